"""The registry of grasp control laws: ``LAWS[name](contacts, **params) -> (k, 3)``, and their
specs (:class:`controllers.law_spec.LawSpec`) in ``LAW_SPECS``.

Keys: "force" eq. (3), "moment" eq. (6), "null_space" eq. (7), "switching" eq. (18),
"approx_null_space" eq. (25), "friction_end" (beyond the paper: eq. 25 with the friction-aware
end, controllers/friction_end.py), then the laws installed packages register (entry-point group
``graspsim.laws``); lookups also take a reference to a law of one's own, ``module:NAME`` or
``path/to/file.py:NAME``. Both mappings are views of one
:class:`controllers.registry.LawRegistry`, the owner of where laws come from and of their checks.
"""

from __future__ import annotations

from controllers.law_spec import Law, LawSpec
from controllers.registry import LAW_SPECS, LAWS, LawRegistry

__all__ = ["LAWS", "LAW_SPECS", "Law", "LawRegistry", "LawSpec"]
