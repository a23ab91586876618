"""The collision limit's compiled broad and narrow phase, and the stop check's, against readable
numpy references (hypothesis).

graspsim.qp.limits.collision_avoidance's kernels replace numpy code that is stated here once
more, as it was before it was compiled: the world-frame boxes of the world geoms (a geom's local
box ``geom_aabb`` rotated and moved: centre ``x + R c``, half sizes ``|R| h``), the bounding
spheres of the robot geoms against them, and the narrow phase's loop over MuJoCo's
``mj_geomDistance``, its sort by distance, normals and damper bounds. The pieces are rotated at
random and their boxes are off their frames' origins, as a mesh's convex pieces are. Both the
compiled functions and their Python sources (``kernel.py_func``) are checked; the profile is
derandomized so that CI sees the same examples every run.

The boxes sum as numpy's stacked matmul and the broad phase's squares as its einsum: on the
pinned OpenBLAS kernels (graspsim.blas_kernels) they agree bit for bit; elsewhere to rounding.
The narrow phase calls the same C function as ``mujoco.mj_geomDistance`` and does the same
float arithmetic, so it agrees bit for bit everywhere. The stop check's kernel
(graspsim.trial.termination) answers a yes or no: the same answer as its numpy reference.
"""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspsim.qp.limits.collision_avoidance import (
    CollisionAvoidanceLimit,
    _boxes,
    _broad_phase,
    _narrow_phase,
    _normal,
)
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial import termination
from graspsim.trial.outcome import Outcome, check_stop

PROPERTY = settings(max_examples=60, deadline=None, derandomize=True, database=None)
TOL = 1e-12
PINNED = os.environ.get("OPENBLAS_CORETYPE") == "Haswell"
compiled_and_python = pytest.mark.parametrize("python", [False, True], ids=["compiled", "python"])
seeds = st.integers(0, 2**32 - 1)


def run(function, python: bool, *args):
    return (function.py_func if python else function)(*args)


def random_rotations(rng: np.random.Generator, k: int) -> np.ndarray:
    q = np.linalg.qr(rng.normal(size=(k, 3, 3)))[0]
    return q * np.sign(np.linalg.det(q))[:, None, None]


def assert_same(value, reference):
    """Equal to rounding everywhere, bit for bit on the pinned BLAS kernels."""
    np.testing.assert_allclose(value, reference, rtol=TOL, atol=TOL)
    if PINNED:
        np.testing.assert_array_equal(value, reference)


# -- the broad phase -------------------------------------------------------------------------


def boxes_reference(geom_xpos, geom_xmat, geoms, local_centre, local_half):
    """World-frame axis-aligned boxes (centre, half sizes) of ``geoms``, numpy as it was."""
    rotation = geom_xmat[geoms].reshape(-1, 3, 3)
    centre = geom_xpos[geoms] + (rotation @ local_centre[:, :, None])[:, :, 0]
    half = (np.abs(rotation) @ local_half[:, :, None])[:, :, 0]
    return centre, half


def near_reference(position, centre, half, robot_index, world_index, reach2):
    """The broad phase as it was: a (robot geom × world geom) table of squared distances from
    the spheres' centres to the boxes, the pairs read out of it."""
    outside = np.abs(position[:, None, :] - centre[None, :, :]) - half[None, :, :]
    np.maximum(outside, 0.0, out=outside)
    squared = np.einsum("rwk,rwk->rw", outside, outside)
    return np.flatnonzero(squared[robot_index, world_index] < reach2)


@st.composite
def broad_phase_cases(draw):
    """A dozen geoms at random positions and rotations; some are world geoms with local boxes
    off their origins (rotated convex pieces of a mesh), some of those moving; the others robot
    geoms with reaches that put about half of the pairs near."""
    rng = np.random.default_rng(draw(seeds))
    ngeom = 12
    geom_xpos = rng.normal(size=(ngeom, 3)) * 0.1
    geom_xmat = random_rotations(rng, ngeom).reshape(ngeom, 9)
    order = rng.permutation(ngeom)
    nworld = draw(st.integers(1, 5))
    world_geoms = np.sort(order[:nworld])
    robot_geoms = np.sort(order[nworld:])
    local_centre = rng.normal(size=(nworld, 3)) * 0.03
    local_half = rng.uniform(0.005, 0.08, size=(nworld, 3))
    moving = np.flatnonzero(rng.random(nworld) < 0.6)
    pairs = [(r, w) for r in range(len(robot_geoms)) for w in range(nworld) if rng.random() < 0.8]
    robot_index = np.array([r for r, _ in pairs], dtype=np.int64)
    world_index = np.array([w for _, w in pairs], dtype=np.int64)
    reach = rng.uniform(0.01, 0.15, size=len(robot_geoms))[robot_index]
    return (
        geom_xpos,
        geom_xmat,
        world_geoms,
        local_centre,
        local_half,
        moving,
        robot_geoms,
        robot_index,
        world_index,
        reach * reach,
    )


