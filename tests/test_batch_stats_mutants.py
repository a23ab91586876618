"""The batch library's statistics on hand-made records, every expected number computed by hand
(the comment next to it says how): the regression's checks (graspsim/batch/regression_checks.py:
categories, bins, quartiles, the KS and sign tests, the seed-by-seed comparison) and a run's
summary (graspsim/batch/summary.py: counts, histograms, rates, the regrasp block, the mean
residual curves). Written against the one-line bugs mutation testing plants (issue 33): each
test is about a behaviour a broken line would change, on cases where the change is visible
(values on both sides of every threshold, negative offsets for the ``abs``, a column of one trial
for the means). No trial runs; the file takes about a second.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from graspsim.batch.experiment import Experiment
from graspsim.batch.regression_checks import (
    ALPHA,
    CHECKS,
    DRAWS,
    ORIENTATION_EDGES,
    CheckResult,
    check_run,
    converged_pairs,
    differing_seeds,
    paired_tick_shift,
    predictive_p_value,
)
from graspsim.batch.summary import (
    bin_edges,
    first_attempt,
    histogram,
    mean_residuals,
    regrasp_summary,
    stats,
    summarise,
    to_number,
)
from graspsim.trial import OUTCOMES, TrialConfig

NAN, INF = float("nan"), float("inf")
#: A tenth of the orientation range [0, π/2]: the width of one histogram bin.
BIN = math.pi / 20


def _assert_same(actual, expected, path="summary"):
    """``actual == expected`` with floats to 1e-12 relative (sums of hand-picked decimals carry
    rounding); keys, their order, lists' lengths and every other value exactly."""
    if isinstance(expected, dict):
        assert isinstance(actual, dict), path
        assert list(actual) == list(expected), path
        for key in expected:
            _assert_same(actual[key], expected[key], f"{path}[{key!r}]")
    elif isinstance(expected, list):
        assert isinstance(actual, list) and len(actual) == len(expected), path
        for i, (a, e) in enumerate(zip(actual, expected, strict=True)):
            _assert_same(a, e, f"{path}[{i}]")
    elif isinstance(expected, float):
        assert isinstance(actual, float), path
        assert actual == pytest.approx(expected, rel=1e-12, abs=1e-15), path
    else:
        assert type(actual) is type(expected) and actual == expected, path


# -- regression_checks: a check's verdict ----------------------------------------------------------


def test_a_check_fires_strictly_below_alpha_and_reports_its_counts():
    # The design value (docs/testing.md): five checks of 0.002 bound an experiment's false
    # alarms at 1 % by Bonferroni.
    assert ALPHA == 0.002

    def result(p):
        return CheckResult("outcomes", ["converged", "timeout"], [3, 1], [0, 2], p)

    assert result(0.0019).fired
    assert not result(0.002).fired  # p = ALPHA is not below it
    assert not result(0.5).fired
    assert result(0.0019).to_json() == {
        "check": "outcomes",
        "categories": ["converged", "timeout"],
        "reference": [3, 1],
        "observed": [0, 2],
        "p_value": 0.0019,
        "fired": True,
    }
    assert result(0.3).to_json()["fired"] is False


def test_counts_no_draw_reaches_get_the_smallest_p_value_one_over_draws_plus_one():
    # Reference 40 of 40 in the first category: the predictive is Beta-binomial(10, 0.5, 40.5)
    # for the second category's count k of 10 trials; k = 10 has probability
    # B(10.5, 40.5) / B(0.5, 40.5) (computed below, about 4e-10), the least likely count, so
    # 40 000 draws are not expected to produce it (expected number 2e-5) and the p-value is its
    # floor, (0 + 1) / (40 000 + 1).
    log_mass = (math.lgamma(10.5) + math.lgamma(40.5) - math.lgamma(51.0)) - (
        math.lgamma(0.5) + math.lgamma(40.5) - math.lgamma(41.0)
    )
    assert math.exp(log_mass) < 1e-8
    assert DRAWS == 40_000  # docs/testing.md: "40 000 draws of a fixed generator"
    assert predictive_p_value([40, 0], [0, 10]) == 1 / 40_001


