"""What a task is: a quadratic objective on the QP's variables (mink's ``Task``)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from graspsim.qp.configuration import Configuration


@dataclass(frozen=True)
class Objective:
    """``½ xᵀ H x + cᵀ x`` (constant terms dropped)."""

    hessian: np.ndarray
    linear: np.ndarray


def least_squares(rows: np.ndarray, targets: np.ndarray, weight: float) -> Objective:
    """The cost ``w |R x − t|²`` as an :class:`Objective`: it equals ``2 (½ xᵀ H x + cᵀ x)``
    plus a constant with ``H = w RᵀR`` and ``c = −w Rᵀ t``. Every task uses this halved form, so
    their sum is the QP's cost up to the factor 2, which does not move the minimiser."""
    return Objective(weight * rows.T @ rows, -weight * rows.T @ targets)


class Task(ABC):
    """A term of the QP's cost. ``objective`` gives it for this tick's configuration."""

    @abstractmethod
    def objective(self, configuration: Configuration) -> Objective:
        """This task's quadratic term."""
