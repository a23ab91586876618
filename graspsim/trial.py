"""One grasp-synthesis trial (the paper's Section VII procedure), deterministic in its seed.

    record = run_trial(TrialConfig(object="towel_roll", contacts=2), seed=3)

Phases: a randomised pre-grasp pose (:mod:`graspsim.pregrasp`), preshape, tare, guarded closing
until every (virtual) finger senses contact, then the chosen control law at ``control_hz`` with
the physics at the model's finer step, realised through the hybrid force-position QP.

Gains (how the law's output becomes a contact speed): the law sees contact positions divided by
the grasp's size ``L`` (the largest distance between the contacts when control starts), so its
moment term is dimensionless and comparable to the force term; its output ``u`` is turned into a
speed ``speed_gain · u`` (m/s per unit), scaled down as a whole when its fastest contact would
exceed ``speed_cap``. With ``speed_gain = 0.03`` a typical start (|u| ≈ 0.3 .. 1) moves the
contacts at 1-2 cm/s, so the 5-10 cm they travel on the towel roll take a few hundred 50 Hz
ticks, the paper's time scale. Along the normal an admittance ``v_n = k_a (N - N*)`` (capped at
``normal_speed_cap``) regulates the sensed normal force ``N`` to the small inward setpoint
``N*``. ``k_a = 0.005 m/s/N``: the loop's stiffness depends on which joints the QP moves (a
finger servo ≈ 500 N/m, the arm far stiffer), and over towel-roll seeds 0-11 the share of
sliding ticks within ±50 % of ``N*`` was best there (median 0.93, against 0.88 at 0.01 and 0.85
at 0.02).

Convergence: the SENSED |f| < ``f_tolerance`` and |m| < ``m_tolerance`` (positions in units of
``L``) for ``converge_ticks`` consecutive ticks.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from functools import lru_cache

import mujoco
import numpy as np

from controllers import (
    LAW_SPECS,
    LAWS,
    distribute_velocities,
)
from graspsim.contact_memory import ContactMemory
from graspsim.contact_sensing import ContactSensor, SensedContacts
from graspsim.grasp_contacts import FINGER_GROUPS, grasp_contacts
from graspsim.ground_truth import collisions, object_axis, true_contacts
from graspsim.kinematics import RobotKinematics
from graspsim.load_cell_noise import LoadCellNoise
from graspsim.model_files import object_spec
from graspsim.oracle_curvature import oracle_shape_operators
from graspsim.orientation import hand_orientation
from graspsim.posing import OpenHandModel, arm_configuration_for_palm
from graspsim.pregrasp import PRESHAPE_SPREAD, draw_line_angle, sample_pregrasp
from graspsim.qp import Configuration, QPSolver
from graspsim.qp.limits import (
    CollisionAvoidanceLimit,
    JointPositionLimit,
    LockedJoints,
    VelocityLimit,
    collision_pairs,
)
from graspsim.qp.limits.collision_avoidance import DETECTION_DISTANCE, GAIN, MINIMUM_DISTANCE
from graspsim.qp.tasks import (
    ContactTrackingTask,
    DampingTask,
    JointVelocityTask,
    NormalAdmittanceTask,
    PadRollingTask,
    PostureTask,
    admittance_speed,
)
from graspsim.robot_index import ARM_JOINTS, FINGERS
from graspsim.scene import Scene, SceneConfig, build_scene
from graspsim.validation import grasp_epsilon, pose_in_palm, relative_motion

OUTCOMES = (
    "converged",
    "palm_collision",
    "table_collision",
    "contact_lost",
    "joint_limit",
    "blocked",
    "timeout",
    "unstable",
)
N_ARM = len(ARM_JOINTS)
#: Joint velocity limits of the QP (rad/s).
ARM_VELOCITY_LIMIT = 1.0
HAND_VELOCITY_LIMIT = 1.5
PREGRASP_DRAWS = 200
#: Two contacts: pre-grasp draws that share one drawn contact-line angle.
LINE_ANGLE_DRAWS = 50
#: Geom groups the aiming ray sees: 0 (objects); the robot's geoms are group 2 and static geoms
#: (table, floor) are excluded by the ray call.
OBJECT_GEOM_GROUPS = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
#: Pre-grasp arm poses keep this far from every joint limit (rad).
PREGRASP_LIMIT_ROOM = 0.1
CLOSING_ATTEMPTS = 10
#: The ``blocked`` outcome: the avoidance held the motion (a collision row at its bound) on every
#: one of BLOCKED_TICKS ticks while the sensed residual V = ε_f + ε_m fell by less than
#: BLOCKED_PROGRESS of its value at the window's start.
BLOCKED_TICKS = 150
BLOCKED_PROGRESS = 0.05
#: Lift test (issue 5): squeeze force per fingertip (N) and its settling time, lift height and
#: speed, hold time, and the largest slip relative to the palm that still counts as held.
LIFT_SQUEEZE_FORCE = 6.0
LIFT_SQUEEZE_S = 1.5
LIFT_HEIGHT = 0.10
LIFT_SPEED = 0.05
LIFT_HOLD_S = 2.0
LIFT_MAX_SLIP_M = 0.01
LIFT_MAX_SLIP_RAD = np.radians(10.0)
#: The lift test adds MuJoCo's no-slip solver pass (``noslip_iterations``) to the scene's
#: physics: a held grasp should stick as Coulomb friction would, where the regularised friction
#: of the main solver lets a tangential load well inside the cone creep. Measured on the
#: 58-trial towel roll (2 contacts): 46 of 55 converged grasps held with it.
LIFT_NOSLIP_ITERATIONS = 10
#: Joint speed of a finger that has no contact to track, as a fraction of the closing speed.
FREE_FINGER_CLOSING = 0.25
#: A virtual finger's member without contact opens towards this inner angle (rad) at this gain
#: (1/s), so that its links stay off the object while its partner holds the contact.
FREE_MEMBER_INNER = 0.05
FREE_MEMBER_GAIN = 2.0


@dataclass(frozen=True)
class TrialConfig:
    """Everything a trial depends on besides its seed."""

    object: str = "towel_roll"
    contacts: int = 2
    law: str = "approx_null_space"
    law_params: dict = field(default_factory=dict)
    control_hz: float = 50.0
    max_ticks: int = 3000
    force_setpoint: float = 1.0
    admittance_gain: float = 0.005
    speed_gain: float = 0.03
    speed_cap: float = 0.02
    normal_speed_cap: float = 0.01
    f_tolerance: float = 0.05
    m_tolerance: float = 0.05
    converge_ticks: int = 25
    contact_threshold: float = 0.1
    lost_ticks: int = 25
    memory_ticks: int = 8
    pad_roll_gain: float = 1.0
    pad_dead_band: float = np.radians(35.0)
    limit_ticks: int = 100
    closing_speed: float = 0.6
    max_closing_s: float = 4.0
    noise: bool = True
    hold_object: bool = True
    validate: bool = True
    avoidance: bool = True
    avoidance_distance: float = MINIMUM_DISTANCE
    avoidance_detection: float = DETECTION_DISTANCE
    avoidance_gain: float = GAIN

    def __post_init__(self) -> None:
        object_spec(self.object)
        if self.contacts not in FINGER_GROUPS:
            raise ValueError(f"contacts must be 2 or 3, got {self.contacts!r}")
        if self.law not in LAWS:
            raise ValueError(f"unknown law {self.law!r} (known: {', '.join(sorted(LAWS))})")
        for name in ("control_hz", "force_setpoint", "speed_gain", "speed_cap"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.max_ticks <= 0:
            raise ValueError(f"max_ticks must be positive, got {self.max_ticks!r}")
        if not 0.0 <= self.avoidance_distance < self.avoidance_detection:
            raise ValueError("need 0 <= avoidance_distance < avoidance_detection")
        if not 0.0 < self.avoidance_gain <= 1.0:
            raise ValueError(f"avoidance_gain must be in (0, 1], got {self.avoidance_gain!r}")


@dataclass
class TrialRecord:
    """What a trial produced. ``to_json`` gives the experiments' record schema."""

    seed: int
    object: str
    contacts: int
    law: str
    outcome: str
    ticks: int
    orientation_initial: float
    orientation_final: float
    eps_f_final: float
    eps_m_final: float
    eps_f_sensed_final: float
    eps_m_sensed_final: float
    grasp_size: float
    final_contacts: list[dict]
    wall_s: float
    initial_contacts: list[dict] = field(default_factory=list)
    avoidance: bool = True
    reason: str = ""
    epsilon: float | None = None
    lift: dict | None = None
    oracle_curvature: bool = False
    history: dict[str, list[float]] = field(default_factory=dict)
    trace: list[dict] = field(default_factory=list, repr=False)

    @classmethod
    def failed(cls, config: TrialConfig, seed: int, reason: str, wall_s: float) -> TrialRecord:
        """The record of a trial that produced none (it raised, or its process died)."""
        nan = float("nan")
        return cls(
            seed=seed,
            object=config.object,
            contacts=config.contacts,
            law=config.law,
            outcome="unstable",
            ticks=0,
            orientation_initial=nan,
            orientation_final=nan,
            eps_f_final=nan,
            eps_m_final=nan,
            eps_f_sensed_final=nan,
            eps_m_sensed_final=nan,
            grasp_size=nan,
            final_contacts=[],
            wall_s=wall_s,
            reason=reason,
            avoidance=config.avoidance,
            oracle_curvature=LAW_SPECS[config.law].needs_curvature,
        )

    def to_json(self, with_history: bool = True) -> dict:
        """A JSON-ready dict (no per-tick contact trace; the rerun recording holds that)."""
        skip = {"trace"} if with_history else {"trace", "history"}
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}


