"""Damping: a small regularisation of every variable (keeps the Hessian positive definite)."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task


class DampingTask(Task):
    """``w |x|²``: among equally good motions, the slowest."""

    def __init__(self, weight: float = 1e-7) -> None:
        self.weight = weight
        self._rows: np.ndarray | None = None
        self._zeros: np.ndarray | None = None

    def residual(self, configuration: Configuration) -> Residual:
        """Rows: the identity; targets 0."""
        n = configuration.n
        if self._rows is None or len(self._rows) != n:
            self._rows, self._zeros = np.eye(n), np.zeros(n)
        return Residual(self._rows, self._zeros, self.weight)
