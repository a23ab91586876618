"""The collision-avoidance limit's parts against brute force: the broad phase never drops a pair
the exact distance query puts within the detection distance, the rows are the nearest pairs
(at most ``max_rows``), each row is the damper of its pair, and the parameters are checked."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from graspsim.kinematics import RobotKinematics
from graspsim.posing import look_at_rotation
from graspsim.qp.limits import avoidance_for_scene
from graspsim.qp.limits.collision_avoidance import CollisionAvoidanceLimit
from graspsim.scene import SceneConfig, build_scene


@pytest.fixture(scope="module")
def close_to_the_roll(place_hand):
    """Palm down over the towel roll's top face, fingers curled so that their links lead,
    lowered in 5 mm steps until at least four pairs are within the detection distance."""
    scene = build_scene(SceneConfig(object="towel_roll"))
    kinematics = RobotKinematics()
    limit = avoidance_for_scene(scene, kinematics)
    for height in np.arange(0.09, 0.0, -0.005):
        palm = pin.SE3(
            look_at_rotation(np.array([0.0, 0.0, -1.0])),
            np.array([*scene.config.object_xy, 0.20 + height]),
        )
        config = place_hand(scene, kinematics, palm, 2.2)
        if len(_exact(limit, scene.data, limit.detection_distance)) >= 4:
            return scene, kinematics, config
    raise AssertionError("no placement brings four pairs within the detection distance")


def _exact(limit, data, detection: float) -> list[tuple[float, int, int]]:
    fromto = np.zeros(6)
    found = []
    for a, b in limit.pairs:
        d = mujoco.mj_geomDistance(limit.model, data, int(a), int(b), detection, fromto)
        if d < detection:
            found.append((d, int(a), int(b)))
    return sorted(found)


def test_the_broad_phase_keeps_every_pair_within_the_detection_distance(close_to_the_roll):
    scene, kinematics, _ = close_to_the_roll
    limit = avoidance_for_scene(scene, kinematics)
    exact = _exact(limit, scene.data, limit.detection_distance)
    assert len(exact) >= 3, "the fixture must put several pairs within the detection distance"
    near = {tuple(int(g) for g in limit.pairs[k]) for k in limit.near(scene.data)}
    assert {(a, b) for _, a, b in exact} <= near
    # ... and prunes: most of the pairs are far (the broad phase's purpose)
    assert len(near) < len(limit.pairs) / 2
    # the object moves (vision's pose): its boxes follow it, so after a shift of the object
    # by 5 cm the pairs near the new pose are kept and the old ones dropped
    data = scene.data
    body = scene.object_body
    jnt = scene.model.body_jntadr[body]
    adr = scene.model.jnt_qposadr[jnt]
    saved = data.qpos[adr : adr + 3].copy()
    try:
        data.qpos[adr : adr + 3] += [0.0, 0.3, 0.0]  # 30 cm aside: out of the hand's way
        mujoco.mj_kinematics(scene.model, data)
        moved = _exact(limit, data, limit.detection_distance)
        near_moved = {tuple(int(g) for g in limit.pairs[k]) for k in limit.near(data)}
        assert {(a, b) for _, a, b in moved} <= near_moved
        object_pairs = {p for p in near_moved if p[1] in set(scene.object_geoms.tolist())}
        assert not object_pairs
    finally:
        data.qpos[adr : adr + 3] = saved
        mujoco.mj_kinematics(scene.model, data)


def test_rows_are_the_nearest_pairs_each_a_damper(close_to_the_roll, place_hand):
    scene, kinematics, config = close_to_the_roll
    rows = 2
    limit = avoidance_for_scene(scene, kinematics, max_rows=rows, gain=0.5)
    exact = _exact(limit, scene.data, limit.detection_distance)
    assert len(exact) > rows
    inequalities = limit.inequalities(config)
    assert inequalities.matrix.shape == (rows, config.n)
    assert limit.active_pairs == [(a, b) for _, a, b in exact[:rows]]
    names = limit.names()
    assert names == [
        f"{scene.model.geom(a).name}/{scene.model.geom(b).name}" for _, a, b in exact[:rows]
    ]
    for i, (d, a, b) in enumerate(exact[:rows]):
        gap = max(d - limit.minimum_distance, 0.0)
        assert inequalities.bound[i] == pytest.approx(0.5 * gap / config.dt, abs=1e-9)
        # the row is nᵀ J_a(p_a): moving along it by a small step changes d by −row·x dt
        fromto = np.zeros(6)
        mujoco.mj_geomDistance(scene.model, scene.data, a, b, 1.0, fromto)
        normal = (fromto[3:] - fromto[:3]) / d if abs(d) > 1e-6 else None
        if normal is not None:
            np.testing.assert_allclose(np.linalg.norm(normal), 1.0, atol=1e-6)
            jac = config.point_jacobian(int(limit.frames[a]), fromto[:3])
            np.testing.assert_allclose(inequalities.matrix[i], normal @ jac, atol=1e-9)
    # far from everything: no rows, and no names
    far = build_scene(SceneConfig(object="towel_roll"))
    far_config = place_hand(
        far,
        kinematics,
        pin.SE3(look_at_rotation(np.array([0.0, 0.0, -1.0])), np.array([0.3, -0.4, 0.6])),
        0.2,
    )
    far_limit = avoidance_for_scene(far, kinematics)
    assert far_limit.inequalities(far_config) is None and far_limit.names() == []


@pytest.mark.parametrize(
    "parameters",
    [
        {"gain": 0.0},
        {"gain": 1.5},
        {"gain": -0.1},
        {"minimum_distance": -0.001},
        {"minimum_distance": 0.02, "detection_distance": 0.02},
        {"minimum_distance": 0.03, "detection_distance": 0.02},
    ],
)
def test_bad_parameters_are_refused(close_to_the_roll, parameters):
    scene, kinematics, _ = close_to_the_roll
    with pytest.raises(ValueError, match=r"gain|minimum_distance"):
        avoidance_for_scene(scene, kinematics, **parameters)


def test_boundary_parameters_are_accepted(close_to_the_roll):
    scene, kinematics, _ = close_to_the_roll
    limit = avoidance_for_scene(scene, kinematics, gain=1.0, minimum_distance=0.0)
    assert limit.gain == 1.0 and limit.minimum_distance == 0.0
    assert limit.pairs.dtype.kind == "i" and limit.pairs.shape[1] == 2
    robot_side = set(limit.pairs[:, 0].tolist())
    assert robot_side <= set(scene.robot.robot_geoms.tolist())


# A box of half sizes (0.10, 0.02, 0.05) turned 45° about z: its corners (±0.10, ±0.02) go to
# x = (0.10 ∓ 0.02)/√2, so its world box reaches x = 0.12/√2 (at y = 0.08/√2), wider than the
# (0.10 − 0.02)/√2 a box turned without |R| would give. A probe sphere of radius 0.01 centred
# 0.02 beyond that corner along x is 0.01 from the box (the corner is its nearest point: x lies
# between the normals of the two faces meeting there), within the detection distance (0.02).
ROTATED_BOX_XML = """
<mujoco>
  <worldbody>
    <geom name="table" type="box" size="0.1 0.02 0.05" pos="0.5 0 0" euler="0 0 45"/>
    <body name="object">
      <freejoint/>
      <geom name="piece" type="box" size="0.1 0.02 0.05"/>
    </body>
    <body name="probe_object" mocap="true" pos="{x} {y} 0">
      <geom name="probe_object" type="sphere" size="0.01" contype="0" conaffinity="0"/>
    </body>
    <body name="probe_table" mocap="true" pos="{table_x} {y} 0">
      <geom name="probe_table" type="sphere" size="0.01" contype="0" conaffinity="0"/>
    </body>
    <body name="probe_far" mocap="true" pos="0.25 -0.25 0">
      <geom name="probe_far" type="sphere" size="0.01" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_the_broad_phase_keeps_a_pair_near_the_corner_of_a_box_turned_45_degrees():
    corner_x, corner_y = 0.12 / math.sqrt(2), 0.08 / math.sqrt(2)
    xml = ROTATED_BOX_XML.format(x=corner_x + 0.02, y=corner_y, table_x=0.5 + corner_x + 0.02)
    model = mujoco.MjModel.from_xml_string(xml)  # MJCF's angles in degrees
    data = mujoco.MjData(model)
    geom = {name: model.geom(name).id for name in ("table", "piece")}
    probes = [model.geom(f"probe_{name}").id for name in ("object", "table", "far")]
    pairs = np.array([(p, w) for p in probes for w in geom.values()])
    limit = CollisionAvoidanceLimit(model, pairs, np.full(model.ngeom, -1))
    # The object (a free body) is turned after the limit is made: its box follows its pose.
    half_turn = math.pi / 8
    data.qpos[3:7] = [math.cos(half_turn), 0.0, 0.0, math.sin(half_turn)]
    mujoco.mj_kinematics(model, data)
    fromto = np.zeros(6)
    for probe, world in [(probes[0], geom["piece"]), (probes[1], geom["table"])]:
        distance = mujoco.mj_geomDistance(model, data, probe, world, 1.0, fromto)
        assert distance == pytest.approx(0.01, abs=1e-6)  # the hand computation above
    near = {tuple(int(g) for g in limit.pairs[k]) for k in limit.near(data)}
    assert near == {(probes[0], geom["piece"]), (probes[1], geom["table"])}
