"""The force loop in the closed loop (docs/design.md 1.2.1): statistics over several seeds, none
on one seed's path.

- A held, sliding contact under the scheduled loop (``force_loop="scheduled"``) shows no
  period-2 (25 Hz) oscillation: the period-2 amplitude of the fingers' sensed normal forces over
  the ticks they slide stays under stated bounds over several seeds (with the servo lead on
  every joint it does not).
- Free towel rolls from rim-straddling starts (one pad on the top face, the other low on the
  side: the starts that used to knock the roll over) converge upright in most trials.
"""

from __future__ import annotations

import numpy as np
import pytest

from graspsim.force_plant import period2_amplitude
from graspsim.trial import TrialConfig, run_trial

#: Held towel roll, two contacts: six seeds of the default base, their first 300 ticks.
SLIDING_SEEDS = (0, 1, 2, 3, 4, 5)
SLIDING_TICKS = 300
#: A finger slides on a tick the law commands it faster than this (m/s).
SLIDING_SPEED = 1e-3
#: Bounds on the fingers' period-2 amplitudes while they slide (N), their median and largest.
#: Measured on these seeds with the default loop: median 0.057, largest 0.10 (10 fingers); with
#: the servo lead on every joint (``servo_lead="all"``, the landed loop's): median 0.10, largest
#: 0.20, the contacts of two seeds lost within 4 ticks.
PERIOD2_MEDIAN = 0.08
PERIOD2_LARGEST = 0.15


def _sliding_forces(trace: list[dict], finger: int) -> np.ndarray:
    """The finger's sensed normal force over the ticks it is commanded to slide, 0 N where it
    senses no contact (a contact that makes and breaks every other tick is a period-2
    oscillation too)."""
    forces = []
    for frame in trace:
        if np.linalg.norm(frame["commanded_velocities"][finger]) > SLIDING_SPEED:
            active = frame["sensed_active"][finger]
            normal = frame["sensed_normals"][finger]
            forces.append(float(-frame["sensed_forces"][finger] @ normal) if active else 0.0)
    return np.asarray(forces)


def test_a_held_sliding_contact_has_no_period_2_oscillation():
    config = TrialConfig(max_ticks=SLIDING_TICKS, validate=False, force_loop="scheduled")
    amplitudes = []
    for seed in SLIDING_SEEDS:
        record = run_trial(config, seed)
        for finger in (0, 2):  # F1 (F2 its partner) against F3
            forces = _sliding_forces(record.trace, finger)
            if len(forces) >= 20:
                amplitudes.append(period2_amplitude(forces))
    assert len(amplitudes) >= len(SLIDING_SEEDS)  # most fingers slid long enough
    assert np.median(amplitudes) < PERIOD2_MEDIAN, amplitudes
    assert max(amplitudes) < PERIOD2_LARGEST, amplitudes


#: Rim-straddling starts: the start's hand orientation (the contact line's angle to the roll's
#: axis) below this (rad), found among the first SCAN seeds of the default base by their
#: placement and closing alone; the first STARTS of them run to an outcome, free-standing.
RIM_ANGLE = 0.7
SCAN = 40
STARTS = 6
#: How many must converge upright (within 0.2 rad of π/2, object tipped neither over nor away).
#: Measured: on the free roll's runs of docs/results.md the starts below 0.7 rad converge in
#: about 90 % of trials (landed before the force loop: under 20 %); at p = 0.9 the chance that 6
#: trials give fewer than 4 is 1.6 %, at p = 0.2 the chance of 4 or more is 1.7 %.
AT_LEAST = 4


@pytest.fixture(scope="module")
def rim_straddling_seeds() -> list[int]:
    probe = TrialConfig(hold_object=False, max_ticks=1, validate=False)
    seeds = []
    for seed in range(SCAN):
        if run_trial(probe, seed).orientation_initial < RIM_ANGLE:
            seeds.append(seed)
        if len(seeds) == STARTS:
            break
    assert len(seeds) == STARTS, f"only {len(seeds)} rim-straddling starts in {SCAN} seeds"
    return seeds


def test_free_towel_rolls_from_rim_straddling_starts_converge_upright(rim_straddling_seeds):
    config = TrialConfig(hold_object=False, validate=False)
    upright = []
    for seed in rim_straddling_seeds:
        record = run_trial(config, seed)
        converged = record.outcome == "converged"
        orthogonal = abs(record.orientation_final - np.pi / 2) < 0.2
        standing = not record.object_motion["tipped"]
        upright.append(bool(converged and orthogonal and standing))
    assert sum(upright) >= AT_LEAST, list(zip(rim_straddling_seeds, upright, strict=True))