def test_the_most_likely_counts_get_p_one_and_the_tail_counts_their_mass():
    # Reference (5, 5): Beta-binomial(2, 5.5, 5.5) for the first category's count of two trials,
    # P(1) = 2 · 5.5 · 5.5 / (11 · 12) = 60.5/132 = 0.458, P(0) = P(2) = 5.5 · 6.5 / 132 = 0.271.
    # (1, 1) is the most likely: every draw is at most as likely (ties included), p = 1 exactly.
    assert predictive_p_value([5, 5], [1, 1]) == 1.0
    # (2, 0): the draws (2, 0) and (0, 2), mass 71.5/132 = 0.5417, within four standard errors
    # of 40 000 draws (4 · sqrt(0.54 · 0.46 / 40 000) = 0.01).
    assert predictive_p_value([5, 5], [2, 0]) == pytest.approx(71.5 / 132, abs=0.01)
    # One trial: P(first) = 5.5/11 = 1/2 for either, both at most as likely: p = 1.
    assert predictive_p_value([5, 5], [0, 1]) == 1.0


# -- regression_checks: the five checks of a run ---------------------------------------------------


def _record(seed, outcome, ticks, final, initial=None, **extra):
    return {
        "seed": seed,
        "outcome": outcome,
        "ticks": ticks,
        "orientation_initial": initial,
        "orientation_final": final,
    } | extra


#: Target 1.0 ± 0.25 rad (hand-picked, not the paper's, so that values fall on both sides).
TARGET, TOLERANCE = 1.0, 0.25
REFERENCE = [
    _record(0, "converged", 100, 1.25, 0.1),  # |1.25 - 1| = 0.25: near (the bound is closed)
    _record(1, "converged", 200, 0.80, 0.2),  # 0.2: near
    _record(2, "converged", 300, 0.50, 0.3),  # -0.5: elsewhere (the abs matters)
    _record(3, "converged", 400, None, None),  # no orientation: elsewhere
    _record(4, "timeout", 900, 0.10, 0.4),
    _record(5, "palm_collision", 50, NAN, 0.5),
]
OBSERVED = [
    _record(0, "converged", 175, 1.30, 1.0),  # 0.3: elsewhere
    _record(1, "converged", 174, 1.00, 1.1),  # near
    _record(2, "converged", 400, 0.74, 1.2),  # -0.26: elsewhere
    _record(3, "blocked", 10, 1.00, 1.3),  # orientation at the target, but not converged
    _record(4, "converged", 325, INF, 1.4),  # infinite orientation: elsewhere, bin "none"
]


def test_the_checks_sort_the_trials_into_their_categories():
    results = check_run(REFERENCE, OBSERVED, TARGET, TOLERANCE)
    assert [r.name for r in results] == list(CHECKS)
    assert list(CHECKS) == [
        "outcomes",
        "near target",
        "final orientation",
        "initial orientation",
        "converged ticks",
    ]
    by_name = {r.name: r for r in results}

    outcomes = by_name["outcomes"]
    # Categories of both runs, sorted; the reference: 4 converged, 1 timeout, 1 palm collision;
    # the run: 4 converged, 1 blocked.
    assert outcomes.categories == ["blocked", "converged", "palm_collision", "timeout"]
    assert (outcomes.reference, outcomes.observed) == ([0, 4, 1, 1], [1, 4, 0, 0])

    near = by_name["near target"]
    # Reference: near 0 and 1, elsewhere 2 and 3, not converged 4 and 5; the run: near 1,
    # elsewhere 0, 2 and 4, not converged 3.
    assert near.categories == ["converged elsewhere", "near target", "not converged"]
    assert (near.reference, near.observed) == ([2, 2, 2], [3, 1, 1])

    final = by_name["final orientation"]
    # Bins of π/20 = 0.1571 rad: 1.25 / 0.1571 = 7.96 -> bin 7, 0.80 -> 5.09, 0.50 -> 3.18,
    # 0.10 -> 0.64; the run's 1.30 -> 8.28, 1.00 -> 6.37 (twice), 0.74 -> 4.71; None, NaN and
    # infinity -> "none".
    assert final.categories == [
        "bin 0", "bin 3", "bin 4", "bin 5", "bin 6", "bin 7", "bin 8", "none",
    ]  # fmt: skip
    assert final.reference == [1, 1, 0, 1, 0, 1, 0, 2]
    assert final.observed == [0, 0, 1, 0, 2, 0, 1, 1]

    initial = by_name["initial orientation"]
    # Five finite starts each (reference 0.1-0.5, the run 1.0-1.4), wholly apart: the exact
    # two-sided KS p-value of D = 1 with n = m = 5 is 2 / C(10, 5) = 2/252.
    assert initial.categories == ["finite values"]
    assert (initial.reference, initial.observed) == ([5], [5])
    assert initial.p_value == pytest.approx(2 / 252, rel=1e-9)

    ticks = by_name["converged ticks"]
    # The reference's converged ticks 100, 200, 300, 400 have the (linear) quartiles 175, 250,
    # 325; a tick count on an edge belongs to the bin above it: 175 -> quartile 2, 174 -> 1,
    # 325 and 400 -> 4; the reference's own 100, 200, 300, 400 -> 1, 2, 3, 4.
    assert ticks.categories == [
        "not converged", "quartile 1", "quartile 2", "quartile 3", "quartile 4",
    ]  # fmt: skip
    assert (ticks.reference, ticks.observed) == ([2, 1, 1, 1, 1], [1, 1, 1, 0, 2])

    # A categorical check's p-value is the predictive's of its (hand-derived) counts, the
    # reference's first (the predictive is not symmetric in its arguments).
    for result in (outcomes, near, final, ticks):
        assert result.p_value == predictive_p_value(result.reference, result.observed)
    assert near.p_value != predictive_p_value(near.observed, near.reference)


