"""Pad rolling: keep each contact on the front of its fingertip pad, away from the finger links."""

from __future__ import annotations

import math

import numpy as np

from graspsim.compiled import kernel
from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task

#: Where on the pad contact should sit, in the fingertip site frame: on the inner face (-x),
#: turned 30° towards the tip's end (+z), away from the distal link.
PAD_FRONT = np.array([-np.cos(np.pi / 6), 0.0, np.sin(np.pi / 6)])
PAD_FRONT_X, PAD_FRONT_Y, PAD_FRONT_Z = PAD_FRONT.tolist()


class PadRollingTask(Task):
    """Turn a fingertip when its contact strays from the pad's front.

    With ``s`` the unit direction from the pad centre to the contact and ``s*`` the pad's front
    (:data:`PAD_FRONT` in the tip frame), a tip turning at ``ω`` moves a fixed contact over the
    pad by ``ds = −ω × s``, so ``ω`` along ``s* × s`` brings the contact back to the front. The
    desired rate is ``ω_i = k (θ_i − θ_0) (s* × s)/|s* × s|`` where the contact strays by
    ``θ_i = ∠(s*, s)`` more than the dead band ``θ_0``, else zero. Cost ``w Σ_i |J_ω,i x − ω_i|²``.
    Rolling also moves the contact on the object, which the law does not model, hence the dead
    band and the small weight.
    """

    def __init__(
        self,
        frames: list[int],
        contact_points: np.ndarray,
        gain: float,
        dead_band: float,
        weight: float = 2e-5,
    ) -> None:
        self.frames = frames
        self.contact_points = contact_points
        self.gain = gain
        self.dead_band = dead_band
        self.weight = weight

    def rates(self, configuration: Configuration) -> np.ndarray:
        """``(m, 3)`` desired angular velocities of the tips (world; compiled:
        :func:`_rates`)."""
        placements = [configuration.placement(frame) for frame in self.frames]
        m = len(placements)
        return _rates(
            np.array([placement.translation for placement in placements]).reshape(m, 3),
            np.array([placement.rotation for placement in placements]).reshape(m, 3, 3),
            np.ascontiguousarray(self.contact_points, dtype=float).reshape(m, 3),
            float(self.gain),
            float(self.dead_band),
        )

    def residual(self, configuration: Configuration) -> Residual:
        """Rows ``J_ω,i`` (the tips' angular Jacobians), targets ``ω_i``."""
        jacobians = configuration.angular_jacobians(self.frames)  # (m, 3, n)
        n = configuration.n
        return Residual(
            jacobians.reshape(-1, n), self.rates(configuration).reshape(-1), self.weight
        )


@kernel
def _rates(
    origins: np.ndarray,
    rotations: np.ndarray,
    points: np.ndarray,
    gain: float,
    dead_band: float,
) -> np.ndarray:
    """The rates of :class:`PadRollingTask` from the tips' world origins and rotations and the
    contact points: ``ω_i = k (θ_i − θ_0) (s* × s)/|s* × s|`` where ``θ_i = ∠(s*, s) > θ_0``,
    the pad's front ``s* = R PAD_FRONT`` summed left to right as numpy's product of the tip's
    rotation and PAD_FRONT does (the same bits)."""
    m = origins.shape[0]
    rates = np.zeros((m, 3))
    for i in range(m):
        ox = points[i, 0] - origins[i, 0]
        oy = points[i, 1] - origins[i, 1]
        oz = points[i, 2] - origins[i, 2]
        rot = rotations[i]
        fx = rot[0, 0] * PAD_FRONT_X + rot[0, 1] * PAD_FRONT_Y + rot[0, 2] * PAD_FRONT_Z
        fy = rot[1, 0] * PAD_FRONT_X + rot[1, 1] * PAD_FRONT_Y + rot[1, 2] * PAD_FRONT_Z
        fz = rot[2, 0] * PAD_FRONT_X + rot[2, 1] * PAD_FRONT_Y + rot[2, 2] * PAD_FRONT_Z
        ax, ay, az = fy * oz - fz * oy, fz * ox - fx * oz, fx * oy - fy * ox
        length = math.sqrt(ox * ox + oy * oy + oz * oz)
        sine = math.sqrt(ax * ax + ay * ay + az * az)  # |s* x offset|
        stray = math.atan2(sine, fx * ox + fy * oy + fz * oz) - dead_band
        if stray > 0 and sine > 1e-9 * max(length, 1e-9):
            scale = gain * stray / sine
            rates[i, 0] = scale * ax
            rates[i, 1] = scale * ay
            rates[i, 2] = scale * az
    return rates
