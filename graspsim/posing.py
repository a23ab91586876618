"""Putting the hand somewhere: palm poses about an object and the arm configuration that reaches
them (IK on the robot's own Pinocchio model)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from graspsim.kinematics import RobotKinematics
from graspsim.model_files import object_spec
from graspsim.scene import HOME_ARM_QPOS, Scene

PALM_SITE = "bhand_palm_site"


def look_at_rotation(approach: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """World rotation of a palm whose normal (local z) points along ``approach``.

    The palm's local y (from F3 towards F1/F2) is the horizontal direction perpendicular to the
    approach, turned by ``roll`` about the approach.
    """
    z = np.asarray(approach, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll), np.sin(roll)
    return np.column_stack([c * x + s * y, -s * x + c * y, z])


def arm_configuration_for_palm(
    kinematics: RobotKinematics,
    palm_target: pin.SE3,
    hand_qpos: np.ndarray | None = None,
    arm_seed: np.ndarray = HOME_ARM_QPOS,
) -> tuple[np.ndarray, float]:
    """Arm joints that put ``bhand_palm_site`` at ``palm_target``; returns (arm q, pose error)."""
    q0 = np.zeros(kinematics.model.nq)
    q0[:7] = arm_seed
    if hand_qpos is not None:
        q0[7:] = hand_qpos
    q, error = kinematics.solve_ik(
        kinematics.frame_id(PALM_SITE), palm_target, q0, joints=np.arange(7)
    )
    return q[:7], error


def place_palm(scene: Scene, kinematics: RobotKinematics, palm_target: pin.SE3) -> float:
    """Reset ``scene`` with the arm at the IK solution for ``palm_target``; returns the IK error.

    This is the start of a trial (the robot moved there before the object was touched), not a
    teleport during grasping.
    """
    arm, error = arm_configuration_for_palm(kinematics, palm_target)
    scene.reset(arm)
    return error


def finger_reach(kinematics: RobotKinematics) -> float:
    """Distance along the palm normal from ``bhand_palm_site`` to a fingertip centre, fingers
    straight (from the robot model)."""
    kinematics.update(np.zeros(kinematics.model.nq))
    palm = kinematics.placement(kinematics.frame_id(PALM_SITE))
    tip = kinematics.placement(kinematics.frame_id("f3_tip_site"))
    return float(palm.actInv(tip).translation[2])


def palm_over_object(scene: Scene, kinematics: RobotKinematics, tip_depth: float) -> pin.SE3:
    """Palm facing down over the object, straight fingertips ``tip_depth`` below its top."""
    obj = object_spec(scene.config.object)
    top = scene.config.table_pos[2] + 2 * obj.half_height
    height = top - tip_depth + finger_reach(kinematics)
    return pin.SE3(
        look_at_rotation(np.array([0.0, 0.0, -1.0])),
        np.array([*scene.config.object_xy, height]),
    )
