"""Trial records as DataFrames (experiments.results): one row per trial with the nested fields as
named columns and the run's configuration as columns, the per-tick history in long format, and
the CSV / Parquet export (one error line and exit code 2 on bad input, never a partial file)."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import fields

import numpy as np
import pandas as pd
import pytest

from experiments import results, towel_roll
from graspsim.batch.results import ResultsError, load, load_history
from graspsim.trial import TrialConfig

LIFT = {"held": True, "slip_m": 0.004, "slip_rad": 0.02, "lifted_m": 0.1}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two tiny runs of two trials each, differing in one gain."""
    root = tmp_path_factory.mktemp("runs")
    folders = []
    for gain in ("0.03", "0.02"):
        out = root / f"gain_{gain}"
        argv = ["--trials", "2", "--workers", "1", "--max-ticks", "12", "--quiet"]
        assert towel_roll.main([*argv, "--out", str(out), "--set", f"speed_gain={gain}"]) == 0
        folders.append(out)
    return folders


def _records(folder) -> list[dict]:
    return [json.loads(line) for line in (folder / "trials.jsonl").read_text().splitlines()]


def _number(value) -> float:
    return math.nan if value is None else value


def _same(column_value, record_value) -> bool:
    """A column's value is the record's (null as NaN)."""
    if record_value is None:
        return bool(pd.isna(column_value))
    return column_value == record_value


def test_one_row_per_trial_with_named_columns(runs):
    folder = runs[0]
    frame = load(folder)
    records = sorted(_records(folder), key=lambda r: r["seed"])
    assert list(frame["seed"]) == [r["seed"] for r in records] == [0, 1]
    assert frame["seed"].dtype == np.int64 and frame["ticks"].dtype == np.int64
    for column in ("lift_held", "lift_slip_m", "lift_slip_rad", "lift_lifted_m", "epsilon"):
        assert column in frame
    assert "history" not in frame and "final_contacts" not in frame and "lift" not in frame
    for row, record in zip(frame.itertuples(), records, strict=True):
        assert row.outcome == record["outcome"] and row.ticks == record["ticks"]
        assert _same(row.orientation_final, record["orientation_final"])
        assert _same(row.eps_f_final, record["eps_f_final"])
        assert row.final_contacts_count == len(record["final_contacts"])
        touching = {c["finger"]: c for c in record["final_contacts"]}
        for finger in ("f1", "f2", "f3"):
            for vector in ("position", "normal", "force"):
                for axis, index in (("x", 0), ("y", 1), ("z", 2)):
                    value = getattr(row, f"final_contacts_{finger}_{vector}_{axis}")
                    if finger in touching:
                        assert _same(value, touching[finger][vector][index])
                    else:
                        assert math.isnan(value)
        assert math.isnan(row.lift_slip_m) and pd.isna(row.lift_held)  # no lift test ran
        assert row.run == str(folder) and row.experiment == "towel_roll_2"
    # The run's configuration, every field, as columns.
    stored = json.loads((folder / "run.json").read_text())["config"]
    for name, value in stored.items():
        expected = json.dumps(value, sort_keys=True) if isinstance(value, dict) else value
        assert all(_same(v, expected) for v in frame[f"config_{name}"]), name
    assert {f"config_{f.name}" for f in fields(TrialConfig)} <= set(frame.columns)


def test_several_runs_concatenate_and_compare_by_groupby(runs):
    frame = load(runs)
    assert len(frame) == 4 and list(frame["run"]) == [str(runs[0])] * 2 + [str(runs[1])] * 2
    by_gain = frame.groupby("config_speed_gain")["ticks"].count()
    assert by_gain.to_dict() == {0.02: 2, 0.03: 2}
    assert frame.groupby("config_law_params").size().to_dict() == {"{}": 4}
    # A trials.jsonl given directly gets its folder's configuration too.
    direct = load(runs[1] / "trials.jsonl")
    assert (direct["config_speed_gain"] == 0.02).all()


