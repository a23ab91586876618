"""The portable regression's p-value (graspsim/batch/regression_checks.py) against closed forms:
the predictive of the reduced run's counts is Dirichlet-multinomial with concentration the
reference's counts plus Jeffreys' 1/2, and the p-value is its mass on the counts of the same
total at most as likely as the observed ones (here summed exactly, the module's by Monte Carlo).
"""

from __future__ import annotations

import itertools
import math

import pytest

from graspsim.batch.regression_checks import DRAWS, predictive_p_value

#: Jeffreys' prior: half a count added to each category.
JEFFREYS = 0.5


def _agrees(p_value: float, exact: float) -> bool:
    """Within four standard errors of DRAWS Monte Carlo draws (and the 1/DRAWS offset)."""
    spread = 4 * math.sqrt(max(exact * (1 - exact), 1 / DRAWS) / DRAWS)
    return abs(p_value - exact) <= spread + 1 / DRAWS


def _dirichlet_multinomial_pmf(counts: tuple[int, ...], alpha: list[float]) -> float:
    """n! / ∏ k_i! · Γ(A) / Γ(n + A) · ∏ Γ(k_i + α_i) / Γ(α_i), with A = Σ α_i."""
    n, total = sum(counts), sum(alpha)
    log = math.lgamma(n + 1) + math.lgamma(total) - math.lgamma(n + total)
    for k, a in zip(counts, alpha, strict=True):
        log += math.lgamma(k + a) - math.lgamma(a) - math.lgamma(k + 1)
    return math.exp(log)


def _exact_p_value(reference: tuple[int, ...], observed: tuple[int, ...]) -> float:
    """Every count vector of the observed total, enumerated: the predictive's mass on those at
    most as likely as the observed one."""
    alpha = [r + JEFFREYS for r in reference]
    n = sum(observed)
    threshold = _dirichlet_multinomial_pmf(observed, alpha) * (1 + 1e-9)
    masses = [
        _dirichlet_multinomial_pmf((*head, n - sum(head)), alpha)
        for head in itertools.product(range(n + 1), repeat=len(reference) - 1)
        if sum(head) <= n
    ]
    assert math.fsum(masses) == pytest.approx(1.0, abs=1e-12)
    return math.fsum(m for m in masses if m <= threshold)


@pytest.mark.parametrize(
    ("reference", "observed", "exact"),
    [
        # Beta-binomial(2, 2.5, 0.5): P(0, 1, 2 of the first) = 0.5·1.5/12, 2·2.5·0.5/12,
        # 2.5·3.5/12 = 1/16, 5/24, 35/48; the observed 0 is the least likely (a uniform prior,
        # Beta-binomial(2, 3, 1), would give 1·2/20 = 1/10).
        ((2, 0), (0, 2), 1 / 16),
        # Beta-binomial(1, 0.5, 1.5): P(1) = 0.5/2 = 1/4 < P(0) = 3/4 (uniform: 1/3).
        ((0, 1), (1, 0), 1 / 4),
    ],
    ids=["reference_2_0_observed_0_2", "reference_0_1_observed_1_0"],
)
def test_the_two_category_p_value_is_the_jeffreys_beta_binomial_tail(reference, observed, exact):
    assert _exact_p_value(reference, observed) == pytest.approx(exact, rel=1e-12)
    assert _agrees(predictive_p_value(reference, observed), exact)


def test_the_three_category_p_value_is_the_jeffreys_dirichlet_multinomial_tail():
    # An empty reference category: the predictive still gives it the prior's half count, so
    # two observed trials there are unlikely but possible (p ≈ 0.033; a uniform prior: 0.066).
    reference, observed = (4, 4, 0), (1, 1, 2)
    exact = _exact_p_value(reference, observed)
    assert 0.03 < exact < 0.04
    assert _agrees(predictive_p_value(reference, observed), exact)


def test_counts_like_the_references_give_a_large_p_value_and_no_trials_give_one():
    reference, observed = (6, 3, 1), (2, 1, 0)
    exact = _exact_p_value(reference, observed)
    assert exact > 0.5
    assert _agrees(predictive_p_value(reference, observed), exact)
    assert predictive_p_value(reference, (0, 0, 0)) == 1.0
