"""What a grasp control law says about itself: its equation, whether it needs the object's
curvature, the parameters a closed loop should run it with, and the name of what it is doing.

Each law file defines its :class:`LawSpec` beside the law; :data:`controllers.laws.LAW_SPECS`
collects them. A closed loop (graspsim's trial) asks the spec instead of knowing law internals.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Protocol

from controllers._linalg import Array
from controllers.contacts import Contacts
from controllers.opposition import PARALLEL_TOL, is_parallel_opposition


class Law(Protocol):
    """A grasp control law: contacts -> Cartesian tangential velocities (..., k, 3)."""

    def __call__(self, contacts: Contacts, /, **params: float | bool) -> Array: ...


def _no_mode(contacts: Contacts, params: Mapping[str, float | bool]) -> str | None:
    return None


@dataclass(frozen=True)
class LawSpec:
    """A law and its metadata.

    Attributes:
        name: registry key.
        equation: the paper's equation number, e.g. "eq. 25".
        law: the function.
        needs_curvature: whether the law uses the contacts' shape operators (eq. 7 does).
        closed_loop_params: parameters to run the law with on sensed contacts, where they differ
            from the function's kinematic defaults (the caller's own parameters override them).
        phase: for laws with internal phases, the name of the current one (None otherwise).
        end: the law's own end of the grasp, for laws that accept a grasp whose residuals of
            eqs. (1)-(2) have not vanished (``friction_end``: the contacts admit equilibrium in
            the assumed friction cones); a closed loop counts a tick it returns True on as
            converged, as it does one inside the residuals' tolerances. None: the residuals only.
    """

    name: str
    equation: str
    law: Law
    needs_curvature: bool = False
    closed_loop_params: Mapping[str, float | bool] = field(
        default_factory=lambda: MappingProxyType({})
    )
    phase: Callable[[Contacts, Mapping[str, float | bool]], str | None] = _no_mode
    end: Callable[[Contacts, Mapping[str, float | bool]], bool] | None = None

    def ended(self, contacts: Contacts, params: Mapping[str, float | bool]) -> bool:
        """Whether the law's own end of the grasp (``end``) holds for ``contacts`` (one contact
        set); False for a law without one."""
        return self.end is not None and bool(self.end(contacts, params))

    def mode(self, contacts: Contacts, params: Mapping[str, float | bool]) -> str:
        """What the law does for ``contacts`` (one contact set): escaping parallel opposition
        (eq. 5, when the law's ``escape`` is on), its current phase, or its name."""
        tol = params.get("parallel_tol", PARALLEL_TOL)
        if params.get("escape", True) and is_parallel_opposition(contacts, parallel_tol=tol):
            return "escape (eq. 5)"
        return self.phase(contacts, params) or self.name
