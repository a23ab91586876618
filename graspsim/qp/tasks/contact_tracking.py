"""Contact tracking: each pad centre moves so that its contact slides at the law's velocity."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task


class ContactTrackingTask(Task):
    """Tangential tracking of the contacts' commanded velocities.

    The fingertip pad is a sphere of radius ``R`` centred on the tip site, so the contact on the
    object follows the pad's centre whatever the pad's spin: the centre is what tracks. On a
    surface of normal curvature ``κ`` along the motion the centre runs on the surface offset by
    ``R``, so to move the contact at ``v`` it moves at ``(1 + R κ) v``. Cost, over the tracked
    contacts i with outward normal ``n_i`` and tangent projector ``P_i = I − n_i n_iᵀ``:

        w Σ_i |P_i (J_i x − (1 + R κ_i) v_i)|²

    (the normal direction belongs to :class:`NormalAdmittanceTask`). ``v_i`` is the law's
    tangential velocity, distributed to the physical fingers (eqs. 3, 7, 18, 25 give it), plus any
    common carrying velocity (the lift test's).
    """

    def __init__(
        self,
        frames: list[int],
        velocities: np.ndarray,
        normals: np.ndarray,
        curvature: np.ndarray,
        pad_radius: float,
        weight: float = 1.0,
    ) -> None:
        self.frames = frames
        self.velocities = velocities
        self.normals = normals
        self.curvature = curvature
        self.pad_radius = pad_radius
        self.weight = weight

    def residual(self, configuration: Configuration) -> Residual:
        """Rows ``P_i J_i`` (three per contact, of rank two) and targets ``P_i (1 + R κ_i) v_i``,
        with ``P_i J = J − n_i (n_iᵀ J)``."""
        jacobians = configuration.linear_jacobians(self.frames)  # (m, 3, n)
        normals = self.normals
        along = np.einsum("mk,mkn->mn", normals, jacobians)
        projected = jacobians - normals[:, :, None] * along[:, None, :]
        velocities = (1.0 + self.pad_radius * self.curvature)[:, None] * self.velocities
        target = velocities - normals * np.sum(normals * velocities, axis=1, keepdims=True)
        n = configuration.n
        return Residual(projected.reshape(-1, n), target.reshape(-1), self.weight)
