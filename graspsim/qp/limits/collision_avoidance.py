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
against world-frame bounding boxes of the others, vectorised) keeps the exact distance queries
to the pairs that can be near.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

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
        self._aabb_centre = model.geom_aabb[self._world_geoms, :3]
        self._aabb_half = model.geom_aabb[self._world_geoms, 3:]
        # The broad phase works on a (robot geom × world geom) table and reads the pairs out.
        self._robot_geoms, self._robot_index = np.unique(self._robot, return_inverse=True)
        reach = model.geom_rbound[self._robot_geoms] + detection_distance
        self._reach2 = (reach * reach)[self._robot_index]
        # Static world geoms (the table) never move: their boxes are computed once, the moving
        # ones' (the object's) rows of the same buffers every call.
        moving = model.body_weldid[model.geom_bodyid[self._world_geoms]] != 0
        self._moving = np.flatnonzero(moving)
        self._moving_geoms = self._world_geoms[self._moving]
        self._moving_centre = self._aabb_centre[self._moving][:, :, None]
        self._moving_half = self._aabb_half[self._moving][:, :, None]
        self._moving_offset = bool(np.any(self._moving_centre))
        self._centre: np.ndarray | None = None
        self._half: np.ndarray | None = None
        self._pair_list = [(int(a), int(b)) for a, b in self.pairs]
        self._frame_list = [int(f) for f in frames]
        self._fromto = np.zeros(6)
        #: The pairs of the last call's rows (for the record's ``reason``).
        self.active_pairs: list[tuple[int, int]] = []

    def near(self, data: mujoco.MjData) -> np.ndarray:
        """Indices of the pairs that may be closer than the detection distance (broad phase): a
        robot geom's bounding sphere against the world geom's bounding box in the world frame,
        compared squared, vectorised over every pair."""
        if self._centre is None:
            self._centre, self._half = self._boxes(data)
        centre, half = self._centre, self._half
        if len(self._moving):
            rotation = data.geom_xmat[self._moving_geoms].reshape(-1, 3, 3)
            centre[self._moving] = data.geom_xpos[self._moving_geoms]
            if self._moving_offset:  # boxes not centred on their geom's frame (meshes)
                centre[self._moving] += (rotation @ self._moving_centre)[:, :, 0]
            half[self._moving] = (np.abs(rotation) @ self._moving_half)[:, :, 0]
        position = data.geom_xpos[self._robot_geoms]
        outside = np.abs(position[:, None, :] - centre[None, :, :]) - half[None, :, :]
        np.maximum(outside, 0.0, out=outside)
        squared = np.einsum("rwk,rwk->rw", outside, outside)
        return np.flatnonzero(squared[self._robot_index, self._world_index] < self._reach2)

    def _boxes(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """World-frame axis-aligned boxes (centre, half sizes) of every world geom."""
        rotation = data.geom_xmat[self._world_geoms].reshape(-1, 3, 3)
        centre = (
            data.geom_xpos[self._world_geoms] + (rotation @ self._aabb_centre[:, :, None])[:, :, 0]
        )
        half = (np.abs(rotation) @ self._aabb_half[:, :, None])[:, :, 0]
        return centre, half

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
        rows, bounds = [], []
        found = []
        model, detection, fromto_buffer = self.model, self.detection_distance, self._fromto
        for k in near.tolist():
            a, b = self._pair_list[k]
            distance = mujoco.mj_geomDistance(model, data, a, b, detection, fromto_buffer)
            if distance < detection:
                found.append((distance, a, b, fromto_buffer.tolist()))
        if not found:
            return None
        found.sort(key=lambda item: item[0])
        for distance, a, b, fromto in found[: self.max_rows]:
            nx, ny, nz = _normal(data, distance, fromto, a, b)
            frame = self._frame_list[a]
            # nᵀ J_p for the witness point p = o + r of frame o's body: v_p = v_o + ω × r, so
            # nᵀ v_p = [n; r × n]ᵀ [v_o; ω], one product with the frame's 6 × n Jacobian (the
            # 3-vector arithmetic in floats: numpy's per-call cost exceeds the maths here).
            ox, oy, oz = configuration.origin(frame)
            rx, ry, rz = fromto[0] - ox, fromto[1] - oy, fromto[2] - oz
            coefficients = (nx, ny, nz, ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx)
            rows.append(np.array(coefficients) @ configuration.frame_jacobian(frame))
            gap = max(distance - self.minimum_distance, 0.0)
            bounds.append(self.gain * gap / configuration.dt)
            self.active_pairs.append((a, b))
        return Inequalities(np.array(rows), np.array(bounds))


def _normal(
    data: mujoco.MjData, distance: float, fromto: list[float], a: int, b: int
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
    x, y, z = (data.geom_xpos[b] - data.geom_xpos[a]).tolist()
    length = max(math.sqrt(x * x + y * y + z * z), 1e-12)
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
