"""What a limit is: bounds on the QP's variables, or general inequality rows (mink's ``Limit``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspsim.qp.configuration import Configuration


@dataclass(frozen=True)
class Box:
    """``low <= x <= high``."""

    low: np.ndarray
    high: np.ndarray


@dataclass(frozen=True)
class Inequalities:
    """``G x <= h``."""

    matrix: np.ndarray
    bound: np.ndarray


class Limit:
    """A constraint of the QP. Box limits return a :class:`Box` from ``box``; general limits
    return :class:`Inequalities` from ``inequalities`` with at most ``max_rows`` rows, so that a
    persistent solver keeps one sparsity pattern."""

    max_rows: int = 0

    def box(self, configuration: Configuration) -> Box | None:
        """Bounds on the variables this tick, or None."""
        return None

    def inequalities(self, configuration: Configuration) -> Inequalities | None:
        """Inequality rows this tick (none inactive), or None."""
        return None
