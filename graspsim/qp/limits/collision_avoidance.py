"""Collision avoidance: the robot's body keeps a minimum distance from the object and the table.

Modelled on mink's ``CollisionAvoidanceLimit`` (kevinzakka/mink), written for this layer's
variables and Pinocchio Jacobians. For a pair (robot geom ``a``, world geom ``b``) at signed
distance ``d`` with witness points ``p_a``, ``p_b`` and unit normal ``n`` from ``a`` to ``b``
(MuJoCo's ``mj_geomDistance``), the distance changes at ``ḋ = −nᵀ J_a(p_a) x`` when only the
robot moves (the object's pose is vision's estimate, taken as still over a tick). The velocity
damper

    ḋ >= −γ (d − d_min) / dt      ⟺      nᵀ J_a(p_a) x <= γ max(d − d_min, 0) / dt

lets the pair close at most a fraction γ of its remaining gap to ``d_min`` per tick and never
approach once inside ``d_min``; x = 0 always satisfies it, so the QP stays feasible. Rows exist
only for pairs closer than the detection distance, at most ``max_rows`` of them (the nearest),
so that the persistent solver keeps its sparsity pattern.

Pairs: every robot geom on a moving body that is not a fingertip pad against every object geom
(the pads are meant to touch the object), and every robot geom on a moving body against the
table's geoms.
The floor (a plane 0.76 m below the table top, out of the hand's reach) is left out.

Only the robot's model at its encoder reading and the object's model at its pose as known from
vision enter: no contact ground truth. A broad phase (bounding spheres of the robot's geoms
against world-frame bounding boxes of the others) keeps the exact distance queries to the pairs
that can be near. Both phases are compiled kernels (:mod:`graspsim.compiled`; their numpy
references are in tests/test_compiled_collision.py): the broad phase loops over the pairs, the
narrow phase calls MuJoCo's ``mj_geomDistance`` from the compiled loop and keeps the nearest
``max_rows`` pairs with their normals and bounds; only the rows' Jacobian products, on Pinocchio's
frames, stay in Python. They sum as the numpy code they replaced (the same bits).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from graspsim.compiled import fma, geom_distance, kernel
from graspsim.kinematics import RobotKinematics
from graspsim.qp.configuration import Configuration
from graspsim.qp.limits.base import Inequalities, Limit
from graspsim.scene import Scene

#: Defaults: distance kept (m), distance below which a pair gets a row (m), damper gain (0..1].
MINIMUM_DISTANCE = 0.003
DETECTION_DISTANCE = 0.02
GAIN = 0.5
MAX_ROWS = 12


class CollisionAvoidanceLimit(Limit):
    """Velocity-damper rows keeping robot geoms ``d_min`` from object and table geoms."""

    def __init__(
        self,
        model: mujoco.MjModel,
        pairs: np.ndarray,
        frames: np.ndarray,
        minimum_distance: float = MINIMUM_DISTANCE,
        detection_distance: float = DETECTION_DISTANCE,
        gain: float = GAIN,
        max_rows: int = MAX_ROWS,
    ) -> None:
        """``pairs`` is ``(p, 2)`` geom ids (robot geom, world geom); ``frames[g]`` is the
        Pinocchio frame of robot geom ``g``'s body."""
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"gain must be in (0, 1], got {gain!r}")
        if not 0.0 <= minimum_distance < detection_distance:
            raise ValueError("need 0 <= minimum_distance < detection_distance")
        self.model = model
        self.pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
        self.frames = frames
        self.minimum_distance = minimum_distance
        self.detection_distance = detection_distance
        self.gain = gain
        self.max_rows = max_rows
        self._robot = self.pairs[:, 0]
        self._world = self.pairs[:, 1]
        self._world_geoms, self._world_index = np.unique(self._world, return_inverse=True)
        self._aabb_centre = np.ascontiguousarray(model.geom_aabb[self._world_geoms, :3])
        self._aabb_half = np.ascontiguousarray(model.geom_aabb[self._world_geoms, 3:])
        # The broad phase reads each pair's robot geom and world geom from these tables.
        self._robot_geoms, self._robot_index = np.unique(self._robot, return_inverse=True)
        reach = model.geom_rbound[self._robot_geoms] + detection_distance
        self._reach2 = (reach * reach)[self._robot_index]
        # Static world geoms (the table) never move: their boxes are computed once, the moving
        # ones' (the object's) rows of the same buffers every call.
        moving = model.body_weldid[model.geom_bodyid[self._world_geoms]] != 0
        self._moving = np.flatnonzero(moving)
        self._centre = np.zeros((len(self._world_geoms), 3))
        self._half = np.zeros((len(self._world_geoms), 3))
        self._boxed = False
        self._model_address = model._address
        self._pair_list = [(int(a), int(b)) for a, b in self.pairs]
        self._frame_list = [int(f) for f in frames]
        self._fromto = np.zeros(6)
        #: The pairs of the last call's rows (for the record's ``reason``).
        self.active_pairs: list[tuple[int, int]] = []

    def near(self, data: mujoco.MjData) -> np.ndarray:
        """Indices of the pairs that may be closer than the detection distance (broad phase): a
        robot geom's bounding sphere against the world geom's bounding box in the world frame
        (:func:`_broad_phase`)."""
        if not self._boxed:  # every world geom's box once, then the moving ones' each call
            _boxes(
                data.geom_xpos,
                data.geom_xmat,
                self._world_geoms,
                self._aabb_centre,
                self._aabb_half,
                np.arange(len(self._world_geoms)),
                self._centre,
                self._half,
            )
            self._boxed = True
        return _broad_phase(
            data.geom_xpos,
            data.geom_xmat,
            self._world_geoms,
            self._aabb_centre,
            self._aabb_half,
            self._moving,
            self._centre,
            self._half,
            self._robot_geoms,
            self._robot_index,
            self._world_index,
            self._reach2,
        )

    def names(self) -> list[str]:
        """The pairs of the last call's rows, "robot geom/world geom"."""
        geom = self.model.geom
        return [f"{geom(a).name}/{geom(b).name}" for a, b in self.active_pairs]

    def inequalities(self, configuration: Configuration) -> Inequalities | None:
        data = configuration.data
        near = self.near(data)
        self.active_pairs = []
        if not len(near):
            return None
        which, witness, normals, bounds = _narrow_phase(
            self._model_address,
            data._address,
            self._robot,
            self._world,
            near,
            self.detection_distance,
            self.max_rows,
            data.geom_xpos,
            self._fromto,
            self.minimum_distance,
            self.gain,
            configuration.dt,
        )
        if not len(which):
            return None
        rows = []
        for k, (px, py, pz), (nx, ny, nz) in zip(
            which.tolist(), witness.tolist(), normals.tolist(), strict=True
        ):
            a, b = self._pair_list[k]
            frame = self._frame_list[a]
            # nᵀ J_p for the witness point p = o + r of frame o's body: v_p = v_o + ω × r, so
            # nᵀ v_p = [n; r × n]ᵀ [v_o; ω], one product with the frame's 6 × n Jacobian (the
            # 3-vector arithmetic in floats: numpy's per-call cost exceeds the maths here).
            ox, oy, oz = configuration.origin(frame)
            rx, ry, rz = px - ox, py - oy, pz - oz
            coefficients = (nx, ny, nz, ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx)
            rows.append(np.array(coefficients) @ configuration.frame_jacobian(frame))
            self.active_pairs.append((a, b))
        return Inequalities(np.array(rows), bounds)


