"""The regrasp's back-off pose (graspsim/trial/regrasp.py): the palm, where its encoders put it,
moved back along minus its normal, away from the object it faces. The palm's pose now is read
from MuJoCo's forward kinematics (the regrasp computes it with Pinocchio's)."""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from graspsim.kinematics import RobotKinematics
from graspsim.posing import PALM_SITE, arm_configuration_for_palm, look_at_rotation
from graspsim.robot_index import ARM_JOINTS, FINGERS
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial.regrasp import _palm_backed_off

#: The palm's distance from the object's centre before backing off (m).
STANDOFF = 0.15


@pytest.fixture(scope="module")
def palm_facing_the_roll():
    """The palm 15 cm from the towel roll's centre, its normal pointing at the centre from
    above and aside (an oblique approach, turned about itself), the fingers half closed; the
    regrasp's view of the robot (its MuJoCo state and the robot's index) and the kinematics."""
    scene = build_scene(SceneConfig(object="towel_roll"))
    kin = RobotKinematics(scene.config.base_pos, scene.config.base_quat)
    robot = scene.robot
    centre = scene.data.xpos[scene.object_body].copy()
    approach = np.array([0.35, -0.25, -1.0])
    approach /= np.linalg.norm(approach)
    palm = pin.SE3(look_at_rotation(approach, roll=0.4), centre - STANDOFF * approach)
    x = np.zeros(robot.n_actuated)
    x[robot.actuated(*(f"{f}_inner" for f in FINGERS))] = 0.8
    arm, error = arm_configuration_for_palm(kin, palm, (robot.coupling @ x)[len(ARM_JOINTS) :])
    assert error < 1e-6
    x[robot.actuated(*ARM_JOINTS)] = arm
    scene.data.qpos[robot.robot_qpos] = robot.coupling @ x
    mujoco.mj_kinematics(scene.model, scene.data)
    site = scene.model.site(PALM_SITE).id
    now = pin.SE3(
        scene.data.site_xmat[site].reshape(3, 3).copy(), scene.data.site_xpos[site].copy()
    )
    return SimpleNamespace(data=scene.data, robot=robot), kin, now, centre, approach


def test_backing_off_moves_the_palm_by_minus_its_normal_and_keeps_its_orientation(
    palm_facing_the_roll,
):
    robot, kin, now, _, _ = palm_facing_the_roll
    for distance in (0.0, 0.025, 0.1):
        backed = _palm_backed_off(robot, kin, distance)
        np.testing.assert_allclose(backed.rotation, now.rotation, atol=1e-9)
        expected = now.translation - distance * now.rotation[:, 2]
        np.testing.assert_allclose(backed.translation, expected, atol=1e-9)


def test_backing_off_takes_the_palm_away_from_the_object_it_faces(palm_facing_the_roll):
    robot, kin, now, centre, approach = palm_facing_the_roll
    np.testing.assert_allclose(now.rotation[:, 2], approach, atol=1e-6)  # it faces the roll
    backed = _palm_backed_off(robot, kin, 0.04)
    # On the line from the roll's centre through the palm, 4 cm further out.
    np.testing.assert_allclose(backed.translation, centre - (STANDOFF + 0.04) * approach, atol=1e-6)
    assert np.linalg.norm(backed.translation - centre) == pytest.approx(STANDOFF + 0.04, abs=1e-6)
