"""What a task is: a weighted least-squares term on the QP's variables (mink's ``Task``).

A task gives, for this tick's configuration, its Jacobian ``J`` (``m × n`` over the QP's
variables) and its target ``t`` (``m``), and has a weight ``w``: its cost is ``w |J x − t|²``.
The base class forms the quadratic term from them (:meth:`Task.objective`), and the solver stacks
every task's rows, scaled by ``√w``, into one matrix ``A`` and one vector ``b``, so that the QP's
cost is ``½ xᵀ (AᵀA) x − (Aᵀb)ᵀ x`` from a single product (:func:`graspsim.qp.solver.assemble`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from graspsim.qp.configuration import Configuration


@dataclass(frozen=True)
class Objective:
    """``½ xᵀ H x + cᵀ x`` (constant terms dropped). A task of cost ``w |J x − t|²`` gives the
    halved form ``H = w JᵀJ``, ``c = −w Jᵀ t`` (every task does, so their sum is the QP's cost up
    to the factor 2, which does not move the minimiser)."""

    hessian: np.ndarray
    linear: np.ndarray


@dataclass(frozen=True)
class Residual:
    """A task's rows this tick: cost ``weight · |jacobian x − target|²``."""

    jacobian: np.ndarray
    target: np.ndarray
    weight: float


class Task(ABC):
    """A term of the QP's cost: :meth:`residual` gives its Jacobian, target and weight for this
    tick's configuration; :meth:`objective` is the quadratic term they make."""

    weight: float = 1.0

    @abstractmethod
    def residual(self, configuration: Configuration) -> Residual:
        """This task's rows ``J``, target ``t`` and weight ``w`` (cost ``w |J x − t|²``)."""

    def objective(self, configuration: Configuration) -> Objective:
        """``H = w JᵀJ``, ``c = −w Jᵀ t`` of this task."""
        residual = self.residual(configuration)
        jacobian, weight = residual.jacobian, residual.weight
        return Objective(weight * (jacobian.T @ jacobian), -weight * (jacobian.T @ residual.target))
