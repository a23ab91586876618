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

import argparse
import json
import math
import multiprocessing
import os
import signal
import sys
import time
import traceback
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from controllers import LAWS
from experiments.cli import OneLineParser, add_max_ticks_argument, non_negative_int, positive_int
from graspsim.trial import OUTCOMES, TrialConfig, TrialRecord, run_trial

SEED_STRIDE = 100_000
HISTOGRAM_BINS = 10
HISTOGRAM_RANGE = (0.0, math.pi / 2)
#: Where converged grasps should end (the paper's main peaks): 2 contacts orthogonal to the
#: major axis (Fig. 4b), 3 contacts with the contact plane's normal along it (Fig. 6b).
TARGET_ORIENTATION = {2: (math.pi / 2, 0.25), 3: (0.0, 0.3)}
DEFAULT_LAW = "approx_null_space"
RECORDS = "trials.jsonl"
REFERENCE_DIR = Path(__file__).resolve().parent.parent / "tests" / "reference"


class BatchError(Exception):
    """A problem with the run's input or output folder: reported as one line, exit code 2."""


@dataclass(frozen=True)
class Experiment:
    """A named batch: the trial configuration, how many trials and the base seed."""

    name: str
    config: TrialConfig
    trials: int
    seed: int = 0

    def seeds(self) -> list[int]:
        return [trial_seed(self.seed, i) for i in range(self.trials)]


def trial_seed(base: int, index: int) -> int:
    """The seed of trial ``index`` of a run with base seed ``base``."""
    if not 0 <= index < SEED_STRIDE:
        raise ValueError(f"at most {SEED_STRIDE} trials per run")
    return base * SEED_STRIDE + index


def experiment_name(config: TrialConfig) -> str:
    """``towel_roll_2``, ``squirt_bottle``, ...; a non-default law or a free object is appended."""
    name = f"towel_roll_{config.contacts}" if config.object == "towel_roll" else config.object
    if config.object != "towel_roll" and config.contacts != 2:
        name += f"_{config.contacts}"
    if config.law != DEFAULT_LAW:
        name += f"_{config.law}"
    if not config.hold_object:
        name += "_free"
    if not config.avoidance:
        name += "_no_avoidance"
    return name


# -- records ------------------------------------------------------------------------------------


def _finite(value):
    """JSON-ready copy of ``value`` with NaN and infinities as None (null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(item) for item in value]
    if isinstance(value, np.generic):
        return _finite(value.item())
    return value


def failure_record(config: TrialConfig, seed: int, reason: str, wall_s: float = 0.0) -> dict:
    """The record of a trial that did not produce one (it raised, or its process died): the
    schema of :class:`graspsim.trial.TrialRecord`, outcome ``unstable``, ``reason`` saying why."""
    return _finite(TrialRecord.failed(config, seed, reason, wall_s).to_json(with_history=True))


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
    result = _finite(record.to_json(with_history=True))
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


# -- summary ------------------------------------------------------------------------------------


def _number(value) -> float:
    return float("nan") if value is None else float(value)


def _stats(values: list[float]) -> dict:
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return {"n": 0, "median": None, "mean": None, "min": None, "max": None}
    array = np.asarray(values, dtype=float)
    return {
        "n": len(values),
        "median": float(np.median(array)),
        "mean": float(np.mean(array)),
        "min": float(array.min()),
        "max": float(array.max()),
    }


def histogram(values: list, edges: np.ndarray) -> list[int]:
    """Counts of the finite ``values`` in the bins of ``edges`` (the last bin is closed)."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return [int(c) for c in np.histogram(finite, bins=edges)[0]]


def bin_edges() -> np.ndarray:
    return np.linspace(*HISTOGRAM_RANGE, HISTOGRAM_BINS + 1)


