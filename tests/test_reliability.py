"""Batch runs that survive their own processes dying, a full disk and outside kills, and a soak.

Each fault test reproduces one failure of issue 12 (it fails on the code before the fix):

- the batch process killed alone (``kill -9``, SIGTERM, SIGHUP): its workers exit by themselves
  and hold no lock, so ``--resume`` goes on at once;
- the whole process group killed mid-run: ``--resume`` ends with the uninterrupted summary;
- a full disk, injected and (as root, where ``mount`` works) a real tiny tmpfs: no partial line,
  one error line and exit code 2, and ``--resume`` after space is freed ends with the
  uninterrupted summary, byte for byte;
- a worker killed twice from outside (the OOM killer): ``--resume`` runs the seed again;
- derived files written atomically.

The soak runs real trials over every object, both contact counts, every law, held and free
objects (short timeouts); ``-m slow`` runs 500 of them.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from controllers import LAW_SPECS, LAWS
from experiments import towel_roll
from graspsim.batch import records as record_files
from graspsim.batch.experiment import Experiment
from graspsim.batch.records import CRASH_REASON, RECORDS, read_records
from graspsim.batch.runs import run_batch
from graspsim.model_files import OBJECTS
from graspsim.trial import OUTCOMES, TrialConfig, TrialRecord

HAS_FORK = "fork" in __import__("multiprocessing").get_all_start_methods()
LINUX = sys.platform.startswith("linux")
REPO = Path(__file__).resolve().parent.parent


def fake_record(config: TrialConfig, seed: int, history: int = 2) -> TrialRecord:
    """A deterministic record of ``seed`` (no physics), with ``history`` ticks of residuals."""
    return TrialRecord(
        seed=seed,
        object=config.object,
        contacts=config.contacts,
        law=config.law,
        outcome="converged" if seed % 3 else "timeout",
        ticks=100 + seed,
        orientation_initial=0.1 * (seed % 15),
        orientation_final=math.pi / 2 - 0.01 * seed,
        eps_f_final=1e-4,
        eps_m_final=2e-4,
        eps_f_sensed_final=1e-4,
        eps_m_sensed_final=2e-4,
        grasp_size=0.1,
        final_contacts=[],
        wall_s=0.0,
        history={
            "eps_f_true": [0.1 / (1 + t + seed) for t in range(history)],
            "eps_m_true": [0.2 / (1 + t + seed) for t in range(history)],
        },
        epsilon=0.05,
        lift={"held": True, "slip_m": 0.001, "slip_rad": 0.01},
    )


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped by its new parent, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def _wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.05)


def _uninterrupted(tmp_path: Path, monkeypatch, experiment: Experiment, **fake) -> bytes:
    """The summary.json of ``experiment`` run in one go with the fake trials."""
    monkeypatch.setattr(
        record_files,
        "run_trial",
        lambda config, seed, observers=(): fake_record(config, seed, **fake),
    )
    run_batch(experiment, tmp_path / "whole", workers=1, quiet=True, figures=False)
    return (tmp_path / "whole" / "summary.json").read_bytes()


# -- the batch process dies -------------------------------------------------------------------

# A batch in its own process: seeds 0 and 1 finish at once, the others hang in their workers
# (each writes its pid first), so a kill always finds two busy workers.
ORPHAN_SCRIPT = """
import os, signal, sys, time
from pathlib import Path
# The signal the test sends takes its default action, however the suite was started: an
# ignored disposition is inherited (nohup ignores SIGHUP), and SIGKILL cannot be changed.
if {sig} != signal.SIGKILL:
    signal.signal({sig}, signal.SIG_DFL)
sys.path.insert(0, {tests!r})
from graspsim.batch import records
from graspsim.batch.runs import run_batch
from graspsim.batch.experiment import Experiment
from graspsim.trial import TrialConfig
from test_reliability import fake_record

pids = Path({pids!r})

def trial(config, seed, observers=()):
    if seed >= 2:
        (pids / f"{{seed}}.pid").write_text(str(os.getpid()))
        time.sleep(300)
    return fake_record(config, seed)

