"""Scenes: the robot at a base pose, the table, and one object on it, composed with MjSpec.

``build_scene(SceneConfig(object="towel_roll"))`` gives a :class:`Scene` holding the compiled
``MjModel``, its ``MjData`` (at the ``home`` arm pose, object held) and the robot's name maps.
"""

from __future__ import annotations

import contextlib
import functools
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from functools import lru_cache

import mujoco
import numpy as np

from graspsim.model_files import ROBOT_XML, TABLE_XML, WORLD_XML, object_spec
from graspsim.robot_index import ARM_JOINTS, RobotIndex
from graspsim.user_objects import load_object_mjcf

#: The robot MJCF's keyframe of the pose every scene starts in.
HOME_KEY = "home"
OBJECT_HOLD = "object_hold"


def _home_arm_qpos() -> np.ndarray:
    """The arm joints of the robot MJCF's ``home`` keyframe (wam_j1 .. wam_j7)."""
    model = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    qpos = model.key(HOME_KEY).qpos
    return np.array([qpos[model.jnt_qposadr[model.joint(name).id]] for name in ARM_JOINTS])


#: Arm pose the scene starts in (the robot MJCF's ``home`` keyframe, its one definition): elbow
#: bent, hand above the table, palm facing down and forward.
HOME_ARM_QPOS = _home_arm_qpos()


@dataclass(frozen=True)
class SceneConfig:
    """What to put where.

    Attributes:
        object: a key of :data:`graspsim.model_files.OBJECTS`, or an object variant's key
            (:func:`graspsim.model_files.variant_name`).
        base_pos, base_quat: robot base pose in the world (quaternion w, x, y, z).
        table_pos: table-top centre; the top surface is at ``table_pos[2]``.
        object_xy: object position on the table top (world x, y).
        object_yaw: rotation of the object about its (vertical) major axis.
    """

    object: str = "towel_roll"
    base_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    table_pos: tuple[float, float, float] = (0.62, 0.0, 0.0)
    object_xy: tuple[float, float] = (0.55, 0.0)
    object_yaw: float = 0.0


@dataclass
class Scene:
    """A compiled scene and what the rest of graspsim needs to find its parts."""

    config: SceneConfig
    model: mujoco.MjModel
    data: mujoco.MjData
    robot: RobotIndex
    object_body: int
    object_geoms: np.ndarray
    table_geoms: np.ndarray
    object_hold_eq: int
    object_geom_mask: np.ndarray
    environment_geom_mask: np.ndarray
    #: The object's major axis in its body frame (:attr:`ObjectSpec.major_axis`).
    major_axis: np.ndarray = dataclass_field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    @functools.cached_property
    def object_qpos(self) -> slice | None:
        """The object's free joint in ``qpos`` (position, then quaternion), or None for an
        object without one."""
        model, body = self.model, self.object_body
        joint = int(model.body_jntadr[body])
        if model.body_jntnum[body] != 1 or model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_FREE:
            return None
        address = int(model.jnt_qposadr[joint])
        return slice(address, address + 7)

    @functools.cached_property
    def stop_pairs(self) -> np.ndarray:
        """``(ngeom, ngeom)`` symmetric: whether a contact of the two geoms is a stop of the
        trial (a robot link that is not a pad on the object, any robot geom on the table or the
        floor); the per-tick stop check looks its contacts up here."""
        robot, tips = self.robot.robot_geom_mask, self.robot.tip_geom_mask
        link = robot & ~tips
        pairs = (link[:, None] & self.object_geom_mask[None, :]) | (
            robot[:, None] & self.environment_geom_mask[None, :]
        )
        return pairs | pairs.T

    @functools.cached_property
    def tip_object_sides(self) -> list[list[int]]:
        """``[ngeom][ngeom]``: +1 where ``geom[0]`` is the object's and ``geom[1]`` a fingertip
        pad's (the contact normal points object -> tip), -1 for the reverse, 0 for any other
        pair; the ground truth's per-tick read looks its few contacts up here (Python lists:
        numpy's per-call cost exceeds the lookups)."""
        tips, on_object = self.robot.tip_geom_mask, self.object_geom_mask
        forward = on_object[:, None] & tips[None, :]
        backward = tips[:, None] & on_object[None, :]
        return np.where(forward, 1, np.where(backward, -1, 0)).tolist()

    def hold_object(self, held: bool) -> None:
        """Switch the weld that keeps the object in place (off for the lift test)."""
        self.data.eq_active[self.object_hold_eq] = held

    def reset(self, arm_qpos: np.ndarray | None = None) -> None:
        """Object back on the table, arm at ``arm_qpos`` (default home), hand open, servos there."""
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        arm = HOME_ARM_QPOS if arm_qpos is None else np.asarray(arm_qpos, dtype=float)
        data.qpos[self.robot.arm_qpos] = arm
        data.ctrl[self.robot.arm_actuators] = arm
        self.hold_object(True)
        mujoco.mj_forward(model, data)


