"""Arm normal: the arm carries the hand along the contacts' tangent planes, the fingers press."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task


class ArmNormalTask(Task):
    """``w Σ_i (n_iᵀ J_i,arm x_arm)²``: the part of each contact's normal speed that the arm's
    joints make, asked to be zero.

    Without it the QP splits a contact's normal motion into large opposing arm and finger parts
    (an arm translation along the contact line is, for two opposed contacts, one pad in and the
    other out, which the fingers undo), and the two are executed by servos of different lag, so
    their difference jitters the force. With it the fingers regulate the normal force
    (:class:`NormalAdmittanceTask`, weighted far above this) and the arm moves only where the
    fingers cannot: at an opening limit the admittance still wins. ``arm`` are the QP's arm
    variables; the rows are ``n_iᵀ J_i`` with the hand's columns zeroed, target 0.
    """

    def __init__(
        self, frames: list[int], normals: np.ndarray, arm: np.ndarray, weight: float = 1.0
    ) -> None:
        self.frames = frames
        self.normals = normals
        self.arm = arm
        self.weight = weight

    def residual(self, configuration: Configuration) -> Residual:
        """Rows ``n_iᵀ J_i`` on the arm's columns (zero elsewhere), targets 0."""
        jacobians = configuration.linear_jacobians(self.frames)  # (m, 3, n)
        rows = np.zeros((len(self.frames), configuration.n))
        rows[:, self.arm] = np.einsum("mk,mkn->mn", self.normals, jacobians[:, :, self.arm])
        return Residual(rows, np.zeros(len(self.frames)), self.weight)