@kernel
def _boxes(
    geom_xpos: np.ndarray,
    geom_xmat: np.ndarray,
    geoms: np.ndarray,
    local_centre: np.ndarray,
    local_half: np.ndarray,
    which: np.ndarray,
    centre: np.ndarray,
    half: np.ndarray,
) -> None:
    """World-frame axis-aligned boxes of the geoms ``geoms[i]``, ``i`` in ``which``, from their
    local boxes (MuJoCo's ``geom_aabb``: centre, half sizes in the geom's frame): ``centre[i] =
    x + R c``, ``half[i] = |R| h`` (the box of the rotated box), in place. Each 3-vector product
    sums as numpy's stacked ``(3, 3) @ (3, 1)`` matmul does on the pinned OpenBLAS kernels (the
    middle term, then the first and the last fused: the same bits)."""
    for i in which:
        g = geoms[i]
        c0, c1, c2 = local_centre[i, 0], local_centre[i, 1], local_centre[i, 2]
        h0, h1, h2 = local_half[i, 0], local_half[i, 1], local_half[i, 2]
        for row in range(3):
            r0, r1, r2 = geom_xmat[g, 3 * row], geom_xmat[g, 3 * row + 1], geom_xmat[g, 3 * row + 2]
            centre[i, row] = geom_xpos[g, row] + fma(r2, c2, fma(r0, c0, r1 * c1))
            half[i, row] = fma(abs(r2), h2, fma(abs(r0), h0, abs(r1) * h1))


