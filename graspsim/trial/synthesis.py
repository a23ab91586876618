"""Synthesis: the paper's control law at the control rate, realised by the hybrid layer, until
an outcome. One tick reads top to bottom in :func:`synthesize`: sense, law, hybrid layer,
physics, record, check."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from controllers import LawSpec, distribute_velocities
from graspsim.contact_sensing import SensedContacts
from graspsim.grasp_contacts import grasp_contacts
from graspsim.ground_truth import ObjectMotion, TipContacts, combine_tip_contacts, read_tip_contacts
from graspsim.oracle_curvature import oracle_shape_operators
from graspsim.robot_index import FINGERS
from graspsim.trial.outcome import Outcome, check_stop, check_tipped
from graspsim.trial.record import Tick, TrialObserver
from graspsim.trial.robot import TrialRobot

#: The ``blocked`` outcome: the avoidance held the motion (a collision row at its bound) on every
#: one of BLOCKED_TICKS ticks while the sensed residual V = ε_f + ε_m fell by less than
#: BLOCKED_PROGRESS of its value at the window's start.
BLOCKED_TICKS = 150
BLOCKED_PROGRESS = 0.05


@dataclass
class SynthesisResult:
    """How synthesis ended, after how many ticks, the grasp size ``L`` (m) the law's positions
    were divided by, and what each tick recorded (``history``: sensed and true residuals;
    ``trace``: per-tick contacts, commands and state for traces and analyses)."""

    outcome: Outcome
    ticks: int
    size: float
    reason: str = ""
    history: dict[str, list[float]] = field(
        default_factory=lambda: {
            "eps_f_sensed": [],
            "eps_m_sensed": [],
            "eps_f_true": [],
            "eps_m_true": [],
        }
    )
    trace: list[dict] = field(default_factory=list)
    #: The object's motion from the control start (ground truth, :class:`ObjectMotion`).
    object_motion: dict = field(default_factory=dict)


def synthesize(
    robot: TrialRobot,
    spec: LawSpec,
    law_params: dict,
    observers: Sequence[TrialObserver] = (),
) -> SynthesisResult:
    """Run the law of ``spec`` with ``law_params`` until an outcome. A law that needs curvature
    (eq. 7) gets, by ``TrialConfig.curvature``, the object's analytic shape operators at the
    sensed contacts ("oracle") or those the contact memory estimates from the sensed normals and
    motion ("estimated", controllers/shape_estimate.py); the record says which."""
    cfg = robot.config
    result = SynthesisResult(Outcome.TIMEOUT, cfg.max_ticks, float("nan"))
    sensed = robot.sensor.read(robot.data)
    start = grasp_contacts(sensed.positions, sensed.normals, sensed.active, cfg.contacts, 1.0)
    if start is None:
        result.outcome, result.ticks = Outcome.CONTACT_LOST, 0
        return result
    pos0 = start.virtual.positions
    size = max(float(np.max(np.linalg.norm(pos0[:, None] - pos0[None], axis=-1))), 1e-3)
    result.size = size
    # Estimated curvature: the memory's fit, towards eq. 3's unit curvature 1/L at first.
    estimated = 1.0 / size if cfg.curvature == "estimated" else None
    if estimated is not None and spec.needs_curvature:
        result.history["curvature_error"] = []
    converged_for = lost_for = at_limit_for = blocked_for = 0
    blocked_from = np.inf
    clock = time.perf_counter
    motion = ObjectMotion(robot.scene)
    log = _TruthLog()
    for observer in observers:
        observer.control_started(robot.model, robot.data)
    for tick in range(1, cfg.max_ticks + 1):
        started = clock()
        # Sense: the fingertip cells, grouped into the (virtual) fingers the law acts on.
        sensed = robot.sensor.read(robot.data)
        operators = None
        if spec.needs_curvature:
            operators = oracle_shape_operators(robot.scene, sensed.positions, sensed.normals)
            if estimated is not None:
                analytic = operators  # for the record only (curvature_error)
                operators = robot.contact_memory.shape_operators(estimated)
                result.history["curvature_error"].append(
                    curvature_error(operators, analytic, sensed.active)
                )
        grasp = grasp_contacts(
            sensed.positions, sensed.normals, sensed.active, cfg.contacts, size, operators
        )
        lost_for = lost_for + 1 if grasp is None else 0
        if lost_for > cfg.lost_ticks:
            result.outcome, result.ticks = Outcome.CONTACT_LOST, tick
            break
        eps_f_now, eps_m_now = grasp.residuals() if grasp else (np.nan, np.nan)
        robot.schedule.update(eps_f_now, eps_m_now)
        sensed_at = clock()
        # Law: tangential contact velocities, one speed factor for all contacts (it keeps the
        # law's direction in contact space), distributed to the physical fingers.
        velocities = np.zeros((len(FINGERS), 3))
        mode = "no contact"
        if grasp is not None:
            mode = spec.mode(grasp.virtual, law_params)
            speed = cfg.speed_gain * spec.law(grasp.virtual, **law_params)
            fastest = float(np.max(np.linalg.norm(speed, axis=1)))
            speed *= min(1.0, cfg.speed_cap / max(fastest, 1e-12))
            velocities[grasp.fingers] = distribute_velocities(
                speed, grasp.groups, grasp.physical, project=True
            )
        law_at = clock()
        # Hybrid layer, then the physics of the tick.
        robot.track(sensed, velocities)
        qp_at = clock()
        ctrl_before = robot.data.ctrl.copy() if observers else None
        robot.step()
        physics_at = clock()
        _record(robot, result, sensed, velocities, eps_f_now, eps_m_now, mode, log)
        # Check: the stop check, then convergence, joint-limit stall, blocked.
        outcome, reason = None, ""
        motion.observe()  # exact for the tipped check, cheap while the object keeps well inside
        stop = check_stop(robot.scene)
        if stop is None and not cfg.hold_object:
            stop = check_tipped(motion)
        if stop is not None:
            outcome, reason = stop.outcome, stop.reason
        converged = (
            grasp is not None
            and np.sqrt(2 * eps_f_now) < cfg.f_tolerance
            and np.sqrt(2 * eps_m_now) < cfg.m_tolerance
        )
        converged_for = converged_for + 1 if converged else 0
        if outcome is None and converged_for >= cfg.converge_ticks:
            outcome = Outcome.CONVERGED
        at_limit_for = at_limit_for + 1 if robot.joint_limit.at_limit(robot.q_target) else 0
        if outcome is None and at_limit_for >= cfg.limit_ticks:
            outcome = Outcome.JOINT_LIMIT
        value = eps_f_now + eps_m_now if grasp is not None else np.inf
        if robot.avoidance_rows:
            blocked_for += 1
            blocked_from = value if blocked_for == 1 else blocked_from
            if blocked_for >= BLOCKED_TICKS:
                if outcome is None and value > (1.0 - BLOCKED_PROGRESS) * blocked_from:
                    outcome, reason = Outcome.BLOCKED, ", ".join(robot.avoidance_names())
                blocked_for = 0
        else:
            blocked_for = 0
        if observers:
            seconds = {
                "sensing": sensed_at - started,
                "law": law_at - sensed_at,
                "qp": qp_at - law_at,
                "physics": physics_at - qp_at,
                "tick": clock() - started,
            }
            record = Tick(
                tick,
                sensed,
                velocities,
                mode,
                robot.qp_path,
                robot.avoidance_rows,
                ctrl_before,
                robot.setpoint.copy(),
                robot.substeps,
                seconds,
            )
            for observer in observers:
                observer.tick(record)
        if outcome is not None:
            result.outcome, result.ticks, result.reason = outcome, tick, reason
            break
    _finish_record(robot, result, size, motion, log)
    return result


#: The curvature error counts contacts whose analytic operator has a norm of at least this
#: (1/m): a relative error means nothing on a flat face.
CURVED = 2.0


def curvature_error(estimated: np.ndarray, analytic: np.ndarray, active: np.ndarray) -> float:
    """Median over the active, curved (|S| >= ``CURVED``) contacts of the relative error
    ``|Ŝ − S|_F / |S|_F`` of the estimated shape operators against the analytic ones at the
    sensed contacts (ground truth through the object model, for the record); NaN if none."""
    norms = np.linalg.norm(analytic, axis=(1, 2))
    use = active & (norms >= CURVED)
    if not use.any():
        return float("nan")
    errors = np.linalg.norm(estimated[use] - analytic[use], axis=(1, 2)) / norms[use]
    return float(np.median(errors))


class _TruthLog:
    """What the record needs of each tick's ground truth, read cheaply as the tick ends (the
    fingertip-object contacts as MuJoCo holds them, the state) beside the tick's trace entry;
    :func:`_finish_record` combines it after the last tick."""

    def __init__(self) -> None:
        self.contacts: list[TipContacts] = []
        self.qpos: list[np.ndarray] = []


def _record(
    robot: TrialRobot,
    result: SynthesisResult,
    sensed: SensedContacts,
    commanded: np.ndarray,
    eps_f: float,
    eps_m: float,
    mode: str,
    log: _TruthLog,
) -> None:
    """The tick's sensed residuals and trace entry, and the ground truth it keeps for the
    record (:class:`_TruthLog`, combined by :func:`_finish_record`)."""
    history = result.history
    history["eps_f_sensed"].append(float(eps_f))
    history["eps_m_sensed"].append(float(eps_m))
    result.trace.append(
        {
            "sensed_positions": sensed.positions.copy(),
            "sensed_normals": sensed.normals.copy(),
            "sensed_active": sensed.active.copy(),
            "sensed_forces": sensed.force_world.copy(),
            "commanded_velocities": commanded,
            "qp_path": robot.qp_path,
            "avoidance_rows": robot.avoidance_rows,
            "mode": mode,
            "force_setpoint": robot.schedule.effective,
        }
    )
    log.contacts.append(read_tip_contacts(robot.scene))
    log.qpos.append(robot.data.qpos.copy())


def _finish_record(
    robot: TrialRobot,
    result: SynthesisResult,
    size: float,
    motion: ObjectMotion,
    log: _TruthLog,
) -> None:
    """After the last tick: every tick's true contacts (into its trace entry), their grouping's
    residuals (the history's ``eps_f_true``, ``eps_m_true``), the fingertips' net force on the
    object and the object's motion (its poses' exact figures, :meth:`ObjectMotion.settle`)."""
    cfg = robot.config
    fingers = len(robot.scene.robot.tip_geoms)
    history = result.history
    for index, frame in enumerate(result.trace):
        truth = combine_tip_contacts(log.contacts[index], fingers)
        motion.pushed(truth.forces)
        grasp = grasp_contacts(truth.positions, truth.normals, truth.touching, cfg.contacts, size)
        true_f, true_m = grasp.residuals() if grasp else (np.nan, np.nan)
        history["eps_f_true"].append(float(true_f))
        history["eps_m_true"].append(float(true_m))
        frame["true_positions"] = truth.positions
        frame["true_normals"] = truth.normals
        frame["true_touching"] = truth.touching
        frame["true_forces"] = truth.forces
        frame["qpos"] = log.qpos[index]
    result.object_motion = motion.to_json()
