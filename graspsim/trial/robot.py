"""The robot a trial drives: the scene, its load cells and contact memory, the hybrid layer
(tasks and limits on a persistent QP) and the servo targets it integrates into.

Every phase (placement, closing, synthesis, the lift test) moves the robot through this one
object: :meth:`TrialRobot.track` (a hybrid force-position tick) or :meth:`TrialRobot.close_step`
(a closing tick), then :meth:`TrialRobot.step` (the physics of one control tick).
"""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np

from controllers import LAW_SPECS
from graspsim.contact_memory import ContactMemory
from graspsim.contact_sensing import ContactSensor, SensedContacts
from graspsim.grasp_contacts import FINGER_GROUPS, grasp_contacts
from graspsim.ground_truth import object_axis, true_contacts
from graspsim.kinematics import RobotKinematics
from graspsim.load_cell_noise import LoadCellNoise
from graspsim.orientation import hand_orientation
from graspsim.qp import Configuration, QPSolver
from graspsim.qp.limits import (
    CollisionAvoidanceLimit,
    JointPositionLimit,
    LockedJoints,
    SupportPlaneLimit,
    VelocityLimit,
    avoidance_for_scene,
    support_for_scene,
)
from graspsim.qp.tasks import (
    ArmNormalTask,
    ContactTrackingTask,
    DampingTask,
    JointVelocityTask,
    NormalAdmittanceTask,
    PadRollingTask,
    PostureTask,
    admittance_speed,
    contact_setpoints,
)
from graspsim.robot_index import ARM_JOINTS, FINGERS
from graspsim.scene import Scene, SceneConfig, build_scene
from graspsim.trial.config import TrialConfig, substeps
from graspsim.trial.force_schedule import ForceSchedule

#: Joint velocity limits of the QP (rad/s).
ARM_VELOCITY_LIMIT = 1.0
HAND_VELOCITY_LIMIT = 1.5
#: Joint speed of a finger that has no contact to track, as a fraction of the closing speed.
FREE_FINGER_CLOSING = 0.25
#: A virtual finger's member without contact opens towards this inner angle (rad) at this gain
#: (1/s), so that its links stay off the object while its partner holds the contact.
FREE_MEMBER_INNER = 0.05
FREE_MEMBER_GAIN = 2.0


def grip_speeds(pressing: np.ndarray, squeeze: np.ndarray, gain: float, cap: float) -> np.ndarray:
    """Normal speeds of a grip: the admittance ``k_a (N − N*)`` applied to the grasp's TOTAL
    pressing force, distributed over the fingers in proportion to their share ``N*_i`` of the
    squeeze, ``v_n,i = k_a N*_i (Σ N / Σ N* − 1)`` (clipped to ``±cap``).

    Per-finger regulation (:func:`admittance_speed`) has no equilibrium when the setpoints do
    not balance (e.g. F1 and F2 at 6 N each against F3 at 6 N), and even with balanced setpoints
    a small sensing bias leaves one: the fingers then push the object through the hand at up to
    ``cap``. The balanced pattern (``Σ N*_i n_i ≈ 0`` at a converged grasp, eqs. 1-2) is the
    internal squeeze, orthogonal to the normal speeds a rigid motion of the object produces, so
    the grip changes the grasp force without moving the object relative to the palm; how the
    total splits between the fingers is left to statics.
    """
    total = float(np.sum(squeeze))
    ratio = float(np.sum(pressing)) / total if total > 0 else 1.0
    return np.clip(gain * squeeze * (ratio - 1.0), -cap, cap)


@lru_cache(maxsize=4)
def scene_for(object_name: str) -> Scene:
    """The compiled scene of an object, shared by the trials of a process (each trial resets
    it)."""
    return build_scene(SceneConfig(object=object_name))