def summarise(experiment: Experiment, records: list[dict]) -> dict:
    """The run's summary from its records (any order; only the planned seeds count)."""
    planned = set(experiment.seeds())
    by_seed = {}
    for record in records:
        if record["seed"] in planned:
            by_seed.setdefault(record["seed"], record)
    records = [by_seed[seed] for seed in sorted(by_seed)]
    config = experiment.config
    edges = bin_edges()
    outcomes = Counter(r["outcome"] for r in records)
    converged = [r for r in records if r["outcome"] == "converged"]
    initial = [r.get("orientation_initial") for r in records]
    final = [r.get("orientation_final") for r in records]
    target, tolerance = TARGET_ORIENTATION[config.contacts]
    near = [
        r
        for r in converged
        if r.get("orientation_final") is not None
        and abs(r["orientation_final"] - target) <= tolerance
    ]
    epsilons = [r.get("epsilon") for r in converged]
    closure = [e for e in epsilons if e is not None and e > 0]
    lifts = [r.get("lift") for r in converged]
    held = [lift for lift in lifts if isinstance(lift, dict) and lift.get("held")]
    tested = [lift for lift in lifts if isinstance(lift, dict)]
    reasons = Counter(
        f"{r['outcome']}: {r.get('reason') or '-'}" for r in records if r["outcome"] != "converged"
    )
    return _finite(
        {
            "experiment": experiment.name,
            "object": config.object,
            "contacts": config.contacts,
            "law": config.law,
            "hold_object": config.hold_object,
            "avoidance": config.avoidance,
            "max_ticks": config.max_ticks,
            "seed": experiment.seed,
            "trials_planned": experiment.trials,
            "trials": len(records),
            "missing_seeds": sorted(planned - set(by_seed)),
            "outcomes": {name: outcomes.get(name, 0) for name in OUTCOMES}
            | {name: n for name, n in outcomes.items() if name not in OUTCOMES},
            "orientation": {
                "definition": "rad; 2 contacts: line through the contacts vs the major axis; "
                "3 contacts: normal of the contact plane vs the major axis (docs/design.md)",
                "bin_edges": edges.tolist(),
                "initial": histogram(initial, edges),
                "final": histogram(final, edges),
                "final_converged": histogram(
                    [r.get("orientation_final") for r in converged], edges
                ),
                "initial_stats": _stats(initial),
                "final_stats": _stats(final),
                "initial_below": {
                    "pi/8": sum(v is not None and v < math.pi / 8 for v in initial),
                    "pi/4": sum(v is not None and v < math.pi / 4 for v in initial),
                },
                "missing_initial": sum(v is None for v in initial),
                "missing_final": sum(v is None for v in final),
            },
            "convergence": {
                "converged": len(converged),
                "rate": len(converged) / len(records) if records else None,
                "ticks": _stats([r["ticks"] for r in converged]),
                "eps_f_final": _stats([r.get("eps_f_final") for r in converged]),
                "eps_m_final": _stats([r.get("eps_m_final") for r in converged]),
                "eps_f_sensed_final": _stats([r.get("eps_f_sensed_final") for r in converged]),
                "eps_m_sensed_final": _stats([r.get("eps_m_sensed_final") for r in converged]),
                "orientation_final": _stats([r.get("orientation_final") for r in converged]),
                "near_target": {
                    "target": target,
                    "tolerance": tolerance,
                    "converged_within": len(near),
                },
            },
            "force_closure": {
                "definition": "converged trials whose true final contacts have Ferrari-Canny "
                "epsilon > 0; a converged trial without an epsilon counts as not validated",
                "converged": len(converged),
                "validated": sum(e is not None for e in epsilons),
                "force_closure": len(closure),
                "rate": len(closure) / len(converged) if converged else None,
                "epsilon": _stats(epsilons),
            },
            "lift": {
                "definition": "converged trials whose lift test held the object (< 1 cm and "
                "< 10 deg relative to the palm); a converged trial without a lift test counts "
                "as not held",
                "converged": len(converged),
                "tested": len(tested),
                "held": len(held),
                "rate": len(held) / len(converged) if converged else None,
                "slip_m": _stats([lift.get("slip_m") for lift in tested]),
                "slip_rad": _stats([lift.get("slip_rad") for lift in tested]),
            },
            "reasons": dict(sorted(reasons.items())),
        }
    )


