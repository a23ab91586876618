"""What a task is: a quadratic objective on the QP's variables (mink's ``Task``)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from graspsim.qp.configuration import Configuration


@dataclass(frozen=True)
class Objective:
    """``½ xᵀ H x + cᵀ x`` (constant terms dropped). A task of cost ``w |R x − t|²`` gives the
    halved form ``H = w RᵀR``, ``c = −w Rᵀ t`` (every task does, so their sum is the QP's cost up
    to the factor 2, which does not move the minimiser)."""

    hessian: np.ndarray
    linear: np.ndarray


class Task(ABC):
    """A term of the QP's cost. ``objective`` gives it for this tick's configuration."""

    @abstractmethod
    def objective(self, configuration: Configuration) -> Objective:
        """This task's quadratic term."""
