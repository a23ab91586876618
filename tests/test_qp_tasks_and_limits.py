"""The hybrid layer's small terms one by one, with hand-computed expected values: the normal
admittance law, the joint-position limit (damper box, avoidance push, stall check, clip), the
posture pull and the pad-rolling rates. Exact arithmetic: tolerances are rounding (1e-12)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from graspsim.kinematics import RobotKinematics
from graspsim.posing import arm_configuration_for_palm, look_at_rotation
from graspsim.qp import Configuration
from graspsim.qp.limits import JointPositionLimit
from graspsim.qp.limits.joint_position_limit import LIMIT_GAIN, LIMIT_MARGIN, PUSH_GAIN, ZONE
from graspsim.qp.tasks import PadRollingTask, PostureTask
from graspsim.qp.tasks.normal_admittance import NormalAdmittanceTask, admittance_speed
from graspsim.qp.tasks.pad_rolling import PAD_FRONT
from graspsim.robot_index import ARM_JOINTS
from graspsim.scene import build_scene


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
