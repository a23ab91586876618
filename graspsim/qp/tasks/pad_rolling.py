"""Pad rolling: keep each contact on the front of its fingertip pad, away from the finger links."""

from __future__ import annotations

import math

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task

#: Where on the pad contact should sit, in the fingertip site frame: on the inner face (-x),
#: turned 30° towards the tip's end (+z), away from the distal link.
PAD_FRONT = np.array([-np.cos(np.pi / 6), 0.0, np.sin(np.pi / 6)])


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
        """``(m, 3)`` desired angular velocities of the tips (world)."""
        rates = np.zeros((len(self.frames), 3))
        for i, frame in enumerate(self.frames):
            placement = configuration.placement(frame)
            offset = self.contact_points[i] - placement.translation
            front = placement.rotation @ PAD_FRONT
            # Scalar arithmetic on 3-vectors: numpy's cross and norm cost more than the maths.
            ox, oy, oz = offset
            fx, fy, fz = front
            ax, ay, az = fy * oz - fz * oy, fz * ox - fx * oz, fx * oy - fy * ox
            length = math.sqrt(ox * ox + oy * oy + oz * oz)
            sine = math.sqrt(ax * ax + ay * ay + az * az)  # |s* x offset|
            stray = math.atan2(sine, fx * ox + fy * oy + fz * oz) - self.dead_band
            if stray > 0 and sine > 1e-9 * max(length, 1e-9):
                rates[i] = (self.gain * stray / sine) * np.array([ax, ay, az])
        return rates

    def residual(self, configuration: Configuration) -> Residual:
        """Rows ``J_ω,i`` (the tips' angular Jacobians), targets ``ω_i``."""
        jacobians = configuration.angular_jacobians(self.frames)  # (m, 3, n)
        n = configuration.n
        return Residual(
            jacobians.reshape(-1, n), self.rates(configuration).reshape(-1), self.weight
        )
