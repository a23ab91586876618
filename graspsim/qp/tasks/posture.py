"""Posture: the redundant arm drifts back towards a nominal configuration."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Objective, Task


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

    def objective(self, configuration: Configuration) -> Objective:
        n = configuration.n
        hessian, linear = np.zeros((n, n)), np.zeros(n)
        error = self.nominal - configuration.q_target[self.variables]
        hessian[self.variables, self.variables] = self.weight
        linear[self.variables] = -self.weight * self.gain * error
        return Objective(hessian, linear)