def test_lift_and_repeated_seeds(runs, tmp_path):
    """A lift result becomes lift_* columns; a seed logged twice (a retried crash) keeps its
    last record; null numbers are NaN."""
    folder = tmp_path / "run"
    shutil.copytree(runs[0], folder)
    first, second = sorted(_records(folder), key=lambda r: r["seed"])
    lifted = {**first, "outcome": "converged", "lift": LIFT, "epsilon": 0.12}
    crashed = {**second, "outcome": "unstable", "reason": "crash", "orientation_final": None}
    failed_lift = {
        **second,
        "lift": {"held": False, "slip_m": None, "slip_rad": None, "reason": "x"},
    }
    lines = [crashed, lifted, failed_lift]
    (folder / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    frame = load(folder)
    assert list(frame["seed"]) == [0, 1]
    row = frame.iloc[0]
    assert row["lift_held"] is np.True_ or row["lift_held"] is True
    assert (row["lift_slip_m"], row["lift_slip_rad"], row["lift_lifted_m"]) == (0.004, 0.02, 0.1)
    assert row["epsilon"] == 0.12 and pd.isna(row["lift_reason"])
    row = frame.iloc[1]  # the last record of seed 1, not the crash
    assert row["outcome"] == second["outcome"] and not bool(row["lift_held"])
    assert math.isnan(row["lift_slip_m"]) and row["lift_reason"] == "x"
    assert frame["lift_held"].dtype == bool  # no gap: plain bool (with one: "boolean")


def test_history_in_long_format(runs):
    history = load_history(runs)
    assert list(history.columns[:3]) == ["run", "seed", "tick"]
    for folder in runs:
        for record in _records(folder):
            rows = history[(history["run"] == str(folder)) & (history["seed"] == record["seed"])]
            assert list(rows["tick"]) == list(range(1, len(record["history"]["eps_f_true"]) + 1))
            for name, values in record["history"].items():
                np.testing.assert_array_equal(rows[name].to_numpy(), [_number(v) for v in values])
    assert len(history) == sum(len(r["history"]["eps_f_true"]) for f in runs for r in _records(f))


def test_a_single_trial_record_loads(runs, tmp_path):
    record = _records(runs[0])[0]
    path = tmp_path / "record.json"
    path.write_text(json.dumps(record, indent=1))
    frame = load(path)
    assert len(frame) == 1 and frame["seed"][0] == record["seed"]
    assert not any(c.startswith("config_") for c in frame.columns)  # no run.json for it


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export(runs, tmp_path, fmt, capsys):
    path = tmp_path / f"trials.{fmt}"
    argv = [str(runs[0]), str(runs[1]), f"--{fmt}", str(path)]
    assert results.main(argv) == 0
    assert "4 trials from 2 run(s)" in capsys.readouterr().out
    frame = load(runs)
    if fmt == "csv":
        back = pd.read_csv(path)
        assert list(back.columns) == list(frame.columns)
        assert list(back["seed"]) == list(frame["seed"])
        np.testing.assert_array_equal(back["eps_f_final"], frame["eps_f_final"])
    else:
        back = pd.read_parquet(path)
        pd.testing.assert_frame_equal(back, frame, check_dtype=False)
    history = tmp_path / f"history.{fmt}"
    assert results.main([str(runs[0]), f"--{fmt}", str(history), "--history"]) == 0
    back = pd.read_csv(history) if fmt == "csv" else pd.read_parquet(history)
    assert len(back) == len(load_history(runs[0]))
    # An existing file is kept unless --overwrite.
    before = path.read_bytes()
    with pytest.raises(SystemExit) as exit_info:
        results.main([str(runs[0]), f"--{fmt}", str(path)])
    assert exit_info.value.code == 2 and path.read_bytes() == before
    assert results.main([str(runs[0]), f"--{fmt}", str(path), "--overwrite"]) == 0
    assert path.read_bytes() != before


def _corrupt(tmp_path, runs):
    folder = tmp_path / "corrupt"
    shutil.copytree(runs[0], folder)
    with (folder / "trials.jsonl").open("a") as log:
        log.write('{"seed": 7, "outc')  # a truncated last line
    return folder


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda tmp, runs: tmp / "absent", "does not exist"),
        (lambda tmp, runs: tmp, "is not a run folder"),
        (_corrupt, "truncated"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(runs, tmp_path, capsys, make, words):
    source = make(tmp_path, runs)
    out = tmp_path / "exports"
    out.mkdir()
    with pytest.raises(SystemExit) as exit_info:
        results.main([str(runs[0]), str(source), "--csv", str(out / "trials.csv")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert list(out.iterdir()) == []
    with pytest.raises(ResultsError):
        load(source)


def test_a_failed_write_leaves_no_partial_file(runs, tmp_path, capsys, monkeypatch):
    def full_disk(self, path, **kwargs):
        with open(path, "w") as file:
            file.write("seed,obj")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_csv", full_disk)
    with pytest.raises(SystemExit) as exit_info:
        results.main([str(runs[0]), "--csv", str(tmp_path / "trials.csv")])
    assert exit_info.value.code == 2
    assert "No space left" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_command_line_errors(capsys, runs, tmp_path):
    for argv in (
        [str(runs[0])],  # no target
        [str(runs[0]), "--csv", "a.csv", "--parquet", "b.parquet"],
        [str(runs[0]), "--csv", ""],
        [str(runs[0]), "--csv", str(tmp_path / "missing" / "a.csv")],
        [str(runs[0]), "--csv", str(tmp_path)],
    ):
        with pytest.raises(SystemExit) as exit_info:
            results.main(argv)
        assert exit_info.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "error" in err[0], (argv, err)


def test_a_run_without_trials_has_the_same_record_columns(runs, tmp_path):
    """A run killed before its first trial loads as an empty frame with every record column,
    so that it concatenates with the others."""
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "trials.jsonl").write_text("")
    frame, full = load(empty), load(runs[0])
    assert len(frame) == 0
    assert list(frame.columns) == [c for c in full.columns if not c.startswith("config_")]
    assert len(pd.concat([full, frame])) == len(full)
    assert list(load_history(empty).columns) == ["run", "seed", "tick"]
