"""Shared command-line plumbing: one clear error line and exit code 2 on bad input, and the
trial configuration from the command line.

Configuration (:func:`add_config_arguments`, :func:`config_from_args`): every field of
:class:`graspsim.trial.TrialConfig` can be set with ``--set NAME=VALUE`` (repeatable) or from a
TOML file ``--config FILE`` whose top-level keys are field names. Values are typed by the field:
numbers (finite), integers, booleans (``true``/``false``/``1``/``0`` on the command line, TOML
booleans in a file), text, ``none`` for a field that may be None, and JSON (a TOML table in a
file) for dicts such as ``law_params``. Precedence, lowest first:

1. TrialConfig's defaults;
2. the ``--config`` file;
3. the command line: the command's own flags (``--law``, ``--max-ticks``, ``--free-object``,
   ``--no-avoidance``, ``--contacts``, ...) and ``--set``. A field given by both a flag and
   ``--set`` must get the same value from both (a contradiction is refused); a field given twice
   with ``--set`` takes the last value. A flag that is not given sets nothing, so the file's
   value stands.

``--law`` (:func:`add_law_argument`) takes a built-in or installed law's name, or a law of one's
own, ``module:NAME`` or ``path/to/file.py:NAME`` (controllers/registry.py): it is loaded when the
flag is read, and its parameters and outputs are checked with the configuration, before any
trial runs.

What a command fixes itself (the towel-roll command's object, the law comparison's laws) cannot
be set to anything else. Unknown names are refused with the list of known ones, and
TrialConfig's own checks apply; every error is one line and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tomllib
import typing
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, NoReturn

from controllers import LAW_SPECS
from controllers.registry import LawError
from graspsim.model_files import known_objects, object_spec
from graspsim.trial import TrialConfig
from graspsim.trial.config import check_law_params, scene_object
from graspsim.user_objects import is_object_path

#: Short names accepted on the command line.
OBJECT_ALIASES = {"squirt": "squirt_bottle", "detergent": "detergent_bottle", "towel": "towel_roll"}


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def object_name(value: str) -> str:
    """argparse type for an object name or alias, or the path of a mesh (``.obj``, ``.stl``,
    ``.ply``) or MJCF (``.xml``) file (which must exist; it is checked with its make when the
    configuration is)."""
    name = OBJECT_ALIASES.get(value, value)
    if is_object_path(name):
        if not Path(name).is_file():
            raise argparse.ArgumentTypeError(f"no such object file: {name}")
        return name
    if name not in known_objects():
        known = ", ".join(sorted([*known_objects(), *OBJECT_ALIASES]))
        raise argparse.ArgumentTypeError(
            f"unknown object {value!r} (known: {known}, or a mesh .obj/.stl/.ply or MJCF .xml file)"
        )
    return name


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


def _integer_at_least(value: str, minimum: int) -> int:
    try:
        number = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {value!r}") from None
    if number < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {number}")
    return number


def positive_int(value: str) -> int:
    """argparse type for an integer > 0."""
    return _integer_at_least(value, 1)


def non_negative_int(value: str) -> int:
    """argparse type for an integer >= 0 (seeds)."""
    return _integer_at_least(value, 0)


def positive_float(value: str) -> float:
    """argparse type for a finite number > 0."""
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {value!r}") from None
    if not (number > 0 and number < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {value}")
    return number


def output_path(value: str) -> Path:
    """argparse type for an output folder or file: not empty (an empty name would be the
    current folder)."""
    if not value.strip():
        raise argparse.ArgumentTypeError("an empty name is not an output (it would be '.')")
    return Path(value)


def add_workers_argument(parser: argparse.ArgumentParser, default: int | None = None) -> None:
    """The shared ``--workers`` flag: parallel trial processes (default: every core)."""
    cores = os.cpu_count() or 1
    default = cores if default is None else default
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=default,
        help=f"parallel worker processes (default {default}; this machine has {cores} cores)",
    )


def add_avoidance_argument(parser: argparse.ArgumentParser) -> None:
    """The shared ``--no-avoidance`` flag: the paper's procedure."""
    parser.add_argument(
        "--no-avoidance",
        action="store_true",
        help="the paper's procedure: no collision avoidance in the hybrid layer (a palm or "
        "finger-link contact still stops the trial); default: avoidance on",
    )


