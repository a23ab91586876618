"""The parallel-opposition escape (eq. 5) in the closed loop.

With the default tolerance (normals parallel within a sine of 1e-2, 0.57°) the escape does not
run on contacts sensed with the cells' noise (about 1.4° on a normal, README, contact sensing);
``law_params={"parallel_tol": ...}`` widens it. These tests do not rest on a trial that happens
to reach parallel opposition (which one does differs from machine to machine): the loop is fed a
constructed state with near-parallel sensed normals, and a real trial is checked only for what
holds on any trajectory, tick by tick."""

from __future__ import annotations

import numpy as np

from controllers import LAW_SPECS
from controllers.opposition import FORCE_TOL, PARALLEL_TOL
from graspsim.contact_sensing import SensedContacts
from graspsim.trial import TrialConfig, TrialObserver, TrialRobot, run_trial
from graspsim.trial.synthesis import synthesize

ESCAPE = "escape (eq. 5)"
#: The sensed normals' tilt in the constructed state: 1.4°, the cells' typical normal error
#: (sine 0.0244: 2.4 times the default tolerance, a twelfth of the wide one, 0.3).
TILT = np.radians(1.4)


class Modes(TrialObserver):
    """The law's mode and the commanded contact velocities of each control tick."""

    def __init__(self) -> None:
        self.ticks = []

    def tick(self, tick) -> None:
        self.ticks.append(tick)


class Cells:
    """Fingertip cells that report the same sensed contacts on every tick (the state under
    test), in place of a trial robot's :class:`ContactSensor`."""

    def __init__(self, sensed: SensedContacts, radius: float) -> None:
        self.sensed, self.radius = sensed, radius

    def read(self, data) -> SensedContacts:
        return self.sensed


def _near_parallel() -> SensedContacts:
    """Three contacts on the two flat faces of a 6 cm thick object: F1 and F2 4 cm apart on the
    face x = +3 cm, normals +x and +x turned by TILT about z; F3 on the face x = −3 cm, normal −x
    turned by TILT about y. All normals parallel within a sine of 0.0244, Σ n ≈ +x (|f| ≈ 1):
    parallel opposition at a tolerance above 0.0244 (Definition 2)."""
    centre = np.array([0.55, 0.0, 0.15])
    positions = centre + np.array([[0.03, 0.02, 0.0], [0.03, -0.02, 0.0], [-0.03, 0.0, 0.0]])
    c, s = np.cos(TILT), np.sin(TILT)
    normals = np.array([[1.0, 0.0, 0.0], [c, s, 0.0], [-c, 0.0, s]])
    return SensedContacts(positions, normals, np.ones(3), -normals, np.zeros(3), np.ones(3, bool))


def _loop_on_constructed_state(**law_params: float) -> list:
    """Three ticks of the trial's synthesis loop (sense, law, hybrid layer, physics) on the
    detergent bottle's scene, the hand at its home pose in free air, the cells reporting
    :func:`_near_parallel`; the ticks the observer saw."""
    config = TrialConfig(object="detergent_bottle", contacts=3, max_ticks=3, validate=False)
    robot = TrialRobot(config, np.random.default_rng(0))
    robot.scene.reset()
    robot.hold(robot.data.qpos[robot.robot.arm_qpos].copy(), 0.0)
    robot.sensor = Cells(_near_parallel(), robot.sensor.radius)
    spec = LAW_SPECS[config.law]
    observer = Modes()
    synthesize(robot, spec, {**spec.closed_loop_params, **law_params}, [observer])
    assert len(observer.ticks) == 3  # nothing in free air stops the loop early
    return observer.ticks


