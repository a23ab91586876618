"""A batch run (:func:`run_batch`): an experiment's trials in parallel into an output folder, a
resumable JSONL log, a summary, figures.

Used by the batch commands (``experiments.towel_roll``, ``experiments.bottles``,
``experiments.objects``, ``experiments.compare``), the robustness sweep and the regression
(:mod:`graspsim.batch.references`).

Seeds: trial ``i`` (0-based) of a run with ``--seed S`` uses the trial seed ``S * 100000 + i``, so
the default ``--seed 0`` runs trial seeds 0, 1, 2, ... (those of ``python -m experiments.trial
--seed N``) and runs with different ``S`` never share a trial.

Files in the output folder:

- ``trials.jsonl``: one record per line (``TrialRecord.to_json(with_history=True)``, non-finite
  numbers written as ``null``), appended (one ``write`` per line) and flushed to disk as each
  trial finishes, in finishing order, and locked while a run writes it. It is never rewritten:
  a run refuses to start on a non-empty one unless resuming, ``--resume`` refuses a truncated or
  corrupt one, and a write that fails (a full disk) is cut back to the last whole line before
  the run stops (one error line, exit code 2). A seed can appear twice: a crash record, then
  its re-run; the last record of a seed counts.
- ``run.json``: the trial configuration, the base seed of the run and the platform it ran on
  (:func:`graspsim.fingerprint.platform_fingerprint`: CPU feature levels, BLAS kernels, package
  versions; same seed, same record holds where it matches); ``--resume`` refuses a
  different one (a different ``--trials`` is fine: the run grows or shrinks), and refuses a log
  whose ``run.json`` is missing (its configuration cannot be checked).
- ``summary.json``: outcome counts, orientation histograms, convergence statistics, force-closure
  and lift rates, computed from the records of the planned seeds sorted by seed. It holds nothing
  nondeterministic (no wall times), so a resumed run ends with the same file as an uninterrupted
  one.
- ``timing.json``: wall times (kept out of the summary on purpose) of the last session that ran
  trials (a ``--resume`` that runs nothing leaves it as it is).
- ``orientation.png`` and ``residuals.png`` (see :mod:`graspsim.batch.figures`).
- ``traces/seed_<seed>.rrd`` with ``--rerun``.

``summary.json``, ``timing.json``, ``run.json``, the figures, the pictures and the traces are
written atomically (:mod:`graspsim.files`: a temporary file in the folder, flushed to disk, then
renamed), so a kill never leaves half of one.

Faults: a trial whose control law raises ends with outcome ``error``, the law's exception as its
``reason`` (graspsim/trial/run.py); a trial that raises otherwise becomes a record with outcome
``unstable`` and the exception as its ``reason``; a trial that kills its worker process (a
segfault, or an outside kill such as the OOM killer's) is re-run alone in a fresh process and, if
it dies there too, recorded as ``unstable`` with the reason "the trial's worker process died
(crash)". Such a crash record is not a result of the seed, so ``--resume`` runs that seed again (a
trial that crashes every time stays ``unstable`` with that reason). With ``--resume --rerun``, a
seed whose trace could not be written is run again too. If the batch process dies (``kill -9``),
its workers exit by themselves and hold no lock on the log, so ``--resume`` can continue at once.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from graspsim.batch.experiment import SEED_STRIDE, Experiment
from graspsim.batch.pool import Progress, TrialRunner, run_trials
from graspsim.batch.records import (
    RECORDS,
    BatchError,
    RecordLog,
    finite,
    is_crash,
    latest,
    read_records,
)
from graspsim.batch.summary import stats, summarise, to_number
from graspsim.files import write_json
from graspsim.fingerprint import platform_fingerprint
from graspsim.trial import TrialConfig

__all__ = ["BatchError", "run_batch"]


def _prepare(out: Path, config_json: dict, seed: int, resume: bool) -> list[dict]:
    """Check the output folder (its log already open and locked), return the records already
    there (resume) or []; write ``run.json`` (the configuration and the base seed)."""
    records_path = out / RECORDS
    if records_path.stat().st_size and not resume:
        raise BatchError(
            f"{records_path} already holds trials: pass --resume to continue that run, "
            "or choose another --out"
        )
    records = read_records(records_path) if resume else []
    run_path = out / "run.json"
    if records and not run_path.exists():
        raise BatchError(
            f"--resume: {run_path} is missing, so the configuration of the trials in "
            f"{records_path} cannot be checked; refusing to resume (restore it, or choose "
            "another --out)"
        )
    if resume and run_path.exists():
        try:
            previous = json.loads(run_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            raise BatchError(f"{run_path} is unreadable; refusing to resume") from None
        before = previous.get("config") if isinstance(previous, dict) else None
        if before != config_json:
            before = before if isinstance(before, dict) else {}
            changed = sorted(
                key
                for key in set(config_json) | set(before)
                if before.get(key) != config_json.get(key)
            )
            raise BatchError(
                f"--resume: {out} holds a run with a different configuration "
                f"({', '.join(changed)}); choose another --out"
            )
        if previous.get("seed", seed) != seed:  # (a run.json of before the seed was kept: any)
            raise BatchError(
                f"--resume: {out} holds a run with base seed {previous['seed']}, not {seed}; "
                "choose another --out"
            )
    for record in records:
        for key in ("object", "contacts", "law", "avoidance"):
            if key in record and record[key] != config_json[key]:
                raise BatchError(
                    f"--resume: {records_path} holds trials of {key}={record[key]!r}, "
                    f"not {config_json[key]!r}; choose another --out"
                )
    try:
        write_json(
            run_path, {"config": config_json, "seed": seed, "platform": platform_fingerprint()}
        )
    except OSError as error:
        raise BatchError(f"cannot write in --out {out}: {error.strerror or error}") from None
    return records


def _config_json(config: TrialConfig) -> dict:
    return json.loads(json.dumps(finite(asdict(config))))


def _to_run(record: dict | None, rerun: bool, snapshot_dir: Path | None = None) -> bool:
    """Whether a seed with this latest record (None: none) runs in this session: a new seed, a
    crash, a trace that failed (with ``rerun``), a picture missing or failed (with snapshots)."""
    if record is None or is_crash(record):
        return True
    if snapshot_dir is not None:
        from graspsim.media.snapshots import snapshot_path

        if (
            "snapshot_error" in record
            or not snapshot_path(snapshot_dir, record["seed"], "final").exists()
        ):
            return True
    return rerun and "trace_error" in record


def _output_dir(out: Path, name: str, what: str) -> Path:
    """``out/name``, created and checked writable before any trial runs."""
    folder = out / name
    try:
        folder.mkdir(exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise BatchError(f"cannot write {what} in {folder}: {error.strerror or error}") from None
    return folder


def _write_output(path: Path, write, log: RecordLog) -> None:
    """Write one of the run's derived files; a failure is one BatchError line that says the
    trials are safe."""
    try:
        write()
    except OSError as error:
        raise BatchError(
            f"cannot write {error.filename or path}: {error.strerror or error}; the trials are "
            f"kept in {log.path}: "
            "fix it and run the same command with --resume to write it"
        ) from None


def run_batch(
    experiment: Experiment,
    out: Path,
    workers: int | None = None,
    resume: bool = False,
    rerun: bool = False,
    quiet: bool = False,
    figures: bool = True,
    executor: TrialRunner | None = None,
    snapshots: bool = False,
) -> dict:
    """Run (or finish, with ``resume``) ``experiment`` into ``out``; returns the summary.

    ``executor`` runs the trials (default :func:`graspsim.batch.pool.run_trials`, a process pool;
    any :class:`graspsim.batch.pool.TrialRunner`). ``snapshots``: each trial's start and final
    grasp pictured in ``out/snapshots`` and a contact sheet of the final grasps,
    ``out/contact_sheet.png`` (:mod:`graspsim.media.snapshots`).

    Raises BatchError for a bad experiment, a bad output folder or a corrupt log before any
    trial runs; for a record or a file that cannot be written (a full disk) after keeping every
    trial already written; and, after writing every file, when ``rerun`` traces could not be
    written."""
    if experiment.trials > SEED_STRIDE:
        raise BatchError(f"at most {SEED_STRIDE} trials per run, not {experiment.trials}")
    out = Path(out)
    workers = workers or os.cpu_count() or 1
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BatchError(f"cannot write in --out {out}: {error.strerror or error}") from None
    with RecordLog(out / RECORDS) as log:
        records = _prepare(out, _config_json(experiment.config), experiment.seed, resume)
        trace_dir = _output_dir(out, "traces", "traces") if rerun else None
        snapshot_dir = _output_dir(out, "snapshots", "pictures") if snapshots else None
        last = latest(records)
        todo = [s for s in experiment.seeds() if _to_run(last.get(s), rerun, snapshot_dir)]
        start = time.perf_counter()
        _run_trials(
            experiment, todo, workers, executor, log, records, quiet, trace_dir, snapshot_dir
        )
        wall = time.perf_counter() - start
        # The derived files, still under the log's lock (a second run cannot interleave).
        last = latest(records)
        ordered = [last[seed] for seed in experiment.seeds() if seed in last]
        summary = summarise(experiment, ordered)
        _write_output(out / "summary.json", lambda: write_json(out / "summary.json", summary), log)
        _write_timing(out, ordered, len(todo), workers, wall, log)
        if figures:
            from graspsim.batch.figures import write_figures

            _write_output(
                out / "orientation.png", lambda: write_figures(summary, ordered, out), log
            )
        if snapshot_dir is not None and any(snapshot_dir.glob("seed_*_final.png")):
            from graspsim.media.snapshots import CONTACT_SHEET, write_contact_sheet

            _write_output(out / CONTACT_SHEET, lambda: write_contact_sheet(out), log)
    if rerun:
        failed = [r for r in ordered if "trace_error" in r]
        if failed:
            raise BatchError(
                f"{len(failed)} of {len(ordered)} traces could not be written (seed "
                f"{failed[0]['seed']}: {failed[0]['trace_error']}); the records, summary and "
                "figures are written: fix the traces folder and run again with --resume --rerun"
            )
    return summary


def _run_trials(
    experiment: Experiment,
    todo: list[int],
    workers: int,
    executor: TrialRunner | None,
    log: RecordLog,
    records: list[dict],
    quiet: bool,
    trace_dir: Path | None,
    snapshot_dir: Path | None,
) -> None:
    """The seeds ``todo`` on ``executor`` (default the process pool), each record appended to
    the log and to ``records`` as it comes, under a progress bar."""
    progress = Progress(
        experiment.name, experiment.trials, experiment.trials - len(todo), not quiet
    )

    def keep(record: dict) -> None:
        log.append(record)
        records.append(record)
        progress.add(record)

    try:
        (executor or run_trials)(experiment.config, todo, workers, keep, trace_dir, snapshot_dir)
    finally:
        progress.close()


def _write_timing(
    out: Path, ordered: list[dict], ran: int, workers: int, wall: float, log: RecordLog
) -> None:
    """``timing.json``: the wall times of this session, when it ran trials (a no-op resume keeps
    the real wall time) or when there is none yet."""
    path = out / "timing.json"
    if not ran and path.exists():
        return
    walls = [r.get("wall_s") for r in ordered]
    timing = finite(
        {
            "wall_s_this_session": wall,
            "trials_this_session": ran,
            "workers": workers,
            "trial_wall_s": stats(walls),
            "trial_wall_s_sum": float(np.nansum([to_number(w) for w in walls])),
        }
    )
    _write_output(path, lambda: write_json(path, timing), log)
