"""The trial configuration from the command line.

Every field of :class:`graspsim.trial.TrialConfig` can be set with ``--set NAME=VALUE``
(repeatable) or from a TOML file ``--config FILE`` whose top-level keys are field names
(:func:`add_config_arguments`, :func:`config_from_args`); the values are typed by
:mod:`graspsim.batch.settings`. Precedence, lowest first:

1. TrialConfig's defaults;
2. the ``--config`` file;
3. the command line: the command's own flags (``--law``, ``--max-ticks``, ``--hold-object``,
   ``--no-avoidance``, ``--contacts``, ...) and ``--set``. A field given by both a flag and
   ``--set`` must get the same value from both (a contradiction is refused); a field given twice
   with ``--set`` takes the last value. A flag that is not given sets nothing, so the file's
   value stands.

``--law`` (:func:`graspsim.cli.flags.add_law_argument`) takes a built-in or installed law's name,
or a law of one's own, ``module:NAME`` or ``path/to/file.py:NAME`` (controllers/registry.py): it
is loaded when the flag is read, and its parameters and outputs are checked with the
configuration, before any trial runs.

What a command fixes itself (the towel-roll command's object, the law comparison's laws) cannot
be set to anything else. Unknown names are refused with the list of known ones, and
TrialConfig's own checks apply; every error is one line and exit code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from graspsim.batch.settings import known_fields, make_config, parse_assignment, read_settings
from graspsim.model_files import object_spec
from graspsim.trial import TrialConfig
from graspsim.trial.config import scene_object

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
    "hold_object": ("hold_object", True),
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


def config_assignment(text: str) -> tuple[str, Any]:
    """argparse type of ``--set NAME=VALUE``: the field's name and its typed value."""
    try:
        return parse_assignment(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def config_file(text: str) -> dict[str, Any]:
    """argparse type of ``--config FILE``: the TOML file's fields, typed and checked."""
    try:
        return read_settings(Path(text))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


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
        + known_fields().replace("%", "%%"),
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
        config = make_config(values)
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
