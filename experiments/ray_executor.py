"""Trials on a Ray cluster (``--executor ray``): the same records, resumability and fault handling
as the process pool of :mod:`experiments.pool`, across as many machines as the cluster has.

Ray is an optional extra (``pip install -e ".[cluster]"``). Without an address (``--ray-address``
or the ``RAY_ADDRESS`` variable) a local Ray is started on this machine with ``workers`` CPUs and
stopped at the end; with one, the run joins that cluster, whose every node must have graspsim
installed (the same checkout, ``pip install -e .``). Traces (``--rerun``) are written by the
worker that ran the trial, so on a multi-node cluster the output folder must be on a filesystem
every node sees.

Faults, as in the pool: a trial that raises is an ``unstable`` record made inside the worker
(:func:`experiments.records.run_one`); a trial whose worker process dies is run once more (Ray's
own task retry, ``max_retries=1``) and, if that worker dies too, recorded as ``unstable`` with the
reason "the trial's worker process died (crash)". Records are written by the driver only, as each
trial finishes, so an interrupted run keeps every finished trial.

Hand-written rather than ``ray.util.multiprocessing.Pool``: that pool hides which task a dead worker
was running, and the records need it.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from pathlib import Path

from experiments.records import BatchError, crash_record, run_one, trial_outputs
from graspsim.trial import TrialConfig

#: What ``--executor ray`` needs and how to get it: the one error line without Ray.
INSTALL_HINT = 'Ray is not installed: pip install -e ".[cluster]"'


def _ray():
    try:
        import ray
    except ImportError:
        raise BatchError(f"--executor ray: {INSTALL_HINT}") from None
    return ray


def ray_runner(address: str | None = None):
    """A :class:`experiments.pool.TrialRunner` on Ray: :func:`run_trials_ray` joining
    ``address`` (None: the ``RAY_ADDRESS`` variable, else a local Ray)."""
    return functools.partial(run_trials_ray, address=address)


def run_trials_ray(
    config: TrialConfig,
    seeds: list[int],
    workers: int,
    on_record: Callable[[dict], None],
    trace_dir: Path | None = None,
    snapshot_dir: Path | None = None,
    *,
    address: str | None = None,
    trial: Callable[..., dict] = run_one,
) -> None:
    """Run ``seeds`` as Ray tasks, calling ``on_record(record)`` on the driver as each finishes.

    ``address``: a Ray cluster to join (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``);
    default the ``RAY_ADDRESS`` variable, else a local Ray with ``workers`` CPUs.
    ``workers`` is also the most trials in flight on a local Ray; a cluster runs as many as it
    has CPUs for. ``trial`` is what each task runs (:func:`experiments.records.run_one`; a
    test passes one that crashes)."""
    if not seeds:
        return
    ray = _ray()
    address = address or os.environ.get("RAY_ADDRESS") or None
    started = not ray.is_initialized()
    if started:
        try:
            if address:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
            else:
                ray.init(
                    num_cpus=workers,
                    include_dashboard=False,
                    log_to_driver=False,
                    configure_logging=False,
                )
        except (ConnectionError, ValueError, RuntimeError) as error:
            where = address or "a local Ray"
            raise BatchError(f"--executor ray: cannot start or join {where}: {error}") from None
    task = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=False)(trial)
    crash = ray.exceptions.RayError
    flight: dict = {}
    try:
        for seed in seeds:
            flight[task.remote(config, seed, *trial_outputs(seed, trace_dir, snapshot_dir))] = seed
        while flight:
            done, _ = ray.wait(list(flight), num_returns=1)
            for ref in done:
                seed = flight.pop(ref)
                try:
                    record = ray.get(ref)
                except crash as error:  # the worker died twice (or its node did)
                    detail = ""
                    if not isinstance(error, ray.exceptions.WorkerCrashedError):
                        detail = type(error).__name__
                    record = crash_record(config, seed, detail)
                on_record(record)
    except BaseException:
        for ref in flight:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
