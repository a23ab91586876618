"""Trial records on disk: the JSON-ready schema (:class:`graspsim.trial.TrialRecord`'s, failure
records included), one trial run into a record, and the append-only ``trials.jsonl`` read back."""

from __future__ import annotations

import json
import math
import time
import traceback
from pathlib import Path

import numpy as np

from graspsim.trial import TrialConfig, TrialRecord, run_trial

RECORDS = "trials.jsonl"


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


def failure_record(config: TrialConfig, seed: int, reason: str, wall_s: float = 0.0) -> dict:
    """The record of a trial that did not produce one (it raised, or its process died): the
    schema of :class:`graspsim.trial.TrialRecord`, outcome ``unstable``, ``reason`` saying why."""
    return finite(TrialRecord.failed(config, seed, reason, wall_s).to_json(with_history=True))


def run_one(config: TrialConfig, seed: int, trace: str | None = None) -> dict:
    """One trial as a JSON-ready record; an exception becomes an ``unstable`` record."""
    start = time.perf_counter()
    try:
        record = run_trial(config, seed)
    except Exception as error:  # the batch goes on whatever one trial does
        where = traceback.extract_tb(error.__traceback__)[-1]
        reason = (
            f"exception {type(error).__name__}: {error} "
            f"({Path(where.filename).name}:{where.lineno})"
        )
        return failure_record(config, seed, reason, time.perf_counter() - start)
    result = finite(record.to_json(with_history=True))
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
