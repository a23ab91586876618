"""One trial, its phases in order: placement and closing, synthesis, validation."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from controllers import LAW_SPECS
from graspsim.trial.closing import prepare
from graspsim.trial.config import TrialConfig
from graspsim.trial.lift import lift_test
from graspsim.trial.outcome import Outcome
from graspsim.trial.record import TrialObserver, TrialRecord
from graspsim.trial.robot import TrialRobot
from graspsim.trial.synthesis import SynthesisResult, synthesize
from graspsim.validation import grasp_epsilon


def run_trial(
    config: TrialConfig, seed: int, observers: Sequence[TrialObserver] = ()
) -> TrialRecord:
    """Run one trial; the same (config, seed) gives the same record (wall time aside).
    ``observers`` (:class:`TrialObserver`) see the control phase start and every tick."""
    wall = time.perf_counter()
    # Separate streams: switching the noise off must not change the pre-grasp draws.
    placement_rng, noise_rng = np.random.default_rng(seed).spawn(2)
    robot = TrialRobot(config, noise_rng)
    spec = LAW_SPECS[config.law]
    # The law's spec says with which parameters to run it on sensed contacts.
    law_params = {**spec.closed_loop_params, **config.law_params}
    synthesis = SynthesisResult(Outcome.UNSTABLE, 0, float("nan"))
    orientation_initial = float("nan")
    initial_contacts: list[dict] = []
    preparation = prepare(robot, placement_rng)
    if preparation.start_failure:
        synthesis.reason = preparation.start_failure
    else:
        orientation_initial = robot.orientation()
        initial_contacts = robot.true_contacts()
        if preparation.stop is not None:
            synthesis.outcome, synthesis.reason = preparation.stop.outcome, preparation.stop.reason
        else:
            synthesis = synthesize(robot, spec, law_params, observers)
    history = synthesis.history
    last = {key: (values[-1] if values else float("nan")) for key, values in history.items()}
    orientation_final = robot.orientation()
    final_contacts = robot.true_contacts()
    epsilon = lift = None
    if synthesis.outcome == Outcome.CONVERGED and config.validate:
        epsilon = grasp_epsilon(robot.scene)
        lift = lift_test(robot).to_json()
    return TrialRecord(
        seed=seed,
        object=config.object,
        contacts=config.contacts,
        law=config.law,
        outcome=synthesis.outcome,
        ticks=synthesis.ticks,
        orientation_initial=orientation_initial,
        orientation_final=orientation_final,
        eps_f_final=last["eps_f_true"],
        eps_m_final=last["eps_m_true"],
        eps_f_sensed_final=last["eps_f_sensed"],
        eps_m_sensed_final=last["eps_m_sensed"],
        grasp_size=synthesis.size,
        final_contacts=final_contacts,
        initial_contacts=initial_contacts,
        avoidance=config.avoidance,
        wall_s=time.perf_counter() - wall,
        reason=synthesis.reason,
        epsilon=epsilon,
        lift=lift,
        oracle_curvature=spec.needs_curvature,
        history=history,
        trace=synthesis.trace,
    )
