"""The guard a law runs in during a trial (controllers/registry.py): what it raises, or a law of
one's own returning unusable velocities, becomes one :class:`LawRaised` that ends the trial
with outcome ``error`` instead of the whole batch.

Pure Python and numpy: nothing of graspsim or MuJoCo.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping

import numpy as np

from controllers.contacts import Contacts
from controllers.law_checks import velocity_problem
from controllers.law_errors import LawRaised, _describe
from controllers.law_spec import LawSpec


def guarded(spec: LawSpec, check_output: bool = False) -> LawSpec:
    """``spec`` with its law and phase raising :class:`LawRaised` (the message, where it was
    raised, and the call count) instead of whatever they raise; with ``check_output`` (a law of
    one's own) also when the law returns velocities of the wrong shape or not finite, and its
    output as a float array."""
    law, phase = spec.law, spec.phase
    name = spec.name
    calls = 0

    @functools.wraps(law)
    def guarded_law(contacts: Contacts, /, **params: float | bool) -> np.ndarray:
        nonlocal calls
        calls += 1
        try:
            velocities = law(contacts, **params)
        except Exception as error:
            raise LawRaised(f"the {name} law raised {_describe(error)}", calls) from error
        if not check_output:
            return velocities
        try:
            v = np.asarray(velocities, dtype=np.float64)
        except (TypeError, ValueError):
            v = None
        if v is None or v.shape != contacts.positions.shape or not np.isfinite(v).all():
            problem = velocity_problem(velocities, contacts) or "returns unusable velocities"
            raise LawRaised(f"the {name} law {problem}", calls)
        return v

    @functools.wraps(phase)
    def guarded_phase(contacts: Contacts, params: Mapping[str, float | bool]) -> str | None:
        try:
            return phase(contacts, params)
        except Exception as error:
            message = f"the {name} law's phase raised {_describe(error)}"
            raise LawRaised(message, calls + 1) from error

    return dataclasses.replace(spec, law=guarded_law, phase=guarded_phase)
