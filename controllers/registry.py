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

Pure Python and numpy: nothing of graspsim or MuJoCo.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import importlib.metadata
import inspect
import math
import os
import re
import sys
import traceback
import types
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

import numpy as np

from controllers.approx_null_space_law import SPEC as APPROX_NULL_SPACE
from controllers.contacts import Contacts
from controllers.force_law import SPEC as FORCE
from controllers.friction_end import SPEC as FRICTION_END
from controllers.law_spec import Law, LawSpec
from controllers.moment_law import SPEC as MOMENT
from controllers.null_space_law import SPEC as NULL_SPACE
from controllers.surfaces import Ellipsoid
from controllers.switching_law import SPEC as SWITCHING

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
#: A law's velocities count as tangent when every |v_i · n_i| is at most this times the largest
#: |v_i| (plus 1e-12): the paper's laws are tangent to 1e-12.
TANGENT_TOL = 1e-6
#: What the one-line errors say a reference looks like.
REFERENCE_FORMS = "MODULE:NAME or PATH.py:NAME"

_IDENTIFIER = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


class LawError(ValueError):
    """A law that cannot be used: it cannot be loaded, is not a law, its parameters do not
    match its signature, or it fails the checks on the test contacts. One line."""

    def __init__(self, message: str) -> None:
        super().__init__(_one_line(message))


class UnknownLaw(LawError, KeyError):
    """A name that is neither built in, nor installed, nor a reference."""

    def __str__(self) -> str:
        return str(self.args[0])


class LawRaised(RuntimeError):
    """The law raised (or returned unusable velocities) while a trial ran it. ``calls``: how
    many times the guarded law had been called in this trial, the failing call included."""

    def __init__(self, message: str, calls: int = 0) -> None:
        super().__init__(_one_line(message))
        self.calls = calls


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def is_reference(law: str) -> bool:
    """Whether ``law`` is a reference to a law of one's own (``MODULE:NAME``, ``PATH.py:NAME``)
    rather than a name."""
    return isinstance(law, str) and ":" in law


def _split(law: str) -> tuple[str, str, bool]:
    """``(module or path, NAME, whether it is a file)`` of a reference; LawError if malformed."""
    where, _, name = law.rpartition(":")
    is_file = where.endswith(".py") or "/" in where or "\\" in where
    if not where or not _IDENTIFIER.match(name):
        raise LawError(
            f"law {law!r}: a reference is {REFERENCE_FORMS}, NAME a Python name (a LawSpec or a "
            "law function defined there)"
        )
    if not is_file and not _IDENTIFIER.match(where):
        raise LawError(
            f"law {law!r}: {where!r} is neither a module name nor a .py file "
            f"(a reference is {REFERENCE_FORMS})"
        )
    return where, name, is_file


def _where(error: BaseException, skip: str | None = None) -> str:
    """`` (file.py:line)``: the innermost frame of ``error``'s traceback (outside ``skip``)."""
    frames = [
        f
        for f in traceback.extract_tb(error.__traceback__)
        if f.filename != skip and not f.filename.startswith("<frozen")
    ]
    if isinstance(error, SyntaxError) and error.filename:
        return f" ({Path(error.filename).name}:{error.lineno})"
    if not frames:
        return ""
    return f" ({Path(frames[-1].filename).name}:{frames[-1].lineno})"


def _describe(error: BaseException) -> str:
    """``Type: message (file.py:line)`` of an exception."""
    if isinstance(error, SyntaxError):
        return f"SyntaxError: {error.msg}{_where(error)}"
    message = str(error)
    return f"{type(error).__name__}{': ' + message if message else ''}{_where(error, __file__)}"


def _as_spec(value: object, name: str, what: str) -> LawSpec:
    """``value`` as a LawSpec: a LawSpec, or a function (which gets a spec with defaults)."""
    if isinstance(value, LawSpec):
        if not callable(value.law):
            raise LawError(
                f"{what}: its LawSpec's law is a {type(value.law).__name__}, not a function"
            )
        _signature(value.law, what)
        return value
    if not callable(value) or isinstance(value, type):
        raise LawError(
            f"{what} is of type {type(value).__name__}, not a law (a LawSpec, or a function "
            "law(contacts, **params) -> (k, 3) velocities)"
        )
    _signature(value, what)
    label = getattr(value, "__name__", name)
    return LawSpec(label if _IDENTIFIER.match(label) else name, "one's own", value)


