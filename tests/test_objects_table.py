"""The objects command's table (experiments/objects.py, issue 30 item 4: converged means held):
the converged-and-held headline, the converged count, the trials the table stopped and the pad
friction the end of the grasp assumed, by hand-computed expectations on fake records (no trial
runs; the one command-line test feeds its batch from a fake executor)."""

from __future__ import annotations

import json

import pytest

from controllers.friction_end import PAD_FRICTION
from experiments import objects
from experiments.objects import (
    HEADER,
    ObjectRow,
    assumed_pad_friction,
    blocked_by_table,
    converged_and_held,
    format_table,
    object_row,
    planned_records,
    table_pairs,
)
from graspsim.batch.experiment import Experiment
from graspsim.batch.records import failure_record
from graspsim.trial import TrialConfig

HELD = {"held": True, "slip_m": 0.001, "slip_rad": 0.01}
DROPPED = {"held": False, "slip_m": 0.05, "slip_rad": 0.4}


def record(seed: int, outcome: str, reason: str = "", lift: dict | None = None) -> dict:
    return {"seed": seed, "outcome": outcome, "reason": reason, "lift": lift, "ticks": 100}


# -- which stops are the table's --------------------------------------------------------------


def test_table_pairs_are_the_pairs_whose_world_geom_is_the_tables_top_or_a_leg():
    reason = "f1_dist_link/cup_piece_0, f3_tip_pad/table_top, wam_link5/table_leg_pm"
    assert table_pairs(reason) == ["f3_tip_pad/table_top", "wam_link5/table_leg_pm"]
    assert table_pairs("f1_knuckle/mug_piece_3, f2_med_link/mug_piece_7") == []
    # The support plane's rows are not the table's (held plane rows do not count to blocked),
    # nor an object whose file happens to be called table_top.stl, nor a bare geom name.
    assert table_pairs("f3_tip_pad/support_plane") == []
    assert table_pairs("f1_dist_link/table_top_piece_0") == []
    assert table_pairs("table_top") == []
    assert table_pairs("") == []


@pytest.mark.parametrize(
    ("outcome", "reason", "expected"),
    [
        ("blocked", "f3_tip_pad/table_top", True),
        ("blocked", "f1_knuckle/egg_piece_0, f1_tip_pad/table_top", True),
        ("blocked", "f2_dist_link/table_leg_mm", True),
        ("blocked", "f1_knuckle/mug_piece_3", False),  # blocked by the object alone
        ("blocked", "f3_tip_pad/support_plane, f1_knuckle/mug_piece_3", False),
        ("blocked", "", False),
        ("table_collision", "f1_tip_pad", True),  # the collision stop names robot geoms only
        ("palm_collision", "f1_med_link", False),
        ("timeout", "f3_tip_pad/table_top", False),  # only blocked reasons name pairs
        ("converged", "", False),
    ],
)
def test_blocked_by_table(outcome, reason, expected):
    assert blocked_by_table(record(0, outcome, reason)) is expected


def test_blocked_by_table_takes_a_record_without_a_reason():
    assert blocked_by_table({"seed": 0, "outcome": "blocked"}) is False
    assert blocked_by_table({"seed": 0, "outcome": "blocked", "reason": None}) is False


def test_converged_and_held_needs_the_lift_to_hold():
    assert converged_and_held(record(0, "converged", lift=HELD)) is True
    assert converged_and_held(record(0, "converged", lift=DROPPED)) is False
    assert converged_and_held(record(0, "converged", lift=None)) is False  # no lift test
    assert converged_and_held(record(0, "converged", lift={"held": False, "reason": "x"})) is False
    assert converged_and_held(record(0, "blocked", lift=HELD)) is False


# -- the assumed pad friction -----------------------------------------------------------------


def test_the_pad_friction_of_friction_end_is_its_default_unless_the_trial_sets_it():
    assert PAD_FRICTION == 0.3
    assert assumed_pad_friction("friction_end", {}) == 0.3
    assert assumed_pad_friction("friction_end", {"pad_friction": 0.2}) == 0.2
    assert assumed_pad_friction("friction_end", {"escape": False}) == 0.3


@pytest.mark.parametrize("law", ["approx_null_space", "force", "moment", "switching"])
def test_a_law_without_a_pad_friction_has_none(law):
    assert assumed_pad_friction(law, {}) is None


def test_a_wrapped_law_of_ones_own_the_trials_params_over_the_specs_over_the_default(tmp_path):
    path = tmp_path / "wrapped_law.py"
    path.write_text(
        "import dataclasses\n"
        "from types import MappingProxyType\n"
        "from controllers.friction_end import friction_law\n"
        "from controllers.switching_law import SPEC\n"
        "WRAPPED = friction_law(SPEC, name='wrapped_switching', pad_friction=0.25)\n"
        "TUNED = dataclasses.replace(\n"
        "    WRAPPED, name='tuned', closed_loop_params=MappingProxyType({'pad_friction': 0.4})\n"
        ")\n"
    )
    assert assumed_pad_friction(f"{path}:WRAPPED", {}) == 0.25  # the wrapper's default
    assert assumed_pad_friction(f"{path}:TUNED", {}) == 0.4  # closed_loop_params over it
    assert assumed_pad_friction(f"{path}:TUNED", {"pad_friction": 0.1}) == 0.1  # the trial's


# -- a row and the table ----------------------------------------------------------------------

