"""The hybrid layer's small terms one by one, with hand-computed expected values: the normal
admittance law, the joint-position limit (damper box, avoidance push, stall check, clip), the
posture pull, contact tracking's ``1 + Rκ`` factor and the pad-rolling rates. Exact arithmetic:
tolerances are rounding (1e-12), except where a test says it runs the physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from graspsim.contact_sensing import SensedContacts
from graspsim.kinematics import RobotKinematics
from graspsim.posing import arm_configuration_for_palm, look_at_rotation
from graspsim.qp import Configuration, QPSolver
from graspsim.qp.limits import JointPositionLimit
from graspsim.qp.limits.joint_position_limit import LIMIT_GAIN, LIMIT_MARGIN, PUSH_GAIN, ZONE
from graspsim.qp.tasks import (
    ArmNormalTask,
    ContactTrackingTask,
    DampingTask,
    PadRollingTask,
    PostureTask,
)
from graspsim.qp.tasks.normal_admittance import (
    NormalAdmittanceTask,
    admittance_speed,
    contact_setpoints,
)
from graspsim.qp.tasks.pad_rolling import PAD_FRONT
from graspsim.robot_index import ARM_JOINTS
from graspsim.scene import build_scene
from graspsim.trial import TrialConfig, TrialRobot
from graspsim.trial.robot import grip_speeds


def test_admittance_backs_off_above_the_setpoint_and_presses_below_it():
    """v_n = k (N − N*) along the outward normal, clipped to ±cap (README: 0.005 m/s/N, 1 N,
    1 cm/s): 3 N backs off at 1 cm/s, 0.5 N moves in at 2.5 mm/s, a lost contact (0 N) moves in
    at 5 mm/s, 10 N is capped."""
    speeds = admittance_speed(np.array([3.0, 0.5, 0.0, 10.0, 1.0]), 1.0, 0.005, 0.01)
    np.testing.assert_allclose(speeds, [0.01, -0.0025, -0.005, 0.01, 0.0], atol=1e-15)
    np.testing.assert_allclose(admittance_speed(np.array([-10.0]), 1.0, 0.005, 0.01), [-0.01])


@pytest.fixture(scope="module")
def configuration():
    scene = build_scene()
    kinematics = RobotKinematics()
    robot = scene.robot
    palm = pin.SE3(look_at_rotation(np.array([0.0, 0.0, -1.0])), np.array([0.5, 0.0, 0.3]))
    arm, error = arm_configuration_for_palm(kinematics, palm)
    assert error < 1e-4
    scene.data.qpos[robot.arm_qpos] = arm
    config = Configuration(kinematics, robot, scene.model, scene.data, dt=0.02)
    q = np.zeros(robot.n_actuated)
    q[robot.actuated(*ARM_JOINTS)] = arm
    config.update(q)
    return config


def test_a_contact_the_cells_miss_holds_for_the_reapproach_delay_then_goes_back_in():
    """Four tracked contacts: sensed (age 0, pressing 0.3 N), missed for 1, 2 and 5 ticks (N = 0).
    Schedule 0.15 N, nominal 1 N, gain 0.005 m/(N s): with a delay of 1 the contact missed for
    one tick holds (setpoint 0: speed 0), the others go back in at 0.005 m/s; the sensed one
    backs off at 0.005 (0.3 - 0.15) = 0.00075 m/s. Without a delay every missed one goes in."""
    active = np.array([True, False, False, False])
    age = np.array([0, 1, 2, 5])
    pressing = np.array([0.3, 0.0, 0.0, 0.0])
    held = contact_setpoints(active, age, 0.15, 1.0, 1)
    np.testing.assert_array_equal(held, [0.15, 0.0, 1.0, 1.0])
    np.testing.assert_allclose(
        admittance_speed(pressing, held, 0.005, 0.01), [0.00075, 0.0, -0.005, -0.005], atol=1e-15
    )
    np.testing.assert_array_equal(contact_setpoints(active, age, 0.15, 1.0, 0), [0.15, 1, 1, 1])
    np.testing.assert_array_equal(contact_setpoints(active, age, 0.15, 1.0, 2), [0.15, 0, 0, 1])


def test_joint_position_limit_box_push_stall_and_clip(configuration):
    n = configuration.n
    lower, upper = -np.ones(n), np.ones(n)
    pushed = np.array([0, 1, 2])
    limit = JointPositionLimit(lower, upper, pushed)
    q = np.zeros(n)
    q[0], q[1], q[2], q[3] = 0.95, -0.8, 0.1, 0.99
    saved = configuration.q_target
    configuration.q_target = q
    try:
        box = limit.box(configuration)
    finally:
        configuration.q_target = saved
    # damper: x <= γ (upper − margin − q), x >= γ (lower + margin − q), each admitting 0
    np.testing.assert_allclose(box.high[0], LIMIT_GAIN * (1.0 - LIMIT_MARGIN - 0.95))
    np.testing.assert_allclose(box.low[1], LIMIT_GAIN * (-1.0 + LIMIT_MARGIN + 0.8))
    np.testing.assert_allclose(box.low[0], LIMIT_GAIN * (-1.0 + LIMIT_MARGIN - 0.95))
    assert box.high[3] == 0.0  # inside the margin: may not move further out, may stay
    assert np.all(box.low <= 0.0) and np.all(box.high >= 0.0)
    # push: joints within ZONE of a limit get PUSH_GAIN rad/s per rad of intrusion, away from it
    targets = limit.avoidance_targets(q)
    assert set(targets) == {0, 1}  # joint 2 is 0.9 from both limits; joint 3 is not pushed
    assert targets[0] == pytest.approx(-PUSH_GAIN * (ZONE - 0.05))  # 0.05 below upper: down
    assert targets[1] == pytest.approx(PUSH_GAIN * (ZONE - 0.2))  # 0.2 above lower: up
    # stall: a pushed joint within margin + slack of a limit; joint 3 is not pushed
    assert not limit.at_limit(q)
    q_stall = q.copy()
    q_stall[0] = 1.0 - LIMIT_MARGIN - 0.005
    assert limit.at_limit(q_stall)
    q_stall[0] = -1.0 + LIMIT_MARGIN + 0.005
    assert limit.at_limit(q_stall)
    q_far = np.zeros(n)
    q_far[3] = 1.0  # an unpushed joint at its limit is not a stall
    assert not limit.at_limit(q_far)
    # clip in place
    wild = np.linspace(-2.0, 2.0, n)
    limit.clip(wild)
    assert wild.min() == -1.0 and wild.max() == 1.0


def test_posture_pulls_the_arm_towards_its_nominal_pose(configuration):
    """Cost w |x_a − k (q_nom − q_a)|² on the arm variables only: H = w on their diagonal,
    c = −w k (q_nom − q_a); the minimiser of that term alone is x_a = k (q_nom − q_a)."""
    arm = configuration.robot.actuated(*ARM_JOINTS)
    nominal = configuration.q_target[arm] + np.linspace(-0.2, 0.2, len(arm))
    objective = PostureTask(arm, nominal, gain=0.5, weight=1e-5).objective(configuration)
    expected_h = np.zeros((configuration.n, configuration.n))
    expected_h[arm, arm] = 1e-5
    np.testing.assert_array_equal(objective.hessian, expected_h)
    np.testing.assert_allclose(objective.linear[arm], -1e-5 * 0.5 * np.linspace(-0.2, 0.2, 7))
    assert not objective.linear[len(arm) :].any()
    step = np.linalg.lstsq(objective.hessian[np.ix_(arm, arm)], -objective.linear[arm])[0]
    np.testing.assert_allclose(step, 0.5 * (nominal - configuration.q_target[arm]), atol=1e-12)


def test_normal_admittance_objective_is_the_normal_rows(configuration):
    frame = configuration.kinematics.frame_id("f3_tip_site")
    normal = np.array([0.0, 0.6, 0.8])
    task = NormalAdmittanceTask([frame], normal[None], np.array([0.004]), weight=3.0)
    objective = task.objective(configuration)
    row = normal @ configuration.frame_jacobian(frame)[:3]
    np.testing.assert_allclose(objective.hessian, 3.0 * np.outer(row, row), atol=1e-15)
    np.testing.assert_allclose(objective.linear, -3.0 * 0.004 * row, atol=1e-15)


def test_pad_rolling_turns_a_stray_contact_back_to_the_pad_front(configuration):
    """A contact at the pad's front (or within the dead band) asks for no rotation; one turned
    by θ > θ_0 about an axis asks for ω = k (θ − θ_0) along s* × s, which moves it back."""
    frame = configuration.kinematics.frame_id("f3_tip_site")
    placement = configuration.placement(frame)
    front = placement.rotation @ PAD_FRONT
    radius = 0.012
    centre = placement.translation
    axis = placement.rotation @ np.array([0.0, 1.0, 0.0])  # ⟂ PAD_FRONT (no y component)
    dead_band = np.radians(35.0)
    for angle, stray in [(0.0, 0.0), (np.radians(30.0), 0.0), (np.radians(50.0), None)]:
        s = pin.exp3(axis * angle) @ front
        task = PadRollingTask([frame], (centre + radius * s)[None], 1.0, dead_band)
        rate = task.rates(configuration)[0]
        if stray == 0.0:
            assert not rate.any(), angle
            continue
        direction = np.cross(front, s)
        direction /= np.linalg.norm(direction)
        np.testing.assert_allclose(rate, (angle - dead_band) * direction, atol=1e-9)
        # turning the tip by ω moves a fixed contact over the pad by −ω × s: towards the front
        assert np.dot(-np.cross(rate, s), front - s) > 0.0
        objective = task.objective(configuration)
        rows = configuration.frame_jacobian(frame)[3:]
        np.testing.assert_allclose(objective.hessian, 2e-5 * rows.T @ rows, atol=1e-18)
        np.testing.assert_allclose(objective.linear, -2e-5 * rows.T @ rate, atol=1e-18)
    # a contact exactly behind the front (θ = π) has no defined axis: no rate, no NaN
    task = PadRollingTask([frame], (centre - radius * front)[None], 1.0, dead_band)
    rate = task.rates(configuration)[0]
    assert np.all(np.isfinite(rate))


def test_pad_rolling_about_an_axis_off_the_world_axes(configuration):
    """A stray about an axis with a part along every world axis, so that each component of the
    rolling rate is checked (the test above turns about world −x only).

    In the fixture's pose F3's tip frame maps x → −y, y → −x, z → −z (world), so its pad front
    s* = (−cos 30°, 0, sin 30°) (tip frame) is (0, 0.866, −0.5) in the world. Turn the contact
    direction by θ = 50° about the unit axis a ⟂ s*, a = (y + b)/√2 with b = (sin 30°, 0,
    cos 30°) the tip frame's other direction ⟂ s*: a = (0.3536, 0.7071, 0.6124) (tip frame),
    (−0.7071, −0.3536, −0.6124) (world). Then s = cos θ s* + sin θ a × s*, s* × s = sin θ a, so
    the rate is k (θ − θ_0) a = 1 · (50° − 35°) a = 0.2618 a = (−0.1851, −0.0926, −0.1603)
    rad/s (world). About −a the rate is its negative. A sign error in one component of the
    cross product changes that component by 0.19-0.37 rad/s."""
    frame = configuration.kinematics.frame_id("f3_tip_site")
    placement = configuration.placement(frame)
    # the pose's tip frame is the signed permutation above to rounding (the IK's 1e-4 is in
    # position; the rotation is the palm's look-at rotation)
    permutation = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(placement.rotation, permutation, atol=1e-6)
    radius, dead_band = 0.012, np.radians(35.0)
    axis_tip = np.array([0.5, 1.0, np.cos(np.pi / 6)]) / np.sqrt(2.0)
    assert abs(axis_tip @ PAD_FRONT) < 1e-15 and np.linalg.norm(axis_tip) == pytest.approx(1)
    front = placement.rotation @ PAD_FRONT
    hand_rate = np.radians(15.0) * np.array([-0.70711, -0.35355, -0.61237])
    for sense in (1.0, -1.0):
        axis = sense * placement.rotation @ axis_tip
        s = pin.exp3(axis * np.radians(50.0)) @ front
        contact = placement.translation + radius * s
        task = PadRollingTask([frame], contact[None], 1.0, dead_band)
        rate = task.rates(configuration)[0]
        np.testing.assert_allclose(rate, sense * hand_rate, atol=1e-5)  # the hand numbers
        np.testing.assert_allclose(rate, np.radians(15.0) * axis, atol=1e-12)
        # turning the tip by ω dt moves the fixed contact over the pad by −ω × s dt: the stray
        # shrinks at the rate's magnitude (d∠/dt = −|ω| for ω along s* × s)
        moved = s - 1e-6 * np.cross(rate, s)
        closer = np.arccos(s @ front) - np.arccos(moved @ front / np.linalg.norm(moved))
        assert closer == pytest.approx(1e-6 * np.linalg.norm(rate), rel=1e-4)


def test_contact_tracking_moves_the_pad_centre_at_one_plus_r_kappa(configuration):
    """The pad centre runs on the surface offset by the pad radius R, so to slide the contact at
    v on a surface of normal curvature κ it moves at (1 + Rκ) v. Two contacts, R = 12 mm:
    F3 on a 40 mm radius (κ = 25 1/m): 1 + 0.012 · 25 = 1.3, v = (10, 0, 0) mm/s tangent to
    n = (0, 0.6, 0.8): the centre at (13, 0, 0) mm/s; F1 on a 20 mm radius (κ = 50 1/m):
    1 + 0.012 · 50 = 1.6, v = (0, 20, 0) mm/s on n = (0, 0, 1): (0, 32, 0) mm/s. A sign error
    gives 0.7 and 0.4 (9 and 12 mm/s off), a dropped factor 1.0 (3 and 12 mm/s off), a factor
    of the other contact 1.6 or 1.3 (6 mm/s off).

    The task's objective is w Σ_i |P_i (J_i x − (1 + Rκ_i) v_i)|²; with the normal admittance
    at the same weight (v_n = 0) it is the point task w Σ_i |J_i x − (1 + Rκ_i) v_i|², whose
    minimum-norm minimiser moves each centre at exactly that (6 rows, 11 joints: consistent)."""
    frames = [configuration.kinematics.frame_id(f"{f}_tip_site") for f in ("f3", "f1")]
    normals = np.array([[0.0, 0.6, 0.8], [0.0, 0.0, 1.0]])
    velocities = np.array([[0.01, 0.0, 0.0], [0.0, 0.02, 0.0]])
    kappa = np.array([25.0, 50.0])
    task = ContactTrackingTask(frames, velocities, normals, kappa, 0.012, weight=2.0)
    objective = task.objective(configuration)
    jacobians = [configuration.frame_jacobian(frame)[:3] for frame in frames]
    centre_velocities = np.array([[0.013, 0.0, 0.0], [0.0, 0.032, 0.0]])  # (1 + Rκ) v, by hand
    projected = [(np.eye(3) - np.outer(n, n)) @ j for n, j in zip(normals, jacobians, strict=True)]
    np.testing.assert_allclose(objective.hessian, 2.0 * sum(p.T @ p for p in projected), atol=1e-15)
    expected_linear = -2.0 * sum(
        j.T @ v for j, v in zip(jacobians, centre_velocities, strict=True)
    )  # P v = v: both v are tangent
    np.testing.assert_allclose(objective.linear, expected_linear, atol=1e-15)
    # The point task's minimiser moves the centres at (1 + Rκ) v.
    admittance = NormalAdmittanceTask(frames, normals, np.zeros(2), weight=2.0)
    point = [task.objective(configuration), admittance.objective(configuration)]
    hessian = sum(o.hessian for o in point)
    linear = sum(o.linear for o in point)
    x = np.linalg.lstsq(hessian, -linear, rcond=1e-10)[0]
    for jacobian, expected in zip(jacobians, centre_velocities, strict=True):
        np.testing.assert_allclose(jacobian @ x, expected, atol=1e-9)
    # With κ = 0 or R = 0 the factor is 1 (the degenerate case the hybrid layer's other tests
    # use): the centre moves with the contact.
    flat = ContactTrackingTask(frames, velocities, normals, np.zeros(2), 0.012, weight=2.0)
    np.testing.assert_allclose(
        flat.objective(configuration).linear,
        -2.0 * sum(j.T @ v for j, v in zip(jacobians, velocities, strict=True)),
        atol=1e-15,
    )


#: The realised-velocity check: a 40 mm radius (κ = 25 1/m) under F3's pad (R = 12 mm), the
#: contact commanded at 10 mm/s along the surface.
OBJECT_RADIUS, CONTACT_SPEED = 0.04, 0.01


def test_the_trial_robot_realises_the_pad_centre_velocity_one_plus_r_kappa():
    """One finger's contact on a 40 mm sphere, fed to the trial's robot through its contact
    memory and ``TrialRobot.track`` (the per-tick hybrid layer of every trial), with the hand
    in free air so that the physics realises what the QP commands.

    Expected by hand: the memory saw the contact slide along a great circle of the sphere, so
    Δn = Δr / 40 mm exactly and its curvature along the motion is κ = 25 1/m; the pad radius is
    the model's R = 12 mm, so the pad centre must move at (1 + Rκ) v = 1.3 v = 13 mm/s along the
    commanded direction and not along the normal (the sensed force is the 1 N setpoint).
    The QP's command: 1.3 to 1e-3 (the posture and damping terms cost it 6e-5, measured). The
    realised motion of F3's tip site in MuJoCo over ticks 10-40 (0.6 s, after the servos'
    step transient: 1.58 at tick 4): measured 1.296, so within 0.05 of 1.3; a dropped factor
    gives 1.0, a sign error 0.7, both 6 tolerances or more away. Normal drift: measured 1 % of
    v, bound 5 %. (The force schedule off: the setpoint is the sensed 1 N from the start.)"""
    config = TrialConfig(object="towel_roll", noise=False, min_force_setpoint=1.0)
    robot = TrialRobot(config, np.random.default_rng(0))
    palm = pin.SE3(look_at_rotation(np.array([0.0, 0.0, -1.0])), np.array([0.45, -0.3, 0.45]))
    arm, error = arm_configuration_for_palm(robot.kin, palm)
    assert error < 1e-4
    robot.scene.reset(arm)
    robot.hold(arm, 0.0)
    robot.settle(0.2)
    assert robot.sensor.radius == 0.012  # the model's pad
    finger = 2  # F3
    frame = robot.tip_frames[finger]
    site = robot.model.site("f3_tip_site").id
    robot.configuration.update(robot.q_target)
    placement = robot.configuration.placement(frame)
    # The contact at the pad's front; the object's outward normal opposes the pad's.
    front = placement.rotation @ PAD_FRONT
    normal = -front
    centre = placement.translation + robot.sensor.radius * front - OBJECT_RADIUS * normal
    direction = np.cross(normal, placement.rotation @ np.array([0.0, 1.0, 0.0]))
    direction /= np.linalg.norm(direction)
    turn = np.cross(normal, direction)  # the great circle's axis

    def sensed(angle: float) -> SensedContacts:
        positions, normals = np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1))
        normals[finger] = pin.exp3(turn * angle) @ normal
        positions[finger] = centre + OBJECT_RADIUS * normals[finger]
        active = np.arange(3) == finger
        return SensedContacts(positions, normals, active * 1.0, -normals, np.zeros(3), active)

    for k in range(-20, 1):  # 1 mm steps towards the present contact
        robot.contact_memory.update(sensed(k * 1e-3 / OBJECT_RADIUS))
    kappa = robot.contact_memory.curvature_along(np.array([finger]), direction[None])[0]
    assert kappa == pytest.approx(25.0, rel=1e-9)
    tangential = np.zeros((3, 3))
    tangential[finger] = CONTACT_SPEED * direction
    positions = [robot.data.site_xpos[site].copy()]
    for tick in range(40):
        robot.track(sensed(0.0), tangential)
        assert robot.avoidance_rows == 0  # free air: nothing but the tasks shapes the motion
        command = robot.configuration.frame_jacobian(frame)[:3] @ robot.q_velocity
        if tick == 0:
            assert command @ direction / CONTACT_SPEED == pytest.approx(1.3, abs=1e-3)
            assert abs(command @ normal) < 1e-6
        robot.step()
        positions.append(robot.data.site_xpos[site].copy())
    realised = (positions[40] - positions[10]) / (30 * robot.dt)
    assert realised @ direction / CONTACT_SPEED == pytest.approx(1 + 0.012 * 25.0, abs=0.05)
    assert abs(realised @ normal) < 0.05 * CONTACT_SPEED


def test_arm_normal_rows_are_the_arms_share_of_the_normal_speed(configuration):
    frame = configuration.kinematics.frame_id("f3_tip_site")
    normal = np.array([0.0, 0.6, 0.8])
    arm = configuration.robot.actuated(*ARM_JOINTS)
    residual = ArmNormalTask([frame], normal[None], arm, weight=10.0).residual(configuration)
    full = normal @ configuration.frame_jacobian(frame)[:3]
    expected = np.zeros_like(full)
    expected[arm] = full[arm]  # the hand's columns zeroed
    np.testing.assert_allclose(residual.jacobian, expected[None], atol=1e-15)
    np.testing.assert_allclose(residual.target, [0.0])
    assert residual.weight == 10.0


def test_with_the_arm_normal_task_the_finger_alone_makes_the_normal_speed(configuration):
    """F3 asked to move 4 mm/s along a normal its flexion can reach: with the admittance alone
    the least-squares split moves the arm too; with the arm's normal share penalised the arm's
    part is (nearly) zero and the finger's joint does it."""
    frame = configuration.kinematics.frame_id("f3_tip_site")
    jacobian = configuration.frame_jacobian(frame)[:3]
    inner = int(configuration.robot.actuated("f3_inner")[0])
    normal = jacobian[:, inner] / np.linalg.norm(jacobian[:, inner])  # along the flexion
    arm = configuration.robot.actuated(*ARM_JOINTS)
    speed = np.array([0.004])
    admittance = NormalAdmittanceTask([frame], normal[None], speed, weight=1000.0)
    solver = QPSolver(configuration.n, max_rows=0)

    def arm_share(tasks) -> tuple[float, float]:
        x = solver.solve(configuration, [*tasks, DampingTask()], []).x
        arm_part = float(normal @ jacobian[:, arm] @ x[arm])
        return arm_part, float(normal @ jacobian @ x)

    free_arm, total = arm_share([admittance])
    assert total == pytest.approx(0.004, rel=1e-4)
    assert abs(free_arm) > 0.5 * 0.004  # the arm's joints carry most of it (more of them)
    held_arm, total = arm_share([admittance, ArmNormalTask([frame], normal[None], arm, 10.0)])
    assert total == pytest.approx(0.004, rel=1e-3)
    assert abs(held_arm) < 0.01 * 0.004