@kernel
def _broad_phase(
    geom_xpos: np.ndarray,
    geom_xmat: np.ndarray,
    world_geoms: np.ndarray,
    local_centre: np.ndarray,
    local_half: np.ndarray,
    moving: np.ndarray,
    centre: np.ndarray,
    half: np.ndarray,
    robot_geoms: np.ndarray,
    robot_index: np.ndarray,
    world_index: np.ndarray,
    reach2: np.ndarray,
) -> np.ndarray:
    """The pairs ``p`` (ascending) whose robot geom ``robot_geoms[robot_index[p]]``'s bounding
    sphere (squared reach ``reach2[p]``: its radius plus the detection distance) meets the world
    geom ``world_index[p]``'s world box (``centre``, ``half``; the boxes of the ``moving`` world
    geoms refreshed first, :func:`_boxes`): the squared distance from the sphere's centre to the
    box, ``Σ_k max(|x_k − c_k| − h_k, 0)²`` summed as numpy's einsum sums three terms (the first
    and the last, then the middle), below ``reach2[p]``."""
    _boxes(geom_xpos, geom_xmat, world_geoms, local_centre, local_half, moving, centre, half)
    count = robot_index.shape[0]
    near = np.empty(count, dtype=np.int64)
    found = 0
    for p in range(count):
        g, w = robot_geoms[robot_index[p]], world_index[p]
        o0 = abs(geom_xpos[g, 0] - centre[w, 0]) - half[w, 0]
        o1 = abs(geom_xpos[g, 1] - centre[w, 1]) - half[w, 1]
        o2 = abs(geom_xpos[g, 2] - centre[w, 2]) - half[w, 2]
        # max(o, 0) keeping a NaN, as np.maximum does
        o0 = 0.0 if o0 < 0.0 else o0
        o1 = 0.0 if o1 < 0.0 else o1
        o2 = 0.0 if o2 < 0.0 else o2
        if (o0 * o0 + o2 * o2) + o1 * o1 < reach2[p]:
            near[found] = p
            found += 1
    return near[:found]