@compiled_and_python
@PROPERTY
@given(case=broad_phase_cases())
def test_boxes_kernel_matches_numpy_reference(python, case):
    geom_xpos, geom_xmat, world_geoms, local_centre, local_half = case[:5]
    centre, half = np.full((len(world_geoms), 3), np.nan), np.full((len(world_geoms), 3), np.nan)
    every = np.arange(len(world_geoms))
    run(
        _boxes,
        python,
        geom_xpos,
        geom_xmat,
        world_geoms,
        local_centre,
        local_half,
        every,
        centre,
        half,
    )
    want_centre, want_half = boxes_reference(
        geom_xpos, geom_xmat, world_geoms, local_centre, local_half
    )
    assert_same(centre, want_centre)
    assert_same(half, want_half)


@compiled_and_python
@PROPERTY
@given(case=broad_phase_cases())
def test_broad_phase_kernel_matches_numpy_reference(python, case):
    """The static boxes as computed once, the moving ones' rows stale (NaN): the kernel refreshes
    those and finds the pairs the table of the numpy code finds."""
    geom_xpos, geom_xmat, world_geoms, local_centre, local_half, moving = case[:6]
    robot_geoms, robot_index, world_index, reach2 = case[6:]
    want_centre, want_half = boxes_reference(
        geom_xpos, geom_xmat, world_geoms, local_centre, local_half
    )
    centre, half = want_centre.copy(), want_half.copy()
    centre[moving] = half[moving] = np.nan
    near = run(
        _broad_phase,
        python,
        geom_xpos,
        geom_xmat,
        world_geoms,
        local_centre,
        local_half,
        moving,
        centre,
        half,
        robot_geoms,
        robot_index,
        world_index,
        reach2,
    )
    assert_same(centre, want_centre)
    assert_same(half, want_half)
    want = near_reference(
        geom_xpos[robot_geoms], want_centre, want_half, robot_index, world_index, reach2
    )
    np.testing.assert_array_equal(near, want)


# -- the narrow phase on a MuJoCo model ------------------------------------------------------

#: Robot geoms of every kind the hand has (capsules, boxes, spheres) on free bodies, against a
#: rotated static box (the table's kind) and an object of two convex mesh pieces, asymmetric so
#: that their local boxes are off their frames' origins, rotated against the object's frame.
SCENE = """
<mujoco>
  <asset>
    <mesh name="wedge" vertex="0 0 0  0.06 0 0  0 0.03 0  0 0 0.02  0.05 0.02 0.01"/>
    <mesh name="spike" vertex="0 0 0  0.02 0 0  0 0.02 0  0.01 0.01 0.07"/>
  </asset>
  <worldbody>
    <geom name="table" type="box" size="0.1 0.08 0.02" pos="0 0 -0.05" euler="3 -4 20"/>
    <body name="object">
      <freejoint/>
      <geom name="wedge" type="mesh" mesh="wedge" pos="0.01 0 0" euler="30 10 -50"/>
      <geom name="spike" type="mesh" mesh="spike" pos="-0.02 0.01 0.02" euler="-20 60 5"/>
    </body>
    <body name="capsule"><freejoint/><geom type="capsule" size="0.008 0.02"/></body>
    <body name="box"><freejoint/><geom type="box" size="0.01 0.015 0.005"/></body>
    <body name="sphere"><freejoint/><geom type="sphere" size="0.01"/></body>
    <body name="capsule2"><freejoint/><geom type="capsule" size="0.006 0.015"/></body>
  </worldbody>
</mujoco>
"""
WORLD_GEOMS = ("table", "wedge", "spike")