def _signature(law: Callable, what: str) -> inspect.Signature:
    """The law's signature; LawError unless it can be called with the contacts alone."""
    try:
        signature = inspect.signature(law)
    except (TypeError, ValueError):
        raise LawError(
            f"{what}: its signature cannot be read (a law is a Python function)"
        ) from None
    positional_only = [
        p
        for p in list(signature.parameters.values())[1:]
        if p.kind is inspect.Parameter.POSITIONAL_ONLY and p.default is inspect.Parameter.empty
    ]
    try:
        signature.bind_partial(object())
        if positional_only:
            raise TypeError
    except TypeError:
        raise LawError(
            f"{what}: law{signature} cannot be called as law(contacts): a law takes the contacts "
            "as its one positional argument and its parameters by keyword"
        ) from None
    return signature


def _parameters(law: Callable) -> tuple[dict[str, object], bool]:
    """The law's parameters (name -> default, ``inspect.Parameter.empty`` when required) and
    whether it takes any keyword (``**params``)."""
    params = list(inspect.signature(law).parameters.values())
    accepted: dict[str, object] = {}
    any_keyword = False
    first = True
    for p in params:
        if p.kind is inspect.Parameter.VAR_KEYWORD:
            any_keyword = True
        elif p.kind is inspect.Parameter.KEYWORD_ONLY:
            accepted[p.name] = p.default
        elif p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD:
            if first:  # the contacts
                first = False
            else:
                accepted[p.name] = p.default
        elif p.kind is inspect.Parameter.POSITIONAL_ONLY:
            first = False
    return accepted, any_keyword


def check_contacts(needs_curvature: bool = False, batch: bool = False) -> list[Contacts]:
    """The small contact sets a law of one's own is checked on: 2 and 3 contacts at fixed
    random points of an ellipsoid (semi-axes 0.6, 0.8, 1; positions of the size a trial's law
    sees, divided by the grasp size), with its shape operators when the law needs curvature.
    ``batch``: the same sets stacked (2, k, 3), as the kinematic simulator calls a law."""
    surface = Ellipsoid((0.6, 0.8, 1.0))
    sets = []
    for k in (2, 3):
        points = surface.sample(np.random.default_rng(k), (2, k))
        contacts = surface.contacts(points, needs_curvature)
        if batch:
            sets.append(contacts)
            continue
        for b in range(points.shape[0]):
            s = None if contacts.shape_operators is None else contacts.shape_operators[b]
            sets.append(Contacts._trusted(contacts.positions[b], contacts.normals[b], s))
    return sets


