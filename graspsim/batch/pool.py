"""How a batch's trials are executed: in parallel on a process pool (:func:`run_trials`), with a
progress bar; a trial that kills its worker is re-run alone.

The seam for other executors (a cluster) is :class:`TrialRunner`: a function with the signature
and the fault semantics of :func:`run_trials`. The executor only runs trials and hands their
records back; writing them (the log, :class:`graspsim.batch.records.RecordLog`) stays with the
caller's ``on_record``.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Protocol

from graspsim.batch.records import crash_record, run_one, trial_outputs
from graspsim.trial import TrialConfig


class TrialRunner(Protocol):
    """An executor of a batch's trials: :func:`run_trials` or another with its contract.

    ``runner(config, seeds, workers, on_record, trace_dir, snapshot_dir)`` runs every seed of
    ``seeds`` once with :func:`graspsim.batch.records.run_one` (its ``trace`` and
    ``snapshots`` from :func:`graspsim.batch.records.trial_outputs`) on at most ``workers`` trials
    at a time, and calls ``on_record(record)`` in the calling process, once per seed, as each
    finishes (in any order).
    Faults: a trial that raises is already an ``unstable`` record (``run_one``); a trial whose
    worker process dies is run once more on its own, and if that worker dies too its record is
    :func:`graspsim.batch.records.crash_record` (retried by ``--resume``). Any exception, from
    ``on_record`` (a full disk) or a KeyboardInterrupt, stops the workers this runner started and
    propagates, with no further ``on_record`` call."""

    def __call__(
        self,
        config: TrialConfig,
        seeds: list[int],
        workers: int,
        on_record: Callable[[dict], None],
        trace_dir: Path | None = None,
        snapshot_dir: Path | None = None,
    ) -> None: ...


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


PR_SET_PDEATHSIG = 1
#: How often a worker checks that its parent is alive (where PR_SET_PDEATHSIG is missing).
WATCHDOG_S = 0.5


def _die_with_parent(parent: int) -> None:
    """Make this worker exit when ``parent`` (the batch) dies, however it dies (``kill -9``
    included): the kernel's parent-death signal on Linux, and a thread that polls the parent's
    pid everywhere (an orphan is re-parented)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _worker_init(parent: int) -> None:
    # Ctrl-C goes to the parent, which stops the pool; workers do not print tracebacks.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent)


def _context(spawn: bool = False):
    """Forked workers (they start at once and share the parent's loaded modules), or spawned ones
    when ``spawn``: offscreen GL does not survive a fork of a process that has rendered (a
    notebook, a test session), so trials that render run in fresh interpreters."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods and not spawn else "spawn")


class _Pool:
    """A process pool that knows its own worker processes, to stop them on an interrupt."""

    def __init__(self, workers: int, spawn: bool = False) -> None:
        self.before = set(multiprocessing.active_children())
        self.executor = ProcessPoolExecutor(
            workers,
            mp_context=_context(spawn),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )

    def submit(
        self, config: TrialConfig, seed: int, trace: str | None, snapshots: str | None = None
    ):
        return self.executor.submit(run_one, config, seed, trace, snapshots)

    def close(self) -> None:
        self.executor.shutdown(wait=True)

    def stop(self) -> None:
        """Cancel what has not started and terminate this pool's workers (mid-trial ones too)."""
        self.executor.shutdown(wait=False, cancel_futures=True)
        for process in set(multiprocessing.active_children()) - self.before:
            process.terminate()
        for process in set(multiprocessing.active_children()) - self.before:
            process.join(timeout=5)


def _alone(config: TrialConfig, seed: int, trace: str | None, snapshots: str | None = None) -> dict:
    """Re-run a trial whose pool broke in a fresh single process; a death there is its own."""
    pool = _Pool(1, spawn=snapshots is not None)
    try:
        future = pool.submit(config, seed, trace, snapshots)
        try:
            record = future.result()
        except BrokenProcessPool:
            record = crash_record(config, seed)
    except BaseException:
        pool.stop()
        raise
    pool.close()
    return record


def run_trials(
    config: TrialConfig,
    seeds: list[int],
    workers: int,
    on_record: Callable[[dict], None],
    trace_dir: Path | None = None,
    snapshot_dir: Path | None = None,
) -> None:
    """Run ``seeds`` on ``workers`` processes, calling ``on_record(record)`` as each finishes
    (the :class:`TrialRunner` contract).

    At most ``workers`` trials are in flight, so when a worker dies (which breaks the whole pool)
    the suspects are few: each is re-run alone (:func:`_alone`), then a fresh pool takes the rest.
    The workers exit by themselves if this process dies (:func:`_die_with_parent`)."""

    def outputs(seed: int) -> tuple[str | None, str | None]:
        return trial_outputs(seed, trace_dir, snapshot_dir)

    spawn = snapshot_dir is not None
    pending = list(reversed(seeds))
    while pending:
        pool = _Pool(min(workers, len(pending)), spawn=spawn)
        flight: dict = {}
        broken: list[int] = []
        broken_pool = False
        try:
            while pending or flight:
                while pending and len(flight) < workers and not (broken or broken_pool):
                    try:
                        future = pool.submit(config, pending[-1], *outputs(pending[-1]))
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
            pool.stop()
            raise
        pool.close()
        for seed in sorted(broken):
            on_record(_alone(config, seed, *outputs(seed)))