def test_orientation_bins_are_closed_on_the_left_and_clipped_to_the_range():
    # The edges: k π/20, k = 0..10 (ten bins over [0, π/2]).
    np.testing.assert_allclose(ORIENTATION_EDGES, [k * BIN for k in range(11)], rtol=1e-15)
    finals = {
        0.0: "bin 0",
        -0.1: "bin 0",  # below the range: the first bin
        float(ORIENTATION_EDGES[5]): "bin 5",  # on an edge: the bin above it
        0.48: "bin 3",  # 0.48 / 0.1571 = 3.06
        0.47: "bin 2",  # 2.99
        math.pi / 2: "bin 9",  # the top edge: the last bin
        2.0: "bin 9",  # above the range: the last bin
    }
    observed = [_record(i, "converged", 1, v) for i, v in enumerate(finals)]
    result = check_run([], observed, TARGET, TOLERANCE)[2]
    counts = dict.fromkeys(["bin 0", "bin 2", "bin 3", "bin 5", "bin 9"], 0)
    for label in finals.values():
        counts[label] += 1
    assert result.categories == list(counts)
    assert result.observed == list(counts.values())  # [2, 1, 1, 1, 2]
    assert result.reference == [0] * 5


def test_fewer_than_four_converged_reference_trials_put_every_converged_trial_in_one_bin():
    # Three converged reference trials give no quartiles: every converged trial is "quartile 1".
    reference = [_record(i, "converged", t, 1.0) for i, t in enumerate((10, 20, 30))]
    reference.append(_record(3, "timeout", 5, None))
    observed = [_record(0, "converged", 5, 1.0), _record(1, "converged", 1000, 1.0)]
    ticks = check_run(reference, observed, TARGET, TOLERANCE)[4]
    assert ticks.categories == ["not converged", "quartile 1"]
    assert (ticks.reference, ticks.observed) == ([1, 3], [0, 2])


def test_the_start_orientations_are_compared_on_three_or_more_finite_values():
    # Reference 0.1, 0.2, 0.3 (NaN, None, infinity and a missing key dropped), the run 0.7, 0.8,
    # 0.9: D = 1, n = m = 3, exact two-sided p = 2 / C(6, 3) = 0.1.
    reference = [{"orientation_initial": v} for v in (0.1, NAN, 0.2, None, 0.3, INF)] + [{}]
    observed = [{"orientation_initial": v} for v in (0.7, 0.8, -INF, 0.9)]
    for records in (reference, observed):
        for i, r in enumerate(records):
            r.update(seed=i, outcome="timeout", ticks=1, orientation_final=None)
    start = check_run(reference, observed, TARGET, TOLERANCE)[3]
    assert (start.reference, start.observed) == ([3], [3])
    assert start.p_value == pytest.approx(0.1, rel=1e-9)
    # Two values on one side: no test, p = 1.
    start = check_run(reference, observed[:2], TARGET, TOLERANCE)[3]
    assert (start.observed, start.p_value) == ([2], 1.0)
    start = check_run(reference[:3], observed, TARGET, TOLERANCE)[3]
    assert (start.reference, start.p_value) == ([2], 1.0)


# -- regression_checks: seed by seed --------------------------------------------------------------


