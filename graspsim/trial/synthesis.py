"""Synthesis: the paper's control law at the control rate, realised by the hybrid layer, until
an outcome. One tick reads top to bottom in :func:`synthesize`: sense, law, hybrid layer,
physics, record, check (the outcome conditions: graspsim/trial/termination.py)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from controllers import LawSpec, distribute_velocities
from graspsim.contact_sensing import SensedContacts
from graspsim.grasp_contacts import GraspContacts, grasp_contacts
from graspsim.ground_truth import ObjectMotion, TipContacts, combine_tip_contacts, read_tip_contacts
from graspsim.oracle_curvature import oracle_shape_operators
from graspsim.robot_index import FINGERS
from graspsim.trial.config import TrialConfig
from graspsim.trial.outcome import Outcome
from graspsim.trial.record import Tick, TrialObserver
from graspsim.trial.robot import TrialRobot
from graspsim.trial.termination import Termination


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
    """Run the law of ``spec`` with ``law_params`` until an outcome (:class:`Termination`). A law
    that needs curvature (eq. 7) gets, by ``TrialConfig.curvature``, the object's analytic shape
    operators at the sensed contacts ("oracle") or those the contact memory estimates from the
    sensed normals and motion ("estimated", controllers/shape_estimate.py); the record says
    which."""
    cfg = robot.config
    result = SynthesisResult(Outcome.TIMEOUT, cfg.max_ticks, float("nan"))
    size = _grasp_size(robot)
    if size is None:
        result.outcome, result.ticks = Outcome.CONTACT_LOST, 0
        return result
    result.size = size
    sensing = _Sensing(robot, spec, size, result.history)
    motion = ObjectMotion(robot.scene)
    termination = Termination(cfg, motion)
    log = _TruthLog()
    for observer in observers:
        observer.control_started(robot.model, robot.data)
    clock = time.perf_counter
    for tick in range(1, cfg.max_ticks + 1):
        started = clock()
        # Sense: the fingertip cells, grouped into the (virtual) fingers the law acts on.
        sensed, grasp = sensing.read()
        if termination.contact_lost(grasp is not None):
            result.outcome, result.ticks = Outcome.CONTACT_LOST, tick
            break
        eps_f, eps_m = grasp.residuals() if grasp else (np.nan, np.nan)
        robot.schedule.update(eps_f, eps_m)
        sensed_at = clock()
        velocities, mode = _law_velocities(cfg, spec, law_params, grasp)
        law_at = clock()
        # Hybrid layer, then the physics of the tick.
        robot.track(sensed, velocities)
        qp_at = clock()
        ctrl_before = robot.data.ctrl.copy() if observers else None
        robot.step()
        physics_at = clock()
        _record(robot, result, sensed, velocities, eps_f, eps_m, mode, log)
        ended = grasp is not None and spec.ended(grasp.virtual, law_params)
        stop = termination.after_step(robot, grasp is not None, eps_f, eps_m, ended)
        if observers:
            stamps = (started, sensed_at, law_at, qp_at, physics_at)
            _observe(observers, robot, tick, sensed, velocities, mode, ctrl_before, stamps)
        if stop is not None:
            result.outcome, result.ticks, result.reason = stop.outcome, tick, stop.reason
            break
    _finish_record(robot, result, size, motion, log)
    return result


def _grasp_size(robot: TrialRobot) -> float | None:
    """The grasp size ``L`` (m): the largest distance between the virtual contacts sensed when
    control starts (``None`` without a grasp)."""
    sensed = robot.sensor.read(robot.data)
    contacts = robot.config.contacts
    start = grasp_contacts(sensed.positions, sensed.normals, sensed.active, contacts, 1.0)
    if start is None:
        return None
    pos0 = start.virtual.positions
    return max(float(np.max(np.linalg.norm(pos0[:, None] - pos0[None], axis=-1))), 1e-3)


class _Sensing:
    """A tick's sensing: the load cells read, with the shape operators a law that needs curvature
    gets (oracle, or the contact memory's estimate, whose error against the oracle's goes into
    the history's ``curvature_error``), grouped into the grasp (virtual fingers, positions in
    units of ``L``)."""

    def __init__(self, robot: TrialRobot, spec: LawSpec, size: float, history: dict) -> None:
        self.robot, self.size = robot, size
        self.needs_curvature = spec.needs_curvature
        # Estimated curvature: the memory's fit, towards eq. 3's unit curvature 1/L at first.
        self.estimated = 1.0 / size if robot.config.curvature == "estimated" else None
        self.errors: list[float] | None = None
        if self.estimated is not None and spec.needs_curvature:
            self.errors = history["curvature_error"] = []

    def read(self) -> tuple[SensedContacts, GraspContacts | None]:
        robot = self.robot
        sensed = robot.sensor.read(robot.data)
        operators = None
        if self.needs_curvature:
            operators = oracle_shape_operators(robot.scene, sensed.positions, sensed.normals)
            if self.estimated is not None:
                analytic = operators  # for the record only (curvature_error)
                operators = robot.contact_memory.shape_operators(self.estimated)
                self.errors.append(curvature_error(operators, analytic, sensed.active))
        grasp = grasp_contacts(
            sensed.positions,
            sensed.normals,
            sensed.active,
            robot.config.contacts,
            self.size,
            operators,
        )
        return sensed, grasp


def _law_velocities(
    cfg: TrialConfig, spec: LawSpec, law_params: dict, grasp: GraspContacts | None
) -> tuple[np.ndarray, str]:
    """The law's tangential contact velocities per physical finger and its mode: one speed
    factor for all contacts (it keeps the law's direction in contact space), then distributed
    from the virtual fingers to their members; zero and "no contact" without a grasp."""
    velocities = np.zeros((len(FINGERS), 3))
    if grasp is None:
        return velocities, "no contact"
    mode = spec.mode(grasp.virtual, law_params)
    speed = cfg.speed_gain * spec.law(grasp.virtual, **law_params)
    fastest = float(np.max(np.linalg.norm(speed, axis=1)))
    speed *= min(1.0, cfg.speed_cap / max(fastest, 1e-12))
    velocities[grasp.fingers] = distribute_velocities(
        speed, grasp.groups, grasp.physical, project=True
    )
    return velocities, mode


def _observe(
    observers: Sequence[TrialObserver],
    robot: TrialRobot,
    index: int,
    sensed: SensedContacts,
    velocities: np.ndarray,
    mode: str,
    ctrl_before: np.ndarray,
    stamps: tuple[float, float, float, float, float],
) -> None:
    """Hand the tick to the observers (:class:`Tick`), with the wall time of its parts from the
    clock ``stamps`` taken at its start and after sensing, the law, the QP and the physics."""
    started, sensed_at, law_at, qp_at, physics_at = stamps
    seconds = {
        "sensing": sensed_at - started,
        "law": law_at - sensed_at,
        "qp": qp_at - law_at,
        "physics": physics_at - qp_at,
        "tick": time.perf_counter() - started,
    }
    record = Tick(
        index,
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
    object and the object's motion (:meth:`ObjectMotion.to_json`)."""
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
