"""The parallel-opposition escape (eq. 5) in the closed loop.

With the default tolerance (normals parallel within a sine of 1e-2, 0.57°) the escape never runs
on sensed contacts: the sensed normals carry about 1.4° of noise (README, contact sensing), so
two sensed normals are never that parallel (no hit in the trials of detergent-bottle seeds 0-11
with 3 contacts). ``law_params={"parallel_tol": ...}`` widens it; this test runs the one trial
found by a search over detergent seeds 0-3 at ``parallel_tol`` 0.3 (seed 2: 5 escape ticks of
250) and checks that the trial's law goes through eq. 5 there, and not at the default."""

from __future__ import annotations

from collections import Counter

from controllers.opposition import PARALLEL_TOL
from graspsim.trial import TrialConfig, TrialObserver, run_trial

ESCAPE = "escape (eq. 5)"


class Modes(TrialObserver):
    """Counts the law's mode per control tick."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def tick(self, tick) -> None:
        self.counts[tick.mode] += 1


def _modes(**law_params: float) -> Counter[str]:
    config = TrialConfig(
        object="detergent_bottle", contacts=3, max_ticks=300, law_params=law_params
    )
    modes = Modes()
    run_trial(config, 2, [modes])
    return modes.counts


def test_a_wide_tolerance_sends_a_trial_through_the_escape():
    tol = 0.3  # 17°: 30 times the default
    assert tol == 30 * PARALLEL_TOL
    assert _modes(parallel_tol=tol)[ESCAPE] > 0


def test_at_the_default_tolerance_sensed_normals_never_escape():
    counts = _modes()
    assert counts[ESCAPE] == 0 and sum(counts.values()) > 0