def test_differing_seeds_compare_outcome_ticks_and_orientation():
    reference = [
        _record(1, "converged", 100, 1.0),
        _record(2, "converged", 100, 1.0),
        _record(3, "timeout", 0, None),
        _record(4, "converged", 100, NAN),
        _record(5, "converged", 50, 0.5),
        _record(8, "converged", 100, 1.0),
        _record(9, "timeout", 30, None),
        _record(10, "converged", 100, NAN),
    ]
    observed = [
        _record(1, "converged", 110, 1.0 + 5e-10),  # 10 more ticks: 10 % of 100, not beyond it
        _record(2, "converged", 89, 1.0),  # 11 fewer: beyond 10 %
        _record(3, "timeout", 0, 1.0),  # an orientation where the reference has none
        _record(4, "converged", 100, INF),  # non-finite on both sides: the same
        _record(5, "converged", 50, 0.5 + 2e-9),  # beyond the 1e-9 of "the same"
        _record(7, "converged", 1, 0.0),  # not in the reference: not compared
        _record(8, "timeout", 100, 1.0),  # another outcome
        _record(9, "timeout", 30, None),  # None on both sides: the same
        _record(10, "converged", 100, 1.0),  # NaN against a number
    ]
    assert differing_seeds(reference, observed, tick_share=0.1) == [2, 3, 5, 8, 10]
    # Without a share any tick difference counts (seed 1's 10 ticks).
    assert differing_seeds(reference, observed) == [1, 2, 3, 5, 8, 10]


def test_orientations_1e_9_apart_are_the_same():
    # 0 and 1e-9: their difference is exactly 1e-9 in floating point, the bound (inclusive).
    assert 1e-9 - 0.0 == 1e-9
    reference = [_record(1, "converged", 100, 0.0)]
    assert differing_seeds(reference, [_record(1, "converged", 100, 1e-9)]) == []
    assert differing_seeds(reference, [_record(1, "converged", 100, 1.1e-9)]) == [1]


def test_a_tick_share_of_a_zero_tick_reference_is_taken_of_one_tick():
    # 0 ticks against 1: the share is of max(0, 1) = 1 tick, 0.5 of it is exceeded by 1.
    reference = [_record(6, "blocked", 0, None)]
    assert differing_seeds(reference, [_record(6, "blocked", 1, None)], tick_share=0.5) == [6]
    assert differing_seeds(reference, [_record(6, "blocked", 1, None)], tick_share=1.0) == []


def test_the_paired_sign_test_counts_slower_and_faster_seeds():
    # Five slower, none faster (two equal pairs dropped): two-sided binomial 2 · (1/2)^5 = 1/16.
    pairs = [(100, 110), (100, 101), (50, 80), (7, 8), (300, 301), (100, 100), (5, 5)]
    assert paired_tick_shift(pairs) == (5, 0, pytest.approx(1 / 16, rel=1e-12))
    # Four faster, one slower: 2 · (C(5,4) + C(5,5)) / 32 = 12/32 = 0.375.
    pairs = [(100, 90), (100, 99), (50, 40), (8, 7), (300, 301)]
    assert paired_tick_shift(pairs) == (1, 4, pytest.approx(0.375, rel=1e-12))
    # One slower, one faster: the counts, and the two-sided p of 1 of 2, which is 1.
    assert paired_tick_shift([(100, 110), (100, 90), (5, 5)]) == (1, 1, 1.0)
    # Nothing changed (or no pairs): no evidence, p = 1.
    assert paired_tick_shift([(10, 10), (20, 20)]) == (0, 0, 1.0)
    assert paired_tick_shift([]) == (0, 0, 1.0)


def test_converged_pairs_are_the_seeds_converged_in_both_runs():
    reference = [
        _record(1, "converged", 100, 1.0),
        _record(2, "timeout", 900, None),
        _record(3, "converged", 300, 1.0),
        _record(4, "converged", 400, 1.0),
    ]
    observed = [
        _record(4, "converged", 410, 1.0),
        _record(1, "converged", 90, 1.0),
        _record(2, "converged", 200, 1.0),  # not converged in the reference
        _record(3, "blocked", 300, 1.0),  # not converged in the run
        _record(5, "converged", 10, 1.0),  # no reference record
    ]
    assert converged_pairs(reference, observed) == [(400, 410), (100, 90)]


# -- summary: the building blocks -----------------------------------------------------------------


