"""Joint position limits, in one place: the QP's velocity damper, the avoidance push, the stall
check and the clip of the integrator's targets all read the same ranges and margins."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.limits.base import Box, Limit

#: Velocity damper: distance kept from a limit (rad) and approach rate (1/s).
LIMIT_MARGIN = 0.03
LIMIT_GAIN = 5.0
#: Arm joints closer than ZONE (rad) to a limit are pushed away at PUSH_GAIN rad/s per rad.
ZONE = 0.3
PUSH_GAIN = 2.0
#: A joint this much inside its damper margin counts as held at the limit (the stall check).
STALL_SLACK = 0.01


class JointPositionLimit(Limit):
    """Position limits ``lower <= q <= upper`` of the actuated joints.

    As a QP limit, a velocity damper: ``x_j >= γ (lower_j + margin − q_j)`` and
    ``x_j <= γ (upper_j − margin − q_j)``, each side clipped to admit 0, so a joint approaches
    ``margin`` from its limit at most exponentially (rate γ) instead of hitting it within one
    tick, and the QP stays feasible. ``q`` is the integrator's target (what the servos track).
    """

    def __init__(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        pushed: np.ndarray,
        margin: float = LIMIT_MARGIN,
        gain: float = LIMIT_GAIN,
    ) -> None:
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        #: Variables that the avoidance push applies to (the arm's).
        self.pushed = np.asarray(pushed, dtype=int)
        self.margin = margin
        self.gain = gain

    def box(self, configuration: Configuration) -> Box:
        q = configuration.q_target
        low = np.minimum(self.gain * (self.lower + self.margin - q), 0.0)
        high = np.maximum(self.gain * (self.upper - self.margin - q), 0.0)
        return Box(low, high)

    def avoidance_targets(self, q: np.ndarray) -> dict[int, float]:
        """Velocity targets moving the pushed joints out of the zone ``ZONE`` next to a limit:
        ``PUSH_GAIN`` rad/s per rad of intrusion (a joint velocity task, see the trial)."""
        sub = q[self.pushed]
        push = np.maximum(0.0, ZONE - (sub - self.lower[self.pushed])) - np.maximum(
            0.0, ZONE - (self.upper[self.pushed] - sub)
        )
        return {int(self.pushed[j]): float(PUSH_GAIN * push[j]) for j in np.flatnonzero(push)}

    def at_limit(self, q: np.ndarray) -> bool:
        """A pushed joint held by the damper (within its margin, plus a slack, of a limit)."""
        sub = q[self.pushed]
        slack = self.margin + STALL_SLACK
        return bool(
            (
                (sub <= self.lower[self.pushed] + slack) | (sub >= self.upper[self.pushed] - slack)
            ).any()
        )

    def clip(self, q: np.ndarray) -> None:
        """Clip targets to the ranges, in place."""
        np.clip(q, self.lower, self.upper, out=q)
