"""The support-plane limit: lowest points in closed form against MuJoCo's distance to the table
top, rows that are the damper of the lowest geoms (the pads with their own clearance), nothing
beyond the top's footprint, the wiring in TrialRobot (off by default, the hand's table-top pairs
moved from the collision avoidance to the plane) and its held rows left out of ``blocked``."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from graspsim.kinematics import RobotKinematics
from graspsim.posing import look_at_rotation
from graspsim.qp.limits import SupportPlaneLimit, support_for_scene
from graspsim.qp.limits.support_plane import hand_geoms, lowest_point, palm_body
from graspsim.qp.tasks import JointVelocityTask
from graspsim.robot_index import FINGERS
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial.config import TrialConfig
from graspsim.trial.robot import TrialRobot


def _palm_over_the_table(height: float) -> pin.SE3:
    """Palm down, 20 cm beside the object (at (0.55, 0)), ``height`` above the top."""
    return pin.SE3(look_at_rotation(np.array([0.0, 0.0, -1.0])), np.array([0.6, 0.2, height]))


@pytest.fixture(scope="module")
def low_over_the_table(place_hand):
    """Fingers half curled, lowered in 5 mm steps until three geoms are within the detection
    distance of the top."""
    scene = build_scene(SceneConfig(object="towel_roll"))
    kinematics = RobotKinematics()
    limit = support_for_scene(scene, kinematics)
    for height in np.arange(0.20, 0.0, -0.005):
        config = place_hand(scene, kinematics, _palm_over_the_table(height), 1.2)
        if len(limit.distances(scene.data)) >= 3:
            return scene, kinematics, config
    raise AssertionError("no placement brings three geoms within the detection distance")


def _plane_distance(scene, geom: int) -> float:
    fromto = np.zeros(6)
    top = scene.model.geom("table_top").id
    return mujoco.mj_geomDistance(scene.model, scene.data, geom, top, 1.0, fromto)


def test_lowest_points_are_mujocos_distances_to_the_table_top(low_over_the_table):
    scene, kinematics, _ = low_over_the_table
    model, data = scene.model, scene.data
    limit = support_for_scene(scene, kinematics)
    assert limit.height == 0.0  # the top of models/table/ is at z = 0
    assert limit.footprint == pytest.approx((0.27, 0.97, -0.45, 0.45))
    checked = 0
    for k, g in enumerate(limit.geoms):
        point = lowest_point(
            limit.kinds[k], model.geom_size[g], data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
        )
        if point[2] < 0.2:  # mj_geomDistance's box face, not an edge, is the nearest
            assert point[2] - limit.height == pytest.approx(_plane_distance(scene, g), abs=1e-9)
            checked += 1
    assert checked >= 5


@pytest.mark.parametrize("kind", ["box", "cylinder", "capsule", "sphere"])
def test_lowest_point_of_each_geom_type_turned_at_random(kind):
    size = {
        "box": "0.03 0.01 0.02",
        "cylinder": "0.02 0.04",
        "capsule": "0.02 0.04",
        "sphere": "0.02",
    }[kind]
    xml = f"""<mujoco><worldbody>
      <geom name="top" type="box" size="1 1 0.02" pos="0 0 -0.02"/>
      <body name="b" pos="0 0 0.3"><freejoint/><geom name="g" type="{kind}" size="{size}"/></body>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    g, top = model.geom("g").id, model.geom("top").id
    rng = np.random.default_rng(7)
    for turn in range(50):
        quaternion = rng.normal(size=4)
        data.qpos[3:7] = quaternion / np.linalg.norm(quaternion)
        if turn == 0:
            data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]  # axis vertical (a cylinder's flat cap)
        mujoco.mj_kinematics(model, data)
        point = lowest_point(
            int(model.geom_type[g]),
            model.geom_size[g],
            data.geom_xpos[g],
            data.geom_xmat[g].reshape(3, 3),
        )
        fromto = np.zeros(6)
        expected = mujoco.mj_geomDistance(model, data, g, top, 1.0, fromto)
        assert point[2] == pytest.approx(expected, abs=1e-7)
        if turn:  # a unique lowest point: MuJoCo's witness point on the geom
            np.testing.assert_allclose(point, fromto[:3], atol=2e-4 if kind == "cylinder" else 1e-6)


def test_rows_are_the_lowest_geoms_each_a_damper(low_over_the_table):
    scene, kinematics, config = low_over_the_table
    model, data = scene.model, scene.data
    rows = 2
    limit = support_for_scene(scene, kinematics, max_rows=rows, pad_distance=0.008, gain=0.5)
    found = limit.distances(data)
    assert len(found) == rows
    inequalities = limit.inequalities(config)
    assert inequalities.matrix.shape == (rows, config.n)
    heights = []
    for k, g in enumerate(limit.geoms):
        point = lowest_point(
            limit.kinds[k], model.geom_size[g], data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
        )
        heights.append((point[2], g, point))
    heights.sort()
    assert limit.active_geoms == [g for _, g, _ in heights[:rows]]
    assert limit.names() == [f"{model.geom(g).name}/support_plane" for g in limit.active_geoms]
    pads = set(scene.robot.tip_geoms.tolist())
    for i, (height, g, point) in enumerate(heights[:rows]):
        clearance = 0.008 if g in pads else limit.clearance[limit.geoms.index(g)]
        assert inequalities.bound[i] == pytest.approx(
            0.5 * max(height - clearance, 0.0) / config.dt, abs=1e-9
        )
        jacobian = config.point_jacobian(int(limit.frames[g]), np.array(point))
        np.testing.assert_allclose(inequalities.matrix[i], -jacobian[2], atol=1e-9)
    assert np.all(inequalities.bound >= 0.0)  # x = 0 is always allowed
    # x = 0 holds exactly the rows already inside their clearance
    assert limit.held(np.zeros(config.n)) == int(np.count_nonzero(inequalities.bound <= 1e-6))


