"""Tasks of the hybrid layer: each contributes a quadratic term to the tick's QP."""

from graspsim.qp.tasks.arm_normal import ArmNormalTask
from graspsim.qp.tasks.base import Objective, Residual, Task
from graspsim.qp.tasks.contact_tracking import ContactTrackingTask
from graspsim.qp.tasks.damping import DampingTask
from graspsim.qp.tasks.joint_velocity import JointVelocityTask
from graspsim.qp.tasks.normal_admittance import (
    NormalAdmittanceTask,
    admittance_speed,
    contact_setpoints,
)
from graspsim.qp.tasks.pad_rolling import PAD_FRONT, PadRollingTask
from graspsim.qp.tasks.posture import PostureTask

__all__ = [
    "PAD_FRONT",
    "ArmNormalTask",
    "ContactTrackingTask",
    "DampingTask",
    "JointVelocityTask",
    "NormalAdmittanceTask",
    "Objective",
    "PadRollingTask",
    "PostureTask",
    "Residual",
    "Task",
    "admittance_speed",
    "contact_setpoints",
]