records.run_trial = trial
run_batch(Experiment("t", TrialConfig(), trials=6), Path({out!r}), workers=2, quiet=True)
"""


@pytest.mark.skipif(not (HAS_FORK and LINUX), reason="fork and /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGHUP])
def test_workers_exit_when_the_batch_process_is_killed(tmp_path, monkeypatch, sig):
    out, pids = tmp_path / "out", tmp_path / "pids"
    pids.mkdir()
    script = ORPHAN_SCRIPT.format(
        sig=int(sig), tests=str(REPO / "tests"), pids=str(pids), out=str(out)
    )
    parent = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(script)], cwd=REPO, start_new_session=True
    )
    workers: list[int] = []
    try:
        _wait_for(lambda: len(list(pids.iterdir())) == 2, 60, "two busy workers")
        workers = [int(p.read_text()) for p in pids.iterdir()]
        assert all(_alive(pid) for pid in workers)
        parent.send_signal(sig)  # the batch process alone, not its group
        parent.wait(timeout=10)
        _wait_for(lambda: not any(_alive(pid) for pid in workers), 5, "the workers to exit")
    finally:
        for pid in [parent.pid, *workers]:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert len(read_records(out / RECORDS)) == 2  # the finished trials are kept
    # The lock went with the batch process: the run continues at once.
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): fake_record(config, seed)
    )
    experiment = Experiment("t", TrialConfig(), trials=6)
    run_batch(experiment, out, workers=2, resume=True, quiet=True)
    assert (out / "summary.json").read_bytes() == _uninterrupted(tmp_path, monkeypatch, experiment)


GROUP_SCRIPT = """
import sys, time
from pathlib import Path
sys.path.insert(0, {tests!r})
from graspsim.batch import records
from graspsim.batch.runs import run_batch
from graspsim.batch.experiment import Experiment
from graspsim.trial import TrialConfig
from test_reliability import fake_record

def trial(config, seed, observers=()):
    time.sleep(0.1)
    return fake_record(config, seed, history=50)

