"""References to laws of one's own (controllers/registry.py): ``MODULE:NAME`` or
``PATH.py:NAME``, parsed and loaded, and what they name made a :class:`LawSpec` (a LawSpec, or a
plain law function that gets one with defaults).

Pure Python: nothing of graspsim or MuJoCo.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import re
import sys
import types
from collections.abc import Callable, Mapping
from pathlib import Path

from controllers.law_errors import LawError, _describe
from controllers.law_spec import LawSpec

#: What the one-line errors say a reference looks like.
REFERENCE_FORMS = "MODULE:NAME or PATH.py:NAME"

_IDENTIFIER = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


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


def load_reference(law: str, shipped: Mapping[str, str], sources: dict[str, str]) -> LawSpec:
    """The spec the reference ``law`` names: its module imported, or its file loaded (the
    ``shipped`` source of the file in place of the file; the source loaded kept in
    ``sources``)."""
    where, name, is_file = _split(law)
    module = _load_file(law, where, shipped, sources) if is_file else _import(law, where)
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


def _import(law: str, module: str) -> types.ModuleType:
    try:
        return importlib.import_module(module)
    except Exception as error:
        raise LawError(f"law {law!r}: cannot import {module}: {_describe(error)}") from None


def _load_file(
    law: str, where: str, shipped: Mapping[str, str], sources: dict[str, str]
) -> types.ModuleType:
    path = str(Path(where))
    source = shipped.get(path)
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
    sources[path] = source
    return module