def law_argument(value: str) -> str:
    """argparse type for ``--law``: a built-in or installed law's name, or a reference to one's
    own (``module:NAME``, ``path/to/file.py:NAME``; a file kept with its absolute path), which
    is loaded here: a module or file that cannot be imported, a missing name or one that is not
    a law is one error line. (Its parameters and outputs are checked with the configuration.)"""
    try:
        law = LAW_SPECS.canonical(value)
        LAW_SPECS[law]
    except LawError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return law


def law_help(default: str) -> str:
    """``--law``'s help: the laws one can name (built-in, installed) and the references."""
    installed = LAW_SPECS.installed()
    names = ", ".join(LAW_SPECS.builtin)
    if installed:
        names += "; installed: " + ", ".join(sorted(installed))
    return (
        f"grasp control law: {names}; or one's own, MODULE:NAME or PATH.py:NAME (a LawSpec or a "
        f"law function; docs/usage.md, 'Your own control law'). Default {default}"
        + (", eq. 25, the paper's experiments" if default == "approx_null_space" else "")
    ).replace("%", "%%")


def add_law_argument(parser: argparse.ArgumentParser, default: str) -> None:
    """The shared ``--law`` flag (:func:`law_argument`), a configuration flag."""
    parser.add_argument(
        "--law",
        action=StoreExplicit,
        type=law_argument,
        default=default,
        metavar="LAW",
        help=law_help(default),
    )


def add_max_ticks_argument(parser: argparse.ArgumentParser) -> None:
    """The shared ``--max-ticks`` flag: a trial's timeout in controller ticks."""
    parser.add_argument(
        "--max-ticks",
        action=StoreExplicit,
        type=positive_int,
        default=TrialConfig.max_ticks,
        help=f"a trial's timeout in controller ticks (default {TrialConfig.max_ticks})",
    )


# -- the trial configuration from the command line ----------------------------------------------

#: The namespace attribute listing the destinations of the flags given on the command line.
EXPLICIT = "explicit_flags"

#: Command value flags that set a TrialConfig field: flag destination -> field. They count when
#: given on the command line, which they record with ``action=StoreExplicit``.
VALUE_FLAGS: dict[str, str] = {
    "object": "object",
    "contacts": "contacts",
    "law": "law",
    "max_ticks": "max_ticks",
    "rate": "control_hz",
    "force": "force_setpoint",
    "curvature": "curvature",
    "regrasps": "regrasps",
}
#: Command switches (``store_true``) that set a boolean TrialConfig field when on:
#: flag destination -> (field, its value when the switch is on).
SWITCHES: dict[str, tuple[str, bool]] = {
    "free_object": ("hold_object", False),
    "no_avoidance": ("avoidance", False),
    "no_noise": ("noise", False),
}


class StoreExplicit(argparse.Action):
    """``store``, remembering on the namespace (:data:`EXPLICIT`) that the flag was given, so
    that a default does not override the ``--config`` file."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        setattr(namespace, EXPLICIT, {*getattr(namespace, EXPLICIT, ()), self.dest})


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


def _known() -> str:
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
        raise ValueError(f"unknown TrialConfig field {name!r} (known: {_known()})")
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
        raise ValueError(f"unknown TrialConfig field {name!r} (known: {_known()})")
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


def config_assignment(text: str) -> tuple[str, Any]:
    """argparse type of ``--set NAME=VALUE``: the field's name and its typed value."""
    name, equals, value = text.partition("=")
    if not equals or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    key = name.strip().removeprefix("object.")
    if name.strip().startswith("object.") and key in OBJECT_TABLE:
        name = OBJECT_TABLE[key]
    try:
        return name.strip(), parse_field(name.strip(), value)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def config_file(text: str) -> dict[str, Any]:
    """argparse type of ``--config FILE``: the TOML file's fields, typed and checked."""
    path = Path(text)
    try:
        with path.open("rb") as file:
            table = tomllib.load(file)
    except OSError as error:
        raise argparse.ArgumentTypeError(f"cannot read {path}: {error.strerror or error}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise argparse.ArgumentTypeError(f"{path} is not TOML: {error}") from None
    try:
        values = {}
        for name, value in table.items():
            if name == "object" and isinstance(value, dict):
                values.update(object_table(value, path.parent))
            else:
                values[name] = field_value(name, value)
        return values
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"{path}: {error}") from None


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """The shared ``--set NAME=VALUE`` and ``--config FILE`` flags (see the module docstring)."""
    group = parser.add_argument_group(
        "trial configuration",
        "any TrialConfig field (graspsim/trial/config.py): defaults < --config file < the "
        "command line (its flags and --set, which must agree)",
    )
    group.add_argument(
        "--set",
        type=config_assignment,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a TrialConfig field, e.g. --set speed_gain=0.02 --set noise=false --set "
        "law_params='{\"escape\": false}' (repeatable; the last of a name wins). Names: "
        + _known().replace("%", "%%"),
    )
    group.add_argument(
        "--config",
        type=config_file,
        metavar="FILE.toml",
        help="TrialConfig fields from a TOML file (top-level keys, e.g. speed_gain = 0.02; "
        "law_params as a table)",
    )


