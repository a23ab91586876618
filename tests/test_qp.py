"""The hybrid layer's QP: the robot map's coupling, every solver path against a fresh qpsolvers
solution, and the collision-avoidance limit on the robot's own kinematics."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
import scipy.sparse as sp

from graspsim.kinematics import RobotKinematics
from graspsim.posing import arm_configuration_for_palm, look_at_rotation
from graspsim.qp import Configuration, Problem, QPSolver, assemble
from graspsim.qp.limits import (
    JointPositionLimit,
    LockedJoints,
    VelocityLimit,
    avoidance_for_scene,
)
from graspsim.qp.tasks import (
    ContactTrackingTask,
    DampingTask,
    JointVelocityTask,
    NormalAdmittanceTask,
)
from graspsim.robot_index import ARM_JOINTS, FINGERS, HAND_JOINTS
from graspsim.scene import SceneConfig, build_scene

N = 11


def test_coupling_is_read_from_the_mjcf_joint_by_joint():
    robot = build_scene().robot
    joints = (*ARM_JOINTS, *HAND_JOINTS)
    assert [joints[j] for j in robot.actuated_joints] == [
        *ARM_JOINTS,
        "f1_spread",
        "f1_inner",
        "f2_inner",
        "f3_inner",
    ]
    # Each follower copies its own finger's leader (a swapped column would move another finger).
    qdot = robot.coupling @ np.arange(1.0, N + 1)
    by_name = dict(zip(joints, qdot, strict=True))
    assert by_name["f2_spread"] == by_name["f1_spread"] == 8.0
    for finger, inner in zip(FINGERS, (9.0, 10.0, 11.0), strict=True):
        assert by_name[f"{finger}_inner"] == inner
        assert by_name[f"{finger}_outer"] == pytest.approx(inner / 3, rel=1e-9)


def _reference(problem: Problem) -> np.ndarray:
    """The same QP written out for qpsolvers/OSQP, solved from scratch at tight tolerances."""
    g = problem.matrix if len(problem.bound) else None
    h = problem.bound if len(problem.bound) else None
    return qpsolvers.solve_qp(
        sp.csc_matrix(problem.hessian),
        problem.linear,
        G=None if g is None else sp.csc_matrix(g),
        h=h,
        lb=problem.low,
        ub=problem.high,
        solver="osqp",
        eps_abs=1e-10,
        eps_rel=1e-10,
        max_iter=200_000,
        raise_error=False,
    )


def _random_problem(rng: np.random.Generator, scale: float, rows: int) -> Problem:
    basis = rng.normal(size=(2 * N, N))
    hessian = basis.T @ basis + 1e-3 * np.eye(N)
    linear = rng.normal(size=N) * scale
    low, high = -rng.uniform(0.2, 1.0, N), rng.uniform(0.2, 1.0, N)
    matrix = rng.normal(size=(rows, N))
    bound = rng.uniform(0.0, 0.3, rows)
    return Problem(hessian, linear, low, high, matrix, bound)


@pytest.mark.parametrize(
    ("scale", "rows", "path"),
    [
        (0.01, 0, "unconstrained"),
        (5.0, 0, "box"),
        (2.0, 8, "active_set"),
        (0.01, 6, "unconstrained"),
    ],
)
def test_every_solver_path_matches_a_fresh_qpsolvers_solution(scale, rows, path):
    """40 random problems per case; the expected path must be taken on most of them and every
    solution must match qpsolvers (1e-4 is far below the 0.2-1 rad/s bounds being tested)."""
    rng = np.random.default_rng(11)
    solver = QPSolver(N, max_rows=8)
    taken = 0
    for _ in range(40):
        problem = _random_problem(rng, scale, rows)
        solution = solver.solve_problem(problem)
        taken += solution.path == path
        np.testing.assert_allclose(solution.x, _reference(problem), atol=1e-4)
    assert taken >= 30, f"path {path} taken {taken}/40 times"


def test_a_semi_definite_problem_is_solved_to_the_optimal_cost():
    """A Hessian with five variables of no curvature (exactly singular): the minimiser is not
    unique, so the cost and the rows are compared with qpsolvers'."""
    rng = np.random.default_rng(3)
    solver = QPSolver(N, max_rows=8)
    for _ in range(10):
        basis = rng.normal(size=(6, N))
        basis[:, 6:] = 0.0
        problem = Problem(
            basis.T @ basis,
            rng.normal(size=N) * 2.0,
            -np.ones(N),
            np.ones(N),
            rng.normal(size=(4, N)),
            np.full(4, 0.05),
        )
        solution = solver.solve_problem(problem)
        assert solution.path != "failed"
        reference = _reference(problem)
        cost = [0.5 * x @ problem.hessian @ x + problem.linear @ x for x in (solution.x, reference)]
        assert cost[0] == pytest.approx(cost[1], abs=1e-5)
        assert np.all(problem.matrix @ solution.x <= problem.bound + 1e-5)


