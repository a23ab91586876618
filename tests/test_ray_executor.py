"""The Ray executor (``--executor ray``): the same records and a byte-identical ``summary.json``
as the process pool for the same seeds, a worker that dies every time recorded as a crash (and
retried by ``--resume``), and one error line without Ray or with a stray ``--ray-address``."""

from __future__ import annotations

import json
import os
import signal
import sys

import pytest

ray = pytest.importorskip("ray", reason="the cluster extra (CI installs it with the test extra)")

from experiments import towel_roll  # noqa: E402
from experiments.ray_executor import run_trials_ray  # noqa: E402
from experiments.records import (  # noqa: E402
    CRASH_REASON,
    RECORDS,
    is_crash,
    read_records,
    run_one,
)
from graspsim.trial import TrialConfig  # noqa: E402

#: Short trials: the executors are compared, not the grasps (the regression tests do those).
ARGV = ["--trials", "3", "--max-ticks", "40", "--workers", "2", "--quiet"]


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module (the executor joins it and leaves it running)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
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
