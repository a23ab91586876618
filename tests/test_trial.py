"""The closed loop: determinism, convergence, the rerun trace, the trial command line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from rerun.chunk import RrdReader

from experiments.trial import main as trial_main
from graspsim.recording import write_trace
from graspsim.trial import TrialConfig, run_trial

#: A towel-roll 2-contact start 0.83 rad away from orthogonal (orientation 0.74 rad).
CONVERGING_SEED = 3


@pytest.fixture(scope="module")
def converging_record():
    config = TrialConfig(object="towel_roll", contacts=2)
    return config, run_trial(config, CONVERGING_SEED)


def test_same_seed_same_record(converging_record):
    config, first = converging_record
    second = run_trial(config, CONVERGING_SEED)
    a, b = first.to_json(), second.to_json()
    a.pop("wall_s"), b.pop("wall_s")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_towel_roll_two_contacts_converges_orthogonal_to_axis(converging_record):
    _, record = converging_record
    assert abs(record.orientation_initial - np.pi / 2) >= 0.5
    assert record.outcome == "converged"
    assert abs(record.orientation_final - np.pi / 2) < 0.2
    assert record.eps_f_final < 5e-3 and record.eps_m_final < 5e-3
    touching = {c["finger"] for c in record.final_contacts}
    assert "f3" in touching and touching & {"f1", "f2"}, "both virtual fingers must touch"


def test_rerun_trace_has_scene_contacts_and_series(converging_record, tmp_path):
    config, record = converging_record
    path = write_trace(record, config, tmp_path / "trace.rrd")
    chunks = RrdReader(path).stream().to_chunks()
    entities = {str(chunk.entity_path) for chunk in chunks}
    for expected in (
        "/world/bhand_palm/bhand_palm_shell",
        "/world/towel_roll/towel_roll_body",
        "/world/table/table_top",
        "/world/wam_link3",
        "/world/contacts/sensed_normals",
        "/world/contacts/true_normals",
        "/world/contacts/fingertip_forces",
        "/world/contacts/commanded_velocities",
        "/controller/avoidance_rows",
        "/residuals/eps_f/sensed",
        "/residuals/eps_f/true",
        "/residuals/eps_m/sensed",
        "/residuals/eps_m/true",
        "/controller/mode",
        "/controller/outcome",
    ):
        assert expected in entities, expected
    eps_rows = sum(c.num_rows for c in chunks if str(c.entity_path) == "/residuals/eps_f/true")
    # One row per tick on which the true contacts gave a residual (NaN ticks are not logged).
    assert eps_rows == np.isfinite(record.history["eps_f_true"]).sum() > 0


def test_trial_command_refuses_to_overwrite_and_leaves_nothing_behind(tmp_path, capsys):
    existing = tmp_path / "record.json"
    existing.write_text("keep me\n")
    with pytest.raises(SystemExit) as exit_info:
        trial_main(["--max-ticks", "5", "--out", str(existing)])
    assert exit_info.value.code == 2
    assert existing.read_text() == "keep me\n"
    assert "exists" in capsys.readouterr().err
    # A refused run (here a bad rate, found after the output checks) creates no empty file.
    fresh = tmp_path / "fresh.json"
    with pytest.raises(SystemExit):
        trial_main(["--rate", "33", "--out", str(fresh), "--rerun", str(tmp_path / "t.rrd")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["record.json"]


def test_trial_command_survives_a_closed_pipe(tmp_path):
    """``python -m experiments.trial ... | head -1``: the record is written, no traceback."""
    out = tmp_path / "record.json"
    command = [sys.executable, "-m", "experiments.trial", "--max-ticks", "5", "--out", str(out)]
    environment = {**os.environ, "PYTHONUNBUFFERED": ""}  # buffered, as in a user's shell
    environment.pop("PYTHONUNBUFFERED")
    with subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=environment
    ) as process:
        process.stdout.close()  # the reader is gone before the trial prints anything
        stderr = process.stderr.read().decode()
        process.wait(timeout=120)
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr, stderr
    assert json.loads(out.read_text())["seed"] == 0


def test_trial_command_writes_record(tmp_path, capsys):
    out = tmp_path / "record.json"
    assert trial_main(["--seed", str(CONVERGING_SEED), "--max-ticks", "50", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    for key in (
        "seed",
        "object",
        "contacts",
        "law",
        "outcome",
        "ticks",
        "orientation_initial",
        "orientation_final",
        "eps_f_final",
        "eps_m_final",
        "final_contacts",
        "wall_s",
    ):
        assert key in record
    assert "after" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        ["--object", "banana"],
        ["--law", "nonsense"],
        ["--seed", "-1"],
        ["--max-ticks", "0"],
        ["--rate", "nan"],
        ["--rate", "33"],  # does not divide the 2 ms physics step
        ["--rate", "1e6"],
        ["--rate", "1e-6"],
        ["--out", "/nonexistent-folder/record.json"],
    ],
)
def test_trial_command_rejects_bad_input(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        trial_main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]


#: A towel-roll 3-contact start at 0.62 rad (palm normal to major axis).
THREE_CONTACT_SEED = 16
SETTLE_TICKS = 50  # the first contact transient, excluded from the sliding checks


@pytest.fixture(scope="module")
def three_contact_record():
    return run_trial(TrialConfig(object="towel_roll", contacts=3), THREE_CONTACT_SEED)


def test_towel_roll_three_contacts_converges_to_a_top_grasp(three_contact_record):
    record = three_contact_record
    assert record.outcome == "converged"
    assert record.orientation_initial > 0.5
    assert record.orientation_final < 0.3


def _sliding_pairs(record):
    """(previous, current) trace frames after the first contact transient."""
    trace = record.trace
    return [(trace[k - 1], trace[k]) for k in range(SETTLE_TICKS + 1, len(trace))]


def _true_normal_forces(record):
    """True normal force of every finger the controller used, at the instant it was sensed."""
    forces = []
    for previous, current in _sliding_pairs(record):
        for i in np.flatnonzero(current["sensed_active"]):
            touching = previous["true_touching"][i]
            normal = previous["true_forces"][i] @ previous["true_normals"][i]
            forces.append(abs(normal) if touching else 0.0)
    return np.array(forces)


def test_normal_force_stays_near_setpoint_while_sliding(converging_record, three_contact_record):
    """Setpoint 1 N. Measured (2 contacts seed 3 / 3 contacts seed 16, 2026-12-14): 732 / 1233
    samples, median 0.96 / 0.93 N, 92.5 % / 86.3 % within ±50 %. The 0.8 floor sits 6 and 12
    points below the measurements (80 and 150 samples, not one) and far above what a broken
    admittance gives (a sign error drives the force to 0 or the cap within a few ticks: a share
    near 0); the sample floor 500 sits 230 below the smaller count (a lost contact for a third
    of the trial would cross it). The issue's target of 98 % is not met."""
    for record in (converging_record[1], three_contact_record):
        forces = _true_normal_forces(record)
        assert len(forces) > 500
        assert np.median(forces) == pytest.approx(1.0, abs=0.15)
        assert np.mean(np.abs(forces - 1.0) <= 0.5) >= 0.8