def test_an_infeasible_problem_fails_to_zero_velocity():
    """Rows no x within the bounds satisfies (x_0 <= -2 with |x_0| <= 1): the solver reports
    "failed" and commands no motion, which every limit of the layer allows."""
    matrix = np.zeros((1, N))
    matrix[0, 0] = 1.0
    problem = Problem(np.eye(N), np.ones(N), -np.ones(N), np.ones(N), matrix, np.array([-2.0]))
    solution = QPSolver(N, max_rows=2).solve_problem(problem)
    assert solution.path == "failed"
    np.testing.assert_array_equal(solution.x, np.zeros(N))


def test_the_solution_is_exact_at_an_active_bound():
    """min ½|x − t|² with t_0 = 2 beyond its bound 1 and every other t_j inside: x = clip(t),
    by hand; the path says a bound held."""
    target = np.linspace(-0.5, 0.5, N)
    target[0] = 2.0
    problem = Problem(np.eye(N), -target, -np.ones(N), np.ones(N), np.zeros((0, N)), np.zeros(0))
    solution = QPSolver(N, max_rows=0).solve_problem(problem)
    assert solution.path == "box"
    np.testing.assert_allclose(solution.x, np.clip(target, -1.0, 1.0), atol=1e-12)


# -- the limits on the robot ---------------------------------------------------------------------


class _Robot:
    """A scene, the Pinocchio twin and a configuration, integrated kinematically (perfect servos):
    what the limit promises is about the commanded motion."""

    def __init__(self, object_name: str = "towel_roll") -> None:
        self.scene = build_scene(SceneConfig(object=object_name))
        self.model, self.data = self.scene.model, self.scene.data
        self.robot = self.scene.robot
        self.kin = RobotKinematics()
        self.config = Configuration(self.kin, self.robot, self.model, self.data, dt=0.02)
        self.avoidance = avoidance_for_scene(self.scene, self.kin)
        self.pairs = self.avoidance.pairs
        actuated = self.robot.actuated_joints
        self.limits = [
            VelocityLimit(np.full(N, 2.0)),
            JointPositionLimit(
                self.kin.lower[actuated], self.kin.upper[actuated], self.robot.actuated(*ARM_JOINTS)
            ),
            LockedJoints(self.robot.actuated("f1_spread"), N),
            self.avoidance,
        ]
        self.solver = QPSolver(N, self.avoidance.max_rows)
        self.palm = self.kin.frame_id("bhand_palm_site")
        self.x = np.zeros(N)

    def place(self, palm: pin.SE3, inner: float) -> None:
        hand = np.zeros(len(HAND_JOINTS))
        inner_vars = self.robot.actuated(*(f"{f}_inner" for f in FINGERS))
        x = np.zeros(N)
        x[inner_vars] = inner
        hand = (self.robot.coupling @ x)[len(ARM_JOINTS) :]
        arm, error = arm_configuration_for_palm(self.kin, palm, hand)
        assert error < 1e-4
        self.q = np.zeros(N)
        self.q[self.robot.actuated(*ARM_JOINTS)] = arm
        self.q[inner_vars] = inner
        self._apply()

    def _apply(self) -> None:
        self.data.qpos[self.robot.robot_qpos] = self.robot.coupling @ self.q
        mujoco.mj_kinematics(self.model, self.data)

    def drive_palm(self, velocity: np.ndarray) -> str:
        """One tick: the palm site tracks ``velocity`` (3-D), the limits hold; returns the path."""
        self.config.update(self.q)
        direction = np.array([1.0, 0.0, 0.0]) if abs(velocity[0]) < 0.9 else np.eye(3)[1]
        tasks = [
            ContactTrackingTask(
                [self.palm], velocity[None], direction[None], np.zeros(1), 0.0, weight=1.0
            ),
            NormalAdmittanceTask([self.palm], direction[None], np.array([velocity @ direction])),
            JointVelocityTask({}),
            DampingTask(1e-4),
        ]
        solution = self.solver.solve(self.config, tasks, self.limits)
        self.q = self.q + solution.x * self.config.dt
        self._apply()
        return solution.path

    def nearest(self, world_geoms: np.ndarray, robot_geoms: np.ndarray | None = None) -> float:
        fromto = np.zeros(6)
        return min(
            mujoco.mj_geomDistance(self.model, self.data, int(a), int(b), 1.0, fromto)
            for a, b in self.pairs
            if b in world_geoms and (robot_geoms is None or a in robot_geoms)
        )

    def palm_position(self) -> np.ndarray:
        return self.data.site_xpos[self.model.site("bhand_palm_site").id].copy()


