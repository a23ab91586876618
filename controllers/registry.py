"""Where a grasp control law comes from, and the checks it passes before a trial runs it.

A law is named by a text, the same on the command line (``--law``), in
``TrialConfig(law=...)``, in a trial's record and in a run's ``run.json``:

- a built-in name: ``force`` (eq. 3), ``moment`` (eq. 6), ``null_space`` (eq. 7),
  ``switching`` (eq. 18), ``approx_null_space`` (eq. 25), and beyond the paper
  ``friction_end`` (eq. 25 stopped once the contacts hold in assumed friction cones);
- the name of a law an installed package registers in the entry-point group
  :data:`ENTRY_POINT_GROUP` (``graspsim.laws``), e.g. in its ``pyproject.toml``::

      [project.entry-points."graspsim.laws"]
      scheduled_force = "mylaws.scheduled:SPEC"

- a reference to one's own: ``module:NAME`` (an importable module) or ``path/to/file.py:NAME``
  (a file anywhere; kept with its absolute path, so a ``--resume`` or a re-run from another
  folder loads the same file).

``NAME`` is a :class:`controllers.law_spec.LawSpec`, or a plain law function
``law(contacts, *, param=default, ...) -> (k, 3)``, which gets a spec with defaults (named after
the function, no curvature, no closed-loop parameters). :data:`LAW_SPECS` is the one owner of
this: a mapping whose keys are the built-in and installed names and whose lookups also take
references (loaded once per process and cached).

Before a trial runs a law of one's own, :meth:`LawRegistry.check` calls it on a few test contact
sets (2 and 3 contacts on an ellipsoid): it must return finite ``(k, 3)`` velocities tangent to
the contacts (``|v_i · n_i|`` within :data:`TANGENT_TOL` of the largest speed). Every failure
is a :class:`LawError`, one line.

During a trial the law runs :func:`guarded`: an exception it raises (or, for a law of one's own,
velocities of the wrong shape or not finite) is a :class:`LawRaised` with its message, which
ends the trial with outcome ``error`` (graspsim/trial/run.py) instead of the whole batch.

Other processes: a forked worker inherits the loaded laws; a fresh one (a spawned worker, a Ray
task) loads the reference again. A file law's source can be shipped with the task
(:meth:`LawRegistry.shipment` on the driver, :meth:`LawRegistry.receive` in the worker), so a
worker on another machine runs the file the driver checked without having it on its disk
(the file must then import only what is installed there); a ``module:NAME`` or an installed law
must be importable on every worker.

The registry's parts: its errors (controllers/law_errors.py), references to laws of one's own
(law_references.py), the checks before a trial (law_checks.py) and the guard during one
(law_guard.py); their public names are importable from here.

Pure Python and numpy: nothing of graspsim or MuJoCo.
"""

from __future__ import annotations

import importlib.metadata
import os
import re
from collections.abc import Iterator, Mapping
from pathlib import Path

from controllers.approx_null_space_law import SPEC as APPROX_NULL_SPACE
from controllers.force_law import SPEC as FORCE
from controllers.friction_end import SPEC as FRICTION_END
from controllers.law_checks import (
    TANGENT_TOL,
    check_contacts,
    check_law_params,
    check_on_test_contacts,
    velocity_problem,
)
from controllers.law_errors import LawError, LawRaised, UnknownLaw, _describe
from controllers.law_guard import guarded
from controllers.law_references import (
    REFERENCE_FORMS,
    _as_spec,
    _split,
    is_reference,
    load_reference,
)
from controllers.law_spec import Law, LawSpec
from controllers.moment_law import SPEC as MOMENT
from controllers.null_space_law import SPEC as NULL_SPACE
from controllers.switching_law import SPEC as SWITCHING

__all__ = [
    "BUILTIN_SPECS",
    "ENTRY_POINT_GROUP",
    "LAWS",
    "LAW_SPECS",
    "REFERENCE_FORMS",
    "TANGENT_TOL",
    "LawError",
    "LawRaised",
    "LawRegistry",
    "UnknownLaw",
    "check_contacts",
    "guarded",
    "is_reference",
    "velocity_problem",
]

