"""The force loop's plant (graspsim/force_plant.py): the pure functions of the loop model on
hand-computed inputs, and, on several seeds' held towel rolls, that the proportional loop's
measured step response has the time constant the measured stiffness predicts, that the chain's
elements add up to the commanded motion, and that the default force loop holds a contact
without a period-2 (25 Hz) oscillation."""

from __future__ import annotations

import numpy as np
import pytest

from graspsim import force_plant as fp
from graspsim.contact_sensing import SensedContacts
from graspsim.trial import TrialConfig
from graspsim.trial.force_schedule import tipping_moment

#: The loop under test: the scheduled force loop (the free-standing object's), on held rolls.
SCHEDULED = TrialConfig(force_loop="scheduled").force_loop_settings()
#: The seeds of the simulated tests: six placements of the held towel roll, two contacts.
SEEDS = (0, 1, 2, 3, 4, 5)

# -- the pure functions -------------------------------------------------------------------------


def test_period2_amplitude_of_hand_computed_series():
    # A pure alternation c + a (−1)^k: its amplitude a.
    assert fp.period2_amplitude(0.8 + 0.3 * (-1.0) ** np.arange(9)) == pytest.approx(0.3)
    # A constant and a linear trend have no period-2 component.
    assert fp.period2_amplitude(np.full(7, 1.2)) == pytest.approx(0.0, abs=1e-15)
    assert fp.period2_amplitude(0.5 + 0.01 * np.arange(20)) == pytest.approx(0.0, abs=1e-15)
    # An impulse [0, 0, 1, 0, 0]: second differences −0.5, 1, −0.5, RMS √0.5, half of it.
    assert fp.period2_amplitude([0, 0, 1, 0, 0]) == pytest.approx(np.sqrt(0.5) / 2)
    with pytest.raises(ValueError, match="at least 3"):
        fp.period2_amplitude([1.0, 2.0])


def test_model_response_hand_computed():
    # g = 0.5 from F_0 = 0 to N* = 1: the error halves every tick.
    assert fp.model_response(0.0, 1.0, 0.5, 4) == pytest.approx([0, 0.5, 0.75, 0.875])
    # One tick of delay: the same, one tick later.
    assert fp.model_response(0.0, 1.0, 0.5, 4, delay=1) == pytest.approx([0, 0, 0.5, 0.75])
    # PI, r = dt/T_i = 0.5: e = −1; e1 = −1 − 0.5 (−1 + 0.5 (−1)) = −0.25;
    # e2 = −0.25 − 0.5 (−0.25 + 0.5 (−1.25)) = 0.1875 (an overshoot).
    assert fp.model_response(0.0, 1.0, 0.5, 3, integral=0.5) == pytest.approx([0, 0.75, 1.1875])


def test_time_constant_and_lead_factor_hand_computed():
    assert fp.time_constant(1.0 - np.exp(-1.0)) == pytest.approx(1.0)
    assert fp.time_constant(0.06) == pytest.approx(-1.0 / np.log(0.94))
    assert fp.time_constant(0.0) == np.inf
    assert np.isnan(fp.time_constant(1.0)) and np.isnan(fp.time_constant(-0.1))
    # The fingers' servos: ℓ = (0.2 + 0.02) / 8 = 27.5 ms, at dt = 20 ms 1 + 2.75 = 3.75.
    assert fp.lead_factor(0.0275, 0.02) == pytest.approx(3.75)


def test_servo_leads_from_the_model(robot_mj):
    names = [robot_mj.actuator(a).name for a in range(robot_mj.nu)]
    leads = dict(zip(names, fp.servo_leads(robot_mj), strict=True))
    assert leads["wam_a1"] == pytest.approx((150 + 1.0) / 2000)  # kv + damping over kp
    assert leads["bhand_f3"] == pytest.approx((0.2 + 0.02) / 8)
    assert fp.lead_factor(leads["wam_a2"], 0.02) == pytest.approx(8.55)


def test_fit_step_recovers_an_exponential_and_its_delay():
    k = np.arange(60)
    exact = 1.0 - 0.5 * 0.9**k
    fit = fp.fit_step(exact)
    assert (fit.delay, fit.tau) == (0, pytest.approx(-1.0 / np.log(0.9), rel=1e-6))
    assert (fit.final, fit.initial) == (pytest.approx(1.0), pytest.approx(0.5))
    assert fit.rms == pytest.approx(0.0, abs=1e-6)
    late = 1.0 - 0.5 * 0.9 ** np.maximum(k - 1, 0)
    assert fp.fit_step(late).delay == 1
    assert fp.fit_step(late).tau == pytest.approx(-1.0 / np.log(0.9), rel=1e-6)
    with pytest.raises(ValueError, match="at least 4"):
        fp.fit_step([0.0, 1.0, 1.0])


def test_overshoot_hand_computed():
    assert fp.overshoot([0.0, 1.2, 1.0], 1.0) == pytest.approx(0.2)
    assert fp.overshoot([0.0, 0.5, 0.9, 1.0], 1.0) == 0.0
    assert fp.overshoot([1.0, 0.4, 0.5], 0.5) == pytest.approx(0.2)  # a step down


