"""Regrasp (issue 21, item 2; graspsim/trial/regrasp.py): after a failed attempt the robot opens,
backs off and places again through its own control, and the record keeps every attempt; with
``regrasps = 0`` nothing of it runs and the record is the paper's single attempt."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import graspsim.trial.run as run_module
from graspsim.batch.experiment import Experiment, experiment_name
from graspsim.batch.figures import orientation_plot
from graspsim.batch.results import load, load_attempts
from graspsim.batch.summary import summarise
from graspsim.cli.config_flags import config_from_args
from graspsim.cli.flags import add_trial_arguments
from graspsim.cli.parser import OneLineParser
from graspsim.scene import Scene
from graspsim.trial import TrialConfig, TrialObserver, run_trial
from graspsim.trial.regrasp import MIN_APPROACH_CHANGE, face_of

#: The injected failure: every attempt times out after this many control ticks (far too few
#: to converge), so the first attempt fails for sure and the regrasp must run.
INJECTED_TIMEOUT = 40


class NoResetAfterControl(TrialObserver):
    """Fails the trial if the scene is reset (the robot or the object put somewhere) once
    control has started: a regrasp must move the robot through its control only."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.started = 0
        original = Scene.reset

        def reset(scene, *args, **kwargs):
            assert not self.started, "the scene was reset after control started (a teleport)"
            return original(scene, *args, **kwargs)

        monkeypatch.setattr(Scene, "reset", reset)

    def control_started(self, model, data) -> None:
        self.started += 1


#: Seeds tried in turn: a regrasp's planning, back-off or closing can fail on a given start
#: (about 14 of some 70 regrasps in the measured runs of docs/results.md, most after a blocked
#: or joint_limit three-contact attempt; 4 of 4 placed again after this test's two-contact
#: timeout on seeds 0-3), and on another CPU the first attempt's last bits differ, so the test
#: takes the first seed whose regrasp placed again. All five failing by chance, at the worst
#: measured rate of 1 in 5: 0.2⁵ ≈ 3e-4.
CANDIDATE_SEEDS = (0, 1, 2, 3, 4)


def test_regrasp_after_an_injected_failure_places_again_and_records_both(monkeypatch):
    config = TrialConfig(
        object="towel_roll",
        contacts=2,
        max_ticks=INJECTED_TIMEOUT,
        regrasps=1,
        validate=False,
    )
    watch = NoResetAfterControl(monkeypatch)
    for seed in CANDIDATE_SEEDS:
        watch.started = 0
        record = run_trial(config, seed, observers=[watch])
        if watch.started == 2:
            break
    attempts = record.attempts
    assert len(attempts) == 2, attempts
    first, second = attempts
    assert first["outcome"] == "timeout" and first["ticks"] == INJECTED_TIMEOUT
    # The second attempt placed again (a transit through the control, then a close that felt
    # the object and a synthesis phase of its own) from another approach.
    assert watch.started == 2
    assert second["transit_ticks"] > 0
    assert second["ticks"] > 0 and math.isfinite(second["orientation_initial"])
    turn = np.arccos(np.clip(np.dot(first["approach"], second["approach"]), -1.0, 1.0))
    assert turn >= MIN_APPROACH_CHANGE
    # The record's own fields are the last attempt's; the JSON keeps both attempts.
    assert record.outcome == second["outcome"] and record.ticks == second["ticks"]
    saved = json.loads(json.dumps(record.to_json(with_history=False)))
    assert [a["outcome"] for a in saved["attempts"]] == [first["outcome"], second["outcome"]]
    # The object did not move: it is held as in every default trial and nothing else moved it.
    assert record.object_motion["translation_m"] < 1e-3


def test_no_regrasps_runs_no_regrasp_and_keeps_the_record(monkeypatch):
    """``regrasps = 0`` (the default): a failed trial is not regrasped and its record has no
    ``attempts`` (the per-seed regression checks the defaults' records themselves)."""

    def refuse(*args, **kwargs):
        raise AssertionError("regrasp ran with regrasps = 0")

    monkeypatch.setattr(run_module, "regrasp", refuse)
    config = TrialConfig(object="towel_roll", contacts=2, max_ticks=INJECTED_TIMEOUT)
    assert TrialConfig().regrasps == 0
    record = run_trial(config, 0)
    assert record.outcome == "timeout" and record.attempts == []
    assert "attempts" not in record.to_json()


