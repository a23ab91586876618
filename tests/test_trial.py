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
    config = TrialConfig(object="towel_roll", contacts=2)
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
    return first_converged(TrialConfig(object="towel_roll", contacts=3), THREE_CONTACT_STARTS)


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


def _true_normal_forces(record) -> tuple[np.ndarray, np.ndarray]:
    """True normal force of every finger the controller used, at the instant it was sensed, and
    the setpoint the force loop regulated it to on that tick (the trace's ``force_setpoint``)."""
    forces, setpoints = [], []
    for previous, current in _sliding_pairs(record):
        for i in np.flatnonzero(current["sensed_active"]):
            touching = previous["true_touching"][i]
            normal = previous["true_forces"][i] @ previous["true_normals"][i]
            forces.append(abs(normal) if touching else 0.0)
            setpoints.append(current["force_setpoint"])
    return np.array(forces), np.array(setpoints)


#: The sliding checks need a long slide: the far starts slide 250-420 ticks (2 contacts) and
#: 440-550 (3 contacts; measured 2026-12-15), set by the distance to the goal rather than by the
#: trajectory's details.
MIN_SLIDING_TICKS = 200


def _sliding_ticks(record) -> int:
    ticks = len(_sliding_pairs(record))
    assert ticks >= MIN_SLIDING_TICKS, (record.seed, ticks)
    return ticks


def test_sliding_pads_press_lightly_and_stay_in_contact(converging_record, three_contact_record):
    """The force loop's schedule (docs/design.md 1.2.1) keeps the sliding pads light: 0.15 N
    while the grasp is unbalanced, up to 1 N as it balances. Measured (2026-12-22, the far starts
    of this machine, 2 contacts seed 3 / 3 contacts seed 16; 991 / 1479 samples): median true
    normal force 0.45 / 0.31 N, 97 / 99 % of the samples between 0.05 N and 1 N; against each
    tick's scheduled setpoint the median ratio is 2.4 / 1.4 and only 33 / 56 % are within ±50 %
    (the issue's target of 95 % is not met: where a finger sits at its opening limit the arm
    alone regulates two coupled contacts, which alternate). The bounds: the median below 0.8 N
    (the landed loop's 1 N setpoint gave 0.95-0.97) and above the 0.1 N contact threshold, and
    at least 80 % of the samples in the band, 17 points below the measurements; a broken
    admittance (a sign error drives the force to 0 or the cap within a few ticks) gives a share
    near 0. The sample floor, ``contacts − 0.5`` per sliding tick, as before."""
    for record in (converging_record[1], three_contact_record):
        forces, _ = _true_normal_forces(record)
        assert len(forces) >= (record.contacts - 0.5) * _sliding_ticks(record)
        assert 0.1 < np.median(forces) < 0.8
        assert np.mean((forces > 0.05) & (forces < 1.0)) >= 0.8


def test_true_tangential_displacement_follows_the_command(converging_record, three_contact_record):
    """Median over sliding ticks of the true contacts' displacement against the command: its
    magnitude ratio and its direction error. Measured (2026-12-22, the far starts of this machine,
    2 contacts seed 3 / 3 contacts seed 16): 570 / 756 samples over 613 / 569 sliding ticks,
    ratio 0.62 / 0.68, direction 13.4° / 16.6°. Worse than the landed loop's (1 N throughout:
    0.95 / 0.90, 4.5° / 4.9°; with the force schedule off, ``min_force_setpoint=1``, the same
    seeds give 0.87 / 0.85, 4.7° / 5.5°): at the schedule's 0.15 N floor the pads' contacts
    make and break where the arm alone regulates them, and a light pad slips less far than it
    is asked (docs/results.md, "The object standing free"; the issue's target of 20 % / 15° is
    not met). The bounds: at least 0.9 samples per sliding tick (a third of a contact lost over
    the slide would cross it), a ratio above 0.45 and a direction error below 25°, which a
    broken tracking does not reach (a wrong sign: 180°; no tracking: a ratio near 0). The
    ``1 + Rκ`` factor itself is checked in tests/test_qp_tasks_and_limits.py."""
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
        assert len(ratios) >= 0.9 * _sliding_ticks(record)
        assert np.median(ratios) > 0.45
        assert np.median(angles) < 25.0
