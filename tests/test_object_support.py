"""The free-standing object's figures and the force loop's state, on hand-computed cases: the
tipping moment the sensed forces exert, the balance-scheduled setpoint, the
tipped outcome, the object's motion in the record, the friction-cone and per-tick-setpoint
figures of contact quality, and the platform fingerprint a run writes."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from graspsim.contact_quality import contact_quality
from graspsim.contact_sensing import SensedContacts
from graspsim.fingerprint import platform_fingerprint
from graspsim.ground_truth import MOVED_DISTANCE, ObjectMotion, TrueContacts
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial.force_schedule import (
    RISE,
    ForceSchedule,
    tipping_moment,
)
from graspsim.trial.outcome import Outcome, check_tipped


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


def _eps(norm: float) -> float:
    """ε = ½|r|² of a residual of size ``norm``."""
    return 0.5 * norm * norm


def test_the_schedule_presses_lightly_until_the_grasp_balances():
    # N* = 1 N, floor 0.2 N, band 0.3 .. 0.1 of max(|f|, |m|).
    schedule = ForceSchedule(1.0, 0.2, 0.3, 0.1)
    assert schedule.effective == 0.2  # it starts light
    # Unbalanced: |f| = 0.5 > 0.3 keeps the floor, whatever |m|.
    assert schedule.update(_eps(0.5), _eps(0.0)) == pytest.approx(0.2)
    # |f| small but |m| = 0.4: the moment alone keeps it light (a lever on the rim).
    assert schedule.update(_eps(0.01), _eps(0.4)) == pytest.approx(0.2)
    # Balance 0.2, half way down the band: the target is 0.2 + 0.8 * 0.5 = 0.6 N, reached at
    # most by RISE a tick: 0.2 * 1.05, then 0.2 * 1.05², ...
    assert schedule.target(0.2) == pytest.approx(0.6)
    assert schedule.update(_eps(0.2), _eps(0.05)) == pytest.approx(0.2 * RISE)
    assert schedule.update(_eps(0.05), _eps(0.2)) == pytest.approx(0.2 * RISE**2)
    for _ in range(100):
        schedule.update(_eps(0.2), _eps(0.0))
    assert schedule.effective == pytest.approx(0.6)
    # Balanced (below 0.1): up to N*, then a grasp that comes apart drops to the floor at once.
    for _ in range(100):
        schedule.update(_eps(0.05), _eps(0.05))
    assert schedule.effective == pytest.approx(1.0)
    assert schedule.update(_eps(0.9), _eps(0.0)) == pytest.approx(0.2)
    # A tick without a grasp (NaN residuals) counts as unbalanced.
    assert schedule.update(math.nan, math.nan) == pytest.approx(0.2)
    assert schedule.balance == math.inf
    # Off (the floor at N*): every tick at N*.
    assert ForceSchedule(1.0, 1.0, 0.3, 0.1).update(_eps(0.9), _eps(0.9)) == 1.0


def test_a_pushed_object_is_a_tipped_trial():
    scene = build_scene(SceneConfig(object="towel_roll"))
    scene.reset()
    scene.hold_object(False)
    motion = ObjectMotion(scene)
    data, model = scene.data, scene.model
    adr = model.jnt_qposadr[model.body_jntadr[scene.object_body]]
    none, no_force = np.zeros((3, 3)), np.zeros((3, 3))
    truth = TrueContacts(none, none, no_force, np.zeros(3, bool))
    # Pushed 15 mm along x: not yet; 25 mm: tipped (moved more than 2 cm), however upright.
    data.qpos[adr] += 0.015
    mujoco.mj_kinematics(model, data)
    motion.update(truth)
    assert check_tipped(motion) is None
    data.qpos[adr] += 0.010
    mujoco.mj_kinematics(model, data)
    motion.update(truth)
    stop = check_tipped(motion)
    assert stop is not None and stop.outcome == Outcome.TIPPED
    assert "moved 25 mm" in stop.reason and motion.to_json()["tipped"]
    # Pushed back to its start and tilted 25° in place: tipped by the tilt.
    scene.reset()
    scene.hold_object(False)
    motion = ObjectMotion(scene)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, [0, 1, 0], np.radians(25.0))
    data.qpos[adr + 3 : adr + 7] = quat
    mujoco.mj_kinematics(model, data)
    motion.update(truth)
    stop = check_tipped(motion)
    assert stop is not None and "tilted 25°" in stop.reason


def _place(scene, shift_x: float, tilt_deg: float) -> None:
    """The free object moved ``shift_x`` (m) along x from its start and tilted about y."""
    model, data = scene.model, scene.data
    adr = model.jnt_qposadr[model.body_jntadr[scene.object_body]]
    data.qpos[adr : adr + 7] = model.qpos0[adr : adr + 7]
    data.qpos[adr] += shift_x
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, [0, 1, 0], np.radians(tilt_deg))
    mujoco.mju_mulQuat(quat, quat, model.qpos0[adr + 3 : adr + 7].copy())
    data.qpos[adr + 3 : adr + 7] = quat
    mujoco.mj_kinematics(model, data)


def test_observed_poses_give_the_largest_tilt_and_translation_and_the_tipped_stop():
    """:meth:`ObjectMotion.observe` (the trial's per-tick call, plain floats) keeps the largest
    tilt and translation over the poses, against numpy's arccos and norm of each pose; the
    tipped stop fires on the first pose over a limit and names the largest tilt of an earlier
    pose; at the translation limit, 0.1 µm decides."""
    scene = build_scene(SceneConfig(object="towel_roll"))
    scene.reset()
    scene.hold_object(False)
    motion = ObjectMotion(scene)
    body = scene.object_body
    start, axis0 = scene.data.xpos[body].copy(), scene.data.xmat[body].reshape(3, 3)[:, 2].copy()
    # A 12° tilt in place, back to 5° pushed 15 mm (all inside: not tipped), then 25 mm.
    poses = [(0.0, 12.0), (0.015, 5.0), (0.025, 5.0)]
    stops, tilts, shifts = [], [], []
    for shift, tilt in poses:
        _place(scene, shift, tilt)
        motion.observe()
        axis = scene.data.xmat[body].reshape(3, 3)[:, 2]
        tilts.append(float(np.arccos(np.clip(axis @ axis0, -1.0, 1.0))))
        shifts.append(float(np.linalg.norm(scene.data.xpos[body] - start)))
        stops.append(check_tipped(motion))
        assert motion.max_tilt == pytest.approx(max(tilts), abs=1e-12)
        assert motion.max_translation == pytest.approx(max(shifts), abs=1e-12)
    assert [stop is None for stop in stops] == [True, True, False]
    assert stops[-1].outcome == Outcome.TIPPED
    assert stops[-1].reason == "object tilted 12°, moved 25 mm"
    assert math.degrees(motion.max_tilt) == pytest.approx(12.0, abs=1e-9)
    figures = motion.to_json()
    assert figures["tipped"] and figures["max_translation_m"] == pytest.approx(0.025, abs=1e-9)
    # At the translation limit: 0.1 µm inside is not over, 0.1 µm beyond is.
    for beyond, tipped in ((-1e-7, False), (1e-7, True)):
        scene.reset()
        scene.hold_object(False)
        motion = ObjectMotion(scene)
        _place(scene, MOVED_DISTANCE + beyond, 0.0)
        motion.observe()
        assert (check_tipped(motion) is not None) is tipped
        assert motion.max_translation == pytest.approx(MOVED_DISTANCE + beyond, abs=1e-12)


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
