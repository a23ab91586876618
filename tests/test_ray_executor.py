"""The Ray executor (``--executor ray``): the same records and a byte-identical ``summary.json``
as the process pool for the same seeds, a worker that dies every time recorded as a crash (and
retried by ``--resume``), one error line without Ray or with a stray ``--ray-address``, and for
a cluster that cannot be reached one error line within 15 s (nothing written), with Ray's own
logging kept out of the terminal; a law of one's own from a file is shipped to the workers."""

from __future__ import annotations

import http.server
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the cluster extra (CI installs it with the test extra)")

from experiments import towel_roll  # noqa: E402
from graspsim.batch import ray_executor  # noqa: E402
from graspsim.batch.ray_executor import run_trials_ray  # noqa: E402
from graspsim.batch.records import (  # noqa: E402
    CRASH_REASON,
    RECORDS,
    BatchError,
    is_crash,
    read_records,
    run_one,
)
from graspsim.trial import TrialConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: Short trials: the executors are compared, not the grasps (the regression tests do those).
ARGV = ["--trials", "3", "--max-ticks", "40", "--workers", "2", "--quiet"]


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module (the executor joins it and leaves it running)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    yield
    ray.shutdown()


def _without_wall(records: list[dict]) -> list[dict]:
    return sorted(
        ({k: v for k, v in r.items() if k != "wall_s"} for r in records), key=lambda r: r["seed"]
    )


def test_ray_gives_the_pool_s_records_and_summary(local_ray, tmp_path):
    assert towel_roll.main([*ARGV, "--out", str(tmp_path / "pool")]) == 0
    assert towel_roll.main([*ARGV, "--executor", "ray", "--out", str(tmp_path / "ray")]) == 0
    pool, on_ray = tmp_path / "pool", tmp_path / "ray"
    assert (pool / "summary.json").read_bytes() == (on_ray / "summary.json").read_bytes()
    assert _without_wall(read_records(pool / RECORDS)) == _without_wall(
        read_records(on_ray / RECORDS)
    )


def _dies_on_seed_1(config: TrialConfig, seed: int, trace: str | None, snapshots=None) -> dict:
    """A trial whose worker process dies (SIGKILL, as the OOM killer would) for seed 1."""
    if seed == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return run_one(config, seed, trace, snapshots)


def test_a_worker_that_dies_every_time_is_a_crash_record(local_ray):
    # The crashing trial is shipped to the workers by value (it lives in a test module).
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    records: list[dict] = []
    config = TrialConfig(max_ticks=20)
    run_trials_ray(config, [0, 1, 2], 2, records.append, trial=_dies_on_seed_1)
    by_seed = {r["seed"]: r for r in records}
    assert sorted(by_seed) == [0, 1, 2] and len(records) == 3
    assert by_seed[1]["outcome"] == "unstable" and by_seed[1]["reason"] == CRASH_REASON
    for seed in (0, 2):  # the others ran on (the worker's death is seed 1's alone)
        assert not is_crash(by_seed[seed]), by_seed[seed]["reason"]
        assert json.dumps(by_seed[seed], allow_nan=False)  # a whole, JSON-ready record


def test_a_file_law_is_shipped_to_workers_that_cannot_read_it(local_ray, tmp_path):
    """A law of one's own from a file the workers cannot read (removed once the driver checked
    it): each task carries the file's source, and its records are the pool's."""
    path = tmp_path / "shipped_law.py"
    path.write_text(
        "from controllers import LawSpec, force_law, moment_law\n\n\n"
        "def mixed(contacts, *, weight: float = 0.5):\n"
        "    return force_law(contacts) + weight * moment_law(contacts)\n\n\n"
        'SPEC = LawSpec("mixed", "eq. 3 + eq. 6 / 2", mixed)\n'
    )
    config = TrialConfig(law=f"{path}:SPEC", max_ticks=20)
    on_pool = run_one(config, 0)
    path.unlink()
    records: list[dict] = []
    run_trials_ray(config, [0], 1, records.append)
    assert len(records) == 1 and records[0]["law"] == f"{path}:SPEC"
    assert records[0]["outcome"] not in ("error", "unstable"), records[0]["reason"]
    assert _without_wall(records) == _without_wall([on_pool])


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_without_ray_the_executor_is_one_error_line_naming_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main([*ARGV, "--executor", "ray", "--out", str(tmp_path / "r")])
    assert exit_info.value.code == 2
    assert ".[cluster]" in _one_error_line(capsys)
    assert not (tmp_path / "r").exists()