def test_grip_speeds_share_the_total_pressing_error_by_the_squeeze():
    """v_n,i = k_a N*_i (Σ N / Σ N* − 1), clipped: pressing 2 + 0 + 1 = 3 N against a squeeze of
    1 + 1 + 2 = 4 N is a ratio 0.75, so each finger moves in at k_a N*_i / 4 (0.005 / 4 m/s per
    newton of its share), the larger share faster; pressing 6 N against 4 (ratio 1.5) backs off at
    k_a N*_i / 2, the 2 N share's 5 mm/s capped at 4."""
    speeds = grip_speeds(np.array([2.0, 0.0, 1.0]), np.array([1.0, 1.0, 2.0]), 0.005, 0.01)
    np.testing.assert_allclose(speeds, [-0.00125, -0.00125, -0.0025], atol=1e-15)
    backing = grip_speeds(np.array([1.5, 1.5, 3.0]), np.array([1.0, 1.0, 2.0]), 0.005, 0.004)
    np.testing.assert_allclose(backing, [0.0025, 0.0025, 0.004], atol=1e-15)  # 0.005 capped
    assert grip_speeds(np.zeros(3), np.zeros(3), 0.005, 0.01) == pytest.approx([0.0, 0.0, 0.0])


@pytest.mark.parametrize("force_loop", ["paper", "scheduled"])
def test_the_servo_setpoint_leads_by_the_lag_of_a_pd_servo_on_a_ramp(force_loop):
    """The paper's loop leads every servo's setpoint by ℓ x, ℓ = (kv + damping) / kp: a finger
    (kp 8, kv 0.2, damping 0.02) by 27.5 ms, arm joint 1 (kp 2000, kv 150, damping 1) by
    75.5 ms; the scheduled loop by nothing (docs/design.md 1.2.1)."""
    config = TrialConfig(object="towel_roll", noise=False, force_loop=force_loop)
    robot = TrialRobot(config, np.random.default_rng(0))
    robot.hold(robot.data.qpos[robot.robot.arm_qpos].copy(), 0.0)
    finger, arm = int(robot.inner_vars[2]), int(robot.arm_vars[0])
    robot.q_target[finger] = 0.8  # mid-range: no clip
    velocity = np.zeros(robot.robot.n_actuated)
    velocity[finger], velocity[arm] = 0.4, -0.2
    robot.q_velocity = velocity
    target = robot.q_target.copy()
    robot.step()
    lead = {"paper": (0.0275, 0.0755), "scheduled": (0.0, 0.0)}[force_loop]
    assert robot.setpoint[finger] - target[finger] == pytest.approx(lead[0] * 0.4, abs=1e-12)
    assert robot.setpoint[arm] - target[arm] == pytest.approx(lead[1] * -0.2, abs=1e-12)


