"""The portable headless regression of the experiments, and the paper's shape.

Reduced runs: seeds 0..9 of each experiment (towel roll with 2 and 3 contacts, squirt and
detergent bottles; approx_null_space, default timeout) under both procedures (collision
avoidance on, the default, and ``--no-avoidance``, the paper's), two worker processes.

References: ``tests/reference/<experiment>.json``, runs of seeds 0..39 with the platform they
were made on, regenerated after a deliberate change of the trial with
``python -m experiments.regression --regenerate``.

Across machines a seed's closed-loop path is not reproducible (docs/design.md, Determinism), so
the run is compared with its reference as a sample of the same distribution: five checks per
experiment (outcomes, near-target share, final and initial orientation histograms, converged
tick quartiles), each firing at p < 0.002 under the Dirichlet-multinomial predictive of the
reference (graspsim/batch/regression_checks.py), which bounds the false alarms under pure
numerical noise at 1 % per experiment, and one sign test over the suite's seeds converged in
both runs (their tick counts, paired, at p < 0.002); docs/testing.md gives the false-alarm
and planted-change measurements (``python -m experiments.regression --seed S`` and
``--demonstrate``). Seed by seed the records must equal the reference's only on the
reference's platform (the fingerprint); elsewhere the differing seeds are reported by a skip,
as information.
"""

from __future__ import annotations

import math

import pytest
from scipy.stats import betabinom

from graspsim.batch.references import (
    REFERENCE_DIR,
    REGRESSION_EXPERIMENTS,
    REGRESSION_TRIALS,
    checks,
    load_reference,
    run_reduced,
)
from graspsim.batch.regression_checks import (
    ALPHA,
    CHECKS,
    DRAWS,
    check_run,
    converged_pairs,
    differing_seeds,
    paired_tick_shift,
    predictive_p_value,
)
from graspsim.fingerprint import platform_fingerprint
from graspsim.trial import TrialConfig


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[dict, list[dict]]]:
    root = tmp_path_factory.mktemp("regression")
    return {name: run_reduced(name, root / name, workers=2) for name in REGRESSION_EXPERIMENTS}


def _describe(result) -> str:
    ref = dict(zip(result.categories, result.reference, strict=True))
    obs = dict(zip(result.categories, result.observed, strict=True))
    return f"{result.name}: {obs} against the reference's {ref} (p = {result.p_value:.2g})"


@pytest.mark.parametrize("name", list(REGRESSION_EXPERIMENTS))
def test_the_reduced_run_is_a_sample_of_the_reference_distribution(runs, name):
    _, records = runs[name]
    assert len(records) == REGRESSION_TRIALS
    fired = [r for r in checks(name, records) if r.fired]
    regenerate = load_reference(name)["regenerate"]
    assert not fired, (
        f"{name}: " + "; ".join(map(_describe, fired)) + f" (a deliberate change? {regenerate})"
    )


def test_the_converged_tick_counts_do_not_shift_seed_by_seed(runs):
    """The suite's sign test: over every experiment's seeds converged in both runs, a tick
    count is as likely to come out higher as lower under numerical noise; a slower or faster
    law moves them all one way (``python -m experiments.regression --demonstrate``)."""
    pairs = [
        pair
        for name in REGRESSION_EXPERIMENTS
        for pair in converged_pairs(load_reference(name)["trials"], runs[name][1])
    ]
    higher, lower, p_value = paired_tick_shift(pairs)
    assert p_value >= ALPHA, f"{higher} slower and {lower} faster of {len(pairs)} seeds"