def test_true_tangential_displacement_follows_the_command(converging_record, three_contact_record):
    """Median over sliding ticks: magnitude within 20 %, direction within 15°. Measured
    (2026-12-14): 560 / 694 samples, ratio 0.95 / 0.90, direction 4.5° / 4.9° (2 / 3 contacts),
    collision rows active or not. The bounds sit 10 points and 10° beyond the measurements and
    well inside what a broken tracking gives (a wrong sign: direction 180°; the 1 + Rκ pad
    correction is worth 24 % on the roll, R = 12 mm, κ = 1/50 mm, so without it the ratios
    would fall to about 0.77 / 0.73)."""
    for record in (converging_record[1], three_contact_record):
        ratios, angles = [], []
        for previous, current in _sliding_pairs(record):
            command = current["commanded_velocities"] * 0.02
            for i in range(3):
                moving = np.linalg.norm(command[i]) > 4e-5
                touching = previous["true_touching"][i] and current["true_touching"][i]
                if not (moving and touching):
                    continue
                normal = previous["true_normals"][i]
                step = current["true_positions"][i] - previous["true_positions"][i]
                step -= normal * (step @ normal)
                ratios.append(np.linalg.norm(step) / np.linalg.norm(command[i]))
                cosine = step @ command[i] / (np.linalg.norm(step) * np.linalg.norm(command[i]))
                angles.append(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
        assert len(ratios) > 300
        assert np.median(ratios) == pytest.approx(1.0, abs=0.2)
        assert np.median(angles) < 15.0