@dataclass(frozen=True)
class Tick:
    """What one control tick did, handed to the trial's observers (benchmark, recorders).

    Attributes:
        index: control tick, from 1.
        sensed: the fingertip cells' contacts the tick acted on.
        commanded: ``(3, 3)`` tangential contact velocities the law asked for (world, m/s).
        mode: what the law was doing (its spec's ``mode``), or "no contact".
        qp_path: the solver path of the tick ("unconstrained", "box" or "osqp").
        avoidance_rows: collision rows held at their bound.
        ctrl_before: the servo commands at the tick's start.
        setpoint: the command the tick ramped to over its ``substeps`` physics steps
            (``ctrl += (setpoint - ctrl_before) / substeps`` before each ``mj_step``).
        substeps: physics steps per control tick.
        seconds: wall time of the tick's parts: "sensing" (cells, contact grouping), "law",
            "qp" (hybrid layer), "physics" (the mj_step calls) and "tick" (all of it, outcome
            checks and the record included, observers excluded).
    """

    index: int
    sensed: SensedContacts
    commanded: np.ndarray
    mode: str
    qp_path: str
    avoidance_rows: int
    ctrl_before: np.ndarray
    setpoint: np.ndarray
    substeps: int
    seconds: dict[str, float]


class TrialObserver:
    """Watches a trial without changing it: ``run_trial(config, seed, observers=[...])``.
    Subclasses override what they need (dm_control-style hooks around the loop)."""

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Called once, with the state the first control tick starts from."""

    def tick(self, tick: Tick) -> None:
        """Called after every control tick."""


@contextmanager
def lift_physics(model: mujoco.MjModel) -> Iterator[None]:
    """The lift test's solver options (``LIFT_NOSLIP_ITERATIONS``), restored afterwards (the
    compiled scene is shared by the trials of a process)."""
    saved = int(model.opt.noslip_iterations)
    model.opt.noslip_iterations = LIFT_NOSLIP_ITERATIONS
    try:
        yield
    finally:
        model.opt.noslip_iterations = saved


@lru_cache(maxsize=4)
def _scene_for(object_name: str) -> Scene:
    return build_scene(SceneConfig(object=object_name))


class _Trial:
    """The state of one running trial; :func:`run_trial` is its only user."""

    def __init__(
        self, config: TrialConfig, seed: int, observers: Sequence[TrialObserver] = ()
    ) -> None:
        self.config = config
        self.observers = tuple(observers)
        self.seed = seed
        # Separate streams: switching the noise off must not change the pre-grasp draws.
        self.rng, noise_rng = np.random.default_rng(seed).spawn(2)
        self.scene = _scene_for(config.object)
        self.model, self.data, self.robot = self.scene.model, self.scene.data, self.scene.robot
        self.kin = RobotKinematics(self.scene.config.base_pos, self.scene.config.base_quat)
        self.tip_frames = [self.kin.frame_id(f"{f}_tip_site") for f in FINGERS]
        self.dt = 1.0 / config.control_hz
        self.substeps = max(1, round(self.dt / self.model.opt.timestep))
        noise = LoadCellNoise(noise_rng, enabled=config.noise)
        self.sensor = ContactSensor(self.model, self.robot, noise, config.contact_threshold)
        self._build_hybrid_layer()
        model = self.model
        servo_dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]
        self.servo_lead = (-model.actuator_biasprm[:, 2] + model.dof_damping[servo_dofs]) / (
            model.actuator_gainprm[:, 0]
        )
        self.history: dict[str, list[float]] = {
            "eps_f_sensed": [],
            "eps_m_sensed": [],
            "eps_f_true": [],
            "eps_m_true": [],
        }
        self.trace: list[dict] = []
        self._ray_geom = np.zeros(1, dtype=np.int32)
        self.contact_memory = ContactMemory(len(FINGERS), config.memory_ticks)
        # A law that needs curvature (eq. 7) gets the object's analytic one, labelled as such
        # (docs/design.md); its spec also says with which parameters to run it on sensed contacts.
        self.law = LAW_SPECS[config.law]
        self.oracle_curvature = self.law.needs_curvature
        self.law_params = {**self.law.closed_loop_params, **config.law_params}
        self.reason = ""

    def _build_hybrid_layer(self) -> None:
        """The QP's configuration, solver, and the limits and fixed tasks of every tick."""
        cfg, robot, model = self.config, self.robot, self.model
        self.configuration = Configuration(self.kin, robot, model, self.data, self.dt)
        n = robot.n_actuated
        actuated = robot.actuated_joints
        self.arm_vars = robot.actuated(*ARM_JOINTS)
        self.spread_var = int(robot.actuated("f1_spread")[0])
        self.inner_vars = robot.actuated(*(f"{f}_inner" for f in FINGERS))
        speed = np.full(n, HAND_VELOCITY_LIMIT)
        speed[self.arm_vars] = ARM_VELOCITY_LIMIT
        self.joint_limit = JointPositionLimit(
            self.kin.lower[actuated], self.kin.upper[actuated], pushed=self.arm_vars
        )
        self.limits = [VelocityLimit(speed), self.joint_limit]
        if cfg.contacts == 2:
            # Two contacts: F1 and F2 stay side by side (the spread motor is not backdrivable).
            self.limits.append(LockedJoints([self.spread_var], n))
        self.avoidance: CollisionAvoidanceLimit | None = None
        if cfg.avoidance:
            scene = self.scene
            table = [
                g
                for g in np.flatnonzero(scene.environment_geom_mask)
                if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
            ]
            pairs = collision_pairs(
                model, robot.robot_geoms, robot.tip_geoms, scene.object_geoms, np.array(table)
            )
            frames = np.full(model.ngeom, -1)
            for g in robot.robot_geoms:
                frames[g] = self.kin.frame_id(model.body(model.geom_bodyid[g]).name)
            self.avoidance = CollisionAvoidanceLimit(
                model,
                pairs,
                frames,
                minimum_distance=cfg.avoidance_distance,
                detection_distance=cfg.avoidance_detection,
                gain=cfg.avoidance_gain,
            )
            self.limits.append(self.avoidance)
        self.solver = QPSolver(n, max_rows=self.avoidance.max_rows if self.avoidance else 0)
        self.posture = PostureTask(self.arm_vars, np.zeros(N_ARM))
        self.damping = DampingTask()
        self.q_target = np.zeros(n)
        self.q_velocity = np.zeros(n)
        self.setpoint = np.zeros(n)
        self.qp_path = "unconstrained"
        self.avoidance_rows = 0

    # -- phases ---------------------------------------------------------------------------------

    def start(self) -> str:
        """Pre-grasp, preshape, tare; returns '' or a failure reason."""
        cfg, scene = self.config, self.scene
        obj = object_spec(cfg.object)
        centre = np.array([*scene.config.object_xy, scene.config.table_pos[2] + obj.half_height])
        data, robot = self.data, self.robot
        hand_model = OpenHandModel(scene, PRESHAPE_SPREAD[cfg.contacts])
        line_angle = None
        for draw in range(PREGRASP_DRAWS):
            # Two contacts: the start's contact-line angle is the experiment's variable (Fig. 4a).
            # It is kept over LINE_ANGLE_DRAWS draws, so that angles that are harder to place and
            # reach are not under-represented.
            if cfg.contacts == 2 and draw % LINE_ANGLE_DRAWS == 0:
                line_angle = draw_line_angle(self.rng)
            pre = sample_pregrasp(
                self.rng,
                obj,
                centre,
                cfg.contacts,
                np.asarray(scene.config.base_pos[:2]),
                self._object_surface_distance,
                hand_model,
                line_angle,
            )
            if pre is None:
                continue
            hand = self.robot.coupling[N_ARM:, self.spread_var] * pre.spread
            arm, error = arm_configuration_for_palm(self.kin, pre.palm, hand)
            room = np.minimum(arm - self.kin.lower[:N_ARM], self.kin.upper[:N_ARM] - arm)
            if error > 1e-3 or room.min() < PREGRASP_LIMIT_ROOM:
                continue
            scene.reset(arm)
            data.qpos[robot.hand_qpos] = hand
            mujoco.mj_forward(self.model, data)
            hits = collisions(scene)
            touching = true_contacts(scene).touching.any()
            if not (hits.palm_object or hits.robot_table or touching):
                break
        else:
            return f"no reachable, collision-free pre-grasp pose in {PREGRASP_DRAWS} draws"
        scene.hold_object(cfg.hold_object)
        self.q_target = np.zeros(self.robot.n_actuated)
        self.q_target[self.arm_vars] = arm
        self.q_target[self.spread_var] = pre.spread
        self.q_velocity = np.zeros_like(self.q_target)
        data.ctrl[:] = self.q_target
        self.posture.nominal = arm.copy()
        self._physics(0.2)
        self.sensor.tare(data)
        return ""

    def prepare(self) -> tuple[str, str]:
        """Pre-grasp, preshape, tare and close, re-placing the hand when closing felt nothing
        (as the operator would); returns (reason the start failed, closing failure outcome)."""
        for attempt in range(1, CLOSING_ATTEMPTS + 1):
            reason = self.start()
            if reason:
                return reason, ""
            failure = self.close()
            if failure != "contact_lost" or attempt == CLOSING_ATTEMPTS:
                return "", failure
        return "", "contact_lost"

    def _object_surface_distance(self, start: np.ndarray, direction: np.ndarray) -> float | None:
        """Ray distance to the object's surface at its known (resting) pose, None on a miss."""
        self.scene.reset()
        hit = mujoco.mj_ray(
            self.model, self.data, start, direction, OBJECT_GEOM_GROUPS, 0, -1, self._ray_geom
        )
        return hit if hit >= 0 and self.scene.object_geom_mask[self._ray_geom[0]] else None

    def close(self) -> str:
        """Guarded closing of every finger until it senses contact; '' or a failure outcome."""
        cfg = self.config
        step = cfg.closing_speed * self.dt
        for _ in range(round(cfg.max_closing_s / self.dt)):
            sensed = self.sensor.read(self.data)
            # A (virtual) finger stops closing as soon as one of its members senses contact.
            closing = np.ones(len(FINGERS), dtype=bool)
            for group in FINGER_GROUPS[cfg.contacts]:
                if sensed.active[list(group)].any():
                    closing[list(group)] = False
            if not closing.any():
                return ""
            if self.avoidance is None:
                inner = self.inner_vars[closing]
                self.q_target[inner] = np.minimum(
                    self.q_target[inner] + step, self.joint_limit.upper[inner]
                )
            else:
                self._close_step(closing)
            self._physics_ticks(1)
            if self._unstable():
                return "unstable"
            hits = collisions(self.scene)
            if hits.palm_object or hits.robot_table:
                self.reason = ", ".join(hits.culprits)
                return "palm_collision" if hits.palm_object else "table_collision"
        sensed = self.sensor.read(self.data)
        if (
            grasp_contacts(sensed.positions, sensed.normals, sensed.active, cfg.contacts, 1.0)
            is None
        ):
            return "contact_lost"
        return ""

    def _close_step(self, closing: np.ndarray) -> None:
        """One tick of whole-hand-aware closing: the closing fingers' inner joints are asked for
        the closing speed, the others to hold, through the QP with every limit (collision
        avoidance included), so a link that would reach the object stops or the arm makes room."""
        cfg = self.config
        self.configuration.update(self.q_target)
        targets = {
            int(var): (cfg.closing_speed if closing[i] else 0.0)
            for i, var in enumerate(self.inner_vars)
        }
        tasks = [JointVelocityTask(targets), self.posture, self.damping]
        solution = self.solver.solve(self.configuration, tasks, self.limits)
        self.q_target += solution.x * self.dt
        self.joint_limit.clip(self.q_target)
        self.q_velocity = solution.x
        self.qp_path = solution.path
        self.avoidance_rows = solution.active_rows

    def control(self) -> tuple[str, int, float]:
        """Run the law until an outcome; returns (outcome, ticks, grasp size)."""
        cfg = self.config
        law = self.law.law
        sensed = self.sensor.read(self.data)
        start = grasp_contacts(sensed.positions, sensed.normals, sensed.active, cfg.contacts, 1.0)
        if start is None:
            return "contact_lost", 0, float("nan")
        pos0 = start.virtual.positions
        size = max(float(np.max(np.linalg.norm(pos0[:, None] - pos0[None], axis=-1))), 1e-3)
        converged_for = lost_for = at_limit_for = blocked_for = 0
        blocked_from = np.inf
        clock = time.perf_counter
        for observer in self.observers:
            observer.control_started(self.model, self.data)
        for tick in range(1, cfg.max_ticks + 1):
            started = clock()
            sensed = self.sensor.read(self.data)
            operators = (
                oracle_shape_operators(self.scene, sensed.positions, sensed.normals)
                if self.oracle_curvature
                else None
            )
            grasp = grasp_contacts(
                sensed.positions, sensed.normals, sensed.active, cfg.contacts, size, operators
            )
            if grasp is None:
                lost_for += 1
                if lost_for > cfg.lost_ticks:
                    return "contact_lost", tick, size
            else:
                lost_for = 0
            eps_f_now, eps_m_now = grasp.residuals() if grasp else (np.nan, np.nan)
            sensed_at = clock()
            velocities = np.zeros((len(FINGERS), 3))
            mode = "no contact"
            if grasp is not None:
                mode = self.law.mode(grasp.virtual, self.law_params)
                speed = cfg.speed_gain * law(grasp.virtual, **self.law_params)
                # One factor for all contacts keeps the law's direction in contact space.
                fastest = float(np.max(np.linalg.norm(speed, axis=1)))
                speed *= min(1.0, cfg.speed_cap / max(fastest, 1e-12))
                velocities[grasp.fingers] = distribute_velocities(
                    speed, grasp.groups, grasp.physical, project=True
                )
            law_at = clock()
            self._track(sensed, velocities)
            qp_at = clock()
            ctrl_before = self.data.ctrl.copy() if self.observers else None
            self._physics_ticks(1)
            physics_at = clock()
            self._record(sensed, velocities, eps_f_now, eps_m_now, size, mode)
            outcome = ""
            if self._unstable():
                outcome = "unstable"
            elif (hits := collisions(self.scene)).palm_object or hits.robot_table:
                self.reason = ", ".join(hits.culprits)
                outcome = "palm_collision" if hits.palm_object else "table_collision"
            converged = (
                grasp is not None
                and np.sqrt(2 * eps_f_now) < cfg.f_tolerance
                and np.sqrt(2 * eps_m_now) < cfg.m_tolerance
            )
            converged_for = converged_for + 1 if converged else 0
            if not outcome and converged_for >= cfg.converge_ticks:
                outcome = "converged"
            at_limit_for = at_limit_for + 1 if self.joint_limit.at_limit(self.q_target) else 0
            if not outcome and at_limit_for >= cfg.limit_ticks:
                outcome = "joint_limit"
            # Blocked: the avoidance holds the motion and the residual does not fall.
            value = eps_f_now + eps_m_now if grasp is not None else np.inf
            if self.avoidance_rows:
                blocked_for += 1
                blocked_from = value if blocked_for == 1 else blocked_from
                if blocked_for >= BLOCKED_TICKS:
                    if not outcome and value > (1.0 - BLOCKED_PROGRESS) * blocked_from:
                        self.reason = ", ".join(self.avoidance_names())
                        outcome = "blocked"
                    blocked_for = 0
            else:
                blocked_for = 0
            if self.observers:
                seconds = {
                    "sensing": sensed_at - started,
                    "law": law_at - sensed_at,
                    "qp": qp_at - law_at,
                    "physics": physics_at - qp_at,
                    "tick": clock() - started,
                }
                self._notify(
                    Tick(
                        tick,
                        sensed,
                        velocities,
                        mode,
                        self.qp_path,
                        self.avoidance_rows,
                        ctrl_before,
                        self.setpoint.copy(),
                        self.substeps,
                        seconds,
                    )
                )
            if outcome:
                return outcome, tick, size
        return "timeout", cfg.max_ticks, size

    # -- per tick -------------------------------------------------------------------------------

    def _track(
        self,
        sensed: SensedContacts,
        tangential: np.ndarray,
        setpoint: float | None = None,
        carry: np.ndarray | None = None,
    ) -> None:
        """Hybrid force-position step: assemble this tick's tasks, solve the QP over the actuated
        joints' velocities with the limits, integrate into the servo targets.

        ``setpoint`` overrides the normal force setpoint (the lift test's squeeze); ``carry`` is a
        world velocity added to every tracked contact (the lift itself).
        """
        cfg = self.config
        setpoint = cfg.force_setpoint if setpoint is None else setpoint
        self.configuration.update(self.q_target)
        # A finger that lost contact keeps its last sensed contact for memory_ticks and is pushed
        # back along that normal (the admittance with N = 0); after that it closes by joint.
        memory = self.contact_memory
        memory.update(sensed)
        tracked = np.flatnonzero(memory.age <= cfg.memory_ticks)
        frames = [self.tip_frames[i] for i in tracked]
        normals = memory.normals[tracked]
        pressing = np.where(sensed.active, sensed.normal_force, 0.0)[tracked]
        speeds = admittance_speed(pressing, setpoint, cfg.admittance_gain, cfg.normal_speed_cap)
        velocities = tangential[tracked]
        if carry is not None:
            velocities = velocities + carry
            speeds = speeds + normals @ carry
        kappa = memory.curvature_along(tracked, tangential[tracked])
        tasks = [
            ContactTrackingTask(frames, velocities, normals, kappa, self.sensor.radius),
            NormalAdmittanceTask(frames, normals, speeds, weight=10.0),
            PadRollingTask(frames, memory.positions[tracked], cfg.pad_roll_gain, cfg.pad_dead_band),
            self.posture,
            JointVelocityTask(self._joint_targets(memory)),
            self.damping,
        ]
        solution = self.solver.solve(self.configuration, tasks, self.limits)
        self.q_target += solution.x * self.dt
        self.joint_limit.clip(self.q_target)
        self.q_velocity = solution.x
        self.qp_path = solution.path
        self.avoidance_rows = solution.active_rows

    def _notify(self, tick: Tick) -> None:
        for observer in self.observers:
            observer.tick(tick)

    def avoidance_names(self) -> list[str]:
        """The pairs the collision avoidance held on the last tick ("robot geom/world geom")."""
        if self.avoidance is None:
            return []
        model = self.model
        pairs = self.avoidance.active_pairs
        return [f"{model.geom(a).name}/{model.geom(b).name}" for a, b in pairs]

    def _joint_targets(self, memory: ContactMemory) -> dict[int, float]:
        """Velocity targets of directly commanded joints: the fingers of a virtual finger with no
        contact left to track close; a member whose partner holds the contact opens, to keep its
        links off the object; arm joints near a limit are pushed away from it."""
        cfg = self.config
        targets = self.joint_limit.avoidance_targets(self.q_target)
        speed = FREE_FINGER_CLOSING * cfg.closing_speed
        for group in FINGER_GROUPS[cfg.contacts]:
            free = [i for i in group if memory.age[i] > cfg.memory_ticks]
            for i in free:
                var = int(self.inner_vars[i])
                if len(free) == len(group):
                    targets[var] = speed
                else:
                    opening = FREE_MEMBER_GAIN * (FREE_MEMBER_INNER - self.q_target[var])
                    targets[var] = float(np.clip(opening, -speed, speed))
        return targets

    def _physics(self, seconds: float) -> None:
        for _ in range(round(seconds / self.model.opt.timestep)):
            mujoco.mj_step(self.model, self.data)

    def _physics_ticks(self, ticks: int) -> None:
        """Step the physics, ramping the servo targets linearly to ``q_target`` over each tick
        (the servo-rate interpolation of a real controller: a target step every 20 ms would jolt
        the 12 g fingertips and their load cells)."""
        model, data = self.model, self.data
        # Velocity feed-forward through the setpoint: a PD servo tracking a ramp lags by
        # (kv + damping) / kp times the speed; leading the setpoint by that much removes the lag.
        setpoint = np.clip(
            self.q_target + self.servo_lead * self.q_velocity,
            self.joint_limit.lower,
            self.joint_limit.upper,
        )
        self.setpoint = setpoint
        for _ in range(ticks):
            increment = (setpoint - data.ctrl) / self.substeps
            for _ in range(self.substeps):
                data.ctrl += increment
                mujoco.mj_step(model, data)

    def _unstable(self) -> bool:
        data = self.data
        if data.warning.number.any():
            warned = np.flatnonzero(data.warning.number)
            self.reason = "MuJoCo warning: " + ", ".join(
                mujoco.mjtWarning(int(w)).name for w in warned
            )
            return True
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            self.reason = "NaN in the state"
            return True
        return False

    def _record(
        self,
        sensed: SensedContacts,
        commanded: np.ndarray,
        eps_f: float,
        eps_m: float,
        size: float,
        mode: str,
    ) -> None:
        truth = true_contacts(self.scene)
        grasp = grasp_contacts(
            truth.positions, truth.normals, truth.touching, self.config.contacts, size
        )
        true_f, true_m = grasp.residuals() if grasp else (np.nan, np.nan)
        self.history["eps_f_sensed"].append(float(eps_f))
        self.history["eps_m_sensed"].append(float(eps_m))
        self.history["eps_f_true"].append(float(true_f))
        self.history["eps_m_true"].append(float(true_m))
        self.trace.append(
            {
                "sensed_positions": sensed.positions.copy(),
                "sensed_normals": sensed.normals.copy(),
                "sensed_active": sensed.active.copy(),
                "sensed_forces": sensed.force_world.copy(),
                "commanded_velocities": commanded,
                "qp_bounded": self.qp_path != "unconstrained",
                "qp_path": self.qp_path,
                "avoidance_rows": self.avoidance_rows,
                "mode": mode,
                "true_positions": truth.positions,
                "true_normals": truth.normals,
                "true_touching": truth.touching,
                "true_forces": truth.forces,
                "qpos": self.data.qpos.copy(),
            }
        )

    def lift_test(self) -> dict:
        """Squeeze to ``LIFT_SQUEEZE_FORCE``, release the object, lift it ``LIFT_HEIGHT`` at
        ``LIFT_SPEED``, hold ``LIFT_HOLD_S``; ``held`` when the object moved less than 1 cm and
        10° relative to the palm (issue 5). Driven by the sensed contacts like the synthesis."""
        zero = np.zeros((len(FINGERS), 3))
        up = np.array([0.0, 0.0, LIFT_SPEED])
        phases = (
            (LIFT_SQUEEZE_S, None),
            (LIFT_HEIGHT / LIFT_SPEED, up),
            (LIFT_HOLD_S, None),
        )
        with lift_physics(self.model):
            return self._lift(phases, zero)

    def _lift(self, phases: tuple, zero: np.ndarray) -> dict:
        before = None
        start_height = self.data.xpos[self.scene.object_body][2]
        for index, (seconds, carry) in enumerate(phases):
            if index == 1:
                self.scene.hold_object(False)
                before = pose_in_palm(self.scene)
            for _ in range(round(seconds / self.dt)):
                sensed = self.sensor.read(self.data)
                self._track(sensed, zero, setpoint=LIFT_SQUEEZE_FORCE, carry=carry)
                self._physics_ticks(1)
                if self._unstable():
                    return {"held": False, "slip_m": None, "slip_rad": None, "reason": self.reason}
        shift, angle = relative_motion(before, pose_in_palm(self.scene))
        lifted = float(self.data.xpos[self.scene.object_body][2] - start_height)
        held = shift < LIFT_MAX_SLIP_M and angle < LIFT_MAX_SLIP_RAD
        return {"held": bool(held), "slip_m": shift, "slip_rad": angle, "lifted_m": lifted}

    def orientation(self) -> float:
        """Hand orientation now, from the true contacts (sensed if the truth lacks a finger)."""
        truth = true_contacts(self.scene)
        contacts = self.config.contacts
        grasp = grasp_contacts(truth.positions, truth.normals, truth.touching, contacts, 1.0)
        if grasp is None:
            sensed = self.sensor.read(self.data)
            grasp = grasp_contacts(sensed.positions, sensed.normals, sensed.active, contacts, 1.0)
        if grasp is None:
            return float("nan")
        return hand_orientation(grasp.virtual.positions, object_axis(self.scene))

    def true_contacts(self) -> list[dict]:
        """True contacts per touching finger now, in the object frame (for the record)."""
        truth = true_contacts(self.scene)
        rotation = self.data.xmat[self.scene.object_body].reshape(3, 3)
        origin = self.data.xpos[self.scene.object_body]
        contacts = []
        for i, finger in enumerate(FINGERS):
            if not truth.touching[i]:
                continue
            contacts.append(
                {
                    "finger": finger,
                    "position": (rotation.T @ (truth.positions[i] - origin)).tolist(),
                    "normal": (rotation.T @ truth.normals[i]).tolist(),
                    "force": (rotation.T @ truth.forces[i]).tolist(),
                }
            )
        return contacts