def test_moment_parts_hand_computed_and_the_schedule_moment():
    base = np.zeros(3)
    # One contact 0.1 m above the base, outward normal +x, force (−1, 0.5, 0.3): normal part
    # (−1, 0, 0) → moment (0, −0.1, 0); friction part, horizontal (0, 0.5, 0) → (−0.05, 0, 0).
    positions = np.array([[0, 0, 0.1], [0.3, 0, 0.1], [0, 0, 0]], dtype=float)
    normals = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    forces = np.array([[-1, 0.5, 0.3], [5, 5, 5], [0, 0, 0]], dtype=float)
    active = np.array([True, False, False])
    total, normal, tangential = fp.moment_parts(positions, normals, forces, active, base)
    assert (normal, tangential) == (pytest.approx(0.1), pytest.approx(0.05))
    assert total == pytest.approx(np.hypot(0.1, 0.05))
    sensed = SensedContacts(positions, normals, np.ones(3), forces, np.zeros(3), active)
    assert total == pytest.approx(tipping_moment(sensed, base))


def test_compare_loop_on_a_model_response():
    # Two contacts of 600 N/m in series: g = 0.005 × 0.02 × 600 = 0.06; a measured response
    # that is the model's own gives a ratio of 1 and no model error.
    chain = [
        fp.ContactStiffness(7, finger, 1.0, 0.6, {"pad contact": 1e-3}) for finger in ("f1", "f3")
    ]
    forces = fp.model_response(0.5, 1.0, 0.06, 100)
    steps = [fp.StepResponse(7, finger, 1.0, forces, 0.0) for finger in ("f1", "f3")]
    loop = fp.compare_loop(chain, steps, 0.005, 0.02)
    assert loop.gain == pytest.approx(0.06)
    assert loop.ratio == pytest.approx(1.0, rel=1e-4)
    assert loop.model_rms[0] == pytest.approx(0.0, abs=1e-12) and loop.isolated
    summary = fp.summarise_loops([loop])
    assert (summary.isolated, summary.delay) == (1, 0)


def test_period2_table_counts_limit_cycles():
    runs = [
        fp.Period2Run(0, "none", 0.005, 0.002, 0.01, 0.0),
        fp.Period2Run(1, "none", 0.005, 0.5, 0.5, 0.0),
        fp.Period2Run(2, "none", 0.005, 0.003, 0.01, 0.0),
        fp.Period2Run(0, "all", 0.01, np.nan, np.nan, np.nan, stopped=True),
    ]
    none, everything = fp.period2_table(runs, 0.005)
    assert (none.factor, none.amplitude, none.cycles, none.runs) == (1.0, 0.003, 1, 3)
    assert (everything.servo_lead, everything.factor, everything.runs) == ("all", 2.0, 0)


# -- on the simulated plant ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def plant() -> tuple[list, list]:
    """Each seed's chain (setpoints 0.7 and 1.3 N) and its proportional loop's step response
    (0.5 → 1.0 N, servo_lead none, the integral term off), TrialConfig's other defaults."""
    config = TrialConfig(hold_object=True, force_loop="scheduled")
    chains = [fp.measure_stiffness(seed, config=config) for seed in SEEDS]
    loops = [fp.loop_comparison(s, config, c) for s, c in zip(SEEDS, chains, strict=True) if c]
    return chains, [loop for loop in loops if loop is not None]


def test_isolated_step_time_constant_agrees_with_the_model(plant):
    """The median over the isolated seeds (a QP bound or row held on at most 10 % of the
    step's ticks) of τ_fit / τ_model lies within 1 ± 0.25.

    τ_model = −1/ln(1 − g), g = k_a dt K_series from the same seed's measured chain (the mean
    over its contacts); τ_fit the exponential fitted to the mean force of its contacts. The
    margin, from 24 seeds measured on 2026-12-22 (seeds 0-23, 23 isolated): per-seed ratios
    median 1.01, quartiles 0.97 and 1.06, SD 0.11; resampling six seeds, their median has an
    SD of 0.04 and a 99.9 % range of 0.82-1.24, so 0.25 is about six SD of that median (the
    lower tail is the heavier one: a slow or fast seed, e.g. 0.80 on seed 0, 1.34 on seed 5).
    """
    _, loops = plant
    isolated = [loop.ratio for loop in loops if loop.isolated]
    assert len(isolated) >= 4, [(loop.seed, loop.constrained) for loop in loops]
    assert abs(np.median(isolated) - 1.0) <= 0.25, [(lp.seed, lp.ratio) for lp in loops]


def test_the_elements_add_up_to_the_commanded_motion(plant):
    """Each contact's element deflections (Jacobian-linearised servo errors, pad penetration,
    the object's give) sum to the commanded pad motion along the normal (exact forward
    kinematics of the setpoints) within 5 % (measured: within 2 % on seeds 0-5)."""
    chains, _ = plant
    contacts = [contact for chain in chains for contact in chain]
    assert len(contacts) >= 2 * (len(SEEDS) - 1)
    worst = max(abs(c.total / c.commanded - 1.0) for c in contacts)
    assert worst < 0.05, worst


def test_scheduled_force_loop_has_no_period2_component_on_a_held_contact():
    """With the scheduled loop's servo lead and the default admittance gain, a contact
    held at 1 N has no period-2 (25 Hz) component above 0.03 N on any of the seeds: measured
    2.0-3.3 mN on seeds 0-15 (the cells' noise floor: 0.61 × their 3 mN σ), against 0.1 N and
    more in the limit cycles that a servo lead or 4 × k_a bring (experiments/force_loop.py)."""
    runs = [
        fp.period2_run(seed, SCHEDULED.servo_lead, TrialConfig.admittance_gain) for seed in SEEDS
    ]
    runs = [run for run in runs if run is not None]
    assert len(runs) >= len(SEEDS) - 1
    assert not any(run.stopped for run in runs)
    assert max(run.amplitude for run in runs) < 0.03, [(r.seed, r.amplitude) for r in runs]