#: Eight trials: 4 converged (2 held, 1 dropped in the lift, 1 without a lift test), 2 blocked
#: (one by the table top, one by the cup), 1 table_collision, 1 contact_lost.
RECORDS = [
    record(0, "converged", lift=HELD),
    record(1, "converged", lift=HELD),
    record(2, "converged", lift=DROPPED),
    record(3, "converged", lift=None),
    record(4, "blocked", "f1_knuckle/cup_piece_0, f3_tip_pad/table_top"),
    record(5, "blocked", "f1_knuckle/cup_piece_0"),
    record(6, "table_collision", "f1_tip_pad"),
    record(7, "contact_lost", "f2_tip_pad lost"),
]


def test_object_row_counts_by_hand():
    config = TrialConfig(object="cup", law="friction_end", law_params={"pad_friction": 0.2})
    row = object_row("cup", config, RECORDS)
    assert row == ObjectRow(
        name="cup",
        trials=8,
        converged=4,
        held=2,
        by_table=2,  # seed 4 (blocked on the table top) and seed 6 (table_collision)
        pad_friction=0.2,
        others={"table_collision": 1, "contact_lost": 1, "blocked": 2},
    )
    # The other outcomes in the summary's reporting order, an unknown outcome last.
    assert list(row.others) == ["table_collision", "contact_lost", "blocked"]
    odd = object_row("cup", TrialConfig(object="cup"), [*RECORDS, record(8, "zzz_odd")])
    assert list(odd.others) == ["table_collision", "contact_lost", "blocked", "zzz_odd"]
    assert odd.pad_friction is None
    assert odd.trials == 9


def test_object_row_of_no_records():
    row = object_row("egg", TrialConfig(object="egg"), [])
    assert (row.trials, row.converged, row.held, row.by_table, row.others) == (0, 0, 0, 0, {})


def test_planned_records_keep_the_last_record_of_each_planned_seed_in_seed_order():
    experiment = Experiment("cup", TrialConfig(object="cup"), 3, 1)  # seeds 100000..100002
    crash = record(100_001, "unstable", "the trial's worker process died (crash)")
    rerun = record(100_001, "converged", lift=HELD)
    other_base = record(2, "converged", lift=HELD)
    logged = [record(100_002, "timeout"), crash, other_base, record(100_000, "blocked"), rerun]
    kept = planned_records(experiment, logged)
    assert [(r["seed"], r["outcome"]) for r in kept] == [
        (100_000, "blocked"),
        (100_001, "converged"),
        (100_002, "timeout"),
    ]


def test_format_table_by_hand():
    rows = [
        ObjectRow("cup", 24, 24, 23, 0, 0.3, {"contact_lost": 1}),
        ObjectRow("egg", 24, 18, 17, 4, None, {"blocked": 4, "timeout": 1, "unstable": 1}),
        ObjectRow("mug", 0, 0, 0, 0, 0.25, {}),
    ]
    assert format_table(rows).splitlines() == [
        "object           trials  converged and held     converged  blocked by table"
        "  pad_friction  other outcomes",
        "cup                  24          23 ( 96 %)    24 (100 %)                 0"
        "           0.3  contact_lost 1",
        "egg                  24          17 ( 71 %)    18 ( 75 %)                 4"
        "             -  blocked 4, timeout 1, unstable 1",
        "mug                   0           0 (  - %)     0 (  - %)                 0"
        "          0.25  -",
    ]
    assert format_table([]) == HEADER


def test_the_table_columns_line_up_with_the_header():
    row = ObjectRow("rounded_box", 24, 22, 20, 1, 0.3, {"joint_limit": 2})
    header, line = format_table([row]).splitlines()
    # Each numeric column ends where its header ends (titles found left to right).
    end = 0
    for title, value in [
        ("trials", "24"),
        ("converged and held", "20 ( 83 %)"),
        ("converged", "22 ( 92 %)"),
        ("blocked by table", "1"),
        ("pad_friction", "0.3"),
    ]:
        end = header.index(title, end) + len(title)
        assert line[end - len(value) : end] == value, title
    assert line.endswith("  joint_limit 2")


# -- the command ------------------------------------------------------------------------------


def test_the_command_prints_the_table_of_its_batches(tmp_path, monkeypatch, capsys):
    """main() with the trials of a fake executor: the table's row is the records', its held
    count the summary's lift.held, its pad friction the command's --set law_params."""
    plan = {
        0: ("converged", "", HELD),
        1: ("converged", "", DROPPED),
        2: ("blocked", "f3_tip_pad/table_top", None),
        3: ("tipped", "object tilted 25°, moved 3 mm", None),
    }

    def fake_runner(config, seeds, workers, on_record, trace_dir=None, snapshot_dir=None):
        for seed in seeds:
            outcome, reason, lift = plan[seed]
            fake = failure_record(config, seed, reason)
            fake.update(outcome=outcome, lift=lift, ticks=200)
            on_record(fake)

    monkeypatch.setattr(objects, "executor_from_args", lambda parser, args: fake_runner)
    argv = ["--object", "cup", "--trials", "4", "--law", "friction_end", "--quiet"]
    argv += ["--set", 'law_params={"pad_friction": 0.2}', "--out", str(tmp_path)]
    assert objects.main(argv) == 0
    table = capsys.readouterr().out.splitlines()[-2:]
    assert table == [
        HEADER,
        "cup                   4           1 ( 25 %)     2 ( 50 %)                 1"
        "           0.2  blocked 1, tipped 1",
    ]
    # A non-default law's run has its own folder, beside the default law's ``cup``.
    assert [path.name for path in tmp_path.iterdir()] == ["cup_friction_end"]
    summary = json.loads((tmp_path / "cup_friction_end" / "summary.json").read_text())
    assert summary["lift"]["held"] == 1
    assert summary["outcomes"]["converged"] == 2
