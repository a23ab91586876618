"""Trials on a Ray cluster (``--executor ray``): the same records, resumability and fault handling
as the process pool of :mod:`graspsim.batch.pool`, across as many machines as the cluster has.

Ray is an optional extra (``pip install -e ".[cluster]"``). Without an address (``--ray-address``
or the ``RAY_ADDRESS`` variable) a local Ray is started on this machine with ``workers`` CPUs and
stopped at the end; with one, the run joins that cluster, whose every node must have graspsim
installed (the same checkout, ``pip install -e .``). Traces (``--rerun``) are written by the
worker that ran the trial, so on a multi-node cluster the output folder must be on a filesystem
every node sees.

Faults, as in the pool: a trial that raises is an ``unstable`` record made inside the worker
(:func:`graspsim.batch.records.run_one`); a trial whose worker process dies is run once more (Ray's
own task retry, ``max_retries=1``) and, if that worker dies too, recorded as ``unstable`` with the
reason "the trial's worker process died (crash)". Records are written by the driver only, as each
trial finishes, so an interrupted run keeps every finished trial.

An address where no Ray cluster answers is one error line, "cannot reach the Ray cluster at
ADDRESS: ...", within ``2 * PROBE_TIMEOUT_S`` (:func:`reach_problem`, before anything is run or
written): Ray itself would retry for minutes. Ray's own log lines stay out of the terminal: the
driver's Ray logger shows errors only (its warnings, e.g. on token authentication, are dropped),
and the workers' and Ray's processes' output stays in Ray's log files (``/tmp/ray/session_*``),
not copied to the driver. Ray's error reports (a worker that died) still show.

Laws of one's own (``--law PATH.py:NAME``): the file's source, as the driver checked it, goes
with every task (:meth:`controllers.registry.LawRegistry.shipment`) and the worker loads it in
place of the file, so a node that does not have the file runs it (the file must import only
what is installed there). A ``module:NAME`` or an installed law (entry point ``graspsim.laws``)
must be importable on every node, as graspsim itself: a local Ray's workers see the driver's
folder and ``PYTHONPATH``. A worker that cannot load the law records the trial as ``error``
with the reason.

Hand-written rather than ``ray.util.multiprocessing.Pool``: that pool hides which task a dead worker
was running, and the records need it.
"""

from __future__ import annotations

import functools
import logging
import os
import socket
from collections.abc import Callable
from pathlib import Path

from controllers import LAW_SPECS
from graspsim.batch.records import BatchError, crash_record, run_one, trial_outputs
from graspsim.trial import TrialConfig

#: What ``--executor ray`` needs and how to get it: the one error line without Ray.
INSTALL_HINT = 'Ray is not installed: pip install -e ".[cluster]"'


def _ray():
    try:
        import ray
    except ImportError:
        raise BatchError(f"--executor ray: {INSTALL_HINT}") from None
    return ray


#: How long the check of a cluster's address waits for a TCP connection, then for the gRPC
#: server's first answer (s).
PROBE_TIMEOUT_S = 5.0
#: Ray Client's port, for a ``ray://HOST`` address that names none (a GCS address must).
RAY_CLIENT_PORT = 10001
#: An HTTP/2 connection's start (RFC 9113, 3.4): the client preface and an empty SETTINGS
#: frame. A gRPC server, as Ray's GCS and Ray Client are, answers with a SETTINGS frame (type 4).
_HTTP2_START = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
_SETTINGS = 4


def cluster_address(address: str | None) -> str | None:
    """The cluster a run joins: ``address``, else the ``RAY_ADDRESS`` variable, else None (a
    local Ray)."""
    return address or os.environ.get("RAY_ADDRESS") or None


def reach_problem(address: str | None) -> str | None:
    """Why the Ray cluster at ``address`` cannot be reached, as one line ("cannot reach the
    Ray cluster at ADDRESS: ..."), or None when it answers (or when Ray starts a local one:
    None, ``"local"``). Checks that the GCS (or Ray Client) port accepts a TCP connection and
    answers as a gRPC server within :data:`PROBE_TIMEOUT_S` each, where ``ray.init`` would
    retry for minutes; ``"auto"`` is looked up as Ray does (a running Ray on this machine)."""
    address = cluster_address(address)
    if address is None or address == "local":
        return None
    try:
        host, port = _endpoint(address)
    except (ConnectionError, ValueError) as error:
        return f"cannot reach the Ray cluster at {address}: {error}"
    reason = _probe(host, port)
    if reason is None:
        return None
    where = f"{host}:{port}"
    if address.removeprefix("ray://") != where:
        reason += f" (Ray connects to {where})"
    return f"cannot reach the Ray cluster at {address}: {reason}"


