"""The top-face escape, eq. (5'), in the closed loop (issue 31, item 3): three-contact towel-roll
starts with one pad on the roll's top face, which the paper's eq. 25 walks into the lengthwise
grasp (`blocked` at 1.54-1.56 rad: tests/reference/towel_roll_3.json has seeds 1, 2, 4, 13 and
14 so), converge to the top grasp (orientation within 0.3 rad of 0) with the escape.

A statistic over six such starts, with a margin from sampling: measured on this machine, 6 of
these 6 converged at the top grasp (and 35 and 31 of the 40 trials of seed bases 0 and 11,
docs/results.md). At least 4 of 6 must: at p = 0.85 the chance of fewer is 4.7 %; at the paper
law's rate on these starts (1 of 6 in the reference, seed 7) the chance of reaching 4 is 0.9 %.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from controllers.approx_null_space_law import TOP_FACE_PHASE
from graspsim.trial import TrialConfig
from graspsim.trial.run import run_trial

#: Seeds of seed base 0 whose three-contact start put a pad on the top face.
SEEDS = (1, 2, 4, 7, 13, 14)


def _trial(seed: int) -> tuple[str, float, bool]:
    config = TrialConfig(contacts=3, validate=False, law_params={"top_escape": True})
    record = run_trial(config, seed)
    escaped = any(frame["mode"] == TOP_FACE_PHASE for frame in record.trace)
    return record.outcome, record.orientation_final, escaped


@pytest.fixture(scope="module")
def trials() -> list[tuple[str, float, bool]]:
    with ProcessPoolExecutor(2) as pool:
        return list(pool.map(_trial, SEEDS))


def test_starts_on_the_top_face_converge_to_the_top_grasp(trials):
    top = [outcome == "converged" and angle < 0.3 for outcome, angle, _ in trials]
    assert sum(top) >= 4, trials
    # the escape acted: every such start but at most one went through it
    assert sum(escaped for _, _, escaped in trials) >= len(SEEDS) - 1, trials


def test_the_converged_grasps_are_not_lengthwise(trials):
    angles = [angle for outcome, angle, _ in trials if outcome == "converged"]
    assert angles and np.max(angles) < 0.3, trials
