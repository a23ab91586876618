"""Shared command-line plumbing: one clear error line and exit code 2 on bad input."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import NoReturn

from graspsim.model_files import OBJECTS
from graspsim.trial import TrialConfig

#: Short names accepted on the command line.
OBJECT_ALIASES = {"squirt": "squirt_bottle", "detergent": "detergent_bottle", "towel": "towel_roll"}


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def object_name(value: str) -> str:
    """argparse type for an object name or alias."""
    name = OBJECT_ALIASES.get(value, value)
    if name not in OBJECTS:
        known = ", ".join(sorted([*OBJECTS, *OBJECT_ALIASES]))
        raise argparse.ArgumentTypeError(f"unknown object {value!r} (known: {known})")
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


def add_max_ticks_argument(parser: argparse.ArgumentParser) -> None:
    """The shared ``--max-ticks`` flag: a trial's timeout in controller ticks."""
    parser.add_argument(
        "--max-ticks",
        type=positive_int,
        default=TrialConfig.max_ticks,
        help=f"a trial's timeout in controller ticks (default {TrialConfig.max_ticks})",
    )
