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
from dataclasses import dataclass, field, fields
from functools import lru_cache

import mujoco
import numpy as np

from controllers import (
    LAWS,
    Contacts,
    cross,
    distribute_velocities,
    is_parallel_opposition,
)
from graspsim.contact_memory import ContactMemory
from graspsim.contact_sensing import ContactSensor, SensedContacts
from graspsim.grasp_contacts import FINGER_GROUPS, grasp_contacts
from graspsim.ground_truth import collisions, object_axis, true_contacts
from graspsim.hybrid_qp import LIMIT_MARGIN, N_ARM, HybridQP, QPWeights
from graspsim.kinematics import RobotKinematics
from graspsim.load_cell_noise import LoadCellNoise
from graspsim.model_files import object_spec
from graspsim.oracle_curvature import oracle_shape_operators
from graspsim.orientation import hand_orientation
from graspsim.posing import OpenHandModel, arm_configuration_for_palm
from graspsim.pregrasp import PRESHAPE_SPREAD, draw_line_angle, sample_pregrasp
from graspsim.robot_index import FINGERS
from graspsim.scene import Scene, SceneConfig, build_scene
from graspsim.validation import grasp_epsilon, pose_in_palm, relative_motion

OUTCOMES = (
    "converged",
    "palm_collision",
    "table_collision",
    "contact_lost",
    "joint_limit",
    "timeout",
    "unstable",
)
SPREAD_VAR = N_ARM
INNER_VARS = (N_ARM + 1, N_ARM + 2, N_ARM + 3)
#: Laws that need the object's curvature and get it from its analytic model (oracle curvature).
ORACLE_CURVATURE_LAWS = frozenset({"null_space"})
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
#: Arm joints closer than LIMIT_ZONE (rad) to a limit get a joint task pushing them away at
#: LIMIT_PUSH_GAIN rad/s per rad of intrusion.
LIMIT_ZONE = 0.3
LIMIT_PUSH_GAIN = 2.0
CLOSING_ATTEMPTS = 10
#: Where on the pad contact should sit, in the fingertip site frame: on the inner face (-x),
#: turned 30° towards the tip's end (+z), away from the distal link.
PAD_FRONT = np.array([-np.cos(np.pi / 6), 0.0, np.sin(np.pi / 6)])
#: Lift test (issue 5): squeeze force per fingertip (N) and its settling time, lift height and
#: speed, hold time, and the largest slip relative to the palm that still counts as held.
LIFT_SQUEEZE_FORCE = 6.0
LIFT_SQUEEZE_S = 1.5
LIFT_HEIGHT = 0.10
LIFT_SPEED = 0.05
LIFT_HOLD_S = 2.0
LIFT_MAX_SLIP_M = 0.01
LIFT_MAX_SLIP_RAD = np.radians(10.0)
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
    reason: str = ""
    epsilon: float | None = None
    lift: dict | None = None
    oracle_curvature: bool = False
    history: dict[str, list[float]] = field(default_factory=dict)
    trace: list[dict] = field(default_factory=list, repr=False)

    def to_json(self, with_history: bool = True) -> dict:
        """A JSON-ready dict (no per-tick contact trace; the rerun recording holds that)."""
        skip = {"trace"} if with_history else {"trace", "history"}
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}


@lru_cache(maxsize=4)
def _scene_for(object_name: str) -> Scene:
    return build_scene(SceneConfig(object=object_name))


