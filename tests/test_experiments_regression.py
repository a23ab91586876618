"""Headless regression of the experiments' final orientation histograms, and the paper's shape.

Reduced runs: seeds 0..9 of each experiment (towel roll with 2 and 3 contacts, squirt and
detergent bottles; approx_null_space, the object held, default timeout), under both procedures
(collision avoidance on, the default, and ``--no-avoidance``, the paper's), two worker processes,
no figures.

Reference: ``tests/reference/<experiment>.json``, regenerated with

    python -m experiments.batch --regenerate-references

after a deliberate change of the trial (commit the new files with that change).

Tolerance: the same seed gives the same record on the same machine, so the histograms normally
match exactly; across machines floating-point differences may tip a trial over a bin edge or into
another outcome, so each histogram and the outcome counts may differ from the reference by at
most one trial moved (L1 distance <= 2). In the same spirit the per-seed records may differ
from the reference's in at most one seed (its outcome, or its tick count by more than 2 %).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from experiments.references import REFERENCE_DIR, REGRESSION_EXPERIMENTS, run_regression
from graspsim.trial import TrialConfig

TOLERANCE_L1 = 2


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[dict, list[dict]]]:
    root = tmp_path_factory.mktemp("regression")
    return {name: run_regression(name, root / name, workers=2) for name in REGRESSION_EXPERIMENTS}


def _l1(a, b) -> int:
    return int(np.abs(np.asarray(a) - np.asarray(b)).sum())


@pytest.mark.parametrize("name", list(REGRESSION_EXPERIMENTS))
def test_final_orientation_histogram_matches_the_reference(runs, name):
    reference = json.loads((REFERENCE_DIR / f"{name}.json").read_text())
    summary, _ = runs[name]
    orientation = summary["orientation"]
    np.testing.assert_allclose(orientation["bin_edges"], reference["bin_edges"])
    hint = f"(if the trial changed on purpose: {reference['regenerate']})"
    assert _l1(orientation["final"], reference["final"]) <= TOLERANCE_L1, (
        f"{name} final histogram {orientation['final']} != reference {reference['final']} {hint}"
    )
    assert _l1(orientation["initial"], reference["initial"]) <= TOLERANCE_L1, hint
    outcomes = [summary["outcomes"].get(k, 0) for k in reference["outcomes"]]
    assert _l1(outcomes, list(reference["outcomes"].values())) <= TOLERANCE_L1, (
        f"{name} outcomes {summary['outcomes']} != reference {reference['outcomes']} {hint}"
    )


@pytest.mark.parametrize("name", list(REGRESSION_EXPERIMENTS))
def test_per_seed_outcomes_and_ticks_match_the_reference(runs, name):
    reference = json.loads((REFERENCE_DIR / f"{name}.json").read_text())
    _, records = runs[name]
    by_seed = {r["seed"]: r for r in records}
    differing = [
        trial["seed"]
        for trial in reference["trials"]
        if by_seed[trial["seed"]]["outcome"] != trial["outcome"]
        or abs(by_seed[trial["seed"]]["ticks"] - trial["ticks"]) > 0.02 * max(trial["ticks"], 1)
    ]
    assert len(differing) <= 1, f"{name}: seeds {differing} differ ({reference['regenerate']})"


def _converged(records: list[dict]) -> list[dict]:
    return [r for r in records if r["outcome"] == "converged"]


@pytest.mark.parametrize(
    ("name", "target", "tolerance"),
    [("towel_roll_2", math.pi / 2, 0.25), ("towel_roll_3", 0.0, 0.3)],
)
def test_towel_roll_converged_grasps_end_where_the_paper_says(runs, name, target, tolerance):
    """Fig. 4b: most converged two-contact grasps orthogonal to the major axis; Fig. 6b: most
    three-contact grasps with the contact plane's normal along it."""
    converged = _converged(runs[name][1])
    assert converged, f"{name}: no converged trial"
    near = [r for r in converged if abs(r["orientation_final"] - target) <= tolerance]
    assert len(near) > len(converged) / 2, [r["orientation_final"] for r in converged]


@pytest.mark.parametrize("name", ["squirt_bottle", "detergent_bottle"])
def test_bottle_grasps_reach_the_residual_thresholds(runs, name):
    """Figs. 7-8: low-error grasps. Converged trials meet the trial's thresholds on the sensed
    residuals (|f| < 0.05, |m| < 0.05 in units of the grasp size) and the true residuals are
    as small (within twice the thresholds)."""
    config = TrialConfig()
    converged = _converged(runs[name][1])
    assert converged, f"{name}: no converged trial"
    for r in converged:
        assert math.sqrt(2 * r["eps_f_sensed_final"]) < config.f_tolerance
        assert math.sqrt(2 * r["eps_m_sensed_final"]) < config.m_tolerance
        assert math.sqrt(2 * r["eps_f_final"]) < 2 * config.f_tolerance, r["seed"]
        assert math.sqrt(2 * r["eps_m_final"]) < 2 * config.m_tolerance, r["seed"]


def test_references_are_committed():
    for name in REGRESSION_EXPERIMENTS:
        assert Path(REFERENCE_DIR / f"{name}.json").exists(), name
