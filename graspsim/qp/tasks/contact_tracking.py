"""Contact tracking: each pad centre moves so that its contact slides at the law's velocity."""

from __future__ import annotations

import numpy as np

from graspsim.compiled import kernel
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
        with ``P_i J = J − n_i (n_iᵀ J)`` (compiled: :func:`_tracking_rows`)."""
        rows, target = _tracking_rows(
            configuration.frame_jacobians(self.frames),
            np.ascontiguousarray(self.normals, dtype=float),
            np.ascontiguousarray(self.velocities, dtype=float),
            np.ascontiguousarray(self.curvature, dtype=float),
            float(self.pad_radius),
        )
        return Residual(rows, target, self.weight)


@kernel
def _tracking_rows(
    jacobians: np.ndarray,
    normals: np.ndarray,
    velocities: np.ndarray,
    curvature: np.ndarray,
    radius: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(3m, n)`` rows ``P_i J_i`` from the ``(m, 6, n)`` frame Jacobians' linear rows, and
    the ``(3m,)`` targets ``P_i (1 + R κ_i) v_i``."""
    m, n = jacobians.shape[0], jacobians.shape[2]
    rows = np.empty((3 * m, n))
    target = np.empty(3 * m)
    for i in range(m):
        n0, n1, n2 = normals[i, 0], normals[i, 1], normals[i, 2]
        for col in range(n):
            along = n0 * jacobians[i, 0, col] + n1 * jacobians[i, 1, col]
            along += n2 * jacobians[i, 2, col]
            for k in range(3):
                rows[3 * i + k, col] = jacobians[i, k, col] - normals[i, k] * along
        scale = 1.0 + radius * curvature[i]
        v0, v1, v2 = scale * velocities[i, 0], scale * velocities[i, 1], scale * velocities[i, 2]
        normal_speed = n0 * v0 + n1 * v1 + n2 * v2
        target[3 * i] = v0 - n0 * normal_speed
        target[3 * i + 1] = v1 - n1 * normal_speed
        target[3 * i + 2] = v2 - n2 * normal_speed
    return rows, target
