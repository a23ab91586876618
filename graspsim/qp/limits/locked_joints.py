"""Locked joints: variables held still (the spread of a two-finger grasp)."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.limits.base import Box, Limit


class LockedJoints(Limit):
    """``x_j = 0`` for the given variables. The solver eliminates them from the problem (their
    Hessian rows become identity rows), so a lock never makes the fast path fall through."""

    def __init__(self, variables: np.ndarray, n: int) -> None:
        self.variables = np.asarray(variables, dtype=int)
        self._low = np.full(n, -np.inf)
        self._high = np.full(n, np.inf)
        self._low[self.variables] = self._high[self.variables] = 0.0

    def box(self, configuration: Configuration) -> Box:
        return Box(self._low, self._high)