def test_stats_of_the_finite_values():
    # Finite values 3, 1, 2, 10: median (2 + 3) / 2 = 2.5, mean 16 / 4 = 4.
    values = [3.0, 1.0, None, 2.0, NAN, 10.0, INF, -INF]
    assert stats(values) == {"n": 4, "median": 2.5, "mean": 4.0, "min": 1.0, "max": 10.0}
    empty = {"n": 0, "median": None, "mean": None, "min": None, "max": None}
    assert stats([None, NAN]) == empty
    assert stats([]) == empty


def test_the_histogram_counts_finite_values_with_the_last_bin_closed():
    np.testing.assert_allclose(bin_edges(), [k * BIN for k in range(11)], rtol=1e-15)
    assert bin_edges()[0] == 0.0 and bin_edges()[-1] == math.pi / 2
    # 0 and 0.1 in bin 0 (0.1 < 0.1571), 0.16 in bin 1, π/2 in the last (closed) bin; 2.0 and
    # -0.1 are outside the range, None and NaN are not values.
    values = [0.0, 0.1, 0.16, math.pi / 2, 2.0, -0.1, None, NAN]
    assert histogram(values, bin_edges()) == [2, 1, 0, 0, 0, 0, 0, 0, 0, 1]
    assert histogram([], bin_edges()) == [0] * 10


def test_to_number_turns_none_into_nan():
    assert math.isnan(to_number(None))
    assert to_number(3) == 3.0 and isinstance(to_number(3), float)
    assert to_number(0) == 0.0


# -- summary: a run --------------------------------------------------------------------------------

#: Base seed 2: trial i has seed 200 000 + i.
S = 200_000


def _trial(seed, outcome, ticks, initial, final, **extra):
    """:func:`_record` with the initial orientation before the final one."""
    return _record(seed, outcome, ticks, final, initial, **extra)


def _run_records():
    """Seven planned trials (seeds S..S+6), S+5 missing, S+2 recorded twice (a crash, then its
    re-run), and a record of a seed outside the plan."""
    eps = {"eps_f_final": 0.01, "eps_m_final": 0.02}
    sensed = {"eps_f_sensed_final": 0.03, "eps_m_sensed_final": 0.04}
    return [
        _trial(S + 4, "palm_collision", 40, 0.9, 0.2, reason=""),
        _trial(S + 2, "unstable", 0, None, None, reason="the trial's worker process died"),
        _trial(S + 0, "converged", 120, 0.1, 1.5, epsilon=0.02, **eps, **sensed,
               lift={"held": True, "slip_m": 0.001, "slip_rad": 0.01}),
        _trial(S + 1, "converged", 80, 0.5, 1.0, epsilon=0.0, eps_f_final=0.03,
               eps_m_final=0.04, eps_f_sensed_final=0.05, eps_m_sensed_final=0.06,
               lift={"held": False, "slip_m": 0.02, "slip_rad": 0.3}),
        _trial(S + 7, "converged", 10, 0.1, 1.5, epsilon=1.0),  # not planned
        _trial(S + 2, "converged", 200, 1.2, 1.4, epsilon=None, eps_f_final=0.02,
               eps_m_final=None, lift=None),
        _trial(S + 3, "timeout", 900, 0.3, None, reason="no convergence"),
        _trial(S + 6, "exotic", 5, None, None),  # an outcome of another version; no reason
    ]  # fmt: skip