def _flag_name(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def given_flags(args: argparse.Namespace) -> dict[str, tuple[str, Any]]:
    """The configuration flags given on the command line: field -> (flag, field value)."""
    explicit = getattr(args, EXPLICIT, set())
    flags = {
        name: (_flag_name(dest), getattr(args, dest))
        for dest, name in VALUE_FLAGS.items()
        if dest in explicit
    }
    for dest, (name, value) in SWITCHES.items():
        if getattr(args, dest, None) is True:
            flags[name] = (_flag_name(dest), value)
    return flags


def config_from_args(
    parser: argparse.ArgumentParser, args: argparse.Namespace, **fixed: Any
) -> TrialConfig:
    """The TrialConfig of parsed flags: ``--config``, the command's flags (:data:`VALUE_FLAGS`
    given, :data:`SWITCHES` on) and ``--set``, in that precedence, and ``fixed`` (fields the
    command sets itself); a contradiction, an unknown field or a value TrialConfig refuses is
    ``parser.error``."""
    values = dict(getattr(args, "config", None) or {})
    flags = given_flags(args)
    values.update({name: value for name, (_, value) in flags.items()})
    for name, value in getattr(args, "set", None) or []:
        if name in flags and flags[name][1] != value:
            flag, flag_value = flags[name]
            parser.error(f"--set {name}={value!r} contradicts {flag} ({name}={flag_value!r})")
        values[name] = value
    for name, value in fixed.items():
        if name in values and values[name] != value:
            parser.error(
                f"{name} is {value!r} in this command; it cannot be set to {values[name]!r}"
            )
        values[name] = value
    try:
        config = TrialConfig(**values)
        check_law_params(config.law, config.law_params)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    given = {*flags, *dict(getattr(args, "set", None) or [])}
    if values.get("curvature") == "oracle" and "curvature" in given:
        if not object_spec(scene_object(config)).analytic:
            parser.error(
                f"--curvature oracle: {config.object!r} has no analytic shape operator (a mesh or "
                "MJCF object); use --curvature estimated"
            )
    return config


#: The executors a batch command can run its trials on (``--executor``).
EXECUTORS = ("process", "ray")


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """The shared ``--executor`` and ``--ray-address`` flags
    (:mod:`graspsim.batch.ray_executor`)."""
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="process",
        help="where the trials run: 'process', a process pool on this machine (default), or "
        "'ray', Ray tasks on a local Ray or on the cluster of --ray-address (the cluster extra: "
        'pip install -e ".[cluster]"); the records and the summary are the same',
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        default=None,
        help="with --executor ray: the cluster to join (e.g. 'auto' on a node of it, or "
        "'HOST:6379'; default the RAY_ADDRESS variable, else a local Ray on --workers CPUs)",
    )