def build_scene(config: SceneConfig | None = None) -> Scene:
    """Compose and compile the scene of ``config`` (default: towel roll, robot at the origin)."""
    config = config or SceneConfig()
    obj = object_spec(config.object)
    with _empty_prefix_attach_allowed():
        model = _compose(config)
    data = mujoco.MjData(model)
    object_body = model.body(obj.name).id
    table_body = model.body("table").id
    # The object's colliding geoms (a mesh object's whole visual mesh collides with nothing).
    object_geom_mask = (model.geom_bodyid == object_body) & (
        (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    )
    scene = Scene(
        config=config,
        model=model,
        data=data,
        robot=RobotIndex.from_model(model),
        object_body=object_body,
        object_geoms=np.flatnonzero(object_geom_mask),
        table_geoms=np.flatnonzero(model.geom_bodyid == table_body),
        object_hold_eq=model.equality(OBJECT_HOLD).id,
        object_geom_mask=object_geom_mask,
        environment_geom_mask=(model.geom_bodyid == table_body) | (model.geom_bodyid == 0),
        major_axis=np.asarray(obj.major_axis, dtype=float),
    )
    scene.reset()
    return scene


def _compose(config: SceneConfig) -> mujoco.MjModel:
    obj = object_spec(config.object)
    spec = mujoco.MjSpec.from_file(str(WORLD_XML))
    world = spec.worldbody

    robot = mujoco.MjSpec.from_file(str(ROBOT_XML))
    # The home keyframe is the robot file's (the viewer's scene keeps it); a composed scene
    # starts there by Scene.reset and holds no keyframe.
    for key in list(robot.keys):
        robot.delete(key)
    robot_frame = world.add_frame(pos=list(config.base_pos), quat=list(config.base_quat))
    robot_frame.attach_body(robot.body("wam_base"), "", "")

    table_frame = world.add_frame(pos=list(config.table_pos))
    table_frame.attach_body(mujoco.MjSpec.from_file(str(TABLE_XML)).body("table"), "", "")

    top = config.table_pos[2]
    half_yaw = 0.5 * config.object_yaw
    position = [config.object_xy[0], config.object_xy[1], top + obj.half_height]
    if any(obj.body_offset):
        # The body frame away from the resting centre (an MJCF object as given), yawed with it.
        c, s = np.cos(config.object_yaw), np.sin(config.object_yaw)
        dx, dy, dz = obj.body_offset
        position = [position[0] + c * dx - s * dy, position[1] + s * dx + c * dy, position[2] + dz]
    object_frame = world.add_frame(
        pos=position,
        quat=[np.cos(half_yaw), 0.0, 0.0, np.sin(half_yaw)],
    )
    if obj.analytic:
        object_spec_ = mujoco.MjSpec.from_file(str(obj.xml))
    else:
        object_spec_, _ = load_object_mjcf(obj.xml)
    if (obj.radius_scale, obj.mass_scale) != (1.0, 1.0):
        _scale_object(object_spec_, obj.name, obj.radius_scale, obj.mass_scale)
    object_frame.attach_body(object_spec_.body(obj.name), "", "")

    spec.add_equality(
        name=OBJECT_HOLD,
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1=obj.name,
        name2="world",
    )
    return spec.compile()


#: Geom types whose cross-section :func:`_scale_object` can stretch (size indices scaled).
_SCALED_SIZES = {
    mujoco.mjtGeom.mjGEOM_BOX: (0, 1),
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: (0, 1),
    mujoco.mjtGeom.mjGEOM_CYLINDER: (0,),
    mujoco.mjtGeom.mjGEOM_MESH: (),
}


def _scale_object(spec: mujoco.MjSpec, body: str, radius_scale: float, mass_scale: float) -> None:
    """Stretch the object ``body`` of ``spec`` across its major axis (local x and y times
    ``radius_scale``, z kept) and scale its geoms' masses by ``mass_scale``.

    An object variant (graspsim/model_files.py): boxes' and ellipsoids' x and y half sizes,
    cylinders' radii, meshes' x and y (the mesh asset's scale), and every geom's x, y position and
    ``fromto`` are stretched; the masses are the geoms' own (every object geom gives one), so the
    stretch keeps the mass and the inertia follows the shape. ValueError for a geom this cannot
    stretch exactly (a sphere or capsule, or a geom turned about another axis than z)."""
    meshes = {mesh.name: mesh for mesh in spec.meshes}
    for geom in spec.body(body).geoms:
        kind = geom.type
        quat = np.asarray(geom.quat, dtype=float)
        if kind not in _SCALED_SIZES or abs(quat[1]) > 1e-12 or abs(quat[2]) > 1e-12:
            raise ValueError(f"cannot stretch geom {geom.name!r} of {body!r} across its axis")
        if radius_scale != 1.0:
            size = np.array(geom.size, dtype=float)
            size[list(_SCALED_SIZES[kind])] *= radius_scale
            geom.size = size
            geom.pos = np.asarray(geom.pos, dtype=float) * [radius_scale, radius_scale, 1.0]
            fromto = np.asarray(geom.fromto, dtype=float)
            if np.all(np.isfinite(fromto)):
                geom.fromto = fromto * np.tile([radius_scale, radius_scale, 1.0], 2)
            if kind == mujoco.mjtGeom.mjGEOM_MESH:
                mesh = meshes[geom.meshname]
                mesh.scale = np.asarray(mesh.scale, dtype=float) * [radius_scale, radius_scale, 1.0]
        if geom.mass < 0:
            raise ValueError(f"geom {geom.name!r} of {body!r} has no mass to scale")
        geom.mass = geom.mass * mass_scale


@contextlib.contextmanager
def _pads_set(scene: Scene, array: np.ndarray, columns: slice, values) -> Iterator[None]:
    """``array[pads, columns] = values`` for the block, the pads' rows restored afterwards (the
    compiled scene is shared by the trials of a process); ``values`` None: as modelled."""
    if values is None:
        yield
        return
    pads = scene.robot.tip_geoms
    saved = array[pads].copy()
    array[pads, columns] = values
    try:
        yield
    finally:
        array[pads] = saved


def pad_friction(scene: Scene, friction: float | None) -> contextlib.AbstractContextManager:
    """The fingertip pads' sliding friction μ set to ``friction`` for the block (None: as
    modelled), restored afterwards.

    The pads have contact priority 1, so their μ is the μ of every contact they make (object and
    table); the torsional and rolling coefficients are kept."""
    return _pads_set(scene, scene.model.geom_friction, slice(0, 1), friction)


def pad_impedance(
    scene: Scene, solimp: tuple[float, float, float] | None
) -> contextlib.AbstractContextManager:
    """The fingertip pads' contact impedance, MuJoCo's ``solimp`` (dmin, dmax, width in m), set
    for the block (None: as modelled), restored afterwards. The pads have contact priority 1, so
    their impedance is that of every contact they make. A lower impedance is a softer pad: the
    same force needs more penetration (docs/design.md 1.2.1, the pad's compliance)."""
    return _pads_set(scene, scene.model.geom_solimp, slice(0, 3), solimp)


_EMPTY_PREFIX_WARNING = "Attaching a spec with an empty prefix"


@contextlib.contextmanager
def _empty_prefix_attach_allowed() -> Iterator[None]:
    """Silence MuJoCo's note on empty attach prefixes (we keep the files' own names on purpose:
    the robot's names are its interface); every other MuJoCo warning still goes to stderr."""
    previous = mujoco.get_mju_user_warning()

    def forward(message: str) -> None:
        if message.startswith(_EMPTY_PREFIX_WARNING):
            return
        if previous is not None:
            previous(message)
        else:
            print(f"MuJoCo warning: {message}", file=sys.stderr)

    mujoco.set_mju_user_warning(forward)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=_EMPTY_PREFIX_WARNING)
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


@lru_cache(maxsize=1)
def physics_timestep() -> float:
    """The physics step of every scene (s): ``models/world.xml``'s option."""
    return float(mujoco.MjSpec.from_file(str(WORLD_XML)).option.timestep)
