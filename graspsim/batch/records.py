"""Trial records on disk: the JSON-ready schema (:class:`graspsim.trial.TrialRecord`'s, failure
records included), one trial run into a record, the append-only ``trials.jsonl`` (written by
:class:`RecordLog`, read back by :func:`read_records`); the run's other files are written whole
(:mod:`graspsim.files`).

This is the writing side of a batch. How the trials are executed (a process pool, a cluster) is
:mod:`graspsim.batch.pool`'s business; only the process that holds the :class:`RecordLog` writes."""

from __future__ import annotations

import errno
import json
import math
import os
import threading
import time
import traceback
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from controllers.registry import LawError, LawRaised
from graspsim.trial import Outcome, TrialConfig, TrialRecord, run_trial

RECORDS = "trials.jsonl"

#: The ``reason`` of a trial whose worker process died twice (a segfault, or an outside kill such
#: as the OOM killer's). Such a record is not a result of the seed: ``--resume`` runs it again.
#: An executor may append detail after it ("...(crash): WorkerCrashedError").
CRASH_REASON = "the trial's worker process died (crash)"
_CRASH_PREFIX = "the trial's worker process died"


class BatchError(Exception):
    """A problem with the run's input or output folder: reported as one line, exit code 2."""


def finite(value):
    """JSON-ready copy of ``value`` with NaN and infinities as None (null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: finite(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [finite(item) for item in value]
    if isinstance(value, np.generic):
        return finite(value.item())
    return value


def failure_record(
    config: TrialConfig,
    seed: int,
    reason: str,
    wall_s: float = 0.0,
    outcome: Outcome = Outcome.UNSTABLE,
) -> dict:
    """The record of a trial that did not produce one (it raised, or its process died): the
    schema of :class:`graspsim.trial.TrialRecord`, outcome ``unstable`` (``error`` when its law
    could not be loaded or raised), ``reason`` saying why."""
    record = TrialRecord.failed(config, seed, reason, wall_s, outcome)
    return finite(record.to_json(with_history=True))


def crash_record(config: TrialConfig, seed: int, detail: str = "") -> dict:
    """The record of a trial whose worker died twice: ``unstable``, reason :data:`CRASH_REASON`
    (with ``detail`` appended after a colon when given)."""
    return failure_record(config, seed, f"{CRASH_REASON}: {detail}" if detail else CRASH_REASON)


def is_crash(record: dict) -> bool:
    """Whether ``record`` says its worker died (not a result of the seed: retried on resume)."""
    return record.get("outcome") == "unstable" and str(record.get("reason") or "").startswith(
        _CRASH_PREFIX
    )


def latest(records: Iterable[dict]) -> dict[int, dict]:
    """The last record of each seed (a log can hold a seed twice: a crash, then its re-run)."""
    by_seed: dict[int, dict] = {}
    for record in records:
        by_seed[record["seed"]] = record
    return by_seed


def trial_outputs(
    seed: int, trace_dir: Path | None, snapshot_dir: Path | None
) -> tuple[str | None, str | None]:
    """The ``trace`` and ``snapshots`` arguments of :func:`run_one` for trial ``seed`` of a
    batch: ``trace_dir/seed_<seed>.rrd`` and the snapshot folder (None where not asked for)."""
    trace = None if trace_dir is None else str(Path(trace_dir) / f"seed_{seed}.rrd")
    return trace, None if snapshot_dir is None else str(snapshot_dir)


def run_one(
    config: TrialConfig, seed: int, trace: str | None = None, snapshots: str | None = None
) -> dict:
    """One trial as a JSON-ready record; an exception becomes an ``unstable`` record (an
    ``error`` one when the law could not be loaded here, or raised outside the control loop).

    ``trace``: a rerun trace file (a failure is the record's ``trace_error``); ``snapshots``: a
    folder for the trial's start and final pictures (:mod:`graspsim.media.snapshots`; a failure is
    the record's ``snapshot_error``)."""
    start = time.perf_counter()
    observers = []
    if snapshots is not None:
        from graspsim.media.snapshots import snapshot_observers

        observers = snapshot_observers(snapshots)
    try:
        record = run_trial(config, seed, observers)
    except (LawError, LawRaised) as error:  # e.g. a worker that cannot import the law
        return failure_record(config, seed, str(error), time.perf_counter() - start, Outcome.ERROR)
    except Exception as error:  # the batch goes on whatever one trial does
        where = traceback.extract_tb(error.__traceback__)[-1]
        reason = (
            f"exception {type(error).__name__}: {error} "
            f"({Path(where.filename).name}:{where.lineno})"
        )
        return failure_record(config, seed, reason, time.perf_counter() - start)
    result = finite(record.to_json(with_history=True))
    if snapshots is not None:
        from graspsim.media.snapshots import save_snapshots

        save_snapshots(observers, result, snapshots, config)
    if trace is not None:
        try:
            from graspsim.recording import write_trace

            write_trace(record, config, trace)
            result["trace"] = Path(trace).name
        except Exception as error:
            result["trace_error"] = f"{type(error).__name__}: {error}"
    return result


def read_records(path: Path) -> list[dict]:
    """The records of a ``trials.jsonl``; BatchError if it is truncated or corrupt."""
    if not path.exists():
        return []
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise BatchError(f"cannot read {path}: {error}") from None
    if not text:
        return []
    advice = "refusing to resume (the file is left as it is: repair or move it)"
    if not text.endswith("\n"):
        lines = text.count("\n") + 1
        raise BatchError(f"{path} is truncated (line {lines} is incomplete); {advice}")
    records = []
    for number, line in enumerate(text.splitlines(), start=1):
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            record = None
        if not (
            isinstance(record, dict)
            and isinstance(record.get("seed"), int)
            and isinstance(record.get("outcome"), str)
        ):
            raise BatchError(f"{path} line {number} is not a trial record; {advice}")
        records.append(record)
    return records


# -- writing --------------------------------------------------------------------------------------

# The descriptors of the open logs of this process. A forked child (a pool worker) closes its
# copies at once: otherwise an orphaned worker would keep the log's lock after its parent died.
_OPEN_LOGS: set[int] = set()
_OPEN_LOGS_LOCK = threading.Lock()


def _close_inherited_logs() -> None:
    for fd in _OPEN_LOGS:
        try:
            os.close(fd)
        except OSError:
            pass
    _OPEN_LOGS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_inherited_logs)