def _endpoint(address: str) -> tuple[str, int]:
    """The (host, port) that ``ray.init(address)`` connects to."""
    if address.startswith("ray://"):
        return _host_port(address.removeprefix("ray://").split("/", 1)[0], RAY_CLIENT_PORT)
    from ray._private.services import canonicalize_bootstrap_address

    # As ray.init reads it: "auto" is a running Ray found on this machine, and a loopback
    # host becomes this node's address.
    resolved = canonicalize_bootstrap_address(address)
    if resolved is None:
        raise ValueError("not a cluster's address")
    return _host_port(resolved, None)


def _host_port(text: str, default_port: int | None) -> tuple[str, int]:
    if text.startswith("["):  # [IPv6]:port
        host, _, rest = text[1:].partition("]")
        port = rest.removeprefix(":")
    else:
        host, colon, port = text.rpartition(":")
        if not colon:
            host, port = text, ""
    if not port and default_port is not None:
        return host, default_port
    if not (host and port.isdigit() and 0 < int(port) < 65536):
        raise ValueError("not HOST:PORT (the GCS port of `ray start --head --port`)")
    return host, int(port)


def _probe(host: str, port: int) -> str | None:
    """Why nothing Ray-like (a gRPC server) answers at ``host:port``, or None."""
    try:
        connection = socket.create_connection((host, port), timeout=PROBE_TIMEOUT_S)
    except TimeoutError:
        return f"no connection within {PROBE_TIMEOUT_S:g} s"
    except OSError as error:
        return (error.strerror or str(error)).lower()
    with connection:
        if os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
            return None  # a TLS handshake would come first: the open port has to do
        head = b""
        try:
            connection.sendall(_HTTP2_START)
            while len(head) < 9:
                chunk = connection.recv(9 - len(head))
                if not chunk:
                    break
                head += chunk
        except TimeoutError:
            return f"the port accepts connections but sends nothing within {PROBE_TIMEOUT_S:g} s"
        except OSError as error:
            return (error.strerror or str(error)).lower()
    if len(head) < 9 or head[3] != _SETTINGS:
        return "something answers there, but not a Ray cluster (no gRPC server: the GCS port?)"
    return None


def _with_law(
    trial: Callable[..., dict],
    shipment: dict[str, str],
    config: TrialConfig,
    seed: int,
    trace: str | None,
    snapshots: str | None,
) -> dict:
    """A Ray task: take the driver's file law sources (``shipment``), then run ``trial``."""
    LAW_SPECS.receive(shipment)
    return trial(config, seed, trace, snapshots)


def ray_runner(address: str | None = None):
    """A :class:`graspsim.batch.pool.TrialRunner` on Ray: :func:`run_trials_ray` joining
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
    has CPUs for. ``trial`` is what each task runs (:func:`graspsim.batch.records.run_one`; a
    test passes one that crashes)."""
    if not seeds:
        return
    ray = _ray()
    address = cluster_address(address)
    started = not ray.is_initialized()
    if started:
        problem = reach_problem(address)
        if problem is not None:
            raise BatchError(problem)
        # Ray's logger shows errors only (not, e.g., its warning on token authentication), and
        # the workers' output stays in their log files.
        quiet = {"log_to_driver": False, "logging_level": logging.ERROR}
        try:
            if address:
                ray.init(address=address, **quiet)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, **quiet)
        except (ConnectionError, ValueError, RuntimeError) as error:
            where = address or "a local Ray"
            raise BatchError(f"--executor ray: cannot start or join {where}: {error}") from None
    task = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=False)(_with_law)
    shipment = ray.put(LAW_SPECS.shipment(config.law))
    crash = ray.exceptions.RayError
    flight: dict = {}
    try:
        for seed in seeds:
            outputs = trial_outputs(seed, trace_dir, snapshot_dir)
            flight[task.remote(trial, shipment, config, seed, *outputs)] = seed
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