def test_nothing_is_held_up_beyond_the_tables_edge(low_over_the_table):
    scene, kinematics, config = low_over_the_table
    limit = support_for_scene(scene, kinematics)
    assert limit.inequalities(config) is not None
    beyond = SupportPlaneLimit(
        scene.model, limit.geoms, limit.frames, limit.height, (1.0, 2.0, -0.45, 0.45)
    )
    assert beyond.inequalities(config) is None and beyond.names() == []


@pytest.mark.parametrize(
    "parameters",
    [
        {"gain": 0.0},
        {"gain": 1.5},
        {"minimum_distance": -0.001},
        {"pad_distance": 0.02, "detection_distance": 0.02},
    ],
)
def test_bad_parameters_are_refused(low_over_the_table, parameters):
    scene, kinematics, _ = low_over_the_table
    with pytest.raises(ValueError, match=r"gain|distance"):
        support_for_scene(scene, kinematics, **parameters)


def test_the_hand_is_the_palm_and_the_fingers():
    scene = build_scene(SceneConfig(object="egg"))
    model = scene.model
    names = {
        model.geom(g).name for g in hand_geoms(model, scene.robot.robot_geoms, palm_body(model))
    }
    assert "bhand_palm_shell" in names
    assert {f"{f}_{part}" for f in FINGERS for part in ("tip_pad", "distal_link")} <= names
    assert not any(name.startswith("wam_") for name in names)


def test_trial_robot_off_by_default_and_the_hands_top_pairs_moved_to_the_plane():
    rng = np.random.default_rng(0)
    default = TrialRobot(TrialConfig(object="egg", contacts=2), rng)
    assert default.support is None and default.solver.max_rows == default.avoidance.max_rows
    robot = TrialRobot(TrialConfig(object="egg", contacts=2, support_plane=True), rng)
    support, avoidance = robot.support, robot.avoidance
    assert support is not None and support in robot.limits
    assert robot.solver.max_rows == support.max_rows + avoidance.max_rows
    top = robot.model.geom("table_top").id
    before = {tuple(p) for p in default.avoidance.pairs.tolist()}
    after = {tuple(p) for p in avoidance.pairs.tolist()}
    assert before - after == {(g, top) for g in support.geoms}
    assert after < before
    off = TrialRobot(TrialConfig(object="egg", support_plane=True, avoidance=False), rng)
    assert off.support is None and off.avoidance is None
    with pytest.raises(ValueError, match="support_pad_distance"):
        TrialConfig(support_pad_distance=0.05)


def test_rows_the_plane_holds_are_not_counted_for_blocked(place_hand):
    """A hand driven straight down onto the table: the plane holds it, the QP's solution keeps
    its rows at their bound, and ``avoidance_rows`` (what ``blocked`` counts) leaves them out."""
    robot = TrialRobot(
        TrialConfig(object="towel_roll", support_plane=True), np.random.default_rng(0)
    )
    scene, kinematics = robot.scene, robot.kin
    for height in np.arange(0.20, 0.0, -0.005):
        config = place_hand(scene, kinematics, _palm_over_the_table(height), 1.2)
        if any(
            d < robot.support.clearance[k] + 1e-4 for d, k, _ in robot.support.distances(scene.data)
        ):
            break
    q = config.q_target
    robot.q_target = q.copy()
    robot.configuration.update(robot.q_target)
    inequalities = robot.support.inequalities(robot.configuration)
    assert inequalities is not None
    # joint velocities that lower the lowest geom fast (the row's direction, reversed)
    down = inequalities.matrix[0] / np.linalg.norm(inequalities.matrix[0])
    targets = {j: float(v) for j, v in enumerate(1.0 * down)}
    robot._solve([JointVelocityTask(targets, weight=1.0)])
    held = robot.support.held(robot.q_velocity)
    assert held >= 1
    assert robot.avoidance_rows == 0
    assert robot.qp_path == "active_set"
    assert "support_plane" in " ".join(robot.avoidance_names())
    # the same push with the plane off: the collision avoidance's table rows hold, and count
    plain = TrialRobot(TrialConfig(object="towel_roll"), np.random.default_rng(0))
    plain.data.qpos[:] = scene.data.qpos
    mujoco.mj_kinematics(plain.model, plain.data)
    plain.q_target = q.copy()
    plain.configuration.update(plain.q_target)
    plain._solve([JointVelocityTask(targets, weight=1.0)])
    assert plain.avoidance_rows >= 1
