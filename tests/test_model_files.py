"""The model files as MuJoCo Menagerie lays them out: the robot in ``models/wam_bhand/`` with its
``home`` keyframe and a ``scene.xml`` that is the default scene, every object in its own folder
with its assets, default classes and every element named."""

from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from graspsim.model_files import (
    MODELS_DIR,
    OBJECTS,
    OBJECTS_DIR,
    ROBOT_XML,
    SCENE_XML,
    SHIPPED_OBJECTS,
    known_objects,
    object_spec,
)
from graspsim.robot_index import ARM_JOINTS
from graspsim.scene import (
    HOME_ARM_QPOS,
    HOME_KEY,
    SceneConfig,
    _empty_prefix_attach_allowed,
    build_scene,
)
from graspsim.user_objects import load_object_mjcf

#: The MJCF elements that carry a name (Menagerie names every body, joint, actuator, ...).
NAMED = {
    "body",
    "geom",
    "joint",
    "freejoint",
    "site",
    "camera",
    "light",
    "frame",
    "mesh",
    "material",
    "texture",
    "key",
    "numeric",
    "model",
    *("position", "motor", "general", "velocity"),
    *("force", "torque", "jointpos", "framepos"),
    *("weld", "connect"),
}


def _saved(model: mujoco.MjModel) -> bytes:
    buffer = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return buffer.tobytes()


def _viewer_spec() -> mujoco.MjSpec:
    with _empty_prefix_attach_allowed():
        return mujoco.MjSpec.from_file(str(SCENE_XML))


def test_the_viewer_scene_is_the_default_scene_with_the_home_keyframe() -> None:
    """models/wam_bhand/scene.xml compiled is build_scene(SceneConfig())'s model to the byte,
    but for its keyframe; loading the keyframe gives the state a scene starts from."""
    scene = build_scene(SceneConfig())
    spec = _viewer_spec()
    with _empty_prefix_attach_allowed():
        viewer = spec.compile()
    assert viewer.nkey == 1 and viewer.key(0).name == HOME_KEY
    data = mujoco.MjData(viewer)
    mujoco.mj_resetDataKeyframe(viewer, data, 0)
    assert np.array_equal(data.qpos, scene.data.qpos)
    assert np.array_equal(data.ctrl, scene.data.ctrl)
    spec.delete(spec.key(HOME_KEY))
    with _empty_prefix_attach_allowed():
        keyless = spec.compile()
    assert _saved(keyless) == _saved(scene.model), "scene.xml and graspsim/scene.py differ"


def test_the_home_keyframe_is_the_robots_start_and_its_servo_targets() -> None:
    model = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    key = model.key(HOME_KEY)
    arm = [model.jnt_qposadr[model.joint(name).id] for name in ARM_JOINTS]
    assert np.array_equal(key.qpos[arm], HOME_ARM_QPOS)
    # Every servo's target is its joint's position there: the hand open, the arm at home.
    targets = [key.qpos[model.jnt_qposadr[j]] for j in model.actuator_trnid[:, 0]]
    assert np.array_equal(key.ctrl, targets)
    assert not key.qpos[len(ARM_JOINTS) :].any()


def test_pinocchio_reads_the_robot_file_and_its_home_keyframe() -> None:
    robot = pin.buildModelFromMJCF(str(ROBOT_XML))
    assert robot.nq == 15
    home = robot.referenceConfigurations[HOME_KEY]
    assert np.array_equal(home[: len(ARM_JOINTS)], HOME_ARM_QPOS)


@pytest.mark.parametrize("name", known_objects())
def test_each_object_lives_in_its_own_folder_with_its_assets(name: str) -> None:
    xml = object_spec(name).xml
    folder = OBJECTS_DIR / name
    assert xml == folder / f"{name}.xml" and xml.is_file()
    spec, body = load_object_mjcf(xml)
    assert body == name
    for mesh in spec.meshes:
        if mesh.file:
            assert Path(mesh.file).is_relative_to(folder / "assets"), mesh.file


def test_the_objects_folder_holds_one_folder_per_object() -> None:
    assert set(OBJECTS) | set(SHIPPED_OBJECTS) == set(known_objects())
    entries = {path.name for path in OBJECTS_DIR.iterdir() if path.name != "__pycache__"}
    assert entries == set(known_objects())
    assert all((OBJECTS_DIR / name).is_dir() for name in entries)
    loose = {path.name for path in MODELS_DIR.glob("*.xml")}
    assert loose == {"world.xml"}, "the top of models/ holds the world only"


@pytest.mark.parametrize(
    "xml", sorted(MODELS_DIR.rglob("*.xml")), ids=lambda p: str(p.relative_to(MODELS_DIR))
)
def test_every_element_is_named_and_the_model_has_default_classes(xml: Path) -> None:
    root = ElementTree.parse(xml).getroot()
    # A default class's elements are attribute sets, not elements of the model.
    defaults = {id(element) for default in root.iter("default") for element in default.iter()}
    unnamed = [
        element.tag
        for element in root.iter()
        if element.tag in NAMED and not element.get("name") and id(element) not in defaults
    ]
    assert not unnamed, f"unnamed {sorted(set(unnamed))} in {xml.relative_to(MODELS_DIR)}"
    has_bodies = any(True for _ in root.iter("body"))
    if has_bodies:
        assert root.find("default/default") is not None, "a model's geoms take a default class"