def mean_residuals(records: list[dict]) -> dict[str, np.ndarray]:
    """Mean true ε_f and ε_m against controller step over the converged trials (Figs. 5, 7, 8).

    Each trial's history is held at its final value after it ends (a converged grasp stays
    converged), up to the longest converged trial; a tick without a true grasp (a finger's
    true contact flickering) holds the trial's previous value."""
    histories = [r.get("history") or {} for r in records if r["outcome"] == "converged"]
    histories = [h for h in histories if h.get("eps_f_true")]
    if not histories:
        return {"eps_f": np.zeros(0), "eps_m": np.zeros(0), "trials": 0}
    length = max(len(h["eps_f_true"]) for h in histories)
    means = {}
    for key in ("eps_f", "eps_m"):
        rows = np.full((len(histories), length), np.nan)
        for row, h in zip(rows, histories, strict=True):
            values = np.array([_number(v) for v in h[f"{key}_true"]])
            # Hold the last known value over ticks without a true grasp and after the end.
            known = np.where(np.isfinite(values), np.arange(values.size), -1)
            known = np.maximum.accumulate(known)
            filled = np.where(known >= 0, values[np.maximum(known, 0)], np.nan)
            row[: values.size] = filled
            row[values.size :] = filled[-1]
        with np.errstate(all="ignore"):
            counts = np.isfinite(rows).sum(axis=0)
            means[key] = np.where(counts > 0, np.nansum(rows, axis=0) / np.maximum(counts, 1), 0)
    means["trials"] = len(histories)
    return means


# -- running ------------------------------------------------------------------------------------


class Progress:
    """A one-line progress bar on stderr: trials done, outcomes so far, elapsed time and ETA."""

    def __init__(self, name: str, total: int, done: int, enabled: bool) -> None:
        self.name, self.total, self.done = name, total, done
        self.start_done = done
        self.enabled = enabled
        self.outcomes: Counter[str] = Counter()
        self.start = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.show()

    def add(self, record: dict) -> None:
        self.done += 1
        self.outcomes[record["outcome"]] += 1
        self.show()

    def show(self) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        ran = self.done - self.start_done
        left = self.total - self.done
        eta = f"{elapsed / ran * left:.0f} s" if ran else "?"
        width = 20
        filled = round(width * self.done / max(self.total, 1))
        counts = " ".join(f"{name} {n}" for name, n in sorted(self.outcomes.items()))
        line = (
            f"{self.name} [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total}"
            f"  {counts or '-'}  {elapsed:.0f} s, ETA {eta}"
        )
        if self.tty:
            print(f"\r\033[K{line}", end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled and self.tty:
            print(file=sys.stderr, flush=True)


def _worker_init() -> None:
    # Ctrl-C goes to the parent, which stops the pool; workers do not print tracebacks.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _context():
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def _executor(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(workers, mp_context=_context(), initializer=_worker_init)


def _alone(config: TrialConfig, seed: int, trace: str | None) -> dict:
    """Re-run a trial whose pool broke in a fresh single process; a death there is its own."""
    with _executor(1) as pool:
        future = pool.submit(run_one, config, seed, trace)
        try:
            return future.result()
        except BrokenProcessPool:
            return failure_record(config, seed, "the trial's worker process died (crash)")


def run_trials(
    config: TrialConfig,
    seeds: list[int],
    workers: int,
    on_record,
    trace_dir: Path | None = None,
) -> None:
    """Run ``seeds`` on ``workers`` processes, calling ``on_record(record)`` as each finishes.

    At most ``workers`` trials are in flight, so when a worker dies the suspects are few: each is
    re-run alone (:func:`_alone`)."""

    def trace(seed: int) -> str | None:
        return None if trace_dir is None else str(trace_dir / f"seed_{seed}.rrd")

    pending = list(reversed(seeds))
    while pending:
        pool = _executor(min(workers, len(pending)))
        flight: dict = {}
        broken: list[int] = []
        broken_pool = False
        try:
            while pending or flight:
                while pending and len(flight) < workers and not (broken or broken_pool):
                    try:
                        future = pool.submit(run_one, config, pending[-1], trace(pending[-1]))
                    except BrokenProcessPool:  # a worker died before we heard of it
                        broken_pool = True
                        break
                    flight[future] = pending.pop()
                if not flight:
                    break
                done, _ = wait(flight, return_when=FIRST_COMPLETED)
                for future in done:
                    seed = flight.pop(future)
                    try:
                        record = future.result()
                    except BrokenProcessPool:
                        broken.append(seed)
                        continue
                    on_record(record)
                if (broken or broken_pool) and not flight:
                    break
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            for process in list((getattr(pool, "_processes", None) or {}).values()):
                process.terminate()
            raise
        pool.shutdown(wait=True)
        for seed in sorted(broken):
            on_record(_alone(config, seed, trace(seed)))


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
        _write_json(run_path, {"config": config_json})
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


def _write_json(path: Path, value) -> None:
    path.write_text(json.dumps(value, indent=1, allow_nan=False) + "\n")


def _config_json(config: TrialConfig) -> dict:
    return json.loads(json.dumps(_finite(asdict(config))))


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
    _write_json(out / "summary.json", summary)
    planned = set(experiment.seeds())
    walls = [r.get("wall_s") for r in records if r["seed"] in planned]
    _write_json(
        out / "timing.json",
        _finite(
            {
                "wall_s_this_session": wall,
                "trials_this_session": len(todo),
                "workers": workers,
                "trial_wall_s": _stats(walls),
                "trial_wall_s_sum": float(np.nansum([_number(w) for w in walls])),
            }
        ),
    )
    if figures:
        from experiments.figures import write_figures

        ordered = sorted((r for r in records if r["seed"] in planned), key=lambda r: r["seed"])
        write_figures(summary, ordered, out)
    return summary


# -- command line -------------------------------------------------------------------------------


def add_batch_arguments(parser: argparse.ArgumentParser, trials_help: str) -> None:
    """The flags every experiment script shares."""
    parser.add_argument("--trials", type=positive_int, help=trials_help)
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help=f"base seed S: trial i runs with seed S*{SEED_STRIDE}+i (default 0: seeds 0, 1, ...)",
    )
    parser.add_argument(
        "--law",
        choices=sorted(LAWS),
        default=DEFAULT_LAW,
        help=f"grasp control law (default {DEFAULT_LAW}, eq. 25, the paper's experiments)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=os.cpu_count() or 1,
        help=f"parallel worker processes (default: all {os.cpu_count()} cores)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        help="output folder (default out/<experiment name>, e.g. out/towel_roll_2)",
    )
    parser.add_argument(
        "--rerun",
        action="store_true",
        help="also write a rerun trace per trial, OUT/traces/seed_<seed>.rrd (slower)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in OUT: skip the seeds already in OUT/trials.jsonl",
    )
    parser.add_argument(
        "--free-object",
        action="store_true",
        help="the object stands free on the table during synthesis instead of being held",
    )
    parser.add_argument(
        "--no-avoidance",
        action="store_true",
        help="the paper's procedure: no collision avoidance in the hybrid layer (a palm or "
        "finger-link contact still stops the trial); default: avoidance on",
    )
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bar (the final summary is still printed)"
    )
    add_max_ticks_argument(parser)


