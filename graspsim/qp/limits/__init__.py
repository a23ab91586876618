"""Limits of the hybrid layer: each contributes bounds or inequality rows to the tick's QP."""

from graspsim.qp.limits.base import Box, Inequalities, Limit
from graspsim.qp.limits.collision_avoidance import (
    CollisionAvoidanceLimit,
    avoidance_for_scene,
    collision_pairs,
)
from graspsim.qp.limits.joint_position_limit import JointPositionLimit
from graspsim.qp.limits.locked_joints import LockedJoints
from graspsim.qp.limits.support_plane import SupportPlaneLimit, support_for_scene
from graspsim.qp.limits.velocity_limit import VelocityLimit

__all__ = [
    "Box",
    "CollisionAvoidanceLimit",
    "Inequalities",
    "JointPositionLimit",
    "Limit",
    "LockedJoints",
    "SupportPlaneLimit",
    "VelocityLimit",
    "avoidance_for_scene",
    "collision_pairs",
    "support_for_scene",
]
