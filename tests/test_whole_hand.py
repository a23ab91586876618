"""Whole-hand-aware synthesis: broad starts like the paper's, avoidance that turns the paper's
palm and finger-link collisions into grasps, and the record of where control started."""

from __future__ import annotations

import math

import numpy as np
import pytest

from graspsim.orientation import hand_orientation
from graspsim.trial import TrialConfig, run_trial

#: Towel-roll starts below π/4 (0.74, 0.43, 0.48, 0.14 rad), in the order tried. On this machine
#: the first, seed 3, shows it: without avoidance F3's distal link hits the roll at tick 167,
#: with avoidance the trial converges orthogonal to the axis (432 ticks). Which start does
#: differs between machines, so the test takes the first that does. Per small-angle start,
#: P(a distal link hits without avoidance and the start converges with it) ≈ 0.8 (seeds 0-19,
#: 2026-12-15: 4 of their 5 small-angle starts; the fifth, 0.41 rad, times out both ways), so
#: all four fail with probability ≈ 0.2⁴ = 2e-3 under numerical noise alone; ≈ 6 % if it were
#: as low as 0.5.
SMALL_ANGLE_STARTS = (3, 18, 5, 9)
START_SEEDS = range(40)
#: The start tests below count starts (placement and closing, no control: ``max_ticks=1``) on
#: either side of thresholds. They hold on any machine: the starts of seeds 0-39 differ by at
#: most 5e-7 rad between OpenBLAS's Haswell and Sandybridge kernels (``OPENBLAS_CORETYPE``,
#: measured 2026-12-15; 3e-13 rad for three contacts), and the start nearest a threshold is
#: 5.7e-3 rad from it (π/8; π/4: 1.8e-2, 3π/8: 4.7e-2), 10⁴ times as far.


@pytest.fixture(scope="module")
def two_contact_starts():
    config = TrialConfig(object="towel_roll", contacts=2, max_ticks=1, validate=False)
    return [run_trial(config, seed) for seed in START_SEEDS]


def test_two_contact_starts_spread_over_the_quarter_circle(two_contact_starts):
    """Fig. 4a: starts broad over [0, π/2]. Targets: >= 25 % below π/4, >= 10 % below π/8.
    Measured on seeds 0-39: 17/40 (42 %) and 5/40 (12 %); the full-size 58 trials: 24 and 10."""
    starts = np.array([r.orientation_initial for r in two_contact_starts])
    assert np.isfinite(starts).all()
    assert np.mean(starts < math.pi / 4) >= 0.25
    assert np.mean(starts < math.pi / 8) >= 0.10
    assert np.mean(starts > 3 * math.pi / 8) >= 0.25  # and near-orthogonal starts remain


def test_initial_contacts_give_the_start_orientation(two_contact_starts):
    """``initial_contacts`` (object frame) recompute ``orientation_initial``."""
    for record in two_contact_starts[:10]:
        positions = {c["finger"]: np.array(c["position"]) for c in record.initial_contacts}
        assert "f3" in positions and positions.keys() & {"f1", "f2"}, record.seed
        pair = [positions[f] for f in ("f1", "f2") if f in positions]
        virtual = np.array([np.mean(pair, axis=0), positions["f3"]])
        # The object frame's z is the major axis; the true contacts are force-weighted, so the
        # two-member virtual finger is only approximately their mean.
        recomputed = hand_orientation(virtual, np.array([0.0, 0.0, 1.0]))
        assert recomputed == pytest.approx(record.orientation_initial, abs=0.05), record.seed


def test_three_contact_starts_stay_centred_near_one_radian():
    """Fig. 6a: three-contact starts near 1 rad (measured median 0.92 on seeds 0-39)."""
    config = TrialConfig(object="towel_roll", contacts=3, max_ticks=1, validate=False)
    starts = np.array([run_trial(config, seed).orientation_initial for seed in range(10)])
    starts = starts[np.isfinite(starts)]
    assert len(starts) >= 8
    assert 0.75 <= np.median(starts) <= 1.25


def test_a_small_angle_start_collides_without_avoidance_and_converges_with_it():
    """The same small-angle start (the same draw: the starts agree within 0.05 rad, the
    whole-hand-aware close lands the pads a little differently) stops on a distal link's
    contact with the paper's procedure and converges orthogonal to the axis with avoidance, for
    the first of SMALL_ANGLE_STARTS that does (see there). Every link contact of the full-size
    runs without avoidance is a distal link's (29 of 29), so that is asserted of each."""
    config = TrialConfig(object="towel_roll", contacts=2, validate=False)
    paper_config = TrialConfig(object="towel_roll", contacts=2, validate=False, avoidance=False)
    tried = []
    for seed in SMALL_ANGLE_STARTS:
        paper = run_trial(paper_config, seed)
        assert paper.orientation_initial < math.pi / 4, seed
        if paper.outcome != "palm_collision":
            tried.append(f"seed {seed}: {paper.outcome} without avoidance")
            continue
        assert "distal_link" in paper.reason, (seed, paper.reason)  # the record names the link
        record = run_trial(config, seed)
        assert record.orientation_initial == pytest.approx(paper.orientation_initial, abs=0.05)
        if record.outcome == "converged":
            assert abs(record.orientation_final - math.pi / 2) < 0.2
            return
        tried.append(f"seed {seed}: collided without avoidance, {record.outcome} with it")
    pytest.fail("no small-angle start showed it: " + "; ".join(tried))
