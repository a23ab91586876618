"""Oracle curvature for the exact null-space law (eq. 7): the object's analytic shape operators.

Eq. 7 needs the curvature K of the object at each contact, which a load cell does not measure.
docs/design.md sanctions one exception to "only sensed quantities": an experiment may hand the
law the object's analytic curvature, and must label that run "oracle curvature" (the record's
``oracle_curvature`` field). Here each sensed contact point is assigned to the object geom it is
nearest to (signed distances of the primitives, at the object's true pose), and that geom's
shape operator ``S`` (``dn = S dr``, docs/design.md) is returned in the world frame, restricted
to the sensed contact's tangent plane.

Shapes: boxes are flat (S = 0); cylinders and the towel roll's rounded cylinder are surfaces of
revolution, with the parallel curvature ``n_r / r`` (radial component of the normal over the
distance from the axis) and the meridian curvature ``1 / rho`` on the rounded rim, 0 elsewhere;
ellipsoids use :class:`controllers.Ellipsoid`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from controllers import Ellipsoid
from graspsim.scene import Scene

#: Rim radius of mesh objects modelled as rounded cylinders (the towel roll,
#: models/objects/towel_roll/).
ROUNDED_RIM = 0.01


def _cylinder_distance(p: np.ndarray, radius: float, half: float, rim: float = 0.0) -> float:
    """Signed distance to a (rounded) cylinder about the local z axis."""
    d = np.array([np.hypot(p[0], p[1]) - (radius - rim), abs(p[2]) - (half - rim)])
    return float(np.linalg.norm(np.maximum(d, 0.0)) + min(d.max(), 0.0) - rim)


def _box_distance(p: np.ndarray, half: np.ndarray) -> float:
    q = np.abs(p) - half
    return float(np.linalg.norm(np.maximum(q, 0.0)) + min(q.max(), 0.0))


def _ellipsoid_distance(p: np.ndarray, semi_axes: np.ndarray) -> float:
    return float((np.linalg.norm(p / semi_axes) - 1.0) * semi_axes.min())


def _revolution_operator(p: np.ndarray, radius: float, half: float, rim: float) -> np.ndarray:
    """Local shape operator of a cylinder of ``radius`` and ``half`` height with rounded rims."""
    r = np.hypot(p[0], p[1])
    if r < 1e-9:
        return np.zeros((3, 3))
    radial = np.array([p[0] / r, p[1] / r, 0.0])
    around = np.array([-radial[1], radial[0], 0.0])
    if rim <= 0.0:  # a sharp-edged cylinder: the side or an end, whichever is nearer
        on_side = abs(p[2]) - half < r - radius
        return np.outer(around, around) / radius if on_side else np.zeros((3, 3))
    if abs(p[2]) <= half - rim:  # the side
        return np.outer(around, around) / radius
    if r <= radius - rim:  # a flat end
        return np.zeros((3, 3))
    # The rim: a torus of tube radius ``rim`` about the circle of radius ``radius - rim``.
    centre = np.array([radius - rim, np.sign(p[2]) * (half - rim)])
    offset = np.array([r, p[2]]) - centre
    normal_rz = offset / max(np.linalg.norm(offset), 1e-12)
    meridian = normal_rz[1] * radial - normal_rz[0] * np.array([0.0, 0.0, 1.0])
    ring = radius - rim + rim * normal_rz[0]
    return np.outer(meridian, meridian) / rim + normal_rz[0] / ring * np.outer(around, around)


def _local_geometry(model: mujoco.MjModel, geom: int, p: np.ndarray) -> tuple[float, np.ndarray]:
    """(signed distance, local shape operator) of ``geom`` at the local point ``p``."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return _box_distance(p, size), np.zeros((3, 3))
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return _cylinder_distance(p, size[0], size[1]), _revolution_operator(
            p, size[0], size[1], 0.0
        )
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        surface = Ellipsoid(size)
        return _ellipsoid_distance(p, size), surface.shape_operator(surface.project(p))
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        return _cylinder_distance(p, size[0], size[2], ROUNDED_RIM), _revolution_operator(
            p, size[0], size[2], ROUNDED_RIM
        )
    raise ValueError(f"no analytic curvature for geom type {kind} ({model.geom(geom).name})")


def oracle_shape_operators(scene: Scene, positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(k, 3, 3)`` world shape operators of the object at the (sensed) contact ``positions``,
    restricted to the tangent planes of the (sensed) ``normals``."""
    model, data = scene.model, scene.data
    operators = np.zeros((len(positions), 3, 3))
    for i, (point, normal) in enumerate(zip(positions, normals, strict=True)):
        best = (np.inf, np.zeros((3, 3)), np.eye(3))
        for geom in scene.object_geoms:
            rotation = data.geom_xmat[geom].reshape(3, 3)
            local = rotation.T @ (point - data.geom_xpos[geom])
            distance, operator = _local_geometry(model, geom, local)
            if abs(distance) < best[0]:
                best = (abs(distance), operator, rotation)
        _, operator, rotation = best
        tangent = np.eye(3) - np.outer(normal, normal)
        world = tangent @ rotation @ operator @ rotation.T @ tangent
        operators[i] = 0.5 * (world + world.T)
    return operators