def test_a_wide_tolerance_sends_the_loop_through_the_escape():
    """At ``parallel_tol`` 0.3 every tick is eq. 5: each contact slides tangentially away from
    the centroid of its same-face set, F3 (alone on its face) stays. By hand, in the grasp's
    units (positions over L, the largest contact distance, |r1 − r3| = √(0.06² + 0.02²) =
    0.06325 m): v1 = P1 (r1 − (r1 + r2)/2) / L = (0, 0.02, 0) / L = (0, 0.3162, 0);
    v2 = P2 (0, −0.02, 0) / L = (0.02 sin a cos a, −0.02 cos² a, 0) / L with a = TILT; v3 = 0.
    Commanded: speed_gain 0.03 times that (0.0095 m/s, below the 0.02 m/s cap, so unscaled):
    F1 (0, 9.487, 0) mm/s, F2 (0.232, −9.481, 0) mm/s, F3 0."""
    tol = 0.3  # 17°: 30 times the default
    assert tol == 30 * PARALLEL_TOL
    size = np.hypot(0.06, 0.02)
    a = TILT
    expected = (
        0.03
        / size
        * np.array(
            [
                [0.0, 0.02, 0.0],
                [0.02 * np.sin(a) * np.cos(a), -0.02 * np.cos(a) ** 2, 0.0],
                [0, 0, 0],
            ]
        )
    )
    np.testing.assert_allclose(expected[0, 1], 0.009487, atol=1e-6)  # the hand numbers
    np.testing.assert_allclose(expected[1, :2], [0.000232, -0.009481], atol=1e-6)
    for tick in _loop_on_constructed_state(parallel_tol=tol):
        assert tick.mode == ESCAPE
        np.testing.assert_allclose(tick.commanded, expected, atol=1e-12)


def test_at_the_default_tolerance_the_same_normals_do_not_escape():
    """The same sensed state at the default tolerance (sine 1e-2 < 0.0244): the law's own mode,
    not eq. 5, and other velocities (the force residual's gradient ≈ −Ĵ_fᵀ f with |f| ≈ 1,
    not the escape's spreading of F1 and F2)."""
    ticks = _loop_on_constructed_state()
    escape = 0.03 / np.hypot(0.06, 0.02) * np.array([0.0, 0.02, 0.0])
    for tick in ticks:
        assert tick.mode == LAW_SPECS[TrialConfig().law].name
        assert np.linalg.norm(tick.commanded[0] - escape) > 1e-3


class Opposition(TrialObserver):
    """Per tick: the law's mode, and whether the sensed contacts are in parallel opposition at
    a tolerance, by Definition 2 evaluated here on the tick's sensed normals."""

    def __init__(self, tol: float) -> None:
        self.tol = tol
        self.rows: list[tuple[str, bool]] = []

    def tick(self, tick) -> None:
        sensed = tick.sensed
        normals = sensed.normals[sensed.active]
        parallel = False
        if len(normals) == 3:  # three contacts: each finger its own virtual finger
            sine2 = 1.0 - (normals @ normals[0]) ** 2
            f = normals.sum(axis=0)
            parallel = bool(sine2.max() <= self.tol**2 and f @ f > FORCE_TOL**2)
        self.rows.append((tick.mode, parallel))


def test_a_trial_escapes_exactly_on_the_ticks_in_parallel_opposition():
    """``TrialConfig.law_params`` reach the loop's law on every tick: a trial's mode is the
    escape exactly on the ticks whose sensed contacts are in parallel opposition at the
    configured tolerance (Definition 2, evaluated here on the ticks' sensed normals), whatever
    trajectory this machine's trial takes. At ``parallel_tol`` 1 every pair of normals counts as
    parallel, so the escape must run on every tick with three contacts and |Σ n| > 0.5: from
    the first tick of a three-finger grasp of the detergent bottle, whose F1 and F2 face F3
    (seed 1: |Σ n| = 1.12 there, measured; 0.5 is the bound), so the property is checked on
    escape ticks, not vacuously. 20 ticks."""
    config = TrialConfig(
        object="detergent_bottle",
        contacts=3,
        max_ticks=20,
        validate=False,
        law_params={"parallel_tol": 1.0},
    )
    observer = Opposition(1.0)
    run_trial(config, 1, [observer])
    assert observer.rows[0] == (ESCAPE, True)
    for mode, parallel in observer.rows:
        assert (mode == ESCAPE) == parallel, observer.rows
