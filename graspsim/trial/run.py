"""One trial, its phases in order: placement and closing, synthesis, validation.

Perturbations (``TrialConfig`` ``noise_scale``, ``bias_drift``, ``dropout``, ``friction``,
``object_scale``, ``mass_scale``; docs in ``graspsim/trial/config.py``) are applied here, once per
trial, so that the per-tick path is the same code with or without them, and a trial with the
defaults is exactly the unperturbed one:

- the object's scales make the robot's trial run on an object variant
  (:func:`graspsim.model_files.variant_name`): its scene is compiled with the changed object and
  cached as any scene, and the pre-grasp planner, the open-hand model, the collision avoidance,
  the oracle curvature and the validation all read that same object;
- the pads' friction is set on the (shared) compiled scene for the trial and restored after it
  (:func:`graspsim.scene.pad_friction`);
- the load-cell perturbations wrap the robot's cells in a
  :class:`graspsim.load_cell_noise.PerturbedLoadCellNoise` before the first reading.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np

from controllers import LAW_SPECS
from controllers.registry import LawRaised, guarded
from graspsim.load_cell_noise import PerturbedLoadCellNoise
from graspsim.model_files import variant_name
from graspsim.scene import pad_friction, pad_impedance
from graspsim.trial.closing import prepare
from graspsim.trial.config import OBJECT_MAKE_FIELDS, TrialConfig, scene_object
from graspsim.trial.lift import lift_test
from graspsim.trial.outcome import Outcome
from graspsim.trial.record import TrialObserver, TrialRecord, curvature_source, oracle_curvature
from graspsim.trial.regrasp import Attempt, regrasp
from graspsim.trial.robot import TrialRobot
from graspsim.trial.synthesis import SynthesisResult, synthesize
from graspsim.user_objects import is_object_path
from graspsim.validation import grasp_epsilon


def run_trial(
    config: TrialConfig, seed: int, observers: Sequence[TrialObserver] = ()
) -> TrialRecord:
    """Run one trial; the same (config, seed) gives the same record (wall time aside).
    ``observers`` (:class:`TrialObserver`) see the control phase start and every tick."""
    wall = time.perf_counter()
    # Separate streams: switching the noise off must not change the pre-grasp draws.
    placement_rng, noise_rng = np.random.default_rng(seed).spawn(2)
    robot = TrialRobot(robot_config(config), noise_rng)
    _perturb_load_cells(robot, config, noise_rng)
    with pad_friction(robot.scene, config.friction), pad_impedance(robot.scene, config.pad_solimp):
        return _run(config, seed, robot, placement_rng, observers, wall)


def _at_defaults(config: TrialConfig, *names: str) -> bool:
    """Whether the fields ``names`` of ``config`` all hold TrialConfig's defaults."""
    return all(getattr(config, name) == getattr(TrialConfig, name) for name in names)


def robot_config(config: TrialConfig) -> TrialConfig:
    """The configuration the robot runs: ``config`` itself, or, when the object is scaled, the
    same with its object variant (model and vision model alike) as the object."""
    if is_object_path(config.object):  # a mesh or MJCF file: its make folded into the key
        defaults = {f: getattr(TrialConfig, f) for f in OBJECT_MAKE_FIELDS}
        return dataclasses.replace(config, object=scene_object(config), **defaults)
    if _at_defaults(config, "object_scale", "mass_scale"):
        return config
    return dataclasses.replace(
        config,
        object=variant_name(config.object, config.object_scale, config.mass_scale),
        object_scale=1.0,
        mass_scale=1.0,
    )


def _perturb_load_cells(robot: TrialRobot, config: TrialConfig, noise_rng) -> None:
    """Wrap the robot's cells in the configured sensor faults (nothing with the defaults)."""
    if _at_defaults(config, "noise_scale", "bias_drift", "dropout"):
        return
    data = robot.data
    robot.sensor.noise = PerturbedLoadCellNoise(
        robot.sensor.noise,
        noise_scale=config.noise_scale,
        bias_drift=config.bias_drift,
        dropout=config.dropout,
        clock=lambda: data.time,
        fault_rng=noise_rng.spawn(1)[0],
    )


def _law_error(error: LawRaised) -> SynthesisResult:
    """The end of a trial whose law raised: outcome error, its message the reason, the law's
    calls (one per tick with a grasp) as the ticks."""
    return SynthesisResult(Outcome.ERROR, error.calls, float("nan"), reason=str(error))


def _run(
    config: TrialConfig,
    seed: int,
    robot: TrialRobot,
    placement_rng: np.random.Generator,
    observers: Sequence[TrialObserver],
    wall: float,
) -> TrialRecord:
    # A law that raises ends the trial with outcome error (its message the reason), not the
    # batch; a law of one's own is also held to finite (k, 3) velocities on every tick.
    spec = guarded(LAW_SPECS[config.law], check_output=not LAW_SPECS.is_builtin(config.law))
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
            if config.state_jitter:
                robot.data.qpos[robot.robot.robot_qpos] += config.state_jitter
            try:
                synthesis = synthesize(robot, spec, law_params, observers)
            except LawRaised as error:
                synthesis = _law_error(error)
    attempts: list[dict] = []
    if config.regrasps and not preparation.start_failure and synthesis.outcome != Outcome.ERROR:
        first = Attempt(
            str(synthesis.outcome),
            synthesis.ticks,
            orientation_initial,
            robot.orientation(),
            synthesis.reason,
            approach=preparation.pregrasp.approach.tolist() if preparation.pregrasp else [],
        )
        try:
            synthesis, tried, orientation_initial, initial_contacts = regrasp(
                robot,
                placement_rng,
                spec,
                law_params,
                observers,
                synthesis,
                first,
                initial_contacts,
            )
            attempts = [attempt.to_json() for attempt in tried]
        except LawRaised as error:
            synthesis = _law_error(error)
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
        oracle_curvature=oracle_curvature(config),
        curvature=curvature_source(config),
        history=history,
        object_motion=synthesis.object_motion,
        trace=synthesis.trace,
        attempts=attempts,
    )
