"""The one-trial command beyond a plain run: ``--from OUT --seed N`` re-runs a batch's trial with
the run's configuration and checks its record against the stored one; Ctrl-C is one line, exit
code 130 and no file left behind; the demo's flags."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from experiments import demo, towel_roll
from experiments import trial as trial_command
from graspsim.batch.reproduce import NOT_COMPARED, differences, unmatched


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A two-trial batch with a configuration that is not the default one."""
    out = tmp_path_factory.mktemp("batch") / "run"
    argv = ["--trials", "2", "--workers", "1", "--max-ticks", "15", "--quiet", "--out", str(out)]
    assert towel_roll.main([*argv, "--set", "speed_gain=0.02", "--law", "force"]) == 0
    return out


def _stored(run, seed: int) -> dict:
    lines = (run / "trials.jsonl").read_text().splitlines()
    return next(r for r in map(json.loads, lines) if r["seed"] == seed)


def _refused(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        trial_command.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0], err
    return err[0]


def test_from_a_run_reproduces_its_record_and_writes_the_trace(run, tmp_path, capsys):
    out, trace = tmp_path / "record.json", tmp_path / "trace.rrd"
    argv = ["--from", str(run), "--seed", "1", "--out", str(out), "--rerun", str(trace)]
    assert trial_command.main(argv) == 0
    printed = capsys.readouterr()
    assert f"matches the stored record of seed 1 in {run / 'trials.jsonl'}" in printed.out
    assert printed.err == ""
    record = json.loads(out.read_text())
    stored = _stored(run, 1)
    assert (record["law"], record["ticks"]) == ("force", stored["ticks"])
    assert trace.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["record.json", "trace.rrd"]


