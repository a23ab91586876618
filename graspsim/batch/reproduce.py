"""A trial of a finished batch run again (``python -m experiments.trial --from OUT --seed N``):
the run's configuration (its ``run.json``), the stored record of the seed (its
``trials.jsonl``), and the comparison of a new record with the stored one, every field both hold
but :data:`NOT_COMPARED`; a field only one holds (the record schema changed since the run) is
:func:`unmatched`, not compared."""

from __future__ import annotations

import json
from pathlib import Path

from graspsim.batch.records import RECORDS, BatchError, finite, read_records
from graspsim.batch.settings import config_fields, field_value
from graspsim.trial import TrialConfig, TrialRecord

#: Record fields a re-run is not expected to reproduce: the wall time, and what the batch adds
#: about its trace file.
NOT_COMPARED = ("wall_s", "trace", "trace_error", "snapshot_error")


def read_run(out: Path, seed: int) -> tuple[TrialConfig, dict, list[str]]:
    """The configuration of the run in folder ``out``, the stored record of ``seed`` and the
    fields its run.json does not name (their defaults are used); ValueError saying what is
    wrong with the folder."""
    run_path, records_path = out / "run.json", out / RECORDS
    if not out.is_dir():
        raise ValueError("not a folder")
    try:
        stored = json.loads(run_path.read_text())["config"]
        if not isinstance(stored, dict):
            raise TypeError
    except FileNotFoundError:
        raise ValueError("it has no run.json (not a batch run folder)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError):
        raise ValueError(f"{run_path} is unreadable or has no configuration") from None
    try:
        values = {name: field_value(name, value) for name, value in stored.items()}
        config = TrialConfig(**values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{run_path}: {error}") from None
    missing = [name for name in config_fields() if name not in stored]
    try:
        records = {record["seed"]: record for record in read_records(records_path)}
    except BatchError as error:
        raise ValueError(str(error).split("; refusing")[0]) from None
    if seed not in records:
        held = f"{len(records)} seeds, {min(records)}..{max(records)}" if records else "none"
        raise ValueError(f"seed {seed} is not in {records_path} ({held})")
    return config, records[seed], missing


def json_record(record: TrialRecord) -> dict:
    """The record as ``trials.jsonl`` holds it (non-finite numbers as null, tuples as lists)."""
    return json.loads(json.dumps(finite(record.to_json(with_history=True)), allow_nan=False))


def differences(new: dict, stored: dict) -> list[str]:
    """The record fields (but :data:`NOT_COMPARED`) that both JSON records hold and in which
    they differ."""
    keys = (set(new) & set(stored)) - set(NOT_COMPARED)
    return sorted(key for key in keys if new[key] != stored[key])


def unmatched(new: dict, stored: dict) -> list[str]:
    """The record fields (but :data:`NOT_COMPARED`) only one of the records holds (a field the
    code added or dropped since the run): they cannot be compared."""
    return sorted((set(new) ^ set(stored)) - set(NOT_COMPARED))


def check_lines(
    record: TrialRecord,
    stored: dict,
    missing: list[str],
    seed: int,
    source: Path,
    files_written: bool = False,
) -> tuple[list[str], str | None]:
    """What the re-run's ``record`` of ``seed`` says against its ``stored`` record (from
    ``source``, whose run.json names none of ``missing``): the lines to print and the error line
    of a mismatch (None when it matches)."""
    lines = []
    new = json_record(record)
    changed = differences(new, stored)
    mismatch = None
    if changed:
        mismatch = (
            f"error: the re-run of seed {seed} does not reproduce its record in {source}"
            f" ({', '.join(changed)} differ; stored outcome {stored.get('outcome')}, "
            f"{stored.get('ticks')} ticks)"
            + ("; the files written show the re-run" if files_written else "")
        )
    else:
        lines.append(f"matches the stored record of seed {seed} in {source}")
    if only_one := unmatched(new, stored):
        lines.append(f"note: not compared (in one record only): {', '.join(only_one)}")
    if missing:
        lines.append(f"note: run.json names no {', '.join(missing)}: defaults used")
    return lines, mismatch