class TrialRobot:
    """The scene, sensing, hybrid layer and servo state of one running trial."""

    def __init__(self, config: TrialConfig, noise_rng: np.random.Generator) -> None:
        self.config = config
        self.scene = scene_for(config.object)
        self.model, self.data, self.robot = self.scene.model, self.scene.data, self.scene.robot
        self.kin = RobotKinematics(self.scene.config.base_pos, self.scene.config.base_quat)
        self.tip_frames = [self.kin.frame_id(f"{f}_tip_site") for f in FINGERS]
        self.dt = 1.0 / config.control_hz
        self.substeps = substeps(config.control_hz)
        noise = LoadCellNoise(noise_rng, enabled=config.noise)
        self.sensor = ContactSensor(self.model, self.robot, noise, config.contact_threshold)
        estimates = config.curvature == "estimated" and LAW_SPECS[config.law].needs_curvature
        self.contact_memory = ContactMemory(len(FINGERS), config.memory_ticks, shapes=estimates)
        model = self.model
        servo_dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]
        self.servo_lead = (-model.actuator_biasprm[:, 2] + model.dof_damping[servo_dofs]) / (
            model.actuator_gainprm[:, 0]
        )
        self._build_hybrid_layer()
        self.loop = config.force_loop_settings()
        if self.loop.servo_lead == "none":
            self.servo_lead[:] = 0.0
        elif self.loop.servo_lead == "arm":
            arm = np.zeros(len(self.servo_lead), dtype=bool)
            arm[self.arm_vars] = True
            self.servo_lead[~arm] = 0.0
        self.schedule = self.new_schedule()

    def new_attempt(self) -> None:
        """A new attempt (a regrasp's, :mod:`graspsim.trial.regrasp`) starts with empty contact
        memory and the force schedule light."""
        cfg = self.config
        estimates = cfg.curvature == "estimated" and LAW_SPECS[cfg.law].needs_curvature
        self.contact_memory = ContactMemory(len(FINGERS), cfg.memory_ticks, shapes=estimates)
        self.schedule = self.new_schedule()

    def new_schedule(self) -> ForceSchedule:
        """The balance-scheduled setpoint of an attempt (graspsim/trial/force_schedule.py)."""
        cfg = self.config
        return ForceSchedule(
            cfg.force_setpoint, self.loop.min_force_setpoint, cfg.balance_high, cfg.balance_low
        )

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
        self.support: SupportPlaneLimit | None = None
        rows = 0
        if cfg.avoidance and cfg.support_plane:
            self.support = support_for_scene(
                self.scene,
                self.kin,
                minimum_distance=cfg.avoidance_distance,
                pad_distance=cfg.support_pad_distance,
                detection_distance=cfg.avoidance_detection,
                gain=cfg.avoidance_gain,
            )
            self.limits.append(self.support)
            rows += self.support.max_rows
        if cfg.avoidance:
            self.avoidance = avoidance_for_scene(
                self.scene,
                self.kin,
                above_plane=self.support.geoms if self.support else (),
                minimum_distance=cfg.avoidance_distance,
                detection_distance=cfg.avoidance_detection,
                gain=cfg.avoidance_gain,
            )
            self.limits.append(self.avoidance)
            rows += self.avoidance.max_rows
        self.solver = QPSolver(n, max_rows=rows)
        self.posture = PostureTask(self.arm_vars, np.zeros(len(ARM_JOINTS)))
        self.damping = DampingTask()
        self.q_target = np.zeros(n)
        self.q_velocity = np.zeros(n)
        self.setpoint = np.zeros(n)
        self.qp_path = "unconstrained"
        self.avoidance_rows = 0

    # -- moving ---------------------------------------------------------------------------------

    def hold(self, arm: np.ndarray, spread: float) -> None:
        """Servo targets at the arm pose ``arm`` and the hand open at ``spread`` (a placement);
        the arm posture task pulls towards this pose from now on."""
        self.q_target = np.zeros(self.robot.n_actuated)
        self.q_target[self.arm_vars] = arm
        self.q_target[self.spread_var] = spread
        self.q_velocity = np.zeros_like(self.q_target)
        self.data.ctrl[:] = self.q_target
        self.posture.nominal = np.asarray(arm, dtype=float).copy()

    def settle(self, seconds: float) -> None:
        """Step the physics with the servo commands as they are."""
        for _ in range(round(seconds / self.model.opt.timestep)):
            mujoco.mj_step(self.model, self.data)

    def track(
        self,
        sensed: SensedContacts,
        tangential: np.ndarray,
        squeeze: np.ndarray | None = None,
        carry: np.ndarray | None = None,
    ) -> None:
        """Hybrid force-position step: assemble this tick's tasks, solve the QP over the actuated
        joints' velocities with the limits, integrate into the servo targets.

        ``squeeze`` (per finger, N) replaces the per-finger normal force regulation by a grip
        (:func:`grip_speeds`, the lift test); ``carry`` is a world velocity added to every
        tracked contact (the lift itself).
        """
        cfg = self.config
        self.configuration.update(self.q_target)
        # A finger that lost contact keeps its last sensed contact for memory_ticks and is pushed
        # back along that normal (the admittance with N = 0); after that it closes by joint.
        memory = self.contact_memory
        memory.update(sensed)
        tracked = np.flatnonzero(memory.age <= cfg.memory_ticks)
        frames = [self.tip_frames[i] for i in tracked]
        normals = memory.normals[tracked]
        pressing = np.where(sensed.active, sensed.normal_force, 0.0)[tracked]
        if squeeze is None:
            setpoints = contact_setpoints(
                sensed.active[tracked],
                memory.age[tracked],
                self.schedule.effective,
                cfg.force_setpoint,
                self.loop.reapproach_delay,
            )
            speeds = admittance_speed(
                pressing, setpoints, cfg.admittance_gain, cfg.normal_speed_cap
            )
        else:
            speeds = grip_speeds(
                pressing, squeeze[tracked], cfg.admittance_gain, cfg.normal_speed_cap
            )
        velocities = tangential[tracked]
        if carry is not None:
            velocities = velocities + carry
            speeds = speeds + normals @ carry
        kappa = memory.curvature_along(tracked, tangential[tracked])
        loop = self.loop
        tasks = [
            ContactTrackingTask(frames, velocities, normals, kappa, self.sensor.radius),
            NormalAdmittanceTask(frames, normals, speeds, weight=loop.admittance_weight),
            PadRollingTask(frames, memory.positions[tracked], cfg.pad_roll_gain, cfg.pad_dead_band),
            self.posture,
            JointVelocityTask(self._joint_targets(memory)),
            self.damping,
        ]
        if loop.arm_normal_weight > 0:
            tasks.append(ArmNormalTask(frames, normals, self.arm_vars, loop.arm_normal_weight))
        self._solve(tasks)

    def close_step(self, closing: np.ndarray) -> None:
        """One tick of whole-hand-aware closing: the closing fingers' inner joints are asked for
        the closing speed, the others to hold, through the QP with every limit (collision
        avoidance included), so a link that would reach the object stops or the arm makes room."""
        self.configuration.update(self.q_target)
        targets = {
            int(var): (self.config.closing_speed if closing[i] else 0.0)
            for i, var in enumerate(self.inner_vars)
        }
        self._solve([JointVelocityTask(targets), self.posture, self.damping])

    def drive(self, targets: dict[int, float]) -> None:
        """One tick of joint velocity ``targets`` (variable: rad/s) through the QP with every
        limit (the regrasp's transit moves, graspsim/trial/regrasp/)."""
        self.configuration.update(self.q_target)
        self._solve([JointVelocityTask(targets), self.damping])

    def close_by_joint(self, closing: np.ndarray) -> None:
        """One tick of the paper's closing: the closing fingers' inner targets step on at the
        closing speed, nothing else moves (no QP, no avoidance)."""
        inner = self.inner_vars[closing]
        step = self.config.closing_speed * self.dt
        self.q_target[inner] = np.minimum(
            self.q_target[inner] + step, self.joint_limit.upper[inner]
        )

    def _solve(self, tasks: list) -> None:
        solution = self.solver.solve(self.configuration, tasks, self.limits)
        self.q_target += solution.x * self.dt
        self.joint_limit.clip(self.q_target)
        self.q_velocity = solution.x
        self.qp_path = solution.path
        # The support plane's held rows are not an obstruction (``blocked`` counts the object's
        # and the arm's): a pad stopped above the table leaves the law the rest of the grasp.
        held = solution.active_rows
        support = self.support.held(solution.x) if held and self.support is not None else 0
        self.avoidance_rows = held - support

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

    def step(self) -> None:
        """The physics of one control tick, ramping the servo commands linearly to the targets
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
        # The ramp adds into one view of the commands: ``data.ctrl += increment`` would also
        # write the array back through MjData's setter at every substep (3-5 % of the physics,
        # measured against a bare replay; the sums are the same, bit for bit).
        ctrl = data.ctrl
        increment = (setpoint - ctrl) / self.substeps
        for _ in range(self.substeps):
            ctrl += increment
            mujoco.mj_step(model, data)

    # -- reading, for the record ----------------------------------------------------------------

    def avoidance_names(self) -> list[str]:
        """The pairs the collision avoidance had rows for on the last tick ("robot/world"), then
        the support plane's ("robot geom/support_plane", which ``blocked`` does not count)."""
        support = [] if self.support is None else self.support.names()
        return ([] if self.avoidance is None else self.avoidance.names()) + support

    def orientation(self) -> float:
        """Hand orientation now, from the true contacts (sensed if the truth lacks a finger, by
        a read that draws no noise: a record query does not change the trial)."""
        truth = true_contacts(self.scene)
        contacts = self.config.contacts
        grasp = grasp_contacts(truth.positions, truth.normals, truth.touching, contacts, 1.0)
        if grasp is None:
            sensed = self.sensor.read_for_record(self.data)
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
