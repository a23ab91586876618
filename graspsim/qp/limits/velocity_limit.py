"""Joint velocity limits."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.limits.base import Box, Limit


class VelocityLimit(Limit):
    """``|x_j| <= v_max,j`` for every variable."""

    def __init__(self, limit: np.ndarray) -> None:
        self.limit = np.asarray(limit, dtype=float)
        self._box = Box(-self.limit, self.limit)

    def box(self, configuration: Configuration) -> Box:
        return self._box