@pytest.mark.parametrize("name", list(REGRESSION_EXPERIMENTS))
def test_on_the_reference_platform_each_seed_gives_the_reference_record(runs, name):
    reference = load_reference(name)
    differing = differing_seeds(reference["trials"], runs[name][1])
    here, there = platform_fingerprint(), reference["platform"]
    if here["id"] != there["id"]:
        pytest.skip(
            f"information: platform {here['id']} is not the reference's {there['id']} "
            f"(simd {here['simd']} / {there['simd']}, blas {here['blas']} / {there['blas']}); "
            f"{len(differing)} of {REGRESSION_TRIALS} seeds differ: {differing}"
        )
    assert not differing, f"{name}: seeds {differing} differ ({reference['regenerate']})"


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


def test_references_are_committed_with_their_platform():
    for name in REGRESSION_EXPERIMENTS:
        reference = load_reference(name)
        assert (REFERENCE_DIR / f"{name}.json").exists(), name
        assert {"id", "simd", "blas", "packages"} <= set(reference["platform"])
        assert [t["seed"] for t in reference["trials"]][:REGRESSION_TRIALS] == list(
            range(REGRESSION_TRIALS)
        )


# -- the statistics, on hand-computed cases -----------------------------------------------------


def _exact_two_category_p(reference: tuple[int, int], observed: tuple[int, int]) -> float:
    """Two categories: the Dirichlet-multinomial predictive is beta-binomial(n, a+1/2, b+1/2);
    the p-value sums the pmf of every count at most as likely as the observed one."""
    n = sum(observed)
    dist = betabinom(n, reference[0] + 0.5, reference[1] + 0.5)
    pmf = dist.pmf(range(n + 1))
    return float(pmf[pmf <= pmf[observed[0]] * (1 + 1e-9)].sum())


@pytest.mark.parametrize(
    ("reference", "observed"),
    [((36, 4), (9, 1)), ((36, 4), (5, 5)), ((20, 20), (10, 0)), ((0, 40), (3, 7))],
)
def test_the_p_value_is_the_beta_binomial_tail_for_two_categories(reference, observed):
    exact = _exact_two_category_p(reference, observed)
    spread = 4 * math.sqrt(max(exact * (1 - exact), 1 / DRAWS) / DRAWS)
    assert abs(predictive_p_value(reference, observed) - exact) <= spread + 1 / DRAWS


def test_a_check_fires_on_a_shifted_distribution_and_not_on_the_same_one():
    def trial(seed, outcome, ticks, final):
        return {
            "seed": seed,
            "outcome": outcome,
            "ticks": ticks,
            "orientation_initial": 0.1 * (seed % 15),
            "orientation_final": final,
        }

    reference = [trial(s, "converged", 300 + 10 * s, 1.5) for s in range(36)]
    reference += [trial(36 + s, "timeout", 3000, 0.7) for s in range(4)]
    same = reference[0:36:4] + reference[36:37]  # every fourth converged trial, one timeout
    assert not any(r.fired for r in check_run(reference, same, math.pi / 2, 0.25))
    # Twice the ticks (a slower law): every converged trial past the reference's third quartile.
    slow = [dict(r, ticks=2 * r["ticks"]) if r["outcome"] == "converged" else r for r in same]
    fired = {r.name for r in check_run(reference, slow, math.pi / 2, 0.25) if r.fired}
    assert fired == {"converged ticks"}
    assert len(CHECKS) * ALPHA <= 0.01


def test_the_sign_test_fires_when_every_seed_slows_and_not_on_balanced_noise():
    # 12 seeds all slower: two-sided p = 2 / 2**12 = 4.9e-4 < 0.002; 6 up, 6 down: p = 1.
    assert paired_tick_shift([(100, 150)] * 12) == (12, 0, pytest.approx(2 / 2**12))
    assert paired_tick_shift([(100, 101)] * 6 + [(100, 99)] * 6 + [(5, 5)] * 9)[2] == 1.0
    reference = [{"seed": 1, "outcome": "converged", "ticks": 10}]
    reference.append({"seed": 2, "outcome": "timeout", "ticks": 3000})
    run = [dict(r, ticks=r["ticks"] + 1) for r in reference]
    assert converged_pairs(reference, run) == [(10, 11)]
