"""The portable regression's statistics: is a reduced run of an experiment a draw from the same
distribution as its reference run?

Across machines the closed loop is chaotic (docs/design.md, Determinism): a last-bit difference
sends a trial down another path within a few hundred ticks, so a seed's outcome, tick count and
final orientation are, on another machine, fresh draws from the experiment's distribution. What
is portable is that distribution. Four checks sort the trials of the reference run and of the
reduced run into categories (outcomes; near-target; final-orientation bins; tick bins) and ask
how likely the reduced run's counts are if its trials came from the reference's process; the
fifth compares the start orientations' distributions (two-sample Kolmogorov-Smirnov).

Model: the reference's ``R`` trials give the category probabilities a posterior
``Dirichlet(c_ref + 1/2)`` (Jeffreys' prior); the reduced run's ``n`` counts are then
Dirichlet-multinomial. The p-value is the predictive probability of counts at most as likely as
those observed (the exact multinomial test's ordering, with the reference's own sampling spread
folded in), from :data:`DRAWS` draws of a fixed generator, so the same counts always give the same
p-value. A check fires when ``p < ALPHA``; with the :data:`CHECKS` five checks of an experiment
Bonferroni bounds its false-alarm rate under pure numerical noise by ``5 · ALPHA = 1 %``. The
reduced run's seeds are the reference's first ``n``; their trials are, on another machine,
correlated with the reference's rather than independent of it, which only lowers that rate.

One check pools the suite: the same seeds' tick counts, paired (:func:`paired_tick_shift`, a
sign test at p < ALPHA): a slower or faster law moves every converged trial's tick count the same
way, a shift the categorical checks of ten trials cannot resolve within the wide spread of tick
counts across seeds.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import gammaln

#: Per-check significance: five checks per experiment give <= 1 % false alarms by Bonferroni.
ALPHA = 0.002
#: Monte Carlo draws of the predictive (resolution 1/DRAWS, far below ALPHA).
DRAWS = 40_000
#: The generator of the draws (fixed: a check's p-value depends on its counts alone).
DRAW_SEED = 20261217
#: Orientation bins: ten over [0, π/2], as the paper's histograms.
ORIENTATION_EDGES = np.linspace(0.0, math.pi / 2, 11)


@dataclass(frozen=True)
class CheckResult:
    """One check of one experiment: the categories, the counts of both runs, the p-value."""

    name: str
    categories: list[str]
    reference: list[int]
    observed: list[int]
    p_value: float

    @property
    def fired(self) -> bool:
        return self.p_value < ALPHA

    def to_json(self) -> dict:
        return {
            "check": self.name,
            "categories": self.categories,
            "reference": self.reference,
            "observed": self.observed,
            "p_value": self.p_value,
            "fired": self.fired,
        }


def _dm_logpmf(counts: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Log pmf of Dirichlet-multinomial ``counts`` (rows) with concentration ``alpha``, without
    the terms that depend on the total only (constant across rows of one total)."""
    return np.sum(gammaln(counts + alpha) - gammaln(alpha) - gammaln(counts + 1), axis=-1)


def predictive_p_value(reference: Sequence[int], observed: Sequence[int]) -> float:
    """The probability, under the Dirichlet-multinomial predictive of ``reference`` (Jeffreys'
    prior), of counts of the same total at most as likely as ``observed``."""
    ref = np.asarray(reference, dtype=float)
    obs = np.asarray(observed, dtype=float)
    n = int(obs.sum())
    if n == 0:
        return 1.0
    alpha = ref + 0.5
    rng = np.random.default_rng(DRAW_SEED)
    probabilities = rng.dirichlet(alpha, size=DRAWS)
    draws = rng.multinomial(n, probabilities).astype(float)
    observed_log = _dm_logpmf(obs, alpha)
    drawn_log = _dm_logpmf(draws, alpha)
    at_most = int(np.count_nonzero(drawn_log <= observed_log + 1e-9))
    return (at_most + 1) / (DRAWS + 1)


def _categorical(
    name: str, label: Callable[[dict], str], reference: list[dict], observed: list[dict]
) -> CheckResult:
    ref, obs = Counter(map(label, reference)), Counter(map(label, observed))
    categories = sorted(set(ref) | set(obs))
    ref_counts = [ref.get(c, 0) for c in categories]
    obs_counts = [obs.get(c, 0) for c in categories]
    return CheckResult(
        name, categories, ref_counts, obs_counts, predictive_p_value(ref_counts, obs_counts)
    )


def _finite(records: list[dict], key: str) -> list[float]:
    values = [r.get(key) for r in records]
    return [v for v in values if v is not None and math.isfinite(v)]


