"""The errors of the law registry (controllers/registry.py): a law that cannot be used
(:class:`LawError`, :class:`UnknownLaw`), a law that raised during a trial (:class:`LawRaised`),
each one line, and how an exception is described in them (``Type: message (file.py:line)``).

Pure Python: nothing of graspsim or MuJoCo.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Collection
from pathlib import Path

#: The registry's own files: a frame in them is not where a law went wrong (the innermost frame
#: outside them is what :func:`_describe` names).
_REGISTRY_FILES = frozenset(
    os.path.join(os.path.dirname(__file__), name)
    for name in (
        "registry.py",
        "law_errors.py",
        "law_references.py",
        "law_checks.py",
        "law_guard.py",
    )
)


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


def _where(error: BaseException, skip: Collection[str] = ()) -> str:
    """`` (file.py:line)``: the innermost frame of ``error``'s traceback (outside the files
    ``skip``)."""
    frames = [
        f
        for f in traceback.extract_tb(error.__traceback__)
        if f.filename not in skip and not f.filename.startswith("<frozen")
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
    where = _where(error, _REGISTRY_FILES)
    return f"{type(error).__name__}{': ' + message if message else ''}{where}"