#: The entry-point group through which an installed package registers laws by name.
ENTRY_POINT_GROUP = "graspsim.laws"
#: The paper's laws, in the order of their equations, then the built-in laws beyond the paper
#: (``friction_end``: eq. 25 stopped once friction cones hold, controllers/friction_end.py).
BUILTIN_SPECS: tuple[LawSpec, ...] = (
    FORCE,
    MOMENT,
    NULL_SPACE,
    SWITCHING,
    APPROX_NULL_SPACE,
    FRICTION_END,
)


class LawRegistry(Mapping[str, LawSpec]):
    """The laws by name (built-in, then installed through :data:`ENTRY_POINT_GROUP`); lookups
    also take references (``MODULE:NAME``, ``PATH.py:NAME``). Unknown names raise
    :class:`UnknownLaw` (a KeyError); a reference that cannot be loaded, :class:`LawError`."""

    def __init__(self, builtin: tuple[LawSpec, ...]) -> None:
        self._builtin = {spec.name: spec for spec in builtin}
        self._installed: dict[str, importlib.metadata.EntryPoint] | None = None
        self._loaded: dict[str, LawSpec] = {}
        self._checked: set[tuple] = set()
        #: File law sources: absolute path -> source (read here, or shipped by a driver).
        self._sources: dict[str, str] = {}
        self._shipped: dict[str, str] = {}
        self.functions: Mapping[str, Law] = _Functions(self)

    # -- names ------------------------------------------------------------------------------

    @property
    def builtin(self) -> tuple[str, ...]:
        """The paper's laws' names."""
        return tuple(self._builtin)

    def installed(self) -> dict[str, str]:
        """The installed laws: name -> entry point (``module:NAME``); a name that is built in
        stays the built-in law's."""
        if self._installed is None:
            found = {}
            for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
                if entry.name not in self._builtin and entry.name not in found:
                    found[entry.name] = entry
            self._installed = found
        return {name: entry.value for name, entry in self._installed.items()}

    def refresh(self) -> None:
        """Look for installed laws again (after installing a package in this process)."""
        self._installed = None
        self._loaded = {k: v for k, v in self._loaded.items() if is_reference(k)}

    def forget(self, law: str) -> None:
        """Drop ``law`` from this process's loaded laws: the next lookup loads it again."""
        law = self.canonical(law)
        self._loaded.pop(law, None)
        self._checked = {key for key in self._checked if key[0] != law}

    def names(self) -> tuple[str, ...]:
        """Every law one can name without a reference: built-in, then installed (sorted)."""
        return (*self._builtin, *sorted(self.installed()))

    def known(self) -> str:
        """The names and the reference forms, as the error lines and ``--help`` give them."""
        return f"{', '.join(self.names())}; or {REFERENCE_FORMS}"

    def is_builtin(self, law: str) -> bool:
        """Whether ``law`` names one of the paper's laws."""
        return law in self._builtin

    # -- the Mapping ------------------------------------------------------------------------

    def __getitem__(self, law: str) -> LawSpec:
        return self.resolve(law)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def __contains__(self, law: object) -> bool:
        if not isinstance(law, str):
            return False
        if not is_reference(law):
            return law in self._builtin or law in self.installed()
        try:
            self.resolve(law)
        except LawError:
            return False
        return True

    # -- resolving --------------------------------------------------------------------------

    def canonical(self, law: str) -> str:
        """``law`` as a record keeps it: a name as it is, a file reference with the file's
        absolute path (no file is read). LawError for a malformed reference."""
        if not isinstance(law, str) or not law.strip():
            raise UnknownLaw(f"a law is a name or a reference, got {law!r} (known: {self.known()})")
        if not is_reference(law):
            return law
        where, name, is_file = _split(law)
        if not is_file:
            return law
        return f"{os.path.abspath(os.path.expanduser(where))}:{name}"

    def resolve(self, law: str) -> LawSpec:
        """The spec of ``law`` (a name or a reference; loaded once per process)."""
        law = self.canonical(law)
        if law in self._builtin:
            return self._builtin[law]
        if law in self._loaded:
            return self._loaded[law]
        if is_reference(law):
            spec = self._load_reference(law)
        elif law in self.installed():
            spec = self._load_entry_point(law)
        else:
            raise UnknownLaw(f"unknown law {law!r} (known: {self.known()})")
        self._loaded[law] = spec
        return spec

    def _load_entry_point(self, law: str) -> LawSpec:
        assert self._installed is not None
        entry = self._installed[law]
        what = f"law {law!r} (entry point {entry.value} of {ENTRY_POINT_GROUP})"
        try:
            value = entry.load()
        except Exception as error:
            raise LawError(f"{what}: cannot load it: {_describe(error)}") from None
        return _as_spec(value, law, what)

    def _load_reference(self, law: str) -> LawSpec:
        return load_reference(law, self._shipped, self._sources)

    # -- checks -----------------------------------------------------------------------------

    def check_params(self, law: str, params: Mapping[str, object]) -> None:
        """LawError unless ``params`` are parameters of ``law``'s function, each of the type of
        its default, and every parameter without a default is given (by ``params`` or the
        spec's ``closed_loop_params``)."""
        spec = self.resolve(law)
        shown = law if self.is_builtin(law) or not is_reference(law) else f"{spec.name} ({law})"
        check_law_params(spec, shown, params)

    def check(self, law: str, params: Mapping[str, object], batch: bool = False) -> None:
        """LawError unless ``law`` loads, ``params`` match its signature
        (:meth:`check_params`) and, for a law of one's own, the law run with them
        (``closed_loop_params`` first) returns finite ``(k, 3)`` velocities tangent to the
        contacts on every :func:`check_contacts` set (``batch``: on stacked sets, as the
        kinematic simulator runs it). Cached per (law, params)."""
        self.check_params(law, params)
        law = self.canonical(law)
        if self.is_builtin(law):
            return
        key = (law, tuple(sorted((k, repr(v)) for k, v in params.items())), batch)
        if key in self._checked:
            return
        spec = self.resolve(law)
        shown = f"law {law!r}" if is_reference(law) else f"the {law} law"
        check_on_test_contacts(spec, shown, params, batch)
        self._checked.add(key)

    # -- labels and other processes ---------------------------------------------------------

    def label(self, law: str) -> str:
        """A short name for ``law`` (folders, table rows): the name of a built-in or installed
        law, the spec's name of a reference (only letters, digits, ``_``, ``-``, ``.``)."""
        if not is_reference(law):
            return law
        return re.sub(r"[^\w.-]", "_", self.resolve(law).name) or "law"

    def shipment(self, law: str) -> dict[str, str]:
        """What a worker on another machine needs to load ``law``: the source of a file law by
        its absolute path (empty for a name or a module; the law is loaded here first)."""
        law = self.canonical(law)
        if not is_reference(law):
            return {}
        where, _, is_file = _split(law)
        if not is_file:
            return {}
        self.resolve(law)
        path = str(Path(where))
        return {path: self._sources[path]}

    def receive(self, shipment: Mapping[str, str]) -> None:
        """Take the file law sources a driver shipped (:meth:`shipment`): they are loaded in
        place of the files (a source that changed replaces the law loaded before)."""
        for path, source in shipment.items():
            if self._shipped.get(path) == source:
                continue
            self._shipped[path] = source
            stale = [k for k in self._loaded if k.rpartition(":")[0] == path]
            for key in stale:
                del self._loaded[key]
            self._checked = {key for key in self._checked if key[0] not in stale}


class _Functions(Mapping[str, Law]):
    """The registry's laws as functions (``LAWS[name](contacts, **params)``)."""

    def __init__(self, registry: LawRegistry) -> None:
        self._registry = registry

    def __getitem__(self, law: str) -> Law:
        return self._registry[law].law

    def __iter__(self) -> Iterator[str]:
        return iter(self._registry)

    def __len__(self) -> int:
        return len(self._registry)

    def __contains__(self, law: object) -> bool:
        return law in self._registry


#: Every law by name (and by reference): name -> spec.
LAW_SPECS = LawRegistry(BUILTIN_SPECS)
#: Every law by name (and by reference): name -> law function.
LAWS: Mapping[str, Law] = LAW_SPECS.functions
