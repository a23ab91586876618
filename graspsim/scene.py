"""Scenes: the robot at a base pose, the table, and one object on it, composed with MjSpec.

``build_scene(SceneConfig(object="towel_roll"))`` gives a :class:`Scene` holding the compiled
``MjModel``, its ``MjData`` (at the ``home`` arm pose, object held) and the robot's name maps.
"""

from __future__ import annotations

import contextlib
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from graspsim.model_files import MODELS_DIR, ROBOT_XML, TABLE_XML, object_spec
from graspsim.robot_index import RobotIndex

#: Arm pose the scene starts in: elbow bent, hand above the table, palm facing down and forward.
HOME_ARM_QPOS = np.array([0.0, 0.6, 0.0, 1.9, 0.0, 0.5, 0.0])
OBJECT_HOLD = "object_hold"


@dataclass(frozen=True)
class SceneConfig:
    """What to put where.

    Attributes:
        object: a key of :data:`graspsim.model_files.OBJECTS`.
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
    scene = Scene(
        config=config,
        model=model,
        data=data,
        robot=RobotIndex.from_model(model),
        object_body=object_body,
        object_geoms=np.flatnonzero(model.geom_bodyid == object_body),
        table_geoms=np.flatnonzero(model.geom_bodyid == table_body),
        object_hold_eq=model.equality(OBJECT_HOLD).id,
        object_geom_mask=model.geom_bodyid == object_body,
        environment_geom_mask=(model.geom_bodyid == table_body) | (model.geom_bodyid == 0),
    )
    scene.reset()
    return scene


def _compose(config: SceneConfig) -> mujoco.MjModel:
    obj = object_spec(config.object)
    spec = mujoco.MjSpec.from_file(str(MODELS_DIR / "scene.xml"))
    world = spec.worldbody

    robot_frame = world.add_frame(pos=list(config.base_pos), quat=list(config.base_quat))
    robot_frame.attach_body(mujoco.MjSpec.from_file(str(ROBOT_XML)).body("wam_base"), "", "")

    table_frame = world.add_frame(pos=list(config.table_pos))
    table_frame.attach_body(mujoco.MjSpec.from_file(str(TABLE_XML)).body("table"), "", "")

    top = config.table_pos[2]
    half_yaw = 0.5 * config.object_yaw
    object_frame = world.add_frame(
        pos=[config.object_xy[0], config.object_xy[1], top + obj.half_height],
        quat=[np.cos(half_yaw), 0.0, 0.0, np.sin(half_yaw)],
    )
    object_frame.attach_body(mujoco.MjSpec.from_file(str(obj.xml)).body(obj.name), "", "")

    spec.add_equality(
        name=OBJECT_HOLD,
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1=obj.name,
        name2="world",
    )
    return spec.compile()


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
    """The physics step of every scene (s): ``models/scene.xml``'s option."""
    return float(mujoco.MjSpec.from_file(str(MODELS_DIR / "scene.xml")).option.timestep)