@pytest.fixture(scope="module")
def scene():
    model = mujoco.MjModel.from_xml_string(SCENE)
    world = [model.geom(name).id for name in WORLD_GEOMS]
    robot = [g for g in range(model.ngeom) if g not in world]
    pairs = np.array([(a, b) for a in robot for b in world])
    return model, mujoco.MjData(model), pairs


def place(model, data, rng):
    """Every free body at a random pose within a few centimetres of the others."""
    for body in range(1, model.nbody):
        address = model.jnt_qposadr[model.body_jntadr[body]]
        data.qpos[address : address + 3] = rng.normal(size=3) * 0.03
        quaternion = rng.normal(size=4)
        data.qpos[address + 3 : address + 7] = quaternion / np.linalg.norm(quaternion)
    mujoco.mj_kinematics(model, data)


def normal_reference(data, distance, fromto, a, b):
    """The unit normal from geom a to geom b as the limit computed it in Python floats."""
    if abs(distance) > 1e-6:
        return (
            (fromto[3] - fromto[0]) / distance,
            (fromto[4] - fromto[1]) / distance,
            (fromto[5] - fromto[2]) / distance,
        )
    x, y, z = (data.geom_xpos[b] - data.geom_xpos[a]).tolist()
    length = max(math.sqrt(x * x + y * y + z * z), 1e-12)
    return x / length, y / length, z / length


def narrow_reference(model, data, pairs, near, detection, max_rows, minimum, gain, dt):
    """The narrow phase as it was: ``mujoco.mj_geomDistance`` pair by pair, the pairs closer
    than the detection distance sorted by distance (stable), the nearest ``max_rows`` kept."""
    fromto = np.zeros(6)
    found = []
    for k in near.tolist():
        a, b = (int(g) for g in pairs[k])
        distance = mujoco.mj_geomDistance(model, data, a, b, detection, fromto)
        if distance < detection:
            found.append((distance, k, fromto.tolist()))
    found.sort(key=lambda item: item[0])
    which, witness, normals, bounds = [], [], [], []
    for distance, k, segment in found[:max_rows]:
        a, b = (int(g) for g in pairs[k])
        which.append(k)
        witness.append(segment[:3])
        normals.append(normal_reference(data, distance, segment, a, b))
        bounds.append(gain * max(distance - minimum, 0.0) / dt)
    return (
        np.array(which, dtype=np.int64),
        np.array(witness).reshape(-1, 3),
        np.array(normals).reshape(-1, 3),
        np.array(bounds),
    )


@compiled_and_python
@PROPERTY
@given(seed=seeds, max_rows=st.integers(1, 12), detection=st.floats(0.005, 0.05))
def test_narrow_phase_kernel_matches_numpy_reference(scene, python, seed, max_rows, detection):
    """Bit for bit: the same C function, the same float arithmetic, the same stable order. The
    pairs queried are a random subset (as the broad phase passes them), overlapping pairs
    included (negative distances)."""
    model, data, pairs = scene
    rng = np.random.default_rng(seed)
    place(model, data, rng)
    near = np.flatnonzero(rng.random(len(pairs)) < 0.8)
    minimum, gain, dt = 0.003, rng.uniform(0.1, 1.0), 0.02
    fromto = np.zeros(6)
    got = run(
        _narrow_phase,
        python,
        model._address,
        data._address,
        pairs[:, 0].copy(),
        pairs[:, 1].copy(),
        near,
        detection,
        max_rows,
        data.geom_xpos,
        fromto,
        minimum,
        gain,
        dt,
    )
    want = narrow_reference(model, data, pairs, near, detection, max_rows, minimum, gain, dt)
    for value, reference in zip(got, want, strict=True):
        np.testing.assert_array_equal(value, reference)