def run_trial(
    config: TrialConfig, seed: int, observers: Sequence[TrialObserver] = ()
) -> TrialRecord:
    """Run one trial; the same (config, seed) gives the same record (wall time aside).
    ``observers`` (:class:`TrialObserver`) see the control phase start and every tick."""
    wall = time.perf_counter()
    trial = _Trial(config, seed, observers)
    outcome, ticks, size = "", 0, float("nan")
    orientation_initial = float("nan")
    initial_contacts: list[dict] = []
    reason, failure = trial.prepare()
    if reason:
        outcome = "unstable"
    else:
        orientation_initial = trial.orientation()
        initial_contacts = trial.true_contacts()
        if failure:
            outcome = failure
        else:
            outcome, ticks, size = trial.control()
    history = trial.history
    last = {key: (values[-1] if values else float("nan")) for key, values in history.items()}
    orientation_final = trial.orientation()
    final_contacts = trial.true_contacts()
    epsilon = lift = None
    if outcome == "converged" and config.validate:
        epsilon = grasp_epsilon(trial.scene)
        lift = trial.lift_test()
    return TrialRecord(
        seed=seed,
        object=config.object,
        contacts=config.contacts,
        law=config.law,
        outcome=outcome,
        ticks=ticks,
        orientation_initial=orientation_initial,
        orientation_final=orientation_final,
        eps_f_final=last["eps_f_true"],
        eps_m_final=last["eps_m_true"],
        eps_f_sensed_final=last["eps_f_sensed"],
        eps_m_sensed_final=last["eps_m_sensed"],
        grasp_size=size,
        final_contacts=final_contacts,
        initial_contacts=initial_contacts,
        avoidance=config.avoidance,
        wall_s=time.perf_counter() - wall,
        reason=reason or trial.reason,
        epsilon=epsilon,
        lift=lift,
        oracle_curvature=trial.oracle_curvature,
        history=history,
        trace=trial.trace,
    )