def executor_from_args(parser: OneLineParser, args: argparse.Namespace):
    """The trial runner ``--executor`` names (None: the default process pool); one error line
    and exit code 2 for ``--executor ray`` without Ray, for a cluster address where no Ray
    answers (checked here, before the run writes anything; within 2 * ``PROBE_TIMEOUT_S`` of
    :mod:`graspsim.batch.ray_executor`), or for ``--ray-address`` without ``--executor ray``."""
    if args.executor != "ray":
        if args.ray_address is not None:
            parser.error("argument --ray-address: only with --executor ray")
        return None
    from graspsim.batch.ray_executor import INSTALL_HINT, ray_runner, reach_problem

    try:
        import ray  # noqa: F401
    except ImportError:
        parser.error(f"argument --executor ray: {INSTALL_HINT}")
    problem = reach_problem(args.ray_address)
    if problem is not None:
        parser.error(problem)
    return ray_runner(args.ray_address)


def add_curvature_argument(parser: argparse.ArgumentParser) -> None:
    """The shared ``--curvature`` flag: where eq. 7's shape operators come from."""
    parser.add_argument(
        "--curvature",
        action=StoreExplicit,
        choices=("oracle", "estimated"),
        default=TrialConfig.curvature,
        help="shape operators of the null_space law (eq. 7): the object's analytic ones at the "
        "sensed contacts (oracle, the default) or fitted from the sensed normals and contact "
        "motion (estimated); other laws ignore it",
    )


def add_regrasps_argument(parser: argparse.ArgumentParser) -> None:
    """``--regrasps N``: TrialConfig.regrasps (graspsim/trial/regrasp.py)."""
    parser.add_argument(
        "--regrasps",
        action=StoreExplicit,
        type=non_negative_int,
        default=TrialConfig.regrasps,
        metavar="N",
        help="after an attempt that ends blocked, contact_lost, joint_limit or timeout, open the "
        "hand, back off and place again from a pre-grasp chosen with what the attempt sensed, "
        f"up to N times (default {TrialConfig.regrasps}: the paper's single attempt)",
    )


def add_trial_arguments(parser: argparse.ArgumentParser, seed_help: str) -> None:
    """The flags of a one-trial command (``experiments.trial``, ``experiments.view``): the
    object, contacts, law, seed, timeout, rate, force setpoint, noise, hold, avoidance, curvature
    and ``--set`` / ``--config``; defaults are TrialConfig's."""
    parser.add_argument(
        "--object",
        action=StoreExplicit,
        type=object_name,
        default=TrialConfig.object,
        help="towel_roll (default), squirt_bottle (squirt), detergent_bottle (detergent), the "
        "shipped mug, rounded_box, hex_bottle, egg, cup, flower_pot, or a PATH: a mesh (.obj, "
        ".stl, .ply) or an MJCF file with one body (its make: --set object.mass=0.3, "
        "object.scale=0.001, object.friction, object.density, object.rest=as_given, object.axis; "
        "or [object] in --config)",
    )
    parser.add_argument(
        "--contacts",
        action=StoreExplicit,
        type=int,
        choices=(2, 3),
        default=TrialConfig.contacts,
        help="2 (default): F1+F2 as one virtual finger against F3 (Exp. 1, 3); 3: tripod (Exp. 2)",
    )
    add_law_argument(parser, TrialConfig.law)
    parser.add_argument("--seed", type=non_negative_int, default=0, help=seed_help)
    add_max_ticks_argument(parser)
    parser.add_argument(
        "--rate",
        action=StoreExplicit,
        type=positive_float,
        default=TrialConfig.control_hz,
        help=f"controller rate in Hz, a divisor of the 500 Hz physics "
        f"(default {TrialConfig.control_hz:g})",
    )
    parser.add_argument(
        "--force",
        action=StoreExplicit,
        type=positive_float,
        default=TrialConfig.force_setpoint,
        help=f"inward normal force setpoint per fingertip in N "
        f"(default {TrialConfig.force_setpoint:g})",
    )
    parser.add_argument("--no-noise", action="store_true", help="ideal load cells (no noise/bias)")
    parser.add_argument(
        "--free-object",
        action="store_true",
        help="the object stands free during synthesis instead of being held in place",
    )
    add_avoidance_argument(parser)
    add_config_arguments(parser)
    add_curvature_argument(parser)
    add_regrasps_argument(parser)
