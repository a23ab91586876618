"""The commands' argument parser (:class:`OneLineParser`: one clear error line and exit code 2
on bad input) and the argument types their flags share."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NoReturn

from controllers import LAW_SPECS
from controllers.registry import LawError
from graspsim.batch.settings import OBJECT_ALIASES
from graspsim.model_files import known_objects
from graspsim.user_objects import is_object_path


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