def _fmt(value, spec: str = ".2g") -> str:
    return "-" if value is None else format(value, spec)


def report(summary: dict, out: Path, timing: dict | None = None) -> str:
    """A few lines for the terminal."""
    outcomes = ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items() if v)
    conv = summary["convergence"]
    lines = [f"{summary['experiment']}: {summary['trials']} trials: {outcomes}"]
    if conv["converged"]:
        near = conv["near_target"]
        lines.append(
            f"converged {conv['converged']}: ticks median {_fmt(conv['ticks']['median'], '.0f')}"
            f" (mean {_fmt(conv['ticks']['mean'], '.0f')}); final orientation median "
            f"{_fmt(conv['orientation_final']['median'], '.2f')} rad, "
            f"{near['converged_within']} within {near['tolerance']} of {near['target']:.2f}; "
            f"eps_f median {_fmt(conv['eps_f_final']['median'])}, "
            f"eps_m median {_fmt(conv['eps_m_final']['median'])}"
        )
        fc, lift = summary["force_closure"], summary["lift"]
        lines.append(
            f"force closure {fc['force_closure']}/{fc['converged']} "
            f"(epsilon median {_fmt(fc['epsilon']['median'], '.3g')}), "
            f"lift held {lift['held']}/{lift['converged']}"
        )
    edges = summary["orientation"]["bin_edges"]
    lines.append(f"orientation bins {edges[0]:.2f}..{edges[-1]:.2f} rad, {len(edges) - 1} bins:")
    below = summary["orientation"]["initial_below"]
    lines.append(
        f"  initial {summary['orientation']['initial']}  (below pi/8: {below['pi/8']}, "
        f"below pi/4: {below['pi/4']} of {summary['trials']})"
    )
    lines.append(f"  final   {summary['orientation']['final']}")
    if timing:
        lines.append(
            f"wall {timing['wall_s_this_session']:.1f} s for {timing['trials_this_session']} "
            f"trials on {timing['workers']} workers"
        )
    lines.append(f"results: {out}/summary.json, {out}/trials.jsonl, {out}/*.png")
    return "\n".join(lines)


