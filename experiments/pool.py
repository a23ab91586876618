"""Trials in parallel on a process pool, with a progress bar; a trial that kills its worker is
re-run alone."""

from __future__ import annotations

import multiprocessing
import signal
import sys
import time
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from experiments.records import failure_record, run_one
from graspsim.trial import TrialConfig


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
            for process in multiprocessing.active_children():
                process.terminate()
            raise
        pool.shutdown(wait=True)
        for seed in sorted(broken):
            on_record(_alone(config, seed, trace(seed)))
