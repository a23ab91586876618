"""The robot MJCF under physics: hand coupling, load cells, holding poses, scene stability."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from graspsim.kinematics import RobotKinematics
from graspsim.load_cells import FingertipLoadCells
from graspsim.model_files import OBJECTS, ROBOT_XML
from graspsim.posing import (
    arm_configuration_for_palm,
    look_at_rotation,
    palm_over_object,
    place_palm,
)
from graspsim.robot_index import RobotIndex
from graspsim.scene import SceneConfig, build_scene


def step(model, data, seconds: float) -> None:
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)


def test_closing_fingers_keep_torqueswitch_and_spread_coupling(robot_mj):
    data = mujoco.MjData(robot_mj)
    robot = RobotIndex.from_model(robot_mj)
    q = data.qpos
    for spread, inner in [(0.3, 0.6), (1.0, 1.2), (2.5, 2.0)]:
        data.ctrl[robot.hand_actuators] = [spread, inner, inner * 0.8, inner * 0.6]
        step(robot_mj, data, 1.0)
        hand = dict(
            zip(["s1", "i1", "o1", "s2", "i2", "o2", "i3", "o3"], q[robot.hand_qpos], strict=True)
        )
        for finger in "123":
            assert hand[f"i{finger}"] > 0.3
            assert hand[f"o{finger}"] == pytest.approx(hand[f"i{finger}"] / 3, rel=0.02)
        assert hand["s2"] == pytest.approx(hand["s1"], rel=0.02)
        assert hand["s1"] == pytest.approx(spread, abs=0.05)


def box_scene(box_pos, box_half):
    spec = mujoco.MjSpec.from_file(str(ROBOT_XML))
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    box = spec.worldbody.add_body(name="box", pos=box_pos)
    box.add_geom(
        name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=box_half, contype=1, conaffinity=1
    )
    model = spec.compile()
    return model, mujoco.MjData(model)


def test_tared_load_cell_equals_contact_wrench():
    """F3 presses its fingertip on a fixed box; the cell must read the solver's contact wrench.

    Two presses that differ (servo targets 0.55 and 0.7 rad against a face at 0.5 rad: measured
    2.6 N and 11.1 N) so that a cell reading a constant cannot pass. Tolerance 0.01 N on the
    force: the tip-weight compensation this tests is worth 0.08 N here (the error without it;
    0.10-0.11 N with the weight rotated the wrong way), and the measured error is <= 5e-6 N
    (solver tolerance). Torque at the site: 1e-6 N·m, against a measured error <= 4e-9 N·m and
    torques of 3e-5 / 1e-3 N·m (a torque read in the wrong frame errs by about its size)."""
    kin = RobotKinematics()
    rotation = look_at_rotation(np.array([0.1, 0.0, -1.0]))
    palm = pin.SE3(rotation, np.array([0.55, 0.0, 0.40]))
    arm, error = arm_configuration_for_palm(kin, palm)
    assert error < 1e-4
    # Where F3's tip will be when its inner joint reaches 0.5 rad: put the box's face just there.
    q = np.zeros(15)
    q[:7] = arm
    q[13], q[14] = 0.5, 0.5 / 3
    kin.update(q)
    tip_at = kin.placement(kin.frame_id("f3_tip_site")).translation.copy()
    # The closing tip sweeps towards +y (and up): a tall box whose -y face is where the pad will
    # be at 0.5 rad takes its press on that face, with no edge for the pad to ride over.
    box_half = np.array([0.03, 0.02, 0.05])
    centre = tip_at + np.array([0.0, 0.012 + box_half[1], 0.0])
    model, data = box_scene(centre, box_half)
    robot = RobotIndex.from_model(model)
    data.qpos[robot.arm_qpos] = arm
    data.ctrl[robot.arm_actuators] = arm
    mujoco.mj_forward(model, data)
    cells = FingertipLoadCells(model, robot)
    cells.tare(data)
    box_geom = model.geom("box").id
    tip_geom = robot.tip_geoms[2]
    pressed = {}
    for target, label in [(0.55, "light"), (0.7, "firm")]:
        data.ctrl[robot.hand_actuators[3]] = target
        step(model, data, 1.5)
        contacts = [c for c in range(data.ncon) if box_geom in data.contact.geom[c]]
        assert contacts, label
        truth = np.zeros(6)
        site = robot.tip_sites[2]
        for c in contacts:
            contact = data.contact[c]
            assert tip_geom in contact.geom, "only the fingertip may touch the box"
            local = np.zeros(6)
            mujoco.mj_contactForce(model, data, c, local)
            frame = contact.frame.reshape(3, 3)  # rows: normal, tangent, tangent
            force = frame.T @ local[:3]
            torque = frame.T @ local[3:]
            # The contact force acts on geom[1] along +normal (normal points geom[0] -> geom[1]).
            sign = 1.0 if contact.geom[1] == tip_geom else -1.0
            truth[:3] += sign * force
            truth[3:] += sign * (torque + np.cross(contact.pos - data.site_xpos[site], force))
        measured = cells.contact_wrench_world(data)[2]
        pressed[label] = np.linalg.norm(truth[:3])
        assert np.linalg.norm(measured[:3] - truth[:3]) <= 0.01, label
        assert np.linalg.norm(measured[3:] - truth[3:]) <= 1e-6, label
    # the presses differ by far more than the tolerance (measured 2.6 N and 11.1 N)
    assert pressed["light"] > 1.0 and pressed["firm"] > 2.0 * pressed["light"]


@pytest.mark.parametrize(
    "arm",
    [
        [0.0, 0.6, 0.0, 1.9, 0.0, 0.5, 0.0],
        [0.8, -0.4, 1.0, 1.2, -1.0, 0.9, 1.5],
        [-1.2, 1.3, -0.7, 0.4, 0.6, -1.1, -2.0],
    ],
)
def test_arm_holds_pose_under_gravity(robot_mj, arm):
    data = mujoco.MjData(robot_mj)
    robot = RobotIndex.from_model(robot_mj)
    data.qpos[robot.arm_qpos] = arm
    data.ctrl[robot.arm_actuators] = arm
    mujoco.mj_forward(robot_mj, data)
    start = data.xpos[robot.palm_base_body].copy()
    step(robot_mj, data, 2.0)
    assert np.linalg.norm(data.xpos[robot.palm_base_body] - start) < 1e-3


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_scene_stays_stable_while_hand_closes_on_object(name):
    scene = build_scene(SceneConfig(object=name))
    kinematics = RobotKinematics()
    palm = palm_over_object(scene, kinematics, tip_depth=0.07)
    assert place_palm(scene, kinematics, palm) < 1e-4
    model, data = scene.model, scene.data
    data.ctrl[scene.robot.hand_actuators] = [0.0, 1.2, 1.2, 1.2]
    tips = set()  # fingertips that touched the object (a full squeeze may slide them off it)
    for _ in range(round(10.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        for c in range(data.ncon):
            pair = data.contact.geom[c]
            if scene.object_body in model.geom_bodyid[pair]:
                tips |= {int(g) for g in pair if g in scene.robot.tip_geoms}
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert tips, "the closing hand should touch the object with a fingertip"