# Test hooks: the system calls the log makes (a test injects a full disk through them).
_write = os.write
_fsync = os.fsync


class RecordLog:
    """A run's ``trials.jsonl``, open for appending and exclusively locked (``flock``) while open.

    Each record is one line written with one ``write`` (looping only on a short write) and
    flushed to disk (``fsync``) before :meth:`append` returns. A write that fails (a full disk)
    is undone: the file is truncated back to its last whole line, so it never holds a partial
    one, and :class:`BatchError` is raised. The descriptor is not inherited: not by ``exec``
    (``O_CLOEXEC``), and a forked child closes its copy at once, so only this process holds the
    lock and it goes with this process."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.owner = os.getpid()
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_CLOEXEC", 0)
        with _OPEN_LOGS_LOCK:
            try:
                self.fd = os.open(self.path, flags, 0o666)
            except OSError as error:
                raise BatchError(f"cannot write {self.path}: {error.strerror or error}") from None
            _OPEN_LOGS.add(self.fd)
        try:
            self._lock()
            self.size = os.fstat(self.fd).st_size
        except BaseException:
            self.close()
            raise
        self.appended = 0

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise BatchError(f"another run is writing to {self.path}; wait for it") from None

    def append(self, record: dict) -> None:
        """Write ``record`` as one line and flush it to disk; BatchError (and no partial line
        left) if it cannot be written."""
        data = (json.dumps(record, allow_nan=False) + "\n").encode()
        view = memoryview(data)
        written = 0
        try:
            while written < len(data):
                count = _write(self.fd, view[written:])
                if count <= 0:
                    raise OSError(errno.EIO, "the write made no progress")
                written += count
            _fsync(self.fd)
        except OSError as error:
            try:
                os.ftruncate(self.fd, self.size)
                undone = ""
            except OSError as truncate_error:
                undone = (
                    f"; and the partial line could not be removed ({truncate_error.strerror}): "
                    "delete the file's last line before resuming"
                )
            raise BatchError(
                f"cannot append to {self.path}: {error.strerror or error}; the record of seed "
                f"{record.get('seed')} is not written, the {self.appended} written before it in "
                f"this session are kept{undone}; make room and continue with --resume"
            ) from None
        self.size += len(data)
        self.appended += 1

    def close(self) -> None:
        """Close the log (its lock goes with it); a no-op in a forked child."""
        if self.fd < 0 or os.getpid() != self.owner:
            return
        with _OPEN_LOGS_LOCK:
            _OPEN_LOGS.discard(self.fd)
            os.close(self.fd)
            self.fd = -1

    def __enter__(self) -> RecordLog:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
