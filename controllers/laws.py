"""The registry of grasp control laws: ``LAWS[name](contacts, **params) -> (k, 3)``."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Protocol

from controllers._linalg import Array
from controllers.approx_null_space_law import approx_null_space_law
from controllers.contacts import Contacts
from controllers.force_law import force_law
from controllers.moment_law import moment_law
from controllers.null_space_law import null_space_law
from controllers.switching_law import switching_law


class Law(Protocol):
    """A grasp control law: contacts -> Cartesian tangential velocities (..., k, 3)."""

    def __call__(self, contacts: Contacts, /, **params: float | bool) -> Array: ...


#: name -> law. "force" eq. (3), "moment" eq. (6), "null_space" eq. (7),
#: "switching" eq. (18), "approx_null_space" eq. (25).
LAWS: Mapping[str, Law] = MappingProxyType(
    {
        "force": force_law,
        "moment": moment_law,
        "null_space": null_space_law,
        "switching": switching_law,
        "approx_null_space": approx_null_space_law,
    }
)
