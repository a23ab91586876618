"""Damping: a small regularisation of every variable (keeps the Hessian positive definite)."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Objective, Task


class DampingTask(Task):
    """``w |x|²``: among equally good motions, the slowest."""

    def __init__(self, weight: float = 1e-7) -> None:
        self.weight = weight

    def objective(self, configuration: Configuration) -> Objective:
        n = configuration.n
        return Objective(self.weight * np.eye(n), np.zeros(n))