def test_a_run_summary_counts_histograms_and_rates_by_hand():
    config = TrialConfig(object="towel_roll", contacts=2, hold_object=True, avoidance=False,
                         max_ticks=1234)  # fmt: skip
    experiment = Experiment("my_run", config, trials=7, seed=2)
    summary = summarise(experiment, _run_records())
    # The records counted: S+0, S+1, S+2 (the re-run), S+3, S+4, S+6.
    # Starts 0.1, 0.5, 1.2, 0.3, 0.9, None in bins of 0.1571: 0, 3 (3.18), 7 (7.64), 1 (1.91),
    # 5 (5.73); finals 1.5, 1.0, 1.4, None, 0.2, None: 9 (9.55), 6 (6.37), 8 (8.91), 1 (1.27).
    # Target for two contacts π/2 ± 0.25: 1.5 (0.07 off) and 1.4 (0.17) near, 1.0 (-0.57) not.
    expected = {
        "experiment": "my_run",
        "object": "towel_roll",
        "contacts": 2,
        "law": config.law,
        "hold_object": True,
        "avoidance": False,
        "max_ticks": 1234,
        "seed": 2,
        "trials_planned": 7,
        "trials": 6,
        "missing_seeds": [S + 5],
        "outcomes": dict.fromkeys(OUTCOMES, 0)
        | {"converged": 3, "palm_collision": 1, "timeout": 1, "exotic": 1},
        "orientation": {
            "definition": "rad; 2 contacts: line through the contacts vs the major axis; "
            "3 contacts: normal of the contact plane vs the major axis (docs/design.md)",
            "bin_edges": [k * BIN for k in range(11)],
            "initial": [1, 1, 0, 1, 0, 1, 0, 1, 0, 0],
            "final": [0, 1, 0, 0, 0, 0, 1, 0, 1, 1],
            "final_converged": [0, 0, 0, 0, 0, 0, 1, 0, 1, 1],
            # 0.1, 0.3, 0.5, 0.9, 1.2: median 0.5, mean 3.0 / 5
            "initial_stats": {"n": 5, "median": 0.5, "mean": 0.6, "min": 0.1, "max": 1.2},
            # 0.2, 1.0, 1.4, 1.5: median 1.2, mean 4.1 / 4
            "final_stats": {"n": 4, "median": 1.2, "mean": 1.025, "min": 0.2, "max": 1.5},
            # below π/8 = 0.39: 0.1, 0.3; below π/4 = 0.79: 0.1, 0.5, 0.3
            "initial_below": {"pi/8": 2, "pi/4": 3},
            "missing_initial": 1,
            "missing_final": 2,
        },
        "convergence": {
            "converged": 3,
            "rate": 0.5,  # 3 of 6
            # 80, 120, 200: mean 400 / 3
            "ticks": {"n": 3, "median": 120.0, "mean": 400 / 3, "min": 80.0, "max": 200.0},
            "eps_f_final": {"n": 3, "median": 0.02, "mean": 0.02, "min": 0.01, "max": 0.03},
            "eps_m_final": {"n": 2, "median": 0.03, "mean": 0.03, "min": 0.02, "max": 0.04},
            "eps_f_sensed_final": dict(n=2, median=0.04, mean=0.04, min=0.03, max=0.05),
            "eps_m_sensed_final": dict(n=2, median=0.05, mean=0.05, min=0.04, max=0.06),
            # 1.0, 1.4, 1.5: mean 3.9 / 3
            "orientation_final": {"n": 3, "median": 1.4, "mean": 1.3, "min": 1.0, "max": 1.5},
            "near_target": {"target": math.pi / 2, "tolerance": 0.25, "converged_within": 2},
        },
        "force_closure": {
            "definition": "converged trials whose true final contacts have Ferrari-Canny "
            "epsilon > 0; a converged trial without an epsilon counts as not validated",
            "converged": 3,
            "validated": 2,  # epsilons 0.02, 0.0 (None: not validated)
            "force_closure": 1,  # only 0.02 > 0
            "rate": 1 / 3,
            "epsilon": {"n": 2, "median": 0.01, "mean": 0.01, "min": 0.0, "max": 0.02},
        },
        "lift": {
            "definition": "converged trials whose lift test held the object (< 1 cm and "
            "< 10 deg relative to the palm); a converged trial without a lift test counts "
            "as not held",
            "converged": 3,
            "tested": 2,
            "held": 1,
            "rate": 1 / 3,
            "slip_m": {"n": 2, "median": 0.0105, "mean": 0.0105, "min": 0.001, "max": 0.02},
            "slip_rad": {"n": 2, "median": 0.155, "mean": 0.155, "min": 0.01, "max": 0.3},
        },
        "reasons": {"exotic: -": 1, "palm_collision: -": 1, "timeout: no convergence": 1},
    }
    _assert_same(summary, expected)
    # The order of the records does not matter; a reversed log gives the same summary, except
    # that of a seed recorded twice the later record counts.
    records = _run_records()
    crash, rerun = records[1], records[5]
    records[1], records[5] = rerun, crash
    assert summarise(experiment, records)["convergence"]["converged"] == 2


def test_the_starts_below_the_eighth_and_quarter_turn_are_strictly_below():
    config = TrialConfig(object="towel_roll", contacts=2, hold_object=False)
    experiment = Experiment("below", config, trials=4)
    # π/8 = 0.393 and π/4 = 0.785 themselves are not below; 0.37 is below both (and above
    # π/9 = 0.349), 0.7 below π/4 (and above π/5 = 0.628).
    records = [
        _trial(0, "timeout", 1, math.pi / 8, None),
        _trial(1, "timeout", 1, math.pi / 4, None),
        _trial(2, "timeout", 1, 0.37, None),
        _trial(3, "timeout", 1, 0.7, None),
    ]
    below = summarise(experiment, records)["orientation"]["initial_below"]
    assert below == {"pi/8": 1, "pi/4": 3}
    assert summarise(experiment, records)["hold_object"] is False