def test_a_record_that_does_not_match_is_an_error_line_and_exit_1(run, tmp_path, capsys):
    changed = tmp_path / "run"
    shutil.copytree(run, changed)
    lines = (changed / "trials.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    for record in records:
        if record["seed"] == 0:
            record["ticks"] += 1
            record["history"]["eps_f_true"][0] = 9.0
            record["wall_s"] = 123.0  # never compared
    (changed / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    trace = tmp_path / "trace.rrd"
    argv = ["--from", str(changed), "--seed", "0", "--rerun", str(trace)]
    assert trial_command.main(argv) == 1
    printed = capsys.readouterr()
    err = printed.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: the re-run of seed 0 does not reproduce")
    assert "(history, ticks differ" in err[0] and "wall_s" not in err[0]
    assert "matches" not in printed.out
    assert trace.stat().st_size > 0  # the re-run's trace is still written


def test_differences_skip_what_is_not_deterministic():
    stored = {"seed": 1, "ticks": 4, "wall_s": 0.5, "trace": "seed_1.rrd", "history": {"a": [1]}}
    new = {"seed": 1, "ticks": 4, "wall_s": 0.7, "history": {"a": [1]}}
    assert set(NOT_COMPARED) == {"wall_s", "trace", "trace_error", "snapshot_error"}
    assert differences(new, stored) == []
    assert differences({**new, "history": {"a": [None]}}, stored) == ["history"]
    assert differences({**new, "ticks": 5}, stored) == ["ticks"]
    # A field only one record holds (the schema changed since the run) is not compared.
    assert differences({**new, "curvature": "oracle"}, stored) == []
    assert unmatched({**new, "curvature": "oracle"}, stored) == ["curvature"]


def test_a_field_the_stored_record_lacks_is_named_not_compared(run, tmp_path, capsys):
    older = tmp_path / "run"
    shutil.copytree(run, older)
    records = [json.loads(line) for line in (older / "trials.jsonl").read_text().splitlines()]
    for record in records:
        del record["oracle_curvature"]
    (older / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    assert trial_command.main(["--from", str(older), "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "matches the stored record of seed 1" in out
    assert "note: not compared (in one record only): oracle_curvature" in out


def test_from_refuses_configuration_flags_and_bad_runs(run, tmp_path, capsys):
    for flags, named in (
        (["--law", "switching"], "--law"),
        (["--max-ticks", "20"], "--max-ticks"),
        (["--no-noise"], "--no-noise"),
        (["--set", "speed_gain=0.02"], "--set"),
    ):
        line = _refused(capsys, ["--from", str(run), "--seed", "0", *flags])
        assert "--from takes the configuration of" in line and named in line
    line = _refused(capsys, ["--from", str(run), "--seed", "7"])
    assert "seed 7 is not in" in line and "2 seeds, 0..1" in line
    line = _refused(capsys, ["--from", str(tmp_path / "absent"), "--seed", "0"])
    assert "not a folder" in line
    line = _refused(capsys, ["--from", str(tmp_path), "--seed", "0"])
    assert "has no run.json" in line
    other = tmp_path / "other"
    shutil.copytree(run, other)
    config = json.loads((other / "run.json").read_text())
    config["config"]["warp_drive"] = 1.0
    (other / "run.json").write_text(json.dumps(config))
    line = _refused(capsys, ["--from", str(other), "--seed", "0"])
    assert "unknown TrialConfig field 'warp_drive'" in line
    # The outputs are checked before anything runs: an existing file is never overwritten.
    existing = tmp_path / "record.json"
    existing.write_text("keep\n")
    line = _refused(capsys, ["--from", str(run), "--seed", "0", "--out", str(existing)])
    assert "exists" in line and existing.read_text() == "keep\n"


def test_configuration_flags_reach_the_trial(tmp_path, capsys):
    out = tmp_path / "record.json"
    argv = ["--max-ticks", "4", "--set", "speed_gain=0.02", "--law", "force", "--out", str(out)]
    assert trial_command.main([*argv, "--set", "validate=false"]) == 0
    record = json.loads(out.read_text())
    assert record["law"] == "force" and record["ticks"] <= 4
    line = _refused(capsys, ["--set", "speed_gain=-1"])
    assert "speed_gain must be a positive number" in line
    assert not list(tmp_path.glob(".*"))  # no temporary file left


def test_an_interrupted_trace_leaves_no_file(tmp_path, capsys, monkeypatch):
    """Ctrl-C while the trace is written: the temporary trace goes, the finished record stays."""
    import graspsim.recording

    def interrupted(record, config, path):
        path.write_bytes(b"half a trace")
        raise KeyboardInterrupt

    # The recording itself is interrupted: write_trace's atomic write must clean up after it.
    monkeypatch.setattr(graspsim.recording, "_record_trace", interrupted)
    out, trace = tmp_path / "record.json", tmp_path / "trace.rrd"
    argv = ["--max-ticks", "3", "--set", "validate=false", "--out", str(out)]
    assert trial_command.main([*argv, "--rerun", str(trace)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"interrupted: record: {out} written"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["record.json"]
    assert json.loads(out.read_text())["ticks"] == 3


#: A trial that runs for minutes: it never counts as converged.
LONG_TRIAL = ["--max-ticks", "100000", "--set", "converge_ticks=1000000", "--set", "validate=0"]


@pytest.mark.parametrize("started", [True, False], ids=["in the trial", "while loading"])
def test_ctrl_c_is_one_line_exit_130_and_no_files(tmp_path, started):
    """SIGINT to a real ``python -m experiments.trial``: after it has started the trial (2 s of
    CPU: its imports take about 0.6 s of it), or while its modules load (0.25 s of CPU)."""
    out, trace = tmp_path / "record.json", tmp_path / "trace.rrd"
    command = [sys.executable, "-m", "experiments.trial", *LONG_TRIAL]
    command += ["--out", str(out), "--rerun", str(trace)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_cpu(process.pid, seconds=2.0 if started else 0.25)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, (stdout, stderr)
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines() == ["interrupted: nothing written"]
    assert list(tmp_path.iterdir()) == []  # no 0-byte --out or --rerun, no temporary


def _wait_for_cpu(pid: int, seconds: float, timeout: float = 60.0) -> None:
    """Wait until process ``pid`` has used ``seconds`` of CPU (a measure of its progress that
    does not depend on how loaded the machine is)."""
    tick = os.sysconf("SC_CLK_TCK")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with open(f"/proc/{pid}/stat") as stat:
            parts = stat.read().rsplit(")", 1)[1].split()
        if (int(parts[11]) + int(parts[12])) / tick >= seconds:
            return
        time.sleep(0.05)
    raise AssertionError(f"process {pid} did not use {seconds} s of CPU in {timeout} s")


def test_demo_flags(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    args = demo.parse_args(["--object", "squirt"])  # the shared short names
    assert args.object == "squirt_bottle"
    assert args.rerun == demo.DEFAULT_TRACE and str(demo.DEFAULT_TRACE).startswith("out/")
    (tmp_path / "mine.rrd").write_text("keep\n")
    for argv in (["--object", "banana"], ["--seconds", "0"], ["--rerun", "mine.rrd"]):
        with pytest.raises(SystemExit) as exit_info:
            demo.parse_args(argv)
        assert exit_info.value.code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert (tmp_path / "mine.rrd").read_text() == "keep\n"


def test_video_renders_the_control_phase_and_bad_names_are_refused(tmp_path, capsys):
    """``--video``: a GIF (or an mp4 with ffmpeg) of the control phase whose frames are the
    trial's (a 40-tick trial keeps ticks 0, 5, ..., 40: 9 frames); a name that is not .mp4 or
    .gif is one error line, exit 2, before the trial runs."""
    from PIL import Image

    target = tmp_path / "trial.gif"
    argv = ["--seed", "3", "--max-ticks", "40", "--video", str(target)]
    assert trial_command.main(argv) == 0
    assert f"video: {target}" in capsys.readouterr().out
    with Image.open(target) as gif:
        assert gif.n_frames == 9
    err = _refused(capsys, ["--seed", "3", "--video", str(tmp_path / "trial.avi")])
    assert "--video" in err and ".mp4 or .gif" in err
    assert not (tmp_path / "trial.avi").exists()