def test_the_servos_see_a_linear_ramp_to_the_setpoint_over_the_ticks_substeps(monkeypatch):
    """Before each of a tick's physics steps the commands have moved one more ``substeps``-th
    of the way from the tick's start to its setpoint (the sums in order: bit for bit), and the
    tick ends on the setpoint (to the last bits)."""
    config = TrialConfig(object="towel_roll", noise=False)
    robot = TrialRobot(config, np.random.default_rng(0))
    robot.hold(robot.data.qpos[robot.robot.arm_qpos].copy(), 0.0)
    robot.q_target[int(robot.inner_vars[1])] += 0.05
    robot.q_velocity = np.zeros(robot.robot.n_actuated)
    before = robot.data.ctrl.copy()
    seen = []
    step = mujoco.mj_step

    def recording(model, data, *args):
        seen.append(data.ctrl.copy())
        step(model, data, *args)

    monkeypatch.setattr(mujoco, "mj_step", recording)
    robot.step()
    increment = (robot.setpoint - before) / robot.substeps
    expected, ctrl = [], before.copy()
    for _ in range(robot.substeps):
        ctrl += increment
        expected.append(ctrl.copy())
    assert len(seen) == robot.substeps > 1
    np.testing.assert_array_equal(np.array(seen), np.array(expected))
    np.testing.assert_allclose(robot.data.ctrl, robot.setpoint, rtol=0, atol=1e-15)
    assert np.ptp(np.diff(np.array([before, *seen]), axis=0), axis=0).max() < 1e-15
