"""Joint velocity targets: variables commanded directly (a finger closing, a member opening)."""

from __future__ import annotations

import numpy as np

from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task


class JointVelocityTask(Task):
    """``w Σ_j (x_j − x_j*)²`` over the variables given a desired velocity ``x_j*``."""

    def __init__(self, targets: dict[int, float], weight: float = 1e-4) -> None:
        self.targets = targets
        self.weight = weight

    def residual(self, configuration: Configuration) -> Residual:
        """Rows: the unit rows of the commanded variables; targets their speeds."""
        n = configuration.n
        rows = np.zeros((len(self.targets), n))
        rows[np.arange(len(self.targets)), list(self.targets)] = 1.0
        return Residual(rows, np.fromiter(self.targets.values(), float), self.weight)
