"""The experiments' batch runner: trials in parallel, a resumable JSONL log, a summary, figures.

Used by ``experiments.towel_roll``, ``experiments.bottles`` and ``experiments.compare``; run on its
own it regenerates the regression references of ``tests/test_experiments_regression.py``:

    python -m experiments.batch --regenerate-references

Seeds: trial ``i`` (0-based) of a run with ``--seed S`` uses the trial seed ``S * 100000 + i``, so
the default ``--seed 0`` runs trial seeds 0, 1, 2, ... (those of ``python -m experiments.trial
--seed N``) and runs with different ``S`` never share a trial.

Files in the output folder:

- ``trials.jsonl``: one record per line (``TrialRecord.to_json(with_history=True)``, non-finite
  numbers written as ``null``), appended and flushed as each trial finishes, in finishing order.
  It is never truncated or rewritten: a run refuses to start on a non-empty one unless resuming,
  and ``--resume`` refuses a truncated or corrupt one.
- ``run.json``: the trial configuration of the run; ``--resume`` refuses a different one.
- ``summary.json``: outcome counts, orientation histograms, convergence statistics, force-closure
  and lift rates, computed from the records of the planned seeds sorted by seed. It holds nothing
  nondeterministic (no wall times), so a resumed run ends with the same file as an uninterrupted
  one.
- ``timing.json``: wall times (kept out of the summary on purpose).
- ``orientation.png`` and ``residuals.png`` (see :mod:`experiments.figures`).
- ``traces/seed_<seed>.rrd`` with ``--rerun``.

Faults: a trial that raises becomes a record with outcome ``unstable`` and the exception as its
``reason``; a trial that kills its worker process (a segfault) is re-run alone in a fresh
process and, if it kills that one too, recorded the same way.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from experiments.pool import Progress, run_trials
from experiments.records import RECORDS, BatchError, finite, read_records
from experiments.summary import Experiment, stats, summarise, to_number
from graspsim.trial import TrialConfig


def _prepare(out: Path, config_json: dict, resume: bool, log) -> list[dict]:
    """Check the output folder (its log ``log`` open for appending and locked), return the
    records already there (resume) or []."""
    records_path = out / RECORDS
    _lock(log, out)
    if records_path.exists() and records_path.stat().st_size and not resume:
        raise BatchError(
            f"{records_path} already holds trials: pass --resume to continue that run, "
            "or choose another --out"
        )
    records = read_records(records_path) if resume else []
    run_path = out / "run.json"
    if resume and run_path.exists():
        try:
            previous = json.loads(run_path.read_text())
        except (OSError, json.JSONDecodeError):
            raise BatchError(f"{run_path} is unreadable; refusing to resume") from None
        if previous.get("config") != config_json:
            changed = sorted(
                key
                for key in set(config_json) | set(previous.get("config") or {})
                if (previous.get("config") or {}).get(key) != config_json.get(key)
            )
            raise BatchError(
                f"--resume: {out} holds a run with a different configuration "
                f"({', '.join(changed)}); choose another --out"
            )
    for record in records:
        for key in ("object", "contacts", "law"):
            if record.get(key) != config_json[key]:
                raise BatchError(
                    f"--resume: {records_path} holds trials of {key}={record.get(key)!r}, "
                    f"not {config_json[key]!r}; choose another --out"
                )
    try:
        write_json(run_path, {"config": config_json})
    except OSError as error:
        raise BatchError(f"cannot write in --out {out}: {error.strerror or error}") from None
    return records


def _lock(log, out: Path) -> None:
    """Hold an exclusive lock on the log for the run: two runs must not append to one file."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        return
    try:
        fcntl.flock(log.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        raise BatchError(f"another run is writing to {out / RECORDS}; wait for it") from None


def write_json(path: Path, value) -> None:
    path.write_text(json.dumps(value, indent=1, allow_nan=False) + "\n")


def _config_json(config: TrialConfig) -> dict:
    return json.loads(json.dumps(finite(asdict(config))))


def run_batch(
    experiment: Experiment,
    out: Path,
    workers: int | None = None,
    resume: bool = False,
    rerun: bool = False,
    quiet: bool = False,
    figures: bool = True,
) -> dict:
    """Run (or finish, with ``resume``) ``experiment`` into ``out``; returns the summary.

    Raises BatchError for a bad output folder or a corrupt log, before any trial runs."""
    out = Path(out)
    workers = workers or os.cpu_count() or 1
    config = experiment.config
    try:
        out.mkdir(parents=True, exist_ok=True)
        log = open(out / RECORDS, "a")
    except OSError as error:
        raise BatchError(f"cannot write in --out {out}: {error.strerror or error}") from None
    with log:
        records = _prepare(out, _config_json(config), resume, log)
        done = {r["seed"] for r in records}
        todo = [seed for seed in experiment.seeds() if seed not in done]
        trace_dir = None
        if rerun:
            trace_dir = out / "traces"
            try:
                trace_dir.mkdir(exist_ok=True)
            except OSError as error:
                raise BatchError(f"cannot create {trace_dir}: {error.strerror or error}") from None
        progress = Progress(
            experiment.name, experiment.trials, experiment.trials - len(todo), not quiet
        )
        start = time.perf_counter()

        def keep(record: dict) -> None:
            log.write(json.dumps(record, allow_nan=False) + "\n")
            log.flush()
            os.fsync(log.fileno())
            records.append(record)
            progress.add(record)

        try:
            run_trials(config, todo, workers, keep, trace_dir)
        finally:
            progress.close()
        wall = time.perf_counter() - start
    summary = summarise(experiment, records)
    write_json(out / "summary.json", summary)
    planned = set(experiment.seeds())
    walls = [r.get("wall_s") for r in records if r["seed"] in planned]
    write_json(
        out / "timing.json",
        finite(
            {
                "wall_s_this_session": wall,
                "trials_this_session": len(todo),
                "workers": workers,
                "trial_wall_s": stats(walls),
                "trial_wall_s_sum": float(np.nansum([to_number(w) for w in walls])),
            }
        ),
    )
    if figures:
        from experiments.figures import write_figures

        ordered = sorted((r for r in records if r["seed"] in planned), key=lambda r: r["seed"])
        write_figures(summary, ordered, out)
    return summary


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.batch --regenerate-references`` (see experiments.references)."""
    from experiments.references import main as references_main

    return references_main(argv)


if __name__ == "__main__":
    sys.exit(main())