def run_cli(parser: OneLineParser, args: argparse.Namespace, experiment: Experiment) -> int:
    """Run an experiment from parsed flags; errors become one line and exit code 2."""
    out = args.out or Path("out") / experiment.name
    if experiment.trials > SEED_STRIDE:
        parser.error(f"argument --trials: at most {SEED_STRIDE} trials per run")
    try:
        summary = run_batch(
            experiment,
            out,
            workers=args.workers,
            resume=args.resume,
            rerun=args.rerun,
            quiet=args.quiet,
        )
    except BatchError as error:
        parser.error(str(error))
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the finished trials are in {out / RECORDS}; "
            "continue with the same command and --resume",
            file=sys.stderr,
        )
        return 130
    timing = json.loads((out / "timing.json").read_text())
    print(report(summary, out, timing))
    return 0


def config_from_args(args: argparse.Namespace, object_name: str, contacts: int) -> TrialConfig:
    return TrialConfig(
        object=object_name,
        contacts=contacts,
        law=args.law,
        max_ticks=args.max_ticks,
        hold_object=not args.free_object,
        avoidance=not args.no_avoidance,
    )


# -- regression references ----------------------------------------------------------------------

#: The reduced runs of tests/test_experiments_regression.py: seeds 0..REGRESSION_TRIALS-1.
REGRESSION_TRIALS = 10
REGRESSION_EXPERIMENTS = {
    "towel_roll_2": TrialConfig(object="towel_roll", contacts=2),
    "towel_roll_3": TrialConfig(object="towel_roll", contacts=3),
    "squirt_bottle": TrialConfig(object="squirt_bottle", contacts=2),
    "detergent_bottle": TrialConfig(object="detergent_bottle", contacts=2),
    "towel_roll_2_no_avoidance": TrialConfig(object="towel_roll", contacts=2, avoidance=False),
    "towel_roll_3_no_avoidance": TrialConfig(object="towel_roll", contacts=3, avoidance=False),
    "squirt_bottle_no_avoidance": TrialConfig(object="squirt_bottle", avoidance=False),
    "detergent_bottle_no_avoidance": TrialConfig(object="detergent_bottle", avoidance=False),
}


def regression_experiment(name: str) -> Experiment:
    return Experiment(name, REGRESSION_EXPERIMENTS[name], REGRESSION_TRIALS, seed=0)


def reference_of(summary: dict, records: list[dict]) -> dict:
    """What a regression reference keeps of a reduced run."""
    ordered = sorted(records, key=lambda r: r["seed"])
    return {
        "experiment": summary["experiment"],
        "regenerate": "python -m experiments.batch --regenerate-references",
        "bin_edges": summary["orientation"]["bin_edges"],
        "initial": summary["orientation"]["initial"],
        "final": summary["orientation"]["final"],
        "outcomes": summary["outcomes"],
        "trials": [
            {
                "seed": r["seed"],
                "outcome": r["outcome"],
                "ticks": r["ticks"],
                "orientation_final": r.get("orientation_final"),
            }
            for r in ordered
        ],
    }


def run_regression(name: str, out: Path, workers: int = 2) -> tuple[dict, list[dict]]:
    """A reduced run into ``out`` (no figures); returns (summary, records)."""
    summary = run_batch(
        regression_experiment(name), out, workers=workers, quiet=True, figures=False
    )
    return summary, read_records(Path(out) / RECORDS)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m experiments.batch",
        description="The experiments' batch runner. Run experiments with experiments.towel_roll, "
        "experiments.bottles or experiments.compare; this command regenerates the regression "
        f"references in {REFERENCE_DIR}.",
    )
    parser.add_argument(
        "--regenerate-references",
        action="store_true",
        help=f"rerun the reduced runs (seeds 0..{REGRESSION_TRIALS - 1} of each experiment) "
        "and overwrite tests/reference/*.json",
    )
    parser.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    if not args.regenerate_references:
        parser.error("nothing to do: pass --regenerate-references (see --help)")
    import tempfile

    REFERENCE_DIR.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in REGRESSION_EXPERIMENTS:
            summary, records = run_regression(name, Path(tmp) / name, args.workers)
            path = REFERENCE_DIR / f"{name}.json"
            _write_json(path, reference_of(summary, records))
            print(
                f"{path}: outcomes {summary['outcomes']}, final {summary['orientation']['final']}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
