"""The two scripts nothing else runs: the load-cell demo and the law comparison, through their
public entry points with tiny inputs (a fraction of a second each); and the worked example of a
law of one's own (docs/usage.md), from a file outside the checkout, in ``experiments.compare``
on the process pool (its records checked) and in ``experiments.compare_laws``."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from controllers.simulate import Trajectory
from experiments import compare, compare_laws, demo
from graspsim.batch.records import RECORDS, read_records
from graspsim.trial import OUTCOMES


def test_demo_closes_the_hand_and_writes_its_trace(tmp_path, capsys):
    trace = tmp_path / "demo.rrd"
    assert demo.main(["--seconds", "0.4", "--rerun", str(trace)]) == 0
    out = capsys.readouterr().out
    assert trace.exists() and not list(tmp_path.glob(".*tmp*")), "renamed when complete"
    entities = {str(chunk.entity_path) for chunk in RrdReader(trace).stream().to_chunks()}
    assert {"/world/fingertip_forces", "/world/object", "/forces/f1", "/forces/f3"} <= entities
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line[:2] in "f1f2f3"}
    assert set(rows) >= {"f1", "f2", "f3"}
    # Each row is Fx Fy Fz |F| (N); |F| is the norm of the three components printed (to the
    # 3 decimals printed: 2e-3 covers the rounding of four numbers).
    for values in (rows[f] for f in ("f1", "f2", "f3")):
        fx, fy, fz, norm = (float(v) for v in values[:4])
        assert norm == pytest.approx(np.linalg.norm([fx, fy, fz]), abs=2e-3)
    assert "0.4 s simulated" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seconds", "61"], "at most 60"),
        (["--seconds", "-1"], "seconds"),
        (["--object", "banana"], "object"),
    ],
)
def test_demo_rejects_bad_input(tmp_path, argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        demo.main([*argv, "--rerun", str(tmp_path / "t.rrd")])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "t.rrd").exists()


def test_demo_refuses_to_overwrite_another_trace(tmp_path, capsys):
    existing = tmp_path / "mine.rrd"
    existing.write_text("keep me")
    with pytest.raises(SystemExit) as exit_info:
        demo.main(["--seconds", "0.1", "--rerun", str(existing)])
    assert exit_info.value.code == 2
    assert existing.read_text() == "keep me"
    with pytest.raises(SystemExit):
        demo.main(["--seconds", "0.1", "--rerun", str(tmp_path)])  # a folder
    assert "folder" in capsys.readouterr().err


ROW = re.compile(
    r"^\| (?P<surface>.+) \(dt=(?P<dt>[\d.]+)\) \| (?P<k>\d) \| (?P<law>.+?) \| "
    r"(?P<success>\d+) % \| (?P<median>[\d–]+) \| (?P<p90>[\d–]+) \| (?P<cmed>[\d–]+) "
    r"\(n=(?P<n>\d+)\) \| (?P<stalled>\d+)/(?P<slow>\d+)/(?P<cycling>\d+) \|$"
)


def test_compare_laws_prints_one_row_per_surface_and_law(capsys):
    starts = 4
    compare_laws.main(["--starts", str(starts), "--steps", "300", "--k", "2", "--seed", "1"])
    out = capsys.readouterr().out
    rows = [ROW.match(line) for line in out.splitlines() if line.startswith("| ") and "dt=" in line]
    assert all(rows) and len(rows) == len(compare_laws.SURFACES) * len(compare_laws.LAW_VARIANTS)
    for row in rows:
        success = int(row["success"])
        failed = int(row["stalled"]) + int(row["slow"]) + int(row["cycling"])
        # every failed start is classified exactly once
        assert failed == round(starts * (1 - success / 100))
        assert int(row["k"]) == 2
    by_cell = {(r["surface"], r["law"]): int(r["success"]) for r in rows}
    # The capsule with 2 contacts converges in about 10-15 steps for every main law (README
    # table): with a 300-step budget every start must succeed.
    for law in compare_laws.MAIN:
        assert by_cell[("capsule ρ=0.5 h=0.5", law)] == 100, law
    assert f"{starts} starts per row, seed 1, budget 300 steps" in out


def _trajectory(eps: np.ndarray, speed: np.ndarray) -> Trajectory:
    t, b = eps.shape
    return Trajectory(
        positions=np.zeros((t, b, 2, 3)),
        normals=np.zeros((t, b, 2, 3)),
        eps_f=eps,
        eps_m=eps,
        speed=speed,
        converged_step=np.full(b, -1),
        dt=0.1,
        tol=1e-6,
        length_scale=1.0,
    )


def test_failure_modes_classify_stalled_slow_and_cycling():
    """Four failed starts over 300 steps, window 200: one that stops moving, one whose residual
    still falls steadily (halved over the window and at its minimum), one that oscillates at a
    constant level, and one whose residual fell but bounced back (cycling, not slow)."""
    steps = np.arange(301)
    stalled = np.full(301, 0.1)
    slow = 0.1 * np.exp(-steps / 100.0)  # falls by e² ≈ 7.4 over the window
    cycling = 0.1 + 0.05 * np.sin(steps / 5.0)
    bounced = np.where(steps < 250, 0.1 * np.exp(-steps / 50.0), 0.05)
    eps = np.stack([stalled, slow, cycling, bounced], axis=1)
    speed = np.ones((300, 4))
    speed[:, 0] = np.where(np.arange(300) < 50, 1.0, 0.0)
    modes = compare_laws.failure_modes(_trajectory(eps, speed))
    assert modes == {"stalled": 1, "slow": 1, "cycling": 2}
    # a converged start is not a failure
    done = _trajectory(eps, speed)
    done.converged_step[:] = 0
    assert compare_laws.failure_modes(done) == {"stalled": 0, "slow": 0, "cycling": 0}


# -- the worked example of docs/usage.md, "Your own control law" ------------------------------

USAGE = Path(__file__).resolve().parents[1] / "docs" / "usage.md"


def _worked_example(folder: Path) -> Path:
    """The example law of docs/usage.md (its first ``python`` block after "A worked example"),
    written to its own file outside the checkout."""
    text = USAGE.read_text()
    start = text.index("**A worked example.**")
    block = text.index("```python\n", start) + len("```python\n")
    source = text[block : text.index("```", block)]
    assert len(source.strip().splitlines()) <= 20  # "a 20-line law"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "blended.py"
    path.write_text(source)
    return path


def test_the_worked_example_runs_in_compare_on_the_process_pool(tmp_path, capsys):
    law = f"{_worked_example(tmp_path / 'laws_elsewhere')}:SPEC"
    out = tmp_path / "compare"
    argv = ["--laws", f"switching,{law}", "--experiments", "towel_roll_2", "--trials", "2"]
    argv += ["--max-ticks", "50", "--workers", "2", "--quiet", "--out", str(out)]
    assert compare.main(argv) == 0
    table = capsys.readouterr().out
    assert "| towel_roll_2 | switching (eq. 18) |" in table
    assert "| towel_roll_2 | blended (eq. 18, moment term faded in) |" in table
    batch = out / "towel_roll_2" / "blended"
    records = read_records(batch / RECORDS)
    assert sorted(r["seed"] for r in records) == [0, 1]
    for record in records:
        assert record["law"] == law and record["object"] == "towel_roll"
        assert record["outcome"] in OUTCOMES and record["outcome"] not in ("error", "unstable")
        assert 0 < record["ticks"] <= 50, record["ticks"]
        assert len(record["history"]["eps_f_sensed"]) == record["ticks"]
    assert json.loads((batch / "run.json").read_text())["config"]["law"] == law
    assert (batch / "orientation.png").exists() and (batch / "residuals.png").exists()
    rows = json.loads((out / "compare.json").read_text())
    assert [(r["law"], r["trials"]) for r in rows] == [("switching", 2), ("blended", 2)]
    # The same command resumes (the file's absolute path is the law's reference).
    assert compare.main([*argv, "--resume"]) == 0
    assert read_records(batch / RECORDS) == records


def test_the_worked_example_adds_its_rows_to_compare_laws(tmp_path, capsys):
    law = f"{_worked_example(tmp_path)}:SPEC"
    compare_laws.main(["--starts", "3", "--steps", "300", "--k", "2", "--law", law])
    out = capsys.readouterr().out
    rows = [ROW.match(line) for line in out.splitlines() if line.startswith("| ") and "dt=" in line]
    assert all(rows) and len(rows) == len(compare_laws.SURFACES) * (
        len(compare_laws.LAW_VARIANTS) + 1
    )
    mine = {r["surface"]: int(r["success"]) for r in rows if r["law"].startswith("blended")}
    assert mine["capsule ρ=0.5 h=0.5"] == 100 and len(mine) == len(compare_laws.SURFACES)


def test_a_bad_law_in_the_comparisons_is_one_error_line(tmp_path, capsys):
    path = tmp_path / "flat.py"
    path.write_text("def flat(contacts):\n    return contacts.normals\n")
    out = tmp_path / "out"
    for main, argv in (
        (compare.main, ["--laws", f"force,{path}:flat", "--out", str(out)]),
        (compare_laws.main, ["--law", f"{path}:flat"]),
        (compare.main, ["--laws", f"{path}:missing", "--out", str(out)]),
    ):
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        assert "not tangent" in err[0] or "has no 'missing'" in err[0]
    assert not out.exists()
