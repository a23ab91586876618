"""Joint velocity targets: variables commanded directly (a finger closing, a member opening)."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Objective, Task


class JointVelocityTask(Task):
    """``w Σ_j (x_j − x_j*)²`` over the variables given a desired velocity ``x_j*``."""

    def __init__(self, targets: dict[int, float], weight: float = 1e-4) -> None:
        self.targets = targets
        self.weight = weight

    def objective(self, configuration: Configuration) -> Objective:
        n = configuration.n
        hessian, linear = np.zeros((n, n)), np.zeros(n)
        for variable, speed in self.targets.items():
            hessian[variable, variable] += self.weight
            linear[variable] -= self.weight * speed
        return Objective(hessian, linear)
