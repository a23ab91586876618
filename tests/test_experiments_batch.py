"""The experiments' batch runner: resume, bad input and faults, summary, figures (fast)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments import batch, bottles, compare, towel_roll
from graspsim.batch import comparison
from graspsim.batch import records as record_files
from graspsim.batch.experiment import Experiment
from graspsim.batch.records import read_records
from graspsim.batch.runs import run_batch
from graspsim.batch.summary import mean_residuals, summarise
from graspsim.trial import TrialConfig, TrialRecord

# Short real trials: a 40-tick timeout keeps each under half a second.
FAST = ["--max-ticks", "40", "--quiet", "--workers", "2"]


def _fake_record(config: TrialConfig, seed: int, outcome: str = "converged") -> TrialRecord:
    return TrialRecord(
        seed=seed,
        object=config.object,
        contacts=config.contacts,
        law=config.law,
        outcome=outcome,
        ticks=100 + seed,
        orientation_initial=0.1 * seed,
        orientation_final=math.pi / 2 - 0.01 * seed,
        eps_f_final=1e-4,
        eps_m_final=2e-4,
        eps_f_sensed_final=1e-4,
        eps_m_sensed_final=2e-4,
        grasp_size=0.1,
        final_contacts=[],
        wall_s=0.01,
        history={
            "eps_f_sensed": [0.1, 0.01],
            "eps_m_sensed": [0.1, 0.01],
            "eps_f_true": [0.2, float("nan"), 0.02],
            "eps_m_true": [0.1, 0.05, 0.01],
        },
        epsilon=0.05,
        lift={"held": True, "slip_m": 0.001, "slip_rad": 0.01},
    )


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


# -- resume ---------------------------------------------------------------------------------------


def test_resume_gives_the_summary_of_an_uninterrupted_run(tmp_path):
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert towel_roll.main(["--trials", "4", "--out", str(whole), *FAST]) == 0
    lines = (whole / "trials.jsonl").read_text().splitlines(keepends=True)
    assert len(lines) == 4
    # An interrupted run: the first two records to finish, in their finishing order.
    part.mkdir()
    (part / "trials.jsonl").write_text("".join(lines[:2]))
    (part / "run.json").write_text((whole / "run.json").read_text())
    assert (
        towel_roll.main(
            ["--trials", "4", "--out", str(part), "--resume", *FAST[:-2], "--workers", "1"]
        )
        == 0
    )
    resumed = (part / "trials.jsonl").read_text().splitlines(keepends=True)
    assert resumed[:2] == lines[:2]  # appended, never rewritten
    assert len(resumed) == 4
    assert (part / "summary.json").read_bytes() == (whole / "summary.json").read_bytes()
    assert (part / "orientation.png").exists() and (part / "residuals.png").exists()
    # Resuming a finished run runs nothing and changes nothing.
    assert towel_roll.main(["--trials", "4", "--out", str(part), "--resume", *FAST]) == 0
    assert (part / "trials.jsonl").read_text().splitlines(keepends=True) == resumed
    assert (part / "summary.json").read_bytes() == (whole / "summary.json").read_bytes()


@pytest.mark.parametrize(
    "content",
    [
        '{"seed": 0, "outcome": "converged"}\n{"seed": 1, "outc',  # truncated
        '{"seed": 0, "outcome": "converged"}\nnot json\n',  # corrupt line
        "[1, 2]\n",  # not a record
    ],
)
def test_resume_refuses_a_corrupt_log_and_leaves_it(tmp_path, capsys, content):
    log = tmp_path / "trials.jsonl"
    log.write_text(content)
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(["--trials", "2", "--out", str(tmp_path), "--resume", *FAST])
    assert exit_info.value.code == 2
    assert "refusing to resume" in _one_error_line(capsys)
    assert log.read_text() == content


def test_a_new_run_never_overwrites_a_log(tmp_path, capsys):
    log = tmp_path / "trials.jsonl"
    log.write_text('{"seed": 0, "outcome": "converged"}\n')
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(["--trials", "2", "--out", str(tmp_path), *FAST])
    assert exit_info.value.code == 2
    assert "--resume" in _one_error_line(capsys)
    assert log.read_text() == '{"seed": 0, "outcome": "converged"}\n'


def test_resume_refuses_a_log_whose_configuration_cannot_be_checked(tmp_path, capsys, monkeypatch):
    # Free-object records, run.json lost, resumed with --hold-object: refused, not mixed.
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): _fake_record(config, seed)
    )
    assert towel_roll.main(["--trials", "2", "--out", str(tmp_path), *FAST]) == 0
    (tmp_path / "run.json").unlink()
    before = (tmp_path / "trials.jsonl").read_text()
    capsys.readouterr()
    for extra in (["--hold-object"], []):
        with pytest.raises(SystemExit) as exit_info:
            towel_roll.main(["--trials", "3", "--out", str(tmp_path), "--resume", *extra, *FAST])
        assert exit_info.value.code == 2
        assert "run.json is missing" in _one_error_line(capsys)
    assert (tmp_path / "trials.jsonl").read_text() == before
    assert not (tmp_path / "run.json").exists()


def test_a_no_op_resume_keeps_the_timing(tmp_path, monkeypatch):
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): _fake_record(config, seed)
    )
    assert towel_roll.main(["--trials", "2", "--out", str(tmp_path), *FAST]) == 0
    timing = (tmp_path / "timing.json").read_bytes()
    assert json.loads(timing)["trials_this_session"] == 2
    assert towel_roll.main(["--trials", "2", "--out", str(tmp_path), "--resume", *FAST]) == 0
    assert (tmp_path / "timing.json").read_bytes() == timing
    # A resume that runs trials writes its own.
    assert towel_roll.main(["--trials", "3", "--out", str(tmp_path), "--resume", *FAST]) == 0
    assert json.loads((tmp_path / "timing.json").read_text())["trials_this_session"] == 1


def test_resume_refuses_another_base_seed(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): _fake_record(config, seed)
    )
    assert towel_roll.main(["--trials", "2", "--out", str(tmp_path), *FAST]) == 0
    before = (tmp_path / "trials.jsonl").read_text()
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(["--trials", "2", "--out", str(tmp_path), "--resume", "--seed", "1", *FAST])
    assert exit_info.value.code == 2
    assert "base seed 0, not 1" in _one_error_line(capsys)
    assert (tmp_path / "trials.jsonl").read_text() == before


def test_resume_refuses_another_configuration(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): _fake_record(config, seed)
    )
    assert towel_roll.main(["--trials", "2", "--out", str(tmp_path), *FAST]) == 0
    before = (tmp_path / "trials.jsonl").read_text()
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(["--trials", "2", "--out", str(tmp_path), "--resume", "--hold-object"])
    assert exit_info.value.code == 2
    assert "hold_object" in _one_error_line(capsys)
    assert (tmp_path / "trials.jsonl").read_text() == before


# -- bad input ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("main", "argv"),
    [
        (bottles.main, ["--object", "milk"]),
        (bottles.main, []),
        (towel_roll.main, ["--law", "telepathy"]),
        (towel_roll.main, ["--trials", "0"]),
        (towel_roll.main, ["--trials", "-3"]),
        (towel_roll.main, ["--trials", "many"]),
        (towel_roll.main, ["--trials", "100001"]),
        (towel_roll.main, ["--contacts", "4"]),
        (towel_roll.main, ["--workers", "0"]),
        (towel_roll.main, ["--seed", "-1"]),
        (compare.main, ["--trials", "0"]),
        (compare.main, ["--trials", "100001"]),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, main, argv):
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    assert "error" in _one_error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_the_batch_library_is_not_a_command():
    """``python -m experiments.batch``: one line naming the commands, exit code 2."""
    done = subprocess.run(
        [sys.executable, "-m", "experiments.batch"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip() == batch.NOT_A_COMMAND
    assert "experiments.regression --regenerate" in done.stderr


@pytest.mark.parametrize("main", [towel_roll.main, compare.main])
def test_an_empty_out_is_refused_not_the_current_folder(tmp_path, capsys, monkeypatch, main):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main(["--trials", "1", "--out", "", *FAST])
    assert exit_info.value.code == 2
    assert "empty" in _one_error_line(capsys)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_out_is_one_line_and_exit_2(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    for out in (blocker, blocker / "sub"):
        with pytest.raises(SystemExit) as exit_info:
            towel_roll.main(["--trials", "1", "--out", str(out), *FAST])
        assert exit_info.value.code == 2
        assert str(out) in _one_error_line(capsys)
    assert blocker.read_text() == "not a folder"


def test_help_explains_every_flag(capsys):
    for main in (towel_roll.main, bottles.main, compare.main):
        with pytest.raises(SystemExit) as exit_info:
            main(["--help"])
        assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for flag in (
        "--trials",
        "--seed",
        "--law",
        "--workers",
        "--out",
        "--rerun",
        "--resume",
        "--hold-object",
        "--free-object",
        "--quiet",
        "--contacts",
        "--object",
    ):
        assert flag in text


# -- faults ---------------------------------------------------------------------------------------


def test_a_trial_that_raises_becomes_an_unstable_record(tmp_path, monkeypatch):
    def flaky(config, seed, observers=()):
        if seed == 1:
            raise RuntimeError("the simulated hand fell off")
        return _fake_record(config, seed)

    monkeypatch.setattr(record_files, "run_trial", flaky)
    experiment = Experiment("t", TrialConfig(), trials=3)
    summary = run_batch(experiment, tmp_path, workers=1, quiet=True)
    records = {r["seed"]: r for r in read_records(tmp_path / "trials.jsonl")}
    assert sorted(records) == [0, 1, 2]
    assert records[1]["outcome"] == "unstable"
    assert "RuntimeError: the simulated hand fell off" in records[1]["reason"]
    assert records[1]["orientation_final"] is None and records[1]["lift"] is None
    assert summary["outcomes"]["unstable"] == 1 and summary["outcomes"]["converged"] == 2


@pytest.mark.skipif("fork" not in __import__("multiprocessing").get_all_start_methods(), reason="")
def test_a_trial_that_kills_its_worker_becomes_an_unstable_record(tmp_path, monkeypatch):
    # Deterministic: seed 2 kills every worker that runs it, in the pool and alone.
    def deadly(config, seed, observers=()):
        if seed == 2:
            os._exit(3)  # as a segfault in the physics would
        return _fake_record(config, seed)

    monkeypatch.setattr(record_files, "run_trial", deadly)
    experiment = Experiment("t", TrialConfig(), trials=5)
    summary = run_batch(experiment, tmp_path, workers=2, quiet=True, figures=False)
    records = {r["seed"]: r for r in read_records(tmp_path / "trials.jsonl")}
    assert sorted(records) == [0, 1, 2, 3, 4]
    assert records[2]["outcome"] == "unstable"
    assert records[2]["reason"] == record_files.CRASH_REASON
    assert summary["outcomes"] == {
        "converged": 4,
        "palm_collision": 0,
        "table_collision": 0,
        "contact_lost": 0,
        "joint_limit": 0,
        "blocked": 0,
        "tipped": 0,
        "timeout": 0,
        "unstable": 1,
        "error": 0,
    }


def test_rerun_refuses_an_unwritable_traces_folder_before_any_trial(tmp_path, capsys):
    (tmp_path / "traces").write_text("not a folder")
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(["--trials", "2", "--out", str(tmp_path), "--rerun", *FAST])
    assert exit_info.value.code == 2
    assert "traces" in _one_error_line(capsys)
    assert (tmp_path / "trials.jsonl").read_text() == ""


def test_traces_that_cannot_be_written_are_an_error_and_retried(tmp_path, capsys, monkeypatch):
    import graspsim.recording

    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): _fake_record(config, seed)
    )

    def broken_trace(record, config, path):
        raise PermissionError(13, "Permission denied", path)

    monkeypatch.setattr(graspsim.recording, "write_trace", broken_trace)
    argv = ["--trials", "3", "--out", str(tmp_path), "--rerun", *FAST]
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(argv)
    assert exit_info.value.code == 2
    error = _one_error_line(capsys)
    assert "3 of 3 traces could not be written" in error and "Permission denied" in error
    assert (tmp_path / "summary.json").exists()  # the run's results are written all the same
    monkeypatch.undo()
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): _fake_record(config, seed)
    )
    monkeypatch.setattr(graspsim.recording, "write_trace", lambda r, c, path: Path(path).touch())
    assert towel_roll.main([*argv, "--resume"]) == 0
    assert sorted(p.name for p in (tmp_path / "traces").iterdir()) == [
        "seed_0.rrd",
        "seed_1.rrd",
        "seed_2.rrd",
    ]
    last = record_files.latest(read_records(tmp_path / "trials.jsonl"))
    assert all(r.get("trace") == f"seed_{s}.rrd" for s, r in last.items())


def test_rerun_writes_a_trace_per_trial(tmp_path):
    assert towel_roll.main(["--trials", "2", "--out", str(tmp_path), "--rerun", *FAST]) == 0
    assert sorted(p.name for p in (tmp_path / "traces").iterdir()) == [
        "seed_0.rrd",
        "seed_1.rrd",
    ]
    records = read_records(tmp_path / "trials.jsonl")
    assert all(r.get("trace") == f"seed_{r['seed']}.rrd" for r in records)


# -- summary --------------------------------------------------------------------------------------


def test_summary_counts_histograms_and_rates():
    config = TrialConfig()
    experiment = Experiment("t", config, trials=4, seed=0)
    records = [record_files.finite(_fake_record(config, s).to_json()) for s in range(3)]
    records[1]["epsilon"] = None  # not validated: not force closure
    records[2]["lift"] = {"held": False, "slip_m": 0.05, "slip_rad": 0.3}
    records.append(record_files.failure_record(config, 3, "exception X"))
    records.append(record_files.finite(_fake_record(config, 7).to_json()))  # not a planned seed
    summary = summarise(experiment, list(reversed(records)))
    assert summary["trials"] == 4 and summary["missing_seeds"] == []
    assert summary["outcomes"]["converged"] == 3 and summary["outcomes"]["unstable"] == 1
    orientation = summary["orientation"]
    assert len(orientation["bin_edges"]) == 11
    assert orientation["bin_edges"][-1] == pytest.approx(math.pi / 2)
    assert orientation["final"] == [0] * 9 + [3] and orientation["missing_final"] == 1
    assert orientation["initial"] == [2, 1] + [0] * 8
    assert summary["convergence"]["ticks"]["median"] == 101
    assert summary["convergence"]["near_target"]["converged_within"] == 3
    assert summary["force_closure"]["rate"] == pytest.approx(2 / 3)
    assert summary["lift"]["rate"] == pytest.approx(2 / 3)
    assert summary["reasons"] == {"unstable: exception X": 1}
    json.dumps(summary, allow_nan=False)  # strict JSON
    assert summarise(experiment, records) == summary  # order does not matter


def test_mean_residuals_hold_the_last_value():
    config = TrialConfig()
    records = [record_files.finite(_fake_record(config, s).to_json()) for s in range(2)]
    records[1]["history"]["eps_f_true"] = [0.4]
    means = mean_residuals(records)
    assert means["trials"] == 2
    np.testing.assert_allclose(means["eps_f"], [0.3, 0.3, 0.21])


def test_trial_seeds_are_disjoint_across_base_seeds():
    assert Experiment("t", TrialConfig(), 3, seed=0).seeds() == [0, 1, 2]
    assert Experiment("t", TrialConfig(), 3, seed=2).seeds() == [200000, 200001, 200002]


def test_compare_table_mentions_unsupported_null_space():
    summary = summarise(
        Experiment("t", TrialConfig(law="null_space"), 1),
        [
            record_files.failure_record(
                TrialConfig(law="null_space"),
                0,
                "exception ValueError: the null_space law (eq. 7) needs surface curvature",
            )
        ],
    )
    row = comparison.row("towel_roll_2", "null_space", summary)
    assert "no shape operators" in row["note"]
    table = comparison.markdown([row], 1, 0)
    assert "oracle curvature" in table and "unstable 1" in table


def test_paths_in_the_default_out(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(
        record_files, "run_trial", lambda config, seed, observers=(): _fake_record(config, seed)
    )
    assert bottles.main(["--object", "squirt", "--trials", "1", "--quiet"]) == 0
    assert (Path("out") / "squirt_bottle" / "summary.json").exists()
    assert towel_roll.main(["--contacts", "3", "--trials", "1", "--quiet", "--law", "force"]) == 0
    assert (Path("out") / "towel_roll_3_force" / "summary.json").exists()


def test_two_runs_never_write_one_log(tmp_path, capsys):
    fcntl = pytest.importorskip("fcntl")
    with open(tmp_path / "trials.jsonl", "a") as log:
        fcntl.flock(log.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(SystemExit) as exit_info:
            towel_roll.main(["--trials", "1", "--out", str(tmp_path), "--resume", *FAST])
    assert exit_info.value.code == 2
    assert "another run" in _one_error_line(capsys)


# -- figures --------------------------------------------------------------------------------------


def test_figures_say_what_they_count_and_spread_the_first_steps():
    from graspsim.batch.figures import orientation_plot, residuals_plot

    config = TrialConfig()
    records = [record_files.finite(_fake_record(config, s).to_json()) for s in range(3)]
    records.append(record_files.failure_record(config, 3, "exception X"))
    summary = summarise(Experiment("t", config, trials=4), records)
    figure = orientation_plot(summary)
    titles = [axis.get_title() for axis in figure.axes]
    assert titles[0] == "(a) before: 3 trials"
    assert titles[1] == "(b) after: 3 trials, 3 converged"
    assert figure.get_suptitle().endswith(
        ": 4 trials, 1 without a start orientation, 1 without a final orientation"
    )
    figure = residuals_plot(summary, records)
    assert [axis.get_xscale() for axis in figure.axes] == ["log", "log"]
    assert "3 converged trials" in figure.get_suptitle()