def velocity_problem(velocities: object, contacts: Contacts) -> str | None:
    """What is wrong with a law's output for ``contacts`` (wrong shape, non-finite, not
    tangent), or None."""
    shape = contacts.positions.shape
    try:
        v = np.asarray(velocities, dtype=np.float64)
    except (TypeError, ValueError):
        return f"returns a {type(velocities).__name__}, not an array of {shape} velocities"
    if v.shape != shape:
        return f"returns shape {v.shape} for {contacts.k} contacts, not {shape} (k, 3)"
    if not np.isfinite(v).all():
        return f"returns non-finite velocities ({v[~np.isfinite(v)][0]}) for {contacts.k} contacts"
    normal = np.abs(np.sum(v * contacts.normals, axis=-1))
    scale = float(np.max(np.linalg.norm(v, axis=-1), initial=0.0))
    if float(normal.max()) > TANGENT_TOL * scale + 1e-12:
        return (
            f"returns velocities not tangent to the contacts (|v_i · n_i| up to "
            f"{float(normal.max()):.3g} for speeds up to {scale:.3g}, {contacts.k} contacts): a "
            "law slides the contacts along the surface, v_i · n_i = 0"
        )
    return None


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
        where, name, is_file = _split(law)
        module = self._load_file(law, where) if is_file else self._import(law, where)
        value: object = module
        for part in name.split("."):
            if not hasattr(value, part):
                defined = sorted(
                    key
                    for key, item in vars(module).items()
                    if not key.startswith("_")
                    and (
                        isinstance(item, LawSpec)
                        or (inspect.isfunction(item) and item.__module__ == module.__name__)
                    )
                )
                hint = f" (it defines {', '.join(defined)})" if defined else ""
                raise LawError(f"law {law!r}: {where} has no {name!r}{hint}")
            value = getattr(value, part)
        return _as_spec(value, name.split(".")[-1], f"law {law!r}: {name}")

    def _import(self, law: str, module: str) -> types.ModuleType:
        try:
            return importlib.import_module(module)
        except Exception as error:
            raise LawError(f"law {law!r}: cannot import {module}: {_describe(error)}") from None

    def _load_file(self, law: str, where: str) -> types.ModuleType:
        path = str(Path(where))
        source = self._shipped.get(path)
        if source is None:
            try:
                source = Path(path).read_text()
            except FileNotFoundError:
                raise LawError(f"law {law!r}: no such file {path}") from None
            except (OSError, UnicodeDecodeError) as error:
                reason = getattr(error, "strerror", None) or error
                raise LawError(f"law {law!r}: cannot read {path}: {reason}") from None
        digest = hashlib.sha256(f"{path}\0{source}".encode()).hexdigest()[:12]
        stem = re.sub(r"\W", "_", Path(path).stem)
        module_name = f"_graspsim_law_{stem}_{digest}"
        if module_name in sys.modules:
            module = sys.modules[module_name]
        else:
            module = types.ModuleType(module_name)
            module.__file__ = path
            sys.modules[module_name] = module
            try:
                exec(compile(source, path, "exec"), module.__dict__)
            except BaseException as error:
                del sys.modules[module_name]
                if not isinstance(error, Exception):
                    raise
                raise LawError(f"law {law!r}: cannot import {path}: {_describe(error)}") from None
        self._sources[path] = source
        return module

    # -- checks -----------------------------------------------------------------------------

    def check_params(self, law: str, params: Mapping[str, object]) -> None:
        """LawError unless ``params`` are parameters of ``law``'s function, each of the type of
        its default, and every parameter without a default is given (by ``params`` or the
        spec's ``closed_loop_params``)."""
        spec = self.resolve(law)
        accepted, any_keyword = _parameters(spec.law)
        shown = law if self.is_builtin(law) or not is_reference(law) else f"{spec.name} ({law})"
        merged = {**spec.closed_loop_params, **params}
        for name, value in merged.items():
            if name not in accepted:
                if any_keyword:
                    continue
                raise LawError(
                    f"law_params: the {shown} law takes "
                    f"{', '.join(accepted) or 'no parameters'}, not {name!r}"
                )
            default = accepted[name]
            if isinstance(default, bool):
                fits = isinstance(value, bool)
            elif isinstance(default, int | float):
                fits = isinstance(value, int | float) and not isinstance(value, bool)
                fits = fits and math.isfinite(value)
            else:
                fits = True
            if not fits:
                raise LawError(
                    f"law_params: {name} of the {shown} law must be like its default "
                    f"{default!r}, got {value!r}"
                )
        required = [n for n, d in accepted.items() if d is inspect.Parameter.empty]
        missing = [n for n in required if n not in merged]
        if missing:
            raise LawError(
                f"law_params: the {shown} law needs {', '.join(missing)} (no default): give "
                f"them, e.g. --set law_params='{{\"{missing[0]}\": ...}}'"
            )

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
        merged = {**spec.closed_loop_params, **params}
        shown = f"law {law!r}" if is_reference(law) else f"the {law} law"
        for contacts in check_contacts(spec.needs_curvature, batch):
            where = f"{contacts.k} contacts" + (", batched (2, k, 3)" if batch else "")
            try:
                velocities = spec.law(contacts, **merged)
            except Exception as error:
                raise LawError(
                    f"{shown} raises {_describe(error)} on the test contacts ({where})"
                ) from None
            problem = velocity_problem(velocities, contacts)
            if problem is not None:
                raise LawError(f"{shown} {problem}" + (" (batched)" if batch else ""))
            if batch:
                continue
            try:
                spec.phase(contacts, merged)
            except Exception as error:
                raise LawError(
                    f"{shown}: its phase raises {_describe(error)} on the test contacts"
                ) from None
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
