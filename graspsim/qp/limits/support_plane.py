"""Support plane: the hand keeps a clearance above the table top it works over.

The table's top is a plane known from the scene's model (vision knows the table as it knows the
object). A robot geom's distance to it is its lowest point's height above the plane,
``d = p_z − h``, with the lowest point ``p`` in closed form per geom type (sphere, capsule,
cylinder, box; section 1.2 of docs/design.md). When only the robot moves, ``ḋ = e_zᵀ J(p) x``,
and the velocity damper of :class:`~graspsim.qp.limits.collision_avoidance.CollisionAvoidanceLimit`

    ḋ >= −γ (d − d_min) / dt      ⟺      −e_zᵀ J(p) x <= γ max(d − d_min, 0) / dt

lets a geom close at most a fraction γ of its remaining gap per tick and never descend once inside
``d_min``. Only the vertical approach is limited: a pad resting above the table may slide along
it, lift off, or press on the object; x = 0 always satisfies the rows, so the QP stays feasible.
The fingertip pads keep ``pad_distance`` (they are meant to touch the object, not the table), the
other geoms ``minimum_distance``. A geom gets a row only when its lowest point is within the
detection distance of the plane and over the top's footprint (beyond the table's edge the plane
does not hold anything up).

Only the robot's model at its encoder reading and the table's model enter: no contact ground
truth.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from graspsim.kinematics import RobotKinematics
from graspsim.qp.configuration import Configuration
from graspsim.qp.limits.base import Inequalities, Limit
from graspsim.scene import Scene

#: Defaults: clearance of the links and palm (m), of the pads (m), detection distance (m), damper
#: gain (0..1], rows at most (the lowest geoms).
MINIMUM_DISTANCE = 0.003
PAD_DISTANCE = 0.003
DETECTION_DISTANCE = 0.02
GAIN = 0.5
MAX_ROWS = 6

_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)


def lowest_point(kind: int, size: np.ndarray, position: np.ndarray, rotation: np.ndarray):
    """The lowest point (world z) of a geom of MuJoCo type ``kind`` with ``size`` at ``position``
    and ``rotation`` (3 × 3, columns the geom's axes in the world), as (x, y, z) floats."""
    x, y, z = position.tolist()
    if kind == _SPHERE:
        return x, y, z - float(size[0])
    if kind == _BOX:
        for k in range(3):
            a = rotation[:, k]
            s = -float(size[k]) if a[2] > 0 else float(size[k])
            x, y, z = x + s * a[0], y + s * a[1], z + s * a[2]
        return x, y, z
    if kind not in (_CAPSULE, _CYLINDER):
        raise ValueError(f"no lowest point for geom type {kind}")
    ax, ay, az = rotation[:, 2].tolist()
    half = float(size[1]) if az < 0 else -float(size[1])  # the lower end of the axis
    x, y, z = x + half * ax, y + half * ay, z + half * az
    radius = float(size[0])
    if kind == _CAPSULE:
        return x, y, z - radius
    # A cylinder's lowest point is on its lower rim, along −e_z's part across the axis.
    ux, uy, uz = az * ax, az * ay, az * az - 1.0  # −(e_z − (e_z·a) a)
    norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    if norm < 1e-12:  # axis vertical: the whole cap is lowest, its centre will do
        return x, y, z
    scale = radius / norm
    return x + scale * ux, y + scale * uy, z + scale * uz


class SupportPlaneLimit(Limit):
    """Velocity-damper rows keeping robot geoms above a horizontal plane (the table top)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        geoms: np.ndarray,
        frames: np.ndarray,
        height: float,
        footprint: tuple[float, float, float, float],
        pads: np.ndarray = (),
        minimum_distance: float = MINIMUM_DISTANCE,
        pad_distance: float = PAD_DISTANCE,
        detection_distance: float = DETECTION_DISTANCE,
        gain: float = GAIN,
        max_rows: int = MAX_ROWS,
    ) -> None:
        """``geoms``: the robot geoms kept above the plane; ``frames[g]``: the Pinocchio frame of
        geom ``g``'s body; ``height``: the plane's world z; ``footprint``: (x_min, x_max, y_min,
        y_max) of the top; ``pads``: those of ``geoms`` that keep ``pad_distance``."""
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"gain must be in (0, 1], got {gain!r}")
        if not (
            0.0 <= minimum_distance < detection_distance
            and 0.0 <= pad_distance < detection_distance
        ):
            raise ValueError("need 0 <= minimum_distance, pad_distance < detection_distance")
        self.model = model
        self.geoms = [int(g) for g in geoms]
        self.frames = frames
        self.height = float(height)
        self.footprint = tuple(float(v) for v in footprint)
        pad_set = {int(p) for p in pads}
        self.clearance = [pad_distance if g in pad_set else minimum_distance for g in self.geoms]
        self.kinds = [int(model.geom_type[g]) for g in self.geoms]
        for kind in set(self.kinds):
            if kind not in (_SPHERE, _CAPSULE, _CYLINDER, _BOX):
                raise ValueError(f"no lowest point for geom type {kind}")
        self.sizes = [model.geom_size[g].copy() for g in self.geoms]
        self._frame_list = [int(frames[g]) for g in self.geoms]
        self._reach = model.geom_rbound[self.geoms] + detection_distance
        self.detection_distance = detection_distance
        self.gain = gain
        self.max_rows = max_rows
        #: The geoms of the last call's rows (for the record's ``reason``), and those rows.
        self.active_geoms: list[int] = []
        self.last: Inequalities | None = None

    def names(self) -> list[str]:
        """The geoms of the last call's rows, "robot geom/support plane"."""
        return [f"{self.model.geom(g).name}/support_plane" for g in self.active_geoms]

    def distances(self, data: mujoco.MjData) -> list[tuple[float, int, tuple[float, float, float]]]:
        """(height above the plane, index, lowest point) of the geoms within the detection
        distance and over the footprint, lowest first."""
        # Broad phase: the bounding sphere's bottom within reach of the plane.
        near = np.flatnonzero(data.geom_xpos[self.geoms, 2] - self.height < self._reach)
        x_min, x_max, y_min, y_max = self.footprint
        found = []
        for k in near.tolist():
            g = self.geoms[k]
            point = lowest_point(
                self.kinds[k], self.sizes[k], data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
            )
            distance = point[2] - self.height
            if distance >= self.detection_distance:
                continue
            if not (x_min <= point[0] <= x_max and y_min <= point[1] <= y_max):
                continue
            found.append((distance, k, point))
        found.sort(key=lambda item: item[0])
        return found[: self.max_rows]

    def inequalities(self, configuration: Configuration) -> Inequalities | None:
        found = self.distances(configuration.data)
        self.active_geoms = [self.geoms[k] for _, k, _ in found]
        self.last = None
        if not found:
            return None
        rows, bounds = [], []
        for distance, k, (px, py, _) in found:
            frame = self._frame_list[k]
            # −e_zᵀ v_p for p = o + r on frame o's body: v_p = v_o + ω × r, so
            # −e_zᵀ v_p = [−e_z; −(r × e_z)]ᵀ [v_o; ω], with r × e_z = (r_y, −r_x, 0).
            ox, oy, _ = configuration.origin(frame)
            rx, ry = px - ox, py - oy
            coefficients = np.array((0.0, 0.0, -1.0, -ry, rx, 0.0))
            rows.append(coefficients @ configuration.frame_jacobian(frame))
            gap = max(distance - self.clearance[k], 0.0)
            bounds.append(self.gain * gap / configuration.dt)
        self.last = Inequalities(np.array(rows), np.array(bounds))
        return self.last

    def held(self, x: np.ndarray, tolerance: float = 1e-6) -> int:
        """How many of the last call's rows ``x`` holds at their bound."""
        if self.last is None:
            return 0
        return int(np.count_nonzero(self.last.matrix @ x >= self.last.bound - tolerance))


def hand_geoms(model: mujoco.MjModel, robot_geoms: np.ndarray, palm_body: int) -> np.ndarray:
    """The robot geoms on the palm's body or its descendants (the hand: palm, links, pads)."""

    def in_hand(body: int) -> bool:
        while body > 0:
            if body == palm_body:
                return True
            body = int(model.body_parentid[body])
        return False

    return np.array([int(g) for g in robot_geoms if in_hand(int(model.geom_bodyid[g]))], dtype=int)


def support_for_scene(
    scene: Scene, kinematics: RobotKinematics, **parameters: float
) -> SupportPlaneLimit:
    """The limit of a scene: the hand (the palm's body and every body below it) over its table's
    top, the plane and footprint read from the top geom of the table's model; ``parameters`` are
    the limit's keyword arguments (clearances, detection, gain, rows)."""
    model = scene.model
    data = mujoco.MjData(model)  # the static table's pose, on a private copy of the state
    mujoco.mj_kinematics(model, data)
    top = model.geom("table_top").id
    centre, half = data.geom_xpos[top], model.geom_size[top]
    axes = np.abs(data.geom_xmat[top].reshape(3, 3)) @ half
    footprint = (centre[0] - axes[0], centre[0] + axes[0], centre[1] - axes[1], centre[1] + axes[1])
    height = float(centre[2] + axes[2])
    geoms = hand_geoms(model, scene.robot.robot_geoms, palm_body(model))
    frames = np.full(model.ngeom, -1)
    for g in geoms:
        frames[g] = kinematics.frame_id(model.body(model.geom_bodyid[g]).name)
    return SupportPlaneLimit(
        model, geoms, frames, height, footprint, pads=scene.robot.tip_geoms, **parameters
    )


def palm_body(model: mujoco.MjModel) -> int:
    """The hand's root body: the body of the geom ``bhand_palm_shell``."""
    return int(model.geom_bodyid[model.geom("bhand_palm_shell").id])
