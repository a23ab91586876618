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
from graspsim.trial import TrialConfig, TrialRecord, run_trial

#: Towel-roll 2-contact starts at least 0.5 rad away from orthogonal (orientations 0.74, 0.92,
#: 1.01, 1.04 rad: a long slide), in the order tried. Which of them converges differs from
#: machine to machine (a last-bit difference becomes another trajectory within a few hundred
#: ticks), so the closed-loop tests use the first that converges, not one seed. Per start,
#: P(converged) ≈ 0.9 (full-size main job: 105 of 116 with seed bases 0 and 7; far starts:
#: 7 of 8 among seeds 0-19, 2026-12-15), so all four fail with probability ≈ 0.1⁴ = 1e-4 under
#: numerical noise alone, while a loop that cannot converge fails at once. The first is the one
#: this machine converges (432 ticks): the suite's time is unchanged.
FAR_STARTS = (3, 8, 12, 14)
#: 3 contacts: starts above 0.5 rad from the top grasp (orientations 0.62-1.09 rad).
#: P(converged) ≈ 0.59 per start (full size: 47 of 80; seeds 0-19: 12 of 20), so all six fail
#: with probability 0.41⁶ ≈ 5e-3.
THREE_CONTACT_STARTS = (16, 8, 3, 10, 5, 17)


def first_converged(config: TrialConfig, seeds) -> TrialRecord:
    """The record of the first of ``seeds`` whose trial converges; fails, naming every
    outcome, if none does."""
    outcomes = []
    for seed in seeds:
        record = run_trial(config, seed)
        if record.outcome == "converged":
            return record
        outcomes.append(f"seed {seed}: {record.outcome} after {record.ticks} ticks")
    pytest.fail("no start converged: " + "; ".join(outcomes))


@pytest.fixture(scope="module")
def converging_record():
    # Held, the paper's force loop: the contact-keeping figures below are the held object's
    # (standing free, the default, they are far lower: docs/results.md, "Contact quality
    # standing free").
    config = TrialConfig(object="towel_roll", contacts=2, hold_object=True)
    return config, first_converged(config, FAR_STARTS)


def test_same_seed_same_record(converging_record):
    """Same machine, same process: the same seed gives the same record, bit for bit."""
    config, first = converging_record
    second = run_trial(config, first.seed)
    a, b = first.to_json(), second.to_json()
    a.pop("wall_s"), b.pop("wall_s")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_towel_roll_two_contacts_converges_orthogonal_to_axis(converging_record):
    """A far start converges (one of FAR_STARTS: see there) and, as every converged two-contact
    grasp of the roll (105 of 105 at full size), orthogonal to the axis: antipodal contacts on
    the side face lie on a line through the axis and orthogonal to it."""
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
    assert trial_main(["--seed", str(FAR_STARTS[0]), "--max-ticks", "50", "--out", str(out)]) == 0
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


SETTLE_TICKS = 50  # the first contact transient, excluded from the sliding checks


@pytest.fixture(scope="module")
def three_contact_record():
    config = TrialConfig(object="towel_roll", contacts=3, hold_object=True)  # as above
    return first_converged(config, THREE_CONTACT_STARTS)


def test_towel_roll_three_contacts_converges_to_a_top_grasp(three_contact_record):
    """A start above 0.5 rad converges (one of THREE_CONTACT_STARTS: see there) to the top
    grasp, as every converged three-contact grasp of the roll (47 of 47 within 0.3 rad of 0 at
    full size)."""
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


#: The sliding checks need a long slide: the far starts slide 250-420 ticks (2 contacts) and
#: 440-550 (3 contacts; measured 2026-12-15), set by the distance to the goal rather than by the
#: trajectory's details.
MIN_SLIDING_TICKS = 200


def _sliding_ticks(record) -> int:
    ticks = len(_sliding_pairs(record))
    assert ticks >= MIN_SLIDING_TICKS, (record.seed, ticks)
    return ticks


def test_normal_force_stays_near_setpoint_while_sliding(converging_record, three_contact_record):
    """Setpoint 1 N. Measured (2026-12-15) on the far starts (2 contacts seeds 3, 8, 12, 14 /
    3 contacts seeds 16, 8, 3, 10): 1.9-2.6 / 2.7-2.8 samples per sliding tick, median
    0.95-0.97 / 0.93-0.98 N, 92-99.6 % / 86-94 % within ±50 %. The 0.8 floor sits 6 points or
    more below every measurement (more than 70 samples) and far above what a broken admittance
    gives (a sign error drives the force to 0 or the cap within a few ticks: a share near 0);
    the sample floor, ``contacts − 0.5`` per sliding tick, sits 0.4 / 0.2 below the measured
    rates (a finger lost for a quarter of the slide would cross it). Per sliding tick rather
    than a count: which far start converges first, and how long it slides, differs between
    machines. The issue's target of 98 % is not met."""
    for record in (converging_record[1], three_contact_record):
        forces = _true_normal_forces(record)
        assert len(forces) >= (record.contacts - 0.5) * _sliding_ticks(record)
        assert np.median(forces) == pytest.approx(1.0, abs=0.15)
        assert np.mean(np.abs(forces - 1.0) <= 0.5) >= 0.8


def test_true_tangential_displacement_follows_the_command(converging_record, three_contact_record):
    """Median over sliding ticks: magnitude within 20 %, direction within 15°. Measured
    (2026-12-15, the far starts of the test above): 1.5-2.1 / 1.5-1.8 samples per sliding tick,
    ratio 0.94-0.98 / 0.83-0.92, direction 1.9-4.5° / 3.5-10.1° (2 / 3 contacts), collision
    rows active or not (seeds 3 and 16, the ones this machine uses: 0.95 / 0.90 and 4.5° /
    4.9°). The bounds sit 2.8 points and 4.9° or more beyond the measurements and well inside what
    a broken tracking gives (a wrong sign: direction 180°; the 1 + Rκ pad correction is worth
    24 % on the roll, R = 12 mm, κ = 1/50 mm, so without it the ratios would fall to about
    0.77 / 0.73; tests/test_qp_tasks_and_limits.py checks the factor itself)."""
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
        assert len(ratios) >= _sliding_ticks(record)
        assert np.median(ratios) == pytest.approx(1.0, abs=0.2)
        assert np.median(angles) < 15.0