def test_a_ray_address_without_the_ray_executor_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main([*ARGV, "--ray-address", "auto", "--out", str(tmp_path / "r")])
    assert exit_info.value.code == 2
    assert "--ray-address" in _one_error_line(capsys)
    assert not (tmp_path / "r").exists()


def _ray_at(address: str) -> list[str]:
    return ["--executor", "ray", "--ray-address", address]


def _free_loopback_port() -> int:
    """A port on the loopback address where nothing listens (bound, then released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_an_unreachable_cluster_is_one_error_line_within_15_s(tmp_path):
    """The issue's command, as a user runs it, against a loopback port where nothing listens:
    one line and exit code 2 within 15 s (Ray itself retries for minutes), Python's and Ray's
    start included, and no output folder."""
    address = f"127.0.0.1:{_free_loopback_port()}"
    out = tmp_path / "r"
    argv = ["--trials", "1", *_ray_at(address), "--out", str(out)]
    started = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "experiments.towel_roll", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    took = time.monotonic() - started
    assert result.returncode == 2, result.stderr
    assert result.stdout == ""
    (line,) = result.stderr.strip().splitlines()
    assert f"error: cannot reach the Ray cluster at {address}: connection refused" in line, line
    assert took <= 15, f"{took:.1f} s to the error line"
    assert not out.exists(), "nothing is written"


def test_an_unreachable_cluster_leaves_a_resumed_run_as_it_was(tmp_path, capfd):
    out = tmp_path / "r"
    assert (
        towel_roll.main(["--trials", "1", "--max-ticks", "20", "--quiet", "--out", str(out)]) == 0
    )
    before = {path.name: path.read_bytes() for path in out.iterdir()}
    address = f"127.0.0.1:{_free_loopback_port()}"
    capfd.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(
            ["--trials", "2", "--max-ticks", "20", "--resume", "--out", str(out), *_ray_at(address)]
        )
    assert exit_info.value.code == 2
    assert "cannot reach the Ray cluster" in capfd.readouterr().err
    assert {path.name: path.read_bytes() for path in out.iterdir()} == before


def test_the_probe_tells_a_ray_cluster_from_other_listeners(local_ray, monkeypatch):
    monkeypatch.setattr(ray_executor, "PROBE_TIMEOUT_S", 0.5)
    assert ray_executor.reach_problem(ray.get_runtime_context().gcs_address) is None
    with socket.socket() as silent:  # accepts (the kernel's backlog) and never answers
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        address = f"ray://127.0.0.1:{silent.getsockname()[1]}"
        started = time.monotonic()
        problem = ray_executor.reach_problem(address)
        assert time.monotonic() - started < 2
    assert problem == (
        f"cannot reach the Ray cluster at {address}: the port accepts connections but sends "
        "nothing within 0.5 s"
    )
    web = http.server.HTTPServer(("127.0.0.1", 0), _Quiet)
    thread = threading.Thread(target=web.serve_forever, daemon=True)
    thread.start()
    try:
        problem = ray_executor.reach_problem(f"ray://127.0.0.1:{web.server_port}")
    finally:
        web.shutdown()
    assert problem is not None and "not a Ray cluster" in problem, problem
    assert ray_executor.reach_problem("127.0.0.1") is not None  # no port
    assert ray_executor.reach_problem("local") is None  # Ray starts one


class _Quiet(http.server.BaseHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


def test_joining_a_cluster_keeps_ray_s_logging_out_of_the_terminal(local_ray, tmp_path):
    """A command that joins a running cluster (here the module's local Ray, by its GCS
    address): its stderr, Ray's C++ and Python logging included, holds nothing (``--quiet``:
    no progress bar)."""
    address = ray.get_runtime_context().gcs_address
    argv = [*ARGV, "--executor", "ray", "--ray-address", address, "--out", str(tmp_path / "r")]
    result = subprocess.run(
        [sys.executable, "-m", "experiments.towel_roll", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    assert len(read_records(tmp_path / "r" / RECORDS)) == 3


def test_a_local_ray_starts_with_its_logging_kept_quiet(monkeypatch):
    calls: list[dict] = []

    def init(**kwargs) -> None:
        calls.append(kwargs)
        raise RuntimeError("stop here")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", init)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    with pytest.raises(BatchError, match="cannot start or join a local Ray: stop here"):
        run_trials_ray(TrialConfig(max_ticks=20), [0], 2, lambda record: None)
    (kwargs,) = calls
    assert kwargs["log_to_driver"] is False and kwargs["logging_level"] == logging.ERROR
    assert kwargs.get("configure_logging", True), "Ray's logger configured (errors only)"