def test_a_grasp_exactly_the_tolerance_off_the_target_is_near_it():
    # π/2 - 0.25 and π/2 lie in [1, 2), where 0.25 is a multiple of the spacing of doubles:
    # the sum and the difference are exact, so the distance is exactly the tolerance 0.25.
    edge = math.pi / 2 - 0.25
    assert abs(edge - math.pi / 2) == 0.25
    config = TrialConfig(object="towel_roll", contacts=2, hold_object=True, regrasps=1)
    records = [_trial(0, "converged", 50, 0.3, edge), _trial(1, "converged", 50, 0.3, 1.0)]
    summary = summarise(Experiment("edge", config, trials=2), records)
    assert summary["convergence"]["near_target"]["converged_within"] == 1  # 1.0 is 0.57 off
    # The regrasp block's rates, with two contacts: the first attempts are the records.
    assert summary["regrasp"]["first_attempt"]["near_target"] == 1
    assert summary["regrasp"]["within"]["near_target_rate"] == 0.5


def test_an_empty_run_has_no_rates():
    config = TrialConfig(object="towel_roll", contacts=3, hold_object=True)
    summary = summarise(Experiment("empty", config, trials=2, seed=0), [])
    assert summary["trials"] == 0 and summary["missing_seeds"] == [0, 1]
    assert summary["convergence"]["rate"] is None
    assert summary["force_closure"]["rate"] is None
    assert summary["lift"]["rate"] is None
    assert summary["orientation"]["initial"] == [0] * 10
    # Three contacts: the contact plane's normal along the major axis, 0 ± 0.3 rad.
    assert summary["convergence"]["near_target"] == {
        "target": 0.0,
        "tolerance": 0.3,
        "converged_within": 0,
    }
    assert "regrasp" not in summary


# -- summary: the regrasp block --------------------------------------------------------------------


def _regrasp_records():
    return [
        # Converged on its second attempt; the first stopped in the regrasp's transit.
        _trial(0, "converged", 300, 0.2, 0.1, attempts=[
            _trial(0, "timeout", 100, 0.2, 0.9, reason="regrasp transit: blocked"),
            _trial(0, "converged", 200, 0.6, 0.1, reason=None),
        ]),
        # Converged at once (no attempts list: the record is its first attempt).
        _trial(1, "converged", 100, 0.7, 0.25),
        # Three attempts, none converged; the second stopped in transit.
        _trial(2, "timeout", 900, 0.4, None, attempts=[
            _trial(2, "timeout", 300, 0.4, 0.5, reason="no convergence"),
            _trial(2, "palm_collision", 10, 0.8, 0.6, reason="regrasp transit stopped"),
            _trial(2, "timeout", 300, 0.9, None),
        ]),
        # One attempt, converged 0.35 rad below the target (outside the range: no bin).
        _trial(3, "converged", 50, 0.05, -0.35, attempts=[
            _trial(3, "converged", 50, 0.05, -0.35),
        ]),
    ]  # fmt: skip


