"""The free-standing object's figures and the grip's support budget, on hand-computed cases:
the tipping moment the sensed forces exert, the budget's scaling of the setpoint, the object's
motion in the record, the friction-cone and per-tick-setpoint figures of contact quality, and
the platform fingerprint a run writes."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from graspsim.contact_quality import contact_quality
from graspsim.contact_sensing import SensedContacts
from graspsim.fingerprint import platform_fingerprint
from graspsim.ground_truth import ObjectMotion, TrueContacts
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial.support_budget import FALL, RISE, SupportBudget, tipping_moment


def _sensed(positions, forces, active) -> SensedContacts:
    positions, forces = np.asarray(positions, float), np.asarray(forces, float)
    return SensedContacts(
        positions=positions,
        normals=np.zeros((3, 3)),
        normal_force=np.linalg.norm(forces, axis=1),
        force_world=forces,
        torsion=np.zeros(3),
        active=np.asarray(active, bool),
    )


BASE = np.array([0.5, 0.0, 0.0])


def test_the_tipping_moment_is_that_of_the_horizontal_forces_about_the_base():
    # A side pad 0.2 m up pushed back by 0.5 N along -x (the object pushes the tip): arm
    # (0, 0, 0.2) x force (-0.5, 0, 0) = (0, -0.1, 0): 0.1 N·m. A top pad pressing 2 N
    # straight down adds nothing (vertical); an inactive cell is ignored.
    sensed = _sensed(
        [[0.5, 0.0, 0.2], [0.51, 0.0, 0.2], [0.5, 0.3, 0.1]],
        [[-0.5, 0.0, 0.0], [0.0, 0.0, 2.0], [9.0, 9.0, 0.0]],
        [True, True, False],
    )
    assert tipping_moment(sensed, BASE) == pytest.approx(0.1, abs=1e-12)
    # Two opposed horizontal pads at the same height cancel.
    opposed = _sensed(
        [[0.45, 0.0, 0.15], [0.55, 0.0, 0.15], [0, 0, 0]],
        [[0.7, 0.1, 0.0], [-0.7, -0.1, 0.0], [0, 0, 0]],
        [True, True, False],
    )
    assert tipping_moment(opposed, BASE) == pytest.approx(0.0, abs=1e-12)


def test_the_budget_halves_the_setpoint_over_budget_and_grows_it_back_slowly():
    budget = SupportBudget(1.0, 0.25, 0.03, BASE)
    assert budget.effective == 0.25  # it starts light
    light = _sensed(
        [[0.5, 0, 0.2], [0, 0, 0], [0, 0, 0]], [[-0.05, 0, 0], [0, 0, 0], [0, 0, 0]], [1, 0, 0]
    )
    # 0.01 N·m, a third of the budget: the setpoint grows by RISE a tick, up to N*.
    assert budget.update(light) == pytest.approx(0.25 * RISE)
    assert budget.update(light) == pytest.approx(0.25 * RISE**2)
    for _ in range(200):
        budget.update(light)
    assert budget.effective == 1.0
    # 0.4 N at 0.2 m: 0.08 N·m, 2.67 times the budget: scaled by 0.03 / 0.08 = 0.375, which a
    # tick's fall (at most a halving) allows.
    heavy = _sensed(
        [[0.5, 0, 0.2], [0, 0, 0], [0, 0, 0]], [[-0.4, 0, 0], [0, 0, 0], [0, 0, 0]], [1, 0, 0]
    )
    assert budget.update(heavy) == pytest.approx(max(0.375, FALL))
    assert budget.update(heavy) == pytest.approx(0.25)  # never below the floor
    assert SupportBudget(1.0, 0.25, 0.0, BASE).update(heavy) == 1.0  # off


def test_object_motion_reports_translation_tilt_yaw_and_tipping():
    scene = build_scene(SceneConfig(object="towel_roll"))
    scene.reset()
    scene.hold_object(False)
    motion = ObjectMotion(scene)
    # Move the free body by hand: 3 cm along y, tilted 30° about x after a 10° yaw about z.
    joint = scene.model.body_jntadr[scene.object_body]
    adr = scene.model.jnt_qposadr[joint]
    data = scene.data
    data.qpos[adr + 1] += 0.03
    yaw, tilt = np.radians(10.0), np.radians(30.0)
    q_yaw, q_tilt, q = np.zeros(4), np.zeros(4), np.zeros(4)
    mujoco.mju_axisAngle2Quat(q_yaw, [0, 0, 1], yaw)
    mujoco.mju_axisAngle2Quat(q_tilt, [1, 0, 0], tilt)
    mujoco.mju_mulQuat(q, q_tilt, q_yaw)
    data.qpos[adr + 3 : adr + 7] = q
    mujoco.mj_kinematics(scene.model, data)
    none = np.zeros((3, 3))
    forces = np.array([[-0.3, 0.4, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    motion.update(TrueContacts(none, none, forces, np.array([True, False, False])))
    report = motion.to_json()
    assert report["translation_m"] == pytest.approx(0.03, abs=1e-9)
    assert report["tilt_rad"] == pytest.approx(tilt, abs=1e-9)
    assert report["max_tilt_rad"] == pytest.approx(tilt, abs=1e-9)
    assert report["tipped"]  # 30° > 20°
    assert report["net_horizontal_force_max_n"] == pytest.approx(0.5)  # |(0.3, -0.4)|
    # yaw about the start's axis: the tilt about x turns the 10° yaw's x axis within the
    # tilted plane, its azimuth atan2(cos30 sin10, cos10).
    assert report["yaw_rad"] == pytest.approx(
        math.atan2(math.cos(tilt) * math.sin(yaw), math.cos(yaw)), abs=1e-9
    )


def _frame(force, normal, setpoint, speed=0.01, touching=True):
    return {
        "true_forces": np.array([force, [0, 0, 0], [0, 0, 0]], float),
        "true_normals": np.array([normal, [0, 0, 1], [0, 0, 1]], float),
        "true_touching": np.array([touching, False, False]),
        "true_positions": np.zeros((3, 3)),
        "commanded_velocities": np.array([[speed, 0, 0], [0, 0, 0], [0, 0, 0]], float),
        "qp_path": "box",
        "force_setpoint": setpoint,
    }


def test_contact_quality_uses_each_ticks_setpoint_and_counts_the_friction_cone():
    # Past the 10 settling ticks: a pad pressing 0.3 N along its normal with 0.3 N of friction
    # (on the μ = 1 cone), the tick's setpoint 0.25 (within ±50 %, not above 3x); then the same
    # pad at 0.3 N with 0.1 N of friction (inside the cone) on a 1 N tick (out of the band).
    settle = [_frame([0.0, 0.0, 0.3], [0, 0, 1], 0.25)] * 10
    on_cone = _frame([0.3, 0.0, 0.3], [0, 0, 1], 0.25)
    inside = _frame([0.1, 0.0, 0.3], [0, 0, 1], 1.0)
    trace = [*settle, on_cone, inside]
    quality = contact_quality(trace, 3, setpoint=1.0, dt=0.02, friction=1.0)
    assert quality.sliding_pairs == 2
    assert quality.force_in_band == 0.5
    assert quality.cone_saturated == 0.5
    assert quality.over_force_share == 0.0
    assert math.isnan(contact_quality(trace, 3, 1.0, 0.02).cone_saturated)  # μ not given


def test_a_run_records_its_platform(tmp_path):
    from experiments import towel_roll

    out = tmp_path / "run"
    assert towel_roll.main(["--trials", "1", "--max-ticks", "5", "--out", str(out), "--quiet"]) == 0
    platform = json.loads((out / "run.json").read_text())["platform"]
    assert platform == json.loads(json.dumps(platform_fingerprint()))
    assert {"numpy", "scipy", "mujoco", "pin", "daqp"} <= set(platform["packages"])
    assert platform["simd"] and platform["blas"]