def _two_sample(name: str, key: str, reference: list[dict], observed: list[dict]) -> CheckResult:
    """The two-sample Kolmogorov-Smirnov test (exact) of the finite values of ``key``: the
    placement's start is an ordinal quantity, and a narrowed or shifted start distribution moves
    the whole empirical distribution, which the test resolves on ten trials where ten bins
    cannot."""
    from scipy.stats import ks_2samp

    a, b = _finite(reference, key), _finite(observed, key)
    p_value = float(ks_2samp(b, a).pvalue) if len(a) >= 3 and len(b) >= 3 else 1.0
    return CheckResult(name, ["finite values"], [len(a)], [len(b)], p_value)


def _orientation_bin(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "none"
    index = int(np.clip(np.searchsorted(ORIENTATION_EDGES, value, side="right") - 1, 0, 9))
    return f"bin {index}"


def _tick_edges(reference: list[dict]) -> np.ndarray:
    """Quartiles of the reference's converged tick counts (three edges, four bins)."""
    ticks = [r["ticks"] for r in reference if r["outcome"] == "converged"]
    if len(ticks) < 4:
        return np.zeros(0)
    return np.quantile(np.asarray(ticks, dtype=float), [0.25, 0.5, 0.75])


def check_run(
    reference: list[dict], observed: list[dict], target: float, tolerance: float
) -> list[CheckResult]:
    """The checks of a reduced run's trial records ``observed`` against the reference run's
    ``reference`` (each: ``outcome``, ``ticks``, ``orientation_initial``,
    ``orientation_final``); ``target ± tolerance`` is where converged grasps should end."""

    def near(r: dict) -> str:
        if r["outcome"] != "converged":
            return "not converged"
        value = r.get("orientation_final")
        close = value is not None and math.isfinite(value) and abs(value - target) <= tolerance
        return "near target" if close else "converged elsewhere"

    edges = _tick_edges(reference)

    def ticks(r: dict) -> str:
        if r["outcome"] != "converged":
            return "not converged"
        return f"quartile {int(np.searchsorted(edges, r['ticks'], side='right')) + 1}"

    return [
        _categorical("outcomes", lambda r: r["outcome"], reference, observed),
        _categorical("near target", near, reference, observed),
        _categorical(
            "final orientation",
            lambda r: _orientation_bin(r.get("orientation_final")),
            reference,
            observed,
        ),
        _two_sample("initial orientation", "orientation_initial", reference, observed),
        _categorical("converged ticks", ticks, reference, observed),
    ]


#: The checks :func:`check_run` makes of each experiment.
CHECKS = (
    "outcomes",
    "near target",
    "final orientation",
    "initial orientation",
    "converged ticks",
)


def differing_seeds(reference: list[dict], observed: list[dict], tick_share: float = 0.0) -> list:
    """Seeds whose outcome, tick count (beyond ``tick_share`` of it) or final orientation differ
    between two runs' records (the exact comparison, meaningful on the reference's platform)."""
    by_seed = {r["seed"]: r for r in reference}
    differing = []
    for r in observed:
        ref = by_seed.get(r["seed"])
        if ref is None:
            continue
        same_orientation = _same(ref.get("orientation_final"), r.get("orientation_final"))
        if (
            ref["outcome"] != r["outcome"]
            or abs(ref["ticks"] - r["ticks"]) > tick_share * max(ref["ticks"], 1)
            or not same_orientation
        ):
            differing.append(r["seed"])
    return differing


def _same(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.isfinite(a) == math.isfinite(b)
    return abs(a - b) <= 1e-9


def paired_tick_shift(pairs: Sequence[tuple[int, int]]) -> tuple[int, int, float]:
    """The sign test of the converged trials' tick counts, seed by seed: ``pairs`` of
    (reference ticks, run ticks) of seeds converged in both. Under numerical noise a seed's
    trial is the reference's up to a last bit, so its tick count is as likely to come out higher
    as lower (measured: 9 higher and 10 lower of 52 pairs with other BLAS kernels, 9 and 13
    with a 1e-12 rad jitter, the rest equal); a change of the law's pace moves them all one way.
    Returns (higher, lower, two-sided binomial p-value over the pairs that changed)."""
    from scipy.stats import binomtest

    higher = sum(run > ref for ref, run in pairs)
    lower = sum(run < ref for ref, run in pairs)
    if higher + lower == 0:
        return 0, 0, 1.0
    return higher, lower, float(binomtest(higher, higher + lower, 0.5).pvalue)


def converged_pairs(reference: list[dict], observed: list[dict]) -> list[tuple[int, int]]:
    """(reference ticks, run ticks) of the seeds converged in both runs."""
    by_seed = {r["seed"]: r for r in reference}
    return [
        (by_seed[r["seed"]]["ticks"], r["ticks"])
        for r in observed
        if r["outcome"] == "converged" and by_seed.get(r["seed"], {}).get("outcome") == "converged"
    ]
