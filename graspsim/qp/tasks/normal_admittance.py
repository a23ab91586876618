"""Normal admittance: each tracked contact presses with the small inward force of the paper."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task


def admittance_speed(force: np.ndarray, setpoint: float, gain: float, cap: float) -> np.ndarray:
    """Speed along the outward normal ``v_n = k_a (N − N*)``, clipped to ``±cap``: a contact
    pressing harder than the setpoint backs off, one pressing less (or lost, N = 0) moves in."""
    return np.clip(gain * (force - setpoint), -cap, cap)


class NormalAdmittanceTask(Task):
    """Force regulation along each contact normal by admittance.

    With the sensed pressing force ``N_i`` and the setpoint ``N*``, the pad centre's speed along
    the outward normal ``n_i`` should be ``v_n,i = k_a (N_i − N*)`` (:func:`admittance_speed`)
    plus ``n_iᵀ u`` of a common carrying velocity ``u``. Cost ``w Σ_i (n_iᵀ J_i x − v_n,i)²``.
    Together with :class:`ContactTrackingTask` of the same weight this is the point task
    ``w |J_i x − (v_i + v_n,i n_i)|²`` split along the tangent plane and the normal.
    """

    def __init__(
        self,
        frames: list[int],
        normals: np.ndarray,
        speeds: np.ndarray,
        weight: float = 1.0,
    ) -> None:
        self.frames = frames
        self.normals = normals
        self.speeds = speeds
        self.weight = weight

    def residual(self, configuration: Configuration) -> Residual:
        """Rows ``n_iᵀ J_i``, targets ``v_n,i``."""
        jacobians = configuration.linear_jacobians(self.frames)  # (m, 3, n)
        rows = np.einsum("mk,mkn->mn", self.normals, jacobians)
        return Residual(rows, np.asarray(self.speeds, dtype=float), self.weight)