@compiled_and_python
@PROPERTY
@given(
    seed=seeds,
    distance=st.one_of(st.floats(-0.02, 0.02), st.sampled_from([0.0, 1e-6, -1e-6, 2e-6])),
    coincident=st.booleans(),
)
def test_normal_kernel_matches_python_reference(scene, python, seed, distance, coincident):
    """The witness segment over the distance, or (touching: |d| <= 1e-6) the centres'
    direction, floored at 1e-12 where the centres coincide."""
    model, data, _ = scene
    rng = np.random.default_rng(seed)
    place(model, data, rng)
    a, b = 3, model.geom("wedge").id
    if coincident:
        data.geom_xpos[a] = data.geom_xpos[b]
    fromto = rng.normal(size=6) * 0.01
    got = run(_normal, python, distance, fromto, data.geom_xpos, a, b)
    assert got == normal_reference(data, distance, fromto.tolist(), a, b)


@PROPERTY
@given(seed=seeds)
def test_limit_broad_phase_matches_numpy_reference(scene, seed):
    """The limit on the model, moved between calls: its broad phase (static boxes kept from the
    first call, the object's refreshed) finds what the numpy code finds from scratch."""
    model, data, pairs = scene
    limit = CollisionAvoidanceLimit(model, pairs, np.zeros(model.ngeom, dtype=int))
    assert np.any(limit._aabb_centre)  # the mesh pieces' boxes are off their origins
    rng = np.random.default_rng(seed)
    for _ in range(3):
        place(model, data, rng)
        centre, half = boxes_reference(
            data.geom_xpos,
            data.geom_xmat,
            limit._world_geoms,
            limit._aabb_centre,
            limit._aabb_half,
        )
        want = near_reference(
            data.geom_xpos[limit._robot_geoms],
            centre,
            half,
            limit._robot_index,
            limit._world_index,
            limit._reach2,
        )
        np.testing.assert_array_equal(limit.near(data), want)


# -- the stop check --------------------------------------------------------------------------


def clear_reference(warnings, qpos, qvel, contact_geoms, stop_pairs):
    """graspsim.trial.outcome.check_stop's None in numpy: no warning, a finite state, no
    contact of a stopping pair."""
    return bool(
        not warnings.any()
        and np.isfinite(qpos).all()
        and np.isfinite(qvel).all()
        and not stop_pairs[contact_geoms[:, 0], contact_geoms[:, 1]].any()
    )


@compiled_and_python
@PROPERTY
@given(seed=seeds, ncon=st.integers(0, 6))
def test_stop_check_kernel_matches_numpy_reference(python, seed, ncon):
    """Warnings, NaN and infinite state entries and stopping contacts each alone or together;
    the contacts a strided view of a wider array, as MuJoCo's are."""
    rng = np.random.default_rng(seed)
    warnings = np.where(rng.random(8) < 0.05, rng.integers(1, 4, size=8), 0).astype(np.int32)
    qpos, qvel = rng.normal(size=20), rng.normal(size=18)
    for state in (qpos, qvel):
        state[rng.random(len(state)) < 0.02] = rng.choice([np.nan, np.inf, -np.inf])
    ngeom = 10
    stop_pairs = rng.random((ngeom, ngeom)) < 0.05
    stop_pairs |= stop_pairs.T
    contacts = rng.integers(0, ngeom, size=(ncon, 5)).astype(np.int32)
    contact_geoms = contacts[:, 1:3]
    got = run(termination._clear, python, warnings, qpos, qvel, contact_geoms, stop_pairs)
    assert got == clear_reference(warnings, qpos, qvel, contact_geoms, stop_pairs)


def test_the_stop_check_gives_the_readable_checks_answer():
    """On the towel roll's scene: the settled scene (nothing to stop for), a link put on the
    table in the contact list, then a NaN in the state, each the readable check's Stop."""
    scene = build_scene(SceneConfig(object="towel_roll"))
    model, data = scene.model, scene.data
    for _ in range(200):
        mujoco.mj_step(model, data)
    assert data.ncon
    assert termination.check_stop(scene) is None
    assert check_stop(scene) is None
    link = next(g for g in scene.robot.robot_geoms if not scene.robot.tip_geom_mask[g])
    table = int(np.flatnonzero(scene.environment_geom_mask)[0])
    data.contact.geom[0] = (table, link)
    assert termination.check_stop(scene) == check_stop(scene)
    assert termination.check_stop(scene).outcome == Outcome.TABLE_COLLISION
    data.qvel[3] = np.nan
    assert termination.check_stop(scene) == check_stop(scene)
    assert termination.check_stop(scene).outcome == Outcome.UNSTABLE