#: Tolerance of the stop: 0.5 mm, against a commanded approach of 5 cm/s (1 mm per tick) that
#: would otherwise run 10 cm into the obstacle.
STOP_TOLERANCE = 5e-4


def test_a_hand_driven_at_the_table_stops_at_d_min_and_slides_along_it():
    robot = _Robot()
    table = robot.scene.table_geoms
    d_min = robot.avoidance.minimum_distance
    # Palm down above a free part of the table (the object is at x 0.55), fingers open.
    palm = pin.SE3(look_at_rotation(np.array([0.0, 0.0, -1.0])), np.array([0.45, -0.3, 0.22]))
    robot.place(palm, inner=0.2)
    start = robot.nearest(table)
    assert start > 0.05
    paths = set()
    for _ in range(200):  # 4 s at 5 cm/s: 20 cm commanded, about 8 cm available
        paths.add(robot.drive_palm(np.array([0.0, 0.0, -0.05])))
        assert robot.nearest(table) >= d_min - STOP_TOLERANCE
    assert robot.nearest(table) == pytest.approx(d_min, abs=1e-3)
    assert "active_set" in paths  # the collision rows shaped the motion
    before = robot.palm_position()
    for _ in range(50):  # 1 s along the table, still pressing down a little
        robot.drive_palm(np.array([0.05, 0.0, -0.01]))
        assert robot.nearest(table) >= d_min - STOP_TOLERANCE
    moved = robot.palm_position() - before
    assert moved[0] > 0.04, "the limit must not hold motion along the surface"
    assert abs(moved[2]) < 2e-3


def test_finger_links_driven_at_the_object_stop_at_d_min():
    robot = _Robot()
    scene = robot.scene
    links = np.array([g for g in robot.robot.robot_geoms if g not in robot.robot.tip_geoms])
    d_min = robot.avoidance.minimum_distance
    top = np.array([*scene.config.object_xy, 0.20])
    # Palm down over the roll's top face, fingers curled under the palm so that links lead.
    approach = np.array([0.0, 0.0, -1.0])
    robot.place(pin.SE3(look_at_rotation(approach), top + 0.09 * np.array([0, 0, 1.0])), 2.2)
    assert robot.nearest(scene.object_geoms, links) > 0.02
    for _ in range(150):  # 3 s at 4 cm/s: 12 cm commanded, about 6 cm available
        robot.drive_palm(0.04 * approach)
        assert robot.nearest(scene.object_geoms, links) >= d_min - STOP_TOLERANCE
    assert robot.nearest(scene.object_geoms, links) == pytest.approx(d_min, abs=1e-3)


def test_assemble_sums_objectives_and_eliminates_locked_joints():
    robot = _Robot()
    robot.place(pin.SE3(look_at_rotation(np.array([0, 0, -1.0])), np.array([0.5, 0, 0.3])), 0.3)
    robot.config.update(robot.q)
    spread = robot.robot.actuated("f1_spread")
    problem = assemble(
        robot.config,
        [JointVelocityTask({int(spread[0]): 1.0, 0: 0.5}, weight=2.0), DampingTask(1.0)],
        [LockedJoints(spread, N)],
    )
    assert problem.hessian[0, 0] == pytest.approx(3.0)
    assert problem.linear[0] == pytest.approx(-1.0)
    assert problem.hessian[spread[0], spread[0]] == 1.0 and problem.linear[spread[0]] == 0.0
    solution = robot.solver.solve_problem(problem)
    assert solution.x[spread[0]] == 0.0
    assert solution.x[0] == pytest.approx(1.0 / 3.0)