records.run_trial = trial
run_batch(Experiment("t", TrialConfig(), trials=12), Path({out!r}), workers=2, quiet=True)
"""


@pytest.mark.skipif(not HAS_FORK, reason="fork")
def test_a_killed_process_group_resumes_to_the_same_summary(tmp_path, monkeypatch):
    out = tmp_path / "out"
    script = GROUP_SCRIPT.format(tests=str(REPO / "tests"), out=str(out))
    group = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(script)], cwd=REPO, start_new_session=True
    )
    try:
        log = out / RECORDS
        _wait_for(lambda: log.exists() and log.read_bytes().count(b"\n") >= 3, 60, "3 records")
    finally:
        os.killpg(group.pid, signal.SIGKILL)
        group.wait(timeout=10)
    kept = read_records(out / RECORDS)
    assert 3 <= len(kept) < 12
    monkeypatch.setattr(
        record_files,
        "run_trial",
        lambda config, seed, observers=(): fake_record(config, seed, history=50),
    )
    experiment = Experiment("t", TrialConfig(), trials=12)
    run_batch(experiment, out, workers=2, resume=True, quiet=True, figures=False)
    assert read_records(out / RECORDS)[: len(kept)] == kept  # appended, never rewritten
    expected = _uninterrupted(tmp_path, monkeypatch, experiment, history=50)
    assert (out / "summary.json").read_bytes() == expected


# -- a full disk ------------------------------------------------------------------------------


def _full_disk_after(writes: int):
    """An ``os.write`` that works ``writes`` times, then writes half of a line and fails with
    ENOSPC (a disk filling up in the middle of a record)."""
    calls = {"n": 0}

    def write(fd: int, data) -> int:
        calls["n"] += 1
        if calls["n"] <= writes:
            return os.write(fd, data)
        if calls["n"] == writes + 1:
            return os.write(fd, bytes(data[: len(data) // 2]))
        raise OSError(28, os.strerror(28))

    return write


def test_a_full_disk_leaves_whole_lines_and_resume_finishes(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    argv = ["--trials", "5", "--out", str(out), "--quiet", "--workers", "1"]
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): fake_record(config, seed)
    )
    monkeypatch.setattr(record_files, "_write", _full_disk_after(2))
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(argv)
    assert exit_info.value.code == 2
    assert "No space left on device" in _one_error_line(capsys)
    text = (out / RECORDS).read_text()
    assert text.endswith("\n") and len(text.splitlines()) == 2  # no partial line
    assert not (out / "summary.json").exists()
    monkeypatch.setattr(record_files, "_write", os.write)  # space freed
    assert towel_roll.main([*argv, "--resume"]) == 0
    assert len(read_records(out / RECORDS)) == 5
    experiment = Experiment("towel_roll_2", TrialConfig(), trials=5)
    assert (out / "summary.json").read_bytes() == _uninterrupted(tmp_path, monkeypatch, experiment)


def test_a_failing_fsync_is_undone_too(tmp_path, monkeypatch):
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): fake_record(config, seed)
    )

    def fsync(fd: int) -> None:
        raise OSError(5, os.strerror(5))

    monkeypatch.setattr(record_files, "_fsync", fsync)
    with pytest.raises(record_files.BatchError, match="Input/output error"):
        run_batch(Experiment("t", TrialConfig(), trials=2), tmp_path, workers=1, quiet=True)
    assert (tmp_path / RECORDS).read_bytes() == b""


@pytest.fixture
def tiny_filesystem(tmp_path):
    """A real 1 MiB tmpfs (root only, where mounting is allowed)."""
    if os.geteuid() != 0 or not LINUX or shutil.which("mount") is None:
        pytest.skip("needs root to mount a tmpfs")
    mount = tmp_path / "tiny"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)], capture_output=True
    )
    if done.returncode:
        pytest.skip(f"cannot mount a tmpfs: {done.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def test_a_real_full_filesystem(tmp_path, tiny_filesystem, capsys, monkeypatch):
    out = tiny_filesystem / "out"
    out.mkdir()
    # Records of about 60 kB each; the filler leaves room for about two and a half.
    history = 1500
    monkeypatch.setattr(
        record_files,
        "run_trial",
        lambda config, seed, observers=(): fake_record(config, seed, history),
    )
    size = len(json.dumps(record_files.run_one(TrialConfig(), 0))) + 1
    filler = tiny_filesystem / "filler"
    free = shutil.disk_usage(tiny_filesystem).free
    filler.write_bytes(b"x" * (free - int(2.5 * size) - 8192))
    argv = ["--trials", "6", "--out", str(out), "--quiet", "--workers", "1"]
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(argv)
    assert exit_info.value.code == 2
    assert "No space left on device" in _one_error_line(capsys)
    text = (out / RECORDS).read_text()
    assert text.endswith("\n") and len(text.splitlines()) == 2
    filler.unlink()
    assert towel_roll.main([*argv, "--resume"]) == 0
    experiment = Experiment("towel_roll_2", TrialConfig(), trials=6)
    expected = _uninterrupted(tmp_path, monkeypatch, experiment, history=history)
    assert (out / "summary.json").read_bytes() == expected


def test_an_unwritable_summary_after_the_trials_ran(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): fake_record(config, seed)
    )
    (tmp_path / "summary.json").mkdir()  # in the way of the summary
    argv = ["--trials", "3", "--out", str(tmp_path), "--quiet", "--workers", "1"]
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(argv)
    assert exit_info.value.code == 2
    error = _one_error_line(capsys)
    assert "summary.json" in error and "--resume" in error
    log = (tmp_path / RECORDS).read_text()
    assert len(log.splitlines()) == 3
    (tmp_path / "summary.json").rmdir()
    assert towel_roll.main([*argv, "--resume"]) == 0
    assert (tmp_path / RECORDS).read_text() == log  # nothing ran again
    assert json.loads((tmp_path / "summary.json").read_text())["trials"] == 3


# -- outside kills of workers -----------------------------------------------------------------


@pytest.mark.skipif(not HAS_FORK, reason="fork")
def test_a_worker_killed_twice_from_outside_is_retried_by_resume(tmp_path, monkeypatch):
    oom = tmp_path / "oom"  # while this file exists, the trial of seed 2 is killed (SIGKILL)
    oom.touch()

    def trial(config, seed, observers=()):
        if seed == 2 and oom.exists():
            os.kill(os.getpid(), signal.SIGKILL)
        return fake_record(config, seed)

    monkeypatch.setattr(record_files, "run_trial", trial)
    experiment = Experiment("t", TrialConfig(), trials=5)
    out = tmp_path / "out"
    run_batch(experiment, out, workers=2, quiet=True, figures=False)
    first = {r["seed"]: r for r in read_records(out / RECORDS)}
    assert first[2]["outcome"] == "unstable" and first[2]["reason"] == CRASH_REASON
    # A trial that dies every time stays a crash, with its reason, however often it is resumed.
    run_batch(experiment, out, workers=2, resume=True, quiet=True, figures=False)
    again = read_records(out / RECORDS)
    assert [r["seed"] for r in again] == [*first, 2]
    assert again[-1]["reason"] == CRASH_REASON
    crashed = json.loads((out / "summary.json").read_text())
    assert crashed["outcomes"]["unstable"] == 1
    # Once the outside cause is gone, --resume reaches the uninterrupted summary.
    oom.unlink()
    run_batch(experiment, out, workers=2, resume=True, quiet=True, figures=False)
    assert read_records(out / RECORDS)[-1]["seed"] == 2
    expected = _uninterrupted(tmp_path, monkeypatch, experiment)
    assert (out / "summary.json").read_bytes() == expected
    # and nothing is left to retry: a further --resume runs nothing.
    lines = (out / RECORDS).read_bytes()
    run_batch(experiment, out, workers=2, resume=True, quiet=True, figures=False)
    assert (out / RECORDS).read_bytes() == lines


# -- atomic files (the writer itself: tests/test_files.py) -------------------------------------


def test_a_run_leaves_no_temporary_files(tmp_path, monkeypatch):
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): fake_record(config, seed)
    )
    run_batch(Experiment("t", TrialConfig(), trials=3), tmp_path, workers=1, quiet=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "orientation.png",
        "residuals.png",
        "run.json",
        "summary.json",
        "timing.json",
        "trials.jsonl",
    ]


# -- soak -------------------------------------------------------------------------------------

#: 15 configurations in which every pair of the four factors occurs (every object with every
#: law, every law held and free, ...): i mod 3, i mod 2 and i mod 5 run through all their pairs
#: (15 = 3 x 5 >= 2 x 5), and hold flips for i = 5..9. A trial's time here is mostly its
#: placement (max_ticks is small); the slow soak runs the full product.
#: The paper's five laws (the registry's laws beyond the paper run in the slow soak).
SOAK_LAWS = sorted(name for name in LAWS if LAW_SPECS[name].equation != "beyond the paper")
SOAK_FACTORS = [
    (sorted(OBJECTS)[i % 3], 2 + i % 2, SOAK_LAWS[i % 5], (i // 5) % 2 == 0) for i in range(15)
]
SOAK_CONFIGS = [
    TrialConfig(object=obj, contacts=contacts, law=law, hold_object=held, max_ticks=12)
    for obj, contacts, law, held in SOAK_FACTORS
]
#: The full product (every registered law: 72 configurations), for the slow soak.
ALL_CONFIGS = [
    TrialConfig(object=obj, contacts=contacts, law=law, hold_object=held, max_ticks=150)
    for obj in sorted(OBJECTS)
    for contacts in (2, 3)
    for law in sorted(LAWS)
    for held in (True, False)
]


def _soak(tmp_path: Path, configs: list[TrialConfig], seeds: int, base: int) -> list[dict]:
    """Every configuration on ``seeds`` real trials (base seed ``base + its index``), as batches
    on 2 workers; checks every record and returns them."""
    keys = set(TrialRecord.failed(TrialConfig(), 0, "", 0.0).to_json(with_history=True))
    found = []
    for index, config in enumerate(configs):
        experiment = Experiment(f"soak_{index}", config, trials=seeds, seed=base + index)
        out = tmp_path / f"soak_{index}"
        summary = run_batch(experiment, out, workers=2, quiet=True, figures=False)
        records = read_records(out / RECORDS)
        assert sorted(r["seed"] for r in records) == experiment.seeds()
        for record in records:
            where = f"{config} seed {record['seed']}"
            assert keys <= set(record), where
            assert record["outcome"] in OUTCOMES, where
            assert not record["reason"].startswith(("exception", "the trial's worker")), (
                f"{where}: {record['reason']}"
            )
            assert (record["object"], record["contacts"], record["law"]) == (
                config.object,
                config.contacts,
                config.law,
            )
        assert summary["trials"] == seeds and summary["missing_seeds"] == []
        found.extend(records)
    return found


def _without_wall(record: dict) -> dict:
    return {key: value for key, value in record.items() if key != "wall_s"}


def test_soak_covers_every_factor():
    objects, contacts, laws, held = (set(f) for f in zip(*SOAK_FACTORS, strict=True))
    assert objects == set(OBJECTS) and contacts == {2, 3}
    assert len(SOAK_LAWS) == 5 and laws == set(SOAK_LAWS) and held == {True, False}
    for a, b in itertools.combinations(range(4), 2):
        pairs = {(f[a], f[b]) for f in SOAK_FACTORS}
        assert len(pairs) == len({f[a] for f in SOAK_FACTORS}) * len({f[b] for f in SOAK_FACTORS})


def test_soak_every_object_contact_count_law_and_hold(tmp_path):
    # Base seed 3 keeps this near 20 s: placing a two-contact start on the squirt bottle takes
    # from 0.3 s to a minute depending on the seed (rejection sampling of the pre-grasp); the
    # slow soak takes its seeds as they come.
    records = _soak(tmp_path, SOAK_CONFIGS, seeds=1, base=3)
    assert len(records) == len(SOAK_CONFIGS) == 15
    # The same seed alone in this process gives the same record as in the batch.
    for config, record in list(zip(SOAK_CONFIGS, records, strict=True))[::5]:
        alone = record_files.run_one(config, record["seed"])
        assert _without_wall(json.loads(json.dumps(alone))) == _without_wall(record)


@pytest.mark.slow
def test_soak_500_trials(tmp_path, request):
    if "slow" not in (request.config.option.markexpr or "") or "not slow" in (
        request.config.option.markexpr or ""
    ):
        pytest.skip("500 trials: run with -m slow")
    records = _soak(tmp_path, ALL_CONFIGS, seeds=8, base=1000)
    records += _soak(tmp_path / "rest", ALL_CONFIGS[:20], seeds=1, base=2000)
    assert len(records) == 500
