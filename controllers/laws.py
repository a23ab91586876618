"""The registry of grasp control laws: ``LAWS[name](contacts, **params) -> (k, 3)``, and their
specs (:class:`controllers.law_spec.LawSpec`) in ``LAW_SPECS``."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from controllers.approx_null_space_law import SPEC as APPROX_NULL_SPACE
from controllers.force_law import SPEC as FORCE
from controllers.law_spec import Law, LawSpec
from controllers.moment_law import SPEC as MOMENT
from controllers.null_space_law import SPEC as NULL_SPACE
from controllers.switching_law import SPEC as SWITCHING

#: name -> spec. "force" eq. (3), "moment" eq. (6), "null_space" eq. (7),
#: "switching" eq. (18), "approx_null_space" eq. (25).
LAW_SPECS: Mapping[str, LawSpec] = MappingProxyType(
    {spec.name: spec for spec in (FORCE, MOMENT, NULL_SPACE, SWITCHING, APPROX_NULL_SPACE)}
)
#: name -> law function.
LAWS: Mapping[str, Law] = MappingProxyType({name: spec.law for name, spec in LAW_SPECS.items()})