class _Trial:
    """The state of one running trial; :func:`run_trial` is its only user."""

    def __init__(self, config: TrialConfig, seed: int) -> None:
        self.config = config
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
        n_hand = 4
        self.qp = HybridQP(
            lower=self.kin.lower,
            upper=self.kin.upper,
            velocity_limit=np.r_[
                np.full(N_ARM, ARM_VELOCITY_LIMIT), np.full(n_hand, HAND_VELOCITY_LIMIT)
            ],
            dt=self.dt,
            posture=np.zeros(N_ARM),
            weights=QPWeights(),
        )
        self.q_target = np.zeros(self.model.nu)
        self.q_velocity = np.zeros(self.model.nu)
        self.qp_bounded = False
        model = self.model
        servo_dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]
        stall_margin = LIMIT_MARGIN + 0.01
        self._arm_stall_low = model.actuator_ctrlrange[:N_ARM, 0] + stall_margin
        self._arm_stall_high = model.actuator_ctrlrange[:N_ARM, 1] - stall_margin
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
        # Eq. 7 needs curvature; DESIGN.md allows the object's analytic one, labelled as such.
        self.oracle_curvature = config.law in ORACLE_CURVATURE_LAWS
        # The switching law's β (eq. 18) defaults to the convergence tolerance on |f|: with
        # sensed normals |f| rarely falls below the library's kinematic default of 1e-3.
        self.law_params = dict(config.law_params)
        if config.law == "switching":
            self.law_params.setdefault("beta", config.f_tolerance)
        self.reason = ""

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
            hand = np.zeros(8)
            hand[[0, 3]] = pre.spread
            arm, error = arm_configuration_for_palm(self.kin, pre.palm, hand)
            room = np.minimum(arm - self.kin.lower[:N_ARM], self.kin.upper[:N_ARM] - arm)
            if error > 1e-3 or room.min() < PREGRASP_LIMIT_ROOM:
                continue
            scene.reset(arm)
            data.qpos[robot.hand_qpos[[0, 3]]] = pre.spread
            mujoco.mj_forward(self.model, data)
            hits = collisions(scene)
            touching = true_contacts(scene).touching.any()
            if not (hits.palm_object or hits.robot_table or touching):
                break
        else:
            return f"no reachable, collision-free pre-grasp pose in {PREGRASP_DRAWS} draws"
        scene.hold_object(cfg.hold_object)
        self.q_target = np.r_[arm, pre.spread, 0.0, 0.0, 0.0]
        self.q_velocity = np.zeros_like(self.q_target)
        data.ctrl[:] = self.q_target
        self.qp.posture = arm.copy()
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
            inner = self.q_target[8:11]
            inner[closing] = np.minimum(inner[closing] + step, self.kin.upper[[8, 11, 13]][closing])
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

    def control(self) -> tuple[str, int, float]:
        """Run the law until an outcome; returns (outcome, ticks, grasp size)."""
        cfg = self.config
        law = LAWS[cfg.law]
        sensed = self.sensor.read(self.data)
        start = grasp_contacts(sensed.positions, sensed.normals, sensed.active, cfg.contacts, 1.0)
        if start is None:
            return "contact_lost", 0, float("nan")
        pos0 = start.virtual.positions
        size = max(float(np.max(np.linalg.norm(pos0[:, None] - pos0[None], axis=-1))), 1e-3)
        converged_for = lost_for = at_limit_for = 0
        for tick in range(1, cfg.max_ticks + 1):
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
            velocities = np.zeros((len(FINGERS), 3))
            mode = "no contact"
            if grasp is not None:
                mode = self._mode(grasp.virtual, eps_f_now)
                speed = cfg.speed_gain * law(grasp.virtual, **self.law_params)
                # One factor for all contacts keeps the law's direction in contact space.
                fastest = float(np.max(np.linalg.norm(speed, axis=1)))
                speed *= min(1.0, cfg.speed_cap / max(fastest, 1e-12))
                velocities[grasp.fingers] = distribute_velocities(
                    speed, grasp.groups, grasp.physical, project=True
                )
            self._track(sensed, velocities)
            self._physics_ticks(1)
            self._record(sensed, velocities, eps_f_now, eps_m_now, size, mode)
            if self._unstable():
                return "unstable", tick, size
            hits = collisions(self.scene)
            if hits.palm_object or hits.robot_table:
                self.reason = ", ".join(hits.culprits)
                return ("palm_collision" if hits.palm_object else "table_collision"), tick, size
            converged = (
                grasp is not None
                and np.sqrt(2 * eps_f_now) < cfg.f_tolerance
                and np.sqrt(2 * eps_m_now) < cfg.m_tolerance
            )
            converged_for = converged_for + 1 if converged else 0
            if converged_for >= cfg.converge_ticks:
                return "converged", tick, size
            at_limit_for = at_limit_for + 1 if self._at_limit() else 0
            if at_limit_for >= cfg.limit_ticks:
                return "joint_limit", tick, size
        return "timeout", cfg.max_ticks, size

    # -- per tick -------------------------------------------------------------------------------

    def _mode(self, virtual: Contacts, eps_f_now: float) -> str:
        """What the law is doing: escaping parallel opposition (eq. 5), or for the switching law
        whether the moment term is on (eq. 18, |f| <= β), else the law's own name."""
        params = self.law_params
        if params.get("escape", True) and is_parallel_opposition(virtual):
            return "escape (eq. 5)"
        if self.config.law == "switching":
            beta = params["beta"]
            return "switching: force + moment" if 2 * eps_f_now <= beta**2 else "switching: force"
        return self.config.law

    def _track(
        self,
        sensed: SensedContacts,
        tangential: np.ndarray,
        setpoint: float | None = None,
        carry: np.ndarray | None = None,
    ) -> None:
        """Hybrid force-position step: QP over the joint velocities, integrate into targets.

        ``setpoint`` overrides the normal force setpoint (the lift test's squeeze); ``carry`` is a
        world velocity added to every tracked contact (the lift itself).
        """
        cfg = self.config
        setpoint = cfg.force_setpoint if setpoint is None else setpoint
        q = self.data.qpos[self.robot.robot_qpos]
        self.kin.update(q)
        # A finger that lost contact keeps its last sensed contact for memory_ticks and is pushed
        # back along that normal (the admittance with N = 0); after that it closes by joint.
        memory = self.contact_memory
        memory.update(sensed)
        tracked = np.flatnonzero(memory.age <= cfg.memory_ticks)
        pressing = np.where(sensed.active, sensed.normal_force, 0.0)
        normal_speed = np.clip(
            cfg.admittance_gain * (pressing - setpoint),
            -cfg.normal_speed_cap,
            cfg.normal_speed_cap,
        )
        # The pad is a sphere: the contact on the object follows the pad's centre (the site),
        # whatever the pad's spin, so the centre is what tracks the contact velocity.
        jacobians = np.zeros((len(tracked), 6, self.kin.model.nv))
        for row, i in enumerate(tracked):
            jacobians[row] = self.kin.jacobian(self.tip_frames[i])
        # Roll the pad when the contact direction s strays more than the dead band from the pad's
        # front s*: a tip turning at ω moves a fixed contact by ds = -ω x s, so ω runs along
        # s* x s. Rolling also moves the contact on the object, which the law does not model,
        # hence the dead band.
        sites = self.robot.tip_sites[tracked]
        offsets = memory.positions[tracked] - self.data.site_xpos[sites]
        directions = offsets / np.maximum(np.linalg.norm(offsets, axis=1, keepdims=True), 1e-9)
        pad_front = self.data.site_xmat[sites].reshape(-1, 3, 3) @ PAD_FRONT
        axes = cross(pad_front, directions)
        sines = np.linalg.norm(axes, axis=1)
        stray = np.arctan2(sines, np.einsum("ij,ij->i", pad_front, directions))
        stray -= cfg.pad_dead_band
        rolling = np.where(
            ((stray > 0) & (sines > 1e-9))[:, None],
            cfg.pad_roll_gain * stray[:, None] * axes / np.maximum(sines, 1e-9)[:, None],
            0.0,
        )
        # The pad's centre runs on a surface offset by the pad radius: to move the contact at v
        # on a surface of curvature κ, the centre moves at v (1 + R κ).
        kappa = memory.curvature_along(tracked, tangential[tracked])
        scale = 1.0 + self.sensor.radius * kappa[:, None]
        targets = (
            scale * tangential[tracked] + normal_speed[tracked, None] * memory.normals[tracked]
        )
        if carry is not None:
            targets += carry
        # Close, by joint, the fingers of a virtual finger that has no contact left to track;
        # a finger whose partner holds the contact opens, to keep its links off the object.
        joint_targets = {}
        for group in FINGER_GROUPS[cfg.contacts]:
            free = [i for i in group if memory.age[i] > cfg.memory_ticks]
            speed = FREE_FINGER_CLOSING * cfg.closing_speed
            for i in free:
                if len(free) == len(group):
                    joint_targets[INNER_VARS[i]] = speed
                else:
                    inner = self.q_target[INNER_VARS[i]]
                    joint_targets[INNER_VARS[i]] = float(
                        np.clip(FREE_MEMBER_GAIN * (FREE_MEMBER_INNER - inner), -speed, speed)
                    )
        # Arm joints inside the avoidance zone of a limit are asked to move away from it.
        arm = self.q_target[:N_ARM]
        push = np.maximum(0.0, LIMIT_ZONE - (arm - self._ctrl_low[:N_ARM])) - np.maximum(
            0.0, LIMIT_ZONE - (self._ctrl_high[:N_ARM] - arm)
        )
        for joint in np.flatnonzero(push):
            joint_targets[int(joint)] = LIMIT_PUSH_GAIN * push[joint]
        full_target = self._full_target()
        # Two contacts: F1 and F2 stay side by side (the spread motor is not backdrivable).
        locked = (SPREAD_VAR,) if cfg.contacts == 2 else ()
        result = self.qp.solve(
            full_target,
            jacobians[:, :3],
            targets,
            joint_targets,
            jacobians[:, 3:],
            rolling,
            locked,
        )
        self.q_target += result.reduced * self.dt
        np.clip(self.q_target, self._ctrl_low, self._ctrl_high, out=self.q_target)
        self.q_velocity = result.reduced
        self.qp_bounded = result.bounded

    def _full_target(self) -> np.ndarray:
        """The 15 joint targets (couplings applied) of the 11 actuator targets."""
        return self.qp.coupling @ self.q_target

    @property
    def _ctrl_low(self) -> np.ndarray:
        return self.model.actuator_ctrlrange[:, 0]

    @property
    def _ctrl_high(self) -> np.ndarray:
        return self.model.actuator_ctrlrange[:, 1]

    def _at_limit(self) -> bool:
        """An arm joint held by the QP's limit damper (within its margin of a limit)."""
        arm = self.q_target[:N_ARM]
        return bool(((arm <= self._arm_stall_low) | (arm >= self._arm_stall_high)).any())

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
            self.q_target + self.servo_lead * self.q_velocity, self._ctrl_low, self._ctrl_high
        )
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
                "qp_bounded": self.qp_bounded,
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

    def final_contacts(self) -> list[dict]:
        """True final contacts per finger in the object frame."""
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


def run_trial(config: TrialConfig, seed: int) -> TrialRecord:
    """Run one trial; the same (config, seed) gives the same record (wall time aside)."""
    wall = time.perf_counter()
    trial = _Trial(config, seed)
    outcome, ticks, size = "", 0, float("nan")
    orientation_initial = float("nan")
    reason, failure = trial.prepare()
    if reason:
        outcome = "unstable"
    else:
        orientation_initial = trial.orientation()
        if failure:
            outcome = failure
        else:
            outcome, ticks, size = trial.control()
    history = trial.history
    last = {key: (values[-1] if values else float("nan")) for key, values in history.items()}
    orientation_final = trial.orientation()
    final_contacts = trial.final_contacts()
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
        wall_s=time.perf_counter() - wall,
        reason=reason or trial.reason,
        epsilon=epsilon,
        lift=lift,
        oracle_curvature=trial.oracle_curvature,
        history=history,
        trace=trial.trace,
    )