def test_the_regrasp_block_compares_the_first_attempt_with_the_last():
    config = TrialConfig(object="towel_roll", contacts=3, hold_object=True, regrasps=2)
    records = _regrasp_records()
    assert first_attempt(records[0])["reason"] == "regrasp transit: blocked"
    assert first_attempt(records[1]) is records[1]
    assert first_attempt({"seed": 9, "outcome": "unstable", "attempts": []})["seed"] == 9
    block = regrasp_summary(records, config)
    # Three contacts: target 0 ± 0.3 rad. Within two regrasps (the records' own outcome and
    # final orientation): converged 0, 1, 3 (3 of 4), near 0.1 and 0.25 (|-0.35| > 0.3): 2 of
    # 4. First attempts: timeout, converged 0.25 (near), timeout, converged -0.35: 2 and 1 of 4.
    # Attempts: 2, 1, 3, 1 -> two trials regrasped; transit stops: one in 0, one in 2.
    # First attempts' starts 0.2, 0.7, 0.4, 0.05 -> bins 1 (1.27), 4 (4.46), 2 (2.55), 0;
    # their finals 0.9, 0.25, 0.5, -0.35 -> 5 (5.73), 1 (1.59), 3 (3.18), none; converged: 0.25.
    expected = {
        "definition": "first_attempt: each trial's first attempt (the paper's procedure); "
        "within: its outcome after at most 2 regrasps (the last attempt); "
        "near_target: converged within 0.3 rad of 0 rad",
        "regrasps": 2,
        "first_attempt": {
            "outcomes": {"converged": 2, "timeout": 2},
            "converged": 2,
            "rate": 0.5,
            "near_target": 1,
            "near_target_rate": 0.25,
        },
        "within": {
            "outcomes": {"converged": 3, "timeout": 1},
            "converged": 3,
            "rate": 0.75,
            "near_target": 2,
            "near_target_rate": 0.5,
        },
        "attempts": {"1": 2, "2": 1, "3": 1},
        "regrasped": 2,
        "transit_stops": 2,
        "orientation": {
            "initial": [1, 1, 1, 0, 1, 0, 0, 0, 0, 0],
            "first_final": [0, 1, 0, 1, 0, 1, 0, 0, 0, 0],
            "first_final_converged": [0, 1, 0, 0, 0, 0, 0, 0, 0, 0],
        },
    }
    _assert_same(block, expected, "regrasp")
    # The run's summary carries the block when regrasps are on.
    summary = summarise(Experiment("r", config, trials=4), records)
    _assert_same(summary["regrasp"], expected, "summary['regrasp']")


def test_the_regrasp_rates_of_no_trials_are_none():
    config = TrialConfig(object="towel_roll", contacts=2, hold_object=True, regrasps=1)
    block = regrasp_summary([], config)
    assert block["first_attempt"]["rate"] is None
    assert block["first_attempt"]["near_target_rate"] is None
    assert block["within"]["rate"] is None and block["within"]["near_target_rate"] is None
    assert block["attempts"] == {} and block["regrasped"] == 0
    # Two contacts: near_target within 0.25 rad of π/2 = 1.571 rad (4 significant digits).
    assert block["definition"].endswith("converged within 0.25 rad of 1.571 rad")


# -- summary: the mean residual curves -------------------------------------------------------------


def _history(eps_f, eps_m):
    return {"eps_f_true": eps_f, "eps_m_true": eps_m}


def test_the_mean_residuals_hold_each_trial_at_its_last_known_value():
    records = [
        {"outcome": "converged", "history": _history([None, 4, None, 2.0], [1.0, None, 3, 3])},
        {"outcome": "converged", "history": _history([None, 10.0], [5.0, 7.0])},
        {"outcome": "converged", "history": _history([3.0], [None])},
        {"outcome": "timeout", "history": _history([100.0] * 6, [100.0] * 6)},  # not converged
        {"outcome": "converged", "history": _history([], [])},  # no true grasp ever
        {"outcome": "converged", "history": {}},
        {"outcome": "converged"},
    ]  # fmt: skip
    means = mean_residuals(records)
    assert means["trials"] == 3
    # Filled to the longest (4 ticks): ε_f rows [nan, 4, 4, 2], [nan, 10, 10, 10], [3, 3, 3, 3]:
    # tick 0 has one known value (3), then (4 + 10 + 3) / 3 twice, then (2 + 10 + 3) / 3 = 5.
    np.testing.assert_allclose(means["eps_f"], [3.0, 17 / 3, 17 / 3, 5.0], rtol=1e-12)
    # ε_m rows [1, 1, 3, 3], [5, 7, 7, 7], and none known for the third (left out of the means):
    # (1 + 5) / 2, (1 + 7) / 2, (3 + 7) / 2 twice.
    np.testing.assert_allclose(means["eps_m"], [3.0, 4.0, 5.0, 5.0], rtol=1e-12)


def test_a_tick_no_trial_knows_has_mean_zero_and_no_trials_give_empty_curves():
    unknown_first = {"outcome": "converged", "history": _history([None, None], [None, 2.0])}
    means = mean_residuals([unknown_first])
    assert means["trials"] == 1
    np.testing.assert_array_equal(means["eps_f"], [0.0, 0.0])
    np.testing.assert_array_equal(means["eps_m"], [0.0, 2.0])
    empty = mean_residuals([{"outcome": "timeout", "history": _history([1.0], [1.0])}])
    assert empty["trials"] == 0
    assert empty["eps_f"].shape == (0,) and empty["eps_m"].shape == (0,)
