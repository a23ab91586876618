"""An object of one's own from an MJCF file with one body (:mod:`graspsim.user_objects`): its
spec checked and ready to attach to a scene (:func:`load_object_mjcf`), and its resting geometry
as the trial knows it (:func:`mjcf_geometry`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from graspsim.object_keys import MAX_EXTENT, MIN_EXTENT, ObjectError

#: Name of the custom numeric in an object's MJCF that gives its major axis in the body frame.
MAJOR_AXIS_NUMERIC = "graspsim_major_axis"


def load_object_mjcf(xml: Path) -> tuple[mujoco.MjSpec, str]:
    """The spec of an object's MJCF and its body's name: one body under the worldbody, given a
    free joint when it has none; mesh files made absolute (the body is attached to the scene's
    spec, which resolves paths from its own folder). ObjectError if it is not one."""
    if not xml.is_file():
        raise ObjectError(f"no such object file: {xml}")
    try:
        spec = mujoco.MjSpec.from_file(str(xml))
    except Exception as error:
        message = str(error).strip().splitlines()
        raise ObjectError(
            f"cannot read the MJCF {xml}: {message[0] if message else error}"
        ) from None
    bodies = list(spec.worldbody.bodies)
    if len(bodies) != 1:
        raise ObjectError(
            f"the MJCF {xml} must have one body under its worldbody, has {len(bodies)}"
        )
    body = bodies[0]
    if not body.name:
        raise ObjectError(f"the body of the MJCF {xml} has no name")
    folder = xml.parent / (spec.meshdir or "")
    for mesh in spec.meshes:
        if mesh.file and not Path(mesh.file).is_absolute():
            mesh.file = str((folder / mesh.file).resolve())
    spec.meshdir = ""
    joints = list(body.joints)
    if not joints:
        body.add_freejoint(name=f"{body.name}_free")
    elif len(joints) != 1 or joints[0].type != mujoco.mjtJoint.mjJNT_FREE:
        raise ObjectError(f"the body {body.name!r} of {xml} must be free (one free joint or none)")
    return spec, body.name


def _surface_points(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> np.ndarray:
    """Points on the surface of a geom (world frame): a mesh's vertices, else samples."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        local = model.mesh_vert[start : start + count].astype(float)
    else:
        turns = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
        ring = np.column_stack([np.cos(turns), np.sin(turns), np.zeros_like(turns)])
        heights = np.linspace(-1.0, 1.0, 21)
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            local = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * size
        elif kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
            semi = np.full(3, size[0]) if kind == mujoco.mjtGeom.mjGEOM_SPHERE else size
            local = np.concatenate([np.sqrt(1 - h * h) * ring + [0, 0, h] for h in heights]) * semi
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            local = np.concatenate([size[0] * ring + [0, 0, s * size[1]] for s in (-1, 1)])
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            caps = [
                size[0] * (np.sqrt(1 - h * h) * ring + [0, 0, h]) + [0, 0, np.sign(h) * size[1]]
                for h in heights
            ]
            local = np.concatenate(caps)
        else:
            raise ObjectError(f"geom {model.geom(geom).name!r}: an object's geoms must be solids")
    rotation = data.geom_xmat[geom].reshape(3, 3)
    return local @ rotation.T + data.geom_xpos[geom]


@dataclass(frozen=True)
class ObjectGeometry:
    """What the trial knows of an MJCF object at rest, in its body's frame (z up at rest).

    Attributes:
        half_height: half the resting object's height (m).
        radius: radius of the vertical cylinder about the resting centre that bounds it (m).
        body_offset: the body frame's position relative to the resting centre (m).
        major_axis: unit major axis in the body frame.
    """

    half_height: float
    radius: float
    body_offset: tuple[float, float, float]
    major_axis: tuple[float, float, float]


def mjcf_geometry(xml: Path) -> ObjectGeometry:
    """The resting geometry of the MJCF object ``xml`` as given (its body frame's orientation
    kept, z up): bounding box and radius of its colliding geoms, and its major axis (the custom
    numeric :data:`MAJOR_AXIS_NUMERIC`, else the principal axis of least inertia)."""
    spec, name = load_object_mjcf(xml)
    body = spec.body(name)
    body.pos = [0.0, 0.0, 0.0]
    body.quat = [1.0, 0.0, 0.0, 0.0]
    try:
        model = spec.compile()
    except Exception as error:
        message = str(error).strip().splitlines()
        raise ObjectError(
            f"cannot compile the MJCF {xml}: {message[0] if message else error}"
        ) from None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    index = model.body(name).id
    geoms = [
        g
        for g in np.flatnonzero(model.geom_bodyid == index)
        if model.geom_contype[g] or model.geom_conaffinity[g]
    ]
    if not geoms:
        raise ObjectError(f"the body {name!r} of {xml} has no colliding geoms")
    if model.body_mass[index] <= 0:
        raise ObjectError(f"the body {name!r} of {xml} has no mass")
    points = np.concatenate([_surface_points(model, data, g) for g in geoms])
    low, high = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (low + high)
    extent = float((high - low).max())
    if not MIN_EXTENT <= extent <= MAX_EXTENT:
        raise ObjectError(
            f"the MJCF object {xml} is {extent:.3g} m across; an object must be {MIN_EXTENT:g} "
            f"to {MAX_EXTENT:g} m across"
        )
    radius = float(np.max(np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1])))
    try:
        axis = np.asarray(model.numeric(MAJOR_AXIS_NUMERIC).data, dtype=float)
    except KeyError:
        moments = model.body_inertia[index]
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, model.body_iquat[index])
        axis = rotation.reshape(3, 3)[:, int(np.argmin(moments))]
    if axis.shape != (3,) or not np.linalg.norm(axis) > 0:
        raise ObjectError(f"{MAJOR_AXIS_NUMERIC} of {xml} must be a nonzero 3-vector")
    axis = axis / np.linalg.norm(axis)
    return ObjectGeometry(
        half_height=float(0.5 * (high[2] - low[2])),
        radius=radius,
        # Below a micrometre the offset is rounding (the centre of a mesh made centred).
        body_offset=tuple(float(v) if abs(v) > 1e-6 else 0.0 for v in -centre),
        major_axis=tuple(float(v) for v in axis),
    )