def test_regrasps_option_and_its_checks():
    parser = OneLineParser(prog="trial")
    add_trial_arguments(parser, "seed")
    config = config_from_args(parser, parser.parse_args(["--regrasps", "2"]))
    assert config.regrasps == 2
    assert experiment_name(config) == "towel_roll_2_regrasps2"
    assert experiment_name(TrialConfig()) == "towel_roll_2"
    with pytest.raises(SystemExit) as exit_info:
        parser.parse_args(["--regrasps", "-1"])
    assert exit_info.value.code == 2
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="regrasps"):
            TrialConfig(regrasps=bad)


def test_face_of_a_sensed_normal():
    axis = np.array([0.0, 0.0, 1.0])
    assert face_of(np.array([0.1, 0.0, 0.99]), axis) == "top"
    assert face_of(np.array([0.0, 0.2, -0.98]), axis) == "bottom"
    assert face_of(np.array([1.0, 0.0, 0.3]), axis) == "side"


def _record(seed: int, attempts: list[tuple[str, float]]) -> dict:
    entries = [
        {
            "outcome": outcome,
            "ticks": 100 * (k + 1),
            "orientation_initial": 1.0,
            "orientation_final": final,
            "reason": "",
            "approach": [1.0, 0.0, 0.0],
            "transit_ticks": 0 if k == 0 else 300,
            "avoided": "" if k == 0 else "top",
            "sensed_faces": "side,side,top" if outcome != "converged" else "",
        }
        for k, (outcome, final) in enumerate(attempts)
    ]
    last = entries[-1]
    return {
        "seed": seed,
        "object": "towel_roll",
        "contacts": 3,
        "law": "approx_null_space",
        "outcome": last["outcome"],
        "ticks": last["ticks"],
        "orientation_initial": last["orientation_initial"],
        "orientation_final": last["orientation_final"],
        "attempts": entries,
    }


def test_summary_results_and_figure_show_first_attempt_and_final(tmp_path):
    config = TrialConfig(object="towel_roll", contacts=3, regrasps=2)
    records = [
        _record(0, [("converged", 0.1)]),
        _record(1, [("blocked", 1.5), ("converged", 0.05)]),
        _record(2, [("blocked", 1.5), ("timeout", 1.2), ("converged", 0.2)]),
        _record(3, [("joint_limit", 1.4), ("blocked", 1.5), ("blocked", 1.5)]),
    ]
    summary = summarise(Experiment("towel_roll_3_regrasps2", config, 4), records)
    regrasp = summary["regrasp"]
    assert regrasp["first_attempt"]["converged"] == 1 and regrasp["first_attempt"]["rate"] == 0.25
    assert regrasp["within"]["converged"] == 3 and regrasp["within"]["near_target"] == 3
    assert regrasp["attempts"] == {"1": 1, "2": 1, "3": 2} and regrasp["regrasped"] == 3
    assert sum(regrasp["orientation"]["first_final_converged"]) == 1
    assert summary["convergence"]["converged"] == 3
    assert "regrasp" not in summarise(Experiment("x", TrialConfig(contacts=3), 4), records)
    figure = orientation_plot(summary)
    assert [axis.get_title().split(":")[0] for axis in figure.axes] == [
        "(a) before",
        "(b) first attempt",
        "(c) within 2 regrasps",
    ]
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    trials = load(tmp_path)
    assert trials["attempts_count"].tolist() == [1, 2, 3, 3]
    firsts = ["converged", "blocked", "blocked", "joint_limit"]
    assert trials["first_attempt_outcome"].tolist() == firsts
    attempts = load_attempts(tmp_path)
    assert len(attempts) == 9 and attempts["attempt"].max() == 3
    assert attempts.groupby("seed")["outcome"].last().tolist() == trials["outcome"].tolist()
