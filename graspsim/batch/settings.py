"""A trial configuration as settings: :class:`graspsim.trial.TrialConfig`'s fields by name, their
values from text (``--set NAME=VALUE``), from TOML (``--config FILE``, its ``[object]`` table) or
from JSON (a run's ``run.json``), typed by the field; without argparse (the command-line flags
over it are :mod:`graspsim.cli.config_flags`).

Values are typed by the field: numbers (finite), integers, booleans (``true``/``false``/``1``/
``0`` in text, TOML booleans in a file), text, ``none`` for a field that may be None, and JSON (a
TOML table in a file) for dicts such as ``law_params``. Unknown names are refused with the list
of known ones; the field's own range checks are TrialConfig's (:func:`make_config`). Every
problem is a ValueError whose message is the one line a command prints."""

from __future__ import annotations

import json
import math
import tomllib
import typing
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, NoReturn

from controllers import LAW_SPECS
from controllers.registry import LawError
from graspsim.trial import TrialConfig
from graspsim.trial.config import check_law_params

#: Short names accepted on the command line.
OBJECT_ALIASES = {"squirt": "squirt_bottle", "detergent": "detergent_bottle", "towel": "towel_roll"}

#: The keys of a TOML config's ``[object]`` table (and ``--set object.KEY=VALUE``) and the
#: TrialConfig fields they set.
OBJECT_TABLE = {
    "path": "object",
    "name": "object",
    "mass": "object_mass",
    "density": "object_density",
    "friction": "object_friction",
    "scale": "object_file_scale",
    "rest": "object_rest",
    "axis": "object_axis",
}


def object_table(table: dict, folder: Path | None = None) -> dict[str, Any]:
    """The TrialConfig fields of an ``[object]`` table (see :data:`OBJECT_TABLE`); a relative
    ``path`` is taken from ``folder`` (the TOML file's). ValueError for an unknown key."""
    values = {}
    for key, value in table.items():
        if key not in OBJECT_TABLE:
            raise ValueError(f"unknown [object] key {key!r} (known: {', '.join(OBJECT_TABLE)})")
        if key == "path" and isinstance(value, str) and folder is not None:
            value = str(folder / value) if not Path(value).is_absolute() else value
        values[OBJECT_TABLE[key]] = field_value(OBJECT_TABLE[key], value)
    return values


def config_fields() -> dict[str, Any]:
    """TrialConfig's settable fields and their types (the type hint, or the default's type
    when a hint cannot be resolved)."""
    try:
        hints = typing.get_type_hints(TrialConfig)
    except Exception:  # a hint naming something not importable at run time
        hints = {}
    result = {}
    for f in fields(TrialConfig):
        if not f.init:
            continue
        if f.name in hints:
            result[f.name] = hints[f.name]
        else:
            default = f.default_factory() if f.default is MISSING else f.default
            result[f.name] = type(default)
    return result


def known_fields() -> str:
    """The settable field names, comma-separated (for messages and help)."""
    return ", ".join(config_fields())


def _optional(hint) -> tuple[Any, bool]:
    """``(inner type, may be None)`` of a hint such as ``float | None``."""
    args = typing.get_args(hint)
    if type(None) in args:
        rest = [a for a in args if a is not type(None)]
        return (rest[0] if len(rest) == 1 else typing.Any), True
    return hint, False


def field_value(name: str, value: Any) -> Any:
    """``value`` (from TOML or JSON) checked against field ``name``'s type: an int for a float
    becomes a float, a list for a tuple a tuple, an object alias its name. ValueError if it
    does not fit (the field's own range checks are TrialConfig's)."""
    known = config_fields()
    if name not in known:
        raise ValueError(f"unknown TrialConfig field {name!r} (known: {known_fields()})")
    hint, nullable = _optional(known[name])
    if value is None:
        if nullable:
            return None
        raise ValueError(f"{name} cannot be none")
    origin = typing.get_origin(hint) or hint

    def wrong(expected: str) -> NoReturn:
        raise ValueError(f"{name} must be {expected}, got {value!r}")

    if origin is bool:
        if not isinstance(value, bool):
            wrong("true or false")
        return value
    if origin is int:
        if isinstance(value, bool) or not isinstance(value, int):
            wrong("an integer")
        return value
    if origin is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            wrong("a number")
        if not math.isfinite(value):
            wrong("a finite number")
        return float(value)
    if origin is str:
        if not isinstance(value, str):
            wrong("text")
        if name == "law":  # a file reference kept with its absolute path
            try:
                return LAW_SPECS.canonical(value)
            except LawError as error:
                raise ValueError(f"law: {error}") from None
        return OBJECT_ALIASES.get(value, value) if name == "object" else value
    if origin is dict:
        if not isinstance(value, dict):
            wrong("a dict (JSON object, or a TOML table)")
        return value
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            wrong("a list (JSON array)")
        return origin(value)
    return value  # a type this parser does not know: TrialConfig checks it


def parse_field(name: str, text: str) -> Any:
    """The value of field ``name`` from command-line text (see the module docstring);
    ValueError if it is not one."""
    known = config_fields()
    if name not in known:
        raise ValueError(f"unknown TrialConfig field {name!r} (known: {known_fields()})")
    hint, nullable = _optional(known[name])
    origin = typing.get_origin(hint) or hint
    if nullable and text.strip().lower() in ("none", "null"):
        return None
    if origin is bool:
        words = {"true": True, "1": True, "false": False, "0": False}
        if text.strip().lower() not in words:
            raise ValueError(f"{name} must be true, false, 1 or 0, got {text!r}")
        return words[text.strip().lower()]
    if origin is int:
        try:
            return int(text)
        except ValueError:
            raise ValueError(f"{name} must be an integer, got {text!r}") from None
    if origin is float:
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{name} must be a number, got {text!r}") from None
        return field_value(name, value)
    if origin is str:
        return field_value(name, text)
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        raise ValueError(f"{name} must be JSON, got {text!r}") from None
    return field_value(name, value)


def parse_assignment(text: str) -> tuple[str, Any]:
    """``NAME=VALUE`` (``object.KEY=VALUE`` for a key of :data:`OBJECT_TABLE`) as the field's
    name and its typed value; ValueError if it is not one."""
    name, equals, value = text.partition("=")
    if not equals or not name.strip():
        raise ValueError(f"expected NAME=VALUE, got {text!r}")
    key = name.strip().removeprefix("object.")
    if name.strip().startswith("object.") and key in OBJECT_TABLE:
        name = OBJECT_TABLE[key]
    return name.strip(), parse_field(name.strip(), value)


def read_settings(path: Path) -> dict[str, Any]:
    """The fields of TOML file ``path`` (top-level keys, an ``[object]`` table), typed and
    checked; ValueError naming the file if it cannot be read or does not fit."""
    path = Path(path)
    try:
        with path.open("rb") as file:
            table = tomllib.load(file)
    except OSError as error:
        raise ValueError(f"cannot read {path}: {error.strerror or error}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path} is not TOML: {error}") from None
    try:
        values = {}
        for name, value in table.items():
            if name == "object" and isinstance(value, dict):
                values.update(object_table(value, path.parent))
            else:
                values[name] = field_value(name, value)
        return values
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def make_config(values: dict[str, Any]) -> TrialConfig:
    """The TrialConfig of ``values`` with its law's parameters checked; TypeError or ValueError
    (TrialConfig's, the law's) if it is refused."""
    config = TrialConfig(**values)
    check_law_params(config.law, config.law_params)
    return config