@kernel
def _narrow_phase(
    model: int,
    data: int,
    robot: np.ndarray,
    world: np.ndarray,
    near: np.ndarray,
    detection: float,
    max_rows: int,
    geom_xpos: np.ndarray,
    fromto: np.ndarray,
    minimum_distance: float,
    gain: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The exact distances of the pairs ``near`` (``mj_geomDistance`` of geoms ``robot[k]``,
    ``world[k]`` up to ``detection``; ``model``, ``data`` the MuJoCo structs' addresses,
    ``fromto`` a 6-float buffer); of those closer than ``detection``, the nearest ``max_rows``
    in order of distance (ties in the order of ``near``): their pair indices, witness points on
    the robot geom ``(k, 3)``, unit normals from the robot geom to the world geom ``(k, 3)``
    (:func:`_normal`) and the dampers' bounds ``γ max(d − d_min, 0) / dt``."""
    count = near.shape[0]
    distances = np.empty(count)
    segments = np.empty((count, 6))
    pairs = np.empty(count, dtype=np.int64)
    address = fromto.ctypes.data
    found = 0
    for i in range(count):
        k = near[i]
        distance = geom_distance(model, data, robot[k], world[k], detection, address)
        if distance < detection:
            distances[found] = distance
            for c in range(6):
                segments[found, c] = fromto[c]
            pairs[found] = k
            found += 1
    # A stable insertion sort by distance (as Python's sort of the pairs was; a few pairs, and
    # it compiles in a fraction of the time of numpy's mergesort).
    order = np.empty(found, dtype=np.int64)
    for i in range(found):
        j = i
        while j > 0 and distances[order[j - 1]] > distances[i]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = i
    rows = min(found, max_rows)
    which = np.empty(rows, dtype=np.int64)
    witness = np.empty((rows, 3))
    normals = np.empty((rows, 3))
    bounds = np.empty(rows)
    for j in range(rows):
        i = order[j]
        k = pairs[i]
        distance = distances[i]
        which[j] = k
        witness[j, 0], witness[j, 1], witness[j, 2] = segments[i, 0], segments[i, 1], segments[i, 2]
        nx, ny, nz = _normal(distance, segments[i], geom_xpos, robot[k], world[k])
        normals[j, 0], normals[j, 1], normals[j, 2] = nx, ny, nz
        gap = distance - minimum_distance
        gap = 0.0 if gap < 0.0 else gap  # max(gap, 0.0), keeping a NaN
        bounds[j] = gain * gap / dt
    return which, witness, normals, bounds


@kernel
def _normal(
    distance: float, fromto: np.ndarray, geom_xpos: np.ndarray, a: int, b: int
) -> tuple[float, float, float]:
    """Unit normal from geom ``a`` towards geom ``b``: the witness segment ``fromto`` (6 floats)
    divided by the signed distance (the segment points from b into a when they overlap); the
    centres' direction when the segment is degenerate (touching)."""
    if abs(distance) > 1e-6:
        return (
            (fromto[3] - fromto[0]) / distance,
            (fromto[4] - fromto[1]) / distance,
            (fromto[5] - fromto[2]) / distance,
        )
    x = geom_xpos[b, 0] - geom_xpos[a, 0]
    y = geom_xpos[b, 1] - geom_xpos[a, 1]
    z = geom_xpos[b, 2] - geom_xpos[a, 2]
    length = math.sqrt(x * x + y * y + z * z)
    length = 1e-12 if 1e-12 > length else length  # max(length, 1e-12), keeping a NaN
    return x / length, y / length, z / length


def avoidance_for_scene(
    scene: Scene,
    kinematics: RobotKinematics,
    above_plane: np.ndarray = (),
    **parameters: float,
) -> CollisionAvoidanceLimit:
    """The limit of a scene: its robot's links against its object, the robot against its table
    (not the floor plane), witness-point Jacobians from the Pinocchio frames of the geoms' bodies;
    the geoms ``above_plane`` are left out against the table's top (a
    :class:`~graspsim.qp.limits.support_plane.SupportPlaneLimit` keeps them above it);
    ``parameters`` are the limit's keyword arguments (distances, gain, rows)."""
    model, robot = scene.model, scene.robot
    table = [
        g
        for g in np.flatnonzero(scene.environment_geom_mask)
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
    ]
    pairs = collision_pairs(
        model, robot.robot_geoms, robot.tip_geoms, scene.object_geoms, np.array(table)
    )
    if len(above_plane):
        top = model.geom("table_top").id
        left = np.isin(pairs[:, 0], np.asarray(above_plane)) & (pairs[:, 1] == top)
        pairs = pairs[~left]
    frames = np.full(model.ngeom, -1)
    for g in robot.robot_geoms:
        frames[g] = kinematics.frame_id(model.body(model.geom_bodyid[g]).name)
    return CollisionAvoidanceLimit(model, pairs, frames, **parameters)


def collision_pairs(
    model: mujoco.MjModel,
    robot_geoms: np.ndarray,
    pad_geoms: np.ndarray,
    object_geoms: np.ndarray,
    table_geoms: np.ndarray,
) -> np.ndarray:
    """``(p, 2)`` (robot geom, world geom) pairs of the limit: links (not pads) against the
    object, every robot geom on a moving body against the table."""
    moving = [int(g) for g in robot_geoms if model.body_weldid[model.geom_bodyid[g]] != 0]
    links = [g for g in moving if g not in set(int(p) for p in pad_geoms)]
    pairs = [(a, int(b)) for a in links for b in object_geoms]
    pairs += [(a, int(b)) for a in moving for b in table_geoms]
    return np.array(pairs, dtype=int).reshape(-1, 2)
