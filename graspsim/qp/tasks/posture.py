"""Posture: the redundant arm drifts back towards a nominal configuration."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task


class PostureTask(Task):
    """``w |x_a − k (q_nom − q_a)|²`` over the variables ``a`` (the arm joints): a weak pull of
    the arm's self-motion towards ``q_nom`` (the pre-grasp pose), measured on the integrator's
    targets so that it does not fight the servos' tracking error."""

    def __init__(
        self, variables: np.ndarray, nominal: np.ndarray, gain: float = 0.5, weight: float = 1e-5
    ) -> None:
        self.variables = variables
        self.nominal = nominal
        self.gain = gain
        self.weight = weight
        self._rows: np.ndarray | None = None

    def residual(self, configuration: Configuration) -> Residual:
        """Rows: the unit rows of the variables ``a``; targets ``k (q_nom − q_a)``."""
        n = configuration.n
        if self._rows is None or self._rows.shape[1] != n:
            self._rows = np.eye(n)[self.variables]
        error = self.nominal - configuration.q_target[self.variables]
        return Residual(self._rows, self.gain * error, self.weight)
