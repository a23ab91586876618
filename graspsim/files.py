"""Files written whole or not at all: the one atomic writer of the project.

Every file the library and the commands write in place (summaries, tables, figures, pictures,
videos, traces, generated models) goes through a temporary file in the target's folder, flushed
to disk (``fsync``), then renamed over the target (``os.replace``): a kill, a full disk or a
writer that raises leaves the old file (or none) and never part of a new one, and the temporary
file is removed on any failure (Ctrl-C included).

    write_atomically(out / "summary.json", text)                # bytes or text (UTF-8)
    write_json(out / "summary.json", summary)                   # strict JSON, indent 1
    write_with(out / "figure.png", lambda temporary: figure.savefig(temporary, dpi=110))

:func:`write_with` is the form for writers that want a path (matplotlib's ``savefig``, pandas'
``to_parquet``, rerun's ``save``, an ffmpeg process): the temporary file keeps the target's
suffix, so a writer that picks its format from the name picks the right one. Temporary names
are unique (``.<stem>.<random>.tmp<suffix>``), so processes writing the same file at once (a
shared cache) do not clash: the last rename wins, each file whole. The parent folder must exist.

The append-only log of a batch (``trials.jsonl``) is not written this way: it is appended to,
one line at a time (:class:`graspsim.batch.records.RecordLog`).
"""

from __future__ import annotations

import json
import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

#: Attempts at a free temporary name before giving up (each a fresh random name).
_NAME_ATTEMPTS = 100


def _create_temporary(path: Path) -> tuple[Path, int]:
    """A new, empty file beside ``path`` (an ordinary file's permissions) and its descriptor."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(_NAME_ATTEMPTS):
        temporary = path.with_name(f".{path.stem}.{secrets.token_hex(4)}.tmp{path.suffix}")
        try:
            return temporary, os.open(temporary, flags, 0o666)
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {path}")


def _fsync(path: Path) -> None:
    descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _failed(error: BaseException, temporary: Path | None, path: Path) -> None:
    """Remove the temporary file; re-raise an OSError naming ``path`` (not the temporary)."""
    if temporary is not None:
        try:
            temporary.unlink()
        except OSError:
            pass
    if isinstance(error, OSError):
        raise OSError(error.errno, error.strerror or str(error), str(path)) from error


def write_with(path: Path | str, write: Callable[[Path], T]) -> T:
    """Let ``write`` write the file at the temporary path it is given, then flush it to disk and
    rename it to ``path``; returns what ``write`` returns.

    If ``write`` raises (or the flush or the rename fails), the temporary file is removed, the
    old ``path`` is left as it was and the exception propagates; an OSError is re-raised naming
    ``path``. The temporary file exists (empty) when ``write`` is called: ``write`` overwrites
    it (a writer that refuses an existing file needs removing it first)."""
    path = Path(path)
    temporary = None
    try:
        temporary, descriptor = _create_temporary(path)
        os.close(descriptor)
        result = write(temporary)
        _fsync(temporary)
        os.replace(temporary, path)
    except BaseException as error:
        _failed(error, temporary, path)
        raise
    return result


def write_atomically(path: Path | str, data: bytes | str) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` whole or not at all (see :func:`write_with`);
    returns ``path``. Raises OSError naming ``path`` (the temporary file removed)."""
    payload = data.encode() if isinstance(data, str) else data
    write_with(path, lambda temporary: temporary.write_bytes(payload))
    return Path(path)


def write_json(path: Path | str, value: object) -> Path:
    """``value`` as indented strict JSON (no NaN), one trailing newline, written atomically;
    returns ``path``. ValueError for a NaN or an infinity (nothing written)."""
    return write_atomically(path, json.dumps(value, indent=1, allow_nan=False) + "\n")
