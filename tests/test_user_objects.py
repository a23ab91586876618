"""Objects of one's own (graspsim/user_objects.py, issue 24): a mesh or an MJCF body as the
object, the shipped shapes, the decomposition cache, the checks of bad meshes, and the
orientation metric on a mesh object."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import trimesh

from experiments import trial as trial_command
from graspsim import user_objects
from graspsim.ground_truth import object_axis
from graspsim.model_files import SHIPPED_OBJECTS, _file_object_spec, object_spec
from graspsim.orientation import hand_orientation
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial import TrialConfig
from graspsim.trial.config import scene_object
from graspsim.trial.run import robot_config, run_trial


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    """Every test with its own, empty object cache and no remembered specs."""
    monkeypatch.setenv("GRASPSIM_CACHE", str(tmp_path / "cache"))
    _file_object_spec.cache_clear()
    yield
    _file_object_spec.cache_clear()


def _l_prism(arm: float = 0.08, width: float = 0.03, height: float = 0.06) -> trimesh.Trimesh:
    """An L-shaped prism (not convex): the polygon (0,0) (arm,0) (arm,w) (w,w) (w,arm) (0,arm)
    extruded by ``height``; its caps fanned from the reflex corner (w, w), which sees every
    other corner. Volume (2 arm w - w²) height."""
    w = width
    outline = np.array([[0, 0], [arm, 0], [arm, w], [w, w], [w, arm], [0, arm]], dtype=float)
    n = len(outline)
    vertices = np.vstack(
        [np.column_stack([outline, np.zeros(n)]), np.column_stack([outline, np.full(n, height)])]
    )
    reflex = 3
    fan = [(reflex, i, (i + 1) % n) for i in range(n) if reflex not in (i, (i + 1) % n)]
    faces = [(a, c, b) for a, b, c in fan]  # bottom, facing -z
    faces += [(a + n, b + n, c + n) for a, b, c in fan]  # top, facing +z
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]  # sides, facing out (counter-clockwise)
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=True)
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def _cylinder_file(folder, radius=0.05, height=0.2) -> str:
    path = folder / "cylinder.stl"
    trimesh.creation.cylinder(radius, height, sections=64).export(path)
    return str(path)


@pytest.mark.parametrize("name", list(SHIPPED_OBJECTS))
def test_every_shipped_object_runs_a_trial_to_an_outcome(name):
    record = run_trial(TrialConfig(object=name, max_ticks=40, validate=False), seed=0)
    assert record.object == name
    assert record.outcome in ("converged", "timeout", "blocked", "contact_lost", "joint_limit")
    assert record.reason != "" or record.outcome in ("converged", "timeout")
    assert record.initial_contacts, "the hand closed on the object"


def test_a_shipped_object_rests_on_the_table_with_its_body_frame_at_its_centre():
    spec = object_spec("mug")
    scene = build_scene(SceneConfig(object="mug"))
    model, data = scene.model, scene.data
    # The mug is 10 cm tall: its frame 5 cm above the table top (z = 0), its pieces' lowest
    # vertex on the table.
    assert spec.half_height == pytest.approx(0.05, abs=1e-6)
    lowest = min(
        (
            model.mesh_vert[model.mesh_vertadr[m] : model.mesh_vertadr[m] + model.mesh_vertnum[m]]
            @ data.geom_xmat[g].reshape(3, 3).T
            + data.geom_xpos[g]
        )[:, 2].min()
        for g in scene.object_geoms
        for m in [model.geom_dataid[g]]
    )
    assert lowest == pytest.approx(0.0, abs=1e-6)
    assert len(scene.object_geoms) > 1  # convex pieces; the visual mesh collides with nothing
    visual = np.flatnonzero(model.geom_bodyid == scene.object_body)
    assert set(visual) - set(scene.object_geoms)
    assert model.body_mass[scene.object_body] == pytest.approx(0.3)


def test_the_orientation_metric_of_a_mesh_cylinder_is_the_towel_rolls(tmp_path):
    """The same contacts on the towel roll and on a mesh cylinder of its size, both tilted by the
    same rotation: the same orientation, and the hand-computed one (contact line at 30° to the
    tilted axis)."""
    mesh = _cylinder_file(tmp_path)
    spec = object_spec(mesh)
    # Upright (its most stable pose: the caps), 0.2 m tall, radius 0.05 (a 64-gon's vertices;
    # MuJoCo keeps them in single precision).
    assert spec.half_height == pytest.approx(0.1, abs=1e-6)
    assert spec.radius == pytest.approx(0.05, abs=1e-6)
    assert abs(spec.major_axis[2]) == pytest.approx(1.0, abs=1e-6)
    tilt = np.radians(20.0)
    quat = np.array([np.cos(tilt / 2), np.sin(tilt / 2), 0.0, 0.0])  # about world x
    axis = np.array([0.0, -np.sin(tilt), np.cos(tilt)])
    # A contact line at 30° to the tilted axis, in the plane of the axis and world x.
    line = np.cos(np.pi / 6) * axis + np.sin(np.pi / 6) * np.array([1.0, 0.0, 0.0])
    centre = np.array([0.55, 0.0, 0.1])
    contacts = centre + np.array([-0.04, 0.04])[:, None] * line
    angles = []
    for name in ("towel_roll", mesh):
        scene = build_scene(SceneConfig(object=name))
        joint = scene.model.body_jntadr[scene.object_body]
        address = scene.model.jnt_qposadr[joint]
        scene.hold_object(False)
        scene.data.qpos[address + 3 : address + 7] = quat
        mujoco.mj_kinematics(scene.model, scene.data)
        np.testing.assert_allclose(abs(object_axis(scene) @ axis), 1.0, atol=1e-9)
        angles.append(hand_orientation(contacts, object_axis(scene)))
    assert angles[0] == pytest.approx(np.pi / 6, abs=1e-9)
    assert angles[1] == pytest.approx(angles[0], abs=1e-9)


def test_a_mesh_gets_the_density_of_water_unless_its_mass_is_given(tmp_path):
    mesh = _cylinder_file(tmp_path)
    volume = trimesh.load(mesh).volume  # the 64-gon prism: 0.2 * 32 r² sin(2π/64)
    assert volume == pytest.approx(0.2 * 32 * 0.05**2 * np.sin(2 * np.pi / 64))
    scene = build_scene(SceneConfig(object=mesh))
    assert scene.model.body_mass[scene.object_body] == pytest.approx(1000.0 * volume)
    config = TrialConfig(object=mesh, object_mass=0.3, object_friction=0.5)
    key = robot_config(config).object
    assert key == scene_object(config) and "mass=0.3" in key
    scene = build_scene(SceneConfig(object=key))
    assert scene.model.body_mass[scene.object_body] == pytest.approx(0.3)
    assert scene.model.geom_friction[scene.object_geoms, 0] == pytest.approx(0.5)


def test_the_decomposition_is_cached_by_content_and_used_on_the_second_run(tmp_path, monkeypatch):
    path = tmp_path / "l_prism.obj"
    _l_prism().export(path)
    calls = []
    real = __import__("coacd").run_coacd
    monkeypatch.setattr(
        "coacd.run_coacd", lambda *a, **k: calls.append(1) or real(*a, **k), raising=True
    )
    first = object_spec(str(path))
    assert calls == [1]
    pieces = sorted((user_objects.cache_dir() / "objects").glob("*/pieces.npz"))
    assert len(pieces) == 1
    # The pieces fill the L: 2 or more, their volume that of the L (2 a w - w²) h within 10 %.
    scene = build_scene(SceneConfig(object=str(path)))
    assert len(scene.object_geoms) >= 2
    volume = sum(
        trimesh.Trimesh(*piece).convex_hull.volume
        for piece in user_objects.convex_pieces(None, pieces[0].parent)
    )
    assert volume == pytest.approx((2 * 0.08 * 0.03 - 0.03**2) * 0.06, rel=0.1)
    # A second run (a new process: nothing remembered) reads the cache; so does a copy of the
    # file elsewhere (the content, not the path, is the key), with another mass.
    _file_object_spec.cache_clear()
    assert object_spec(str(path)) == first
    copy = tmp_path / "elsewhere" / "same.obj"
    copy.parent.mkdir()
    copy.write_bytes(path.read_bytes())
    object_spec(user_objects.object_key(str(copy), user_objects.ObjectOptions(mass=0.2)))
    assert calls == [1]


def _error_line(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as stop:
        trial_command.main(list(argv))
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def test_a_broken_empty_or_absurdly_scaled_mesh_is_one_error_line(tmp_path, capsys):
    broken = tmp_path / "broken.stl"
    broken.write_bytes(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n")
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    millimetres = tmp_path / "mm.ply"
    trimesh.creation.box([70.0, 50.0, 120.0]).export(millimetres)
    tiny = tmp_path / "tiny.obj"
    trimesh.creation.box([7e-4, 5e-4, 1.2e-3]).export(tiny)
    open_box = tmp_path / "open.obj"
    box = trimesh.creation.box([0.07, 0.05, 0.12])
    box.update_faces(np.arange(len(box.faces)) > 1)  # a side's two triangles gone
    box.export(open_box)
    assert "mesh" in _error_line(capsys, "--object", str(broken))
    assert "no triangles" in _error_line(capsys, "--object", str(empty))
    err = _error_line(capsys, "--object", str(millimetres))
    assert "120 m across" in err and "millimetres" in err
    assert "0.0012 m across" in _error_line(capsys, "--object", str(tiny))
    # fill_holes closes a missing quad; a box with a whole side and a top gone stays open.
    box.update_faces(np.arange(len(box.faces)) > 3)
    box.export(open_box)
    assert "not watertight" in _error_line(capsys, "--object", str(open_box))
    assert "no such object file" in _error_line(capsys, "--object", str(tmp_path / "none.obj"))
    # The same mesh in millimetres with its scale is an object: a 7 x 5 x 12 cm box, resting on
    # its largest face (5 cm tall) or, as given, upright (12 cm).
    key = scene_object(TrialConfig(object=str(millimetres), object_file_scale=0.001))
    assert object_spec(key).half_height == pytest.approx(0.025, abs=1e-6)
    config = TrialConfig(object=str(millimetres), object_file_scale=0.001, object_rest="as_given")
    assert object_spec(scene_object(config)).half_height == pytest.approx(0.06, abs=1e-6)


def test_oracle_curvature_is_refused_for_a_mesh_object(capsys):
    assert "no analytic shape operator" in _error_line(
        capsys, "--object", "egg", "--curvature", "oracle"
    )
    assert "estimated" in _error_line(capsys, "--object", "egg", "--law", "null_space")
    config = TrialConfig(object="egg", law="null_space", curvature="estimated")
    assert config.curvature == "estimated"
    with pytest.raises(ValueError, match="built in"):
        TrialConfig(object="towel_roll", object_mass=0.3)
    with pytest.raises(ValueError, match="object_scale and mass_scale"):
        TrialConfig(object="mug", object_scale=1.2)


def test_an_mjcf_body_is_an_object_with_its_frame_where_it_is(tmp_path):
    """A box 4 x 6 x 10 cm whose body frame is at its base (the geom 5 cm up), without a free
    joint: it rests on the table with the frame there, 5 cm below the resting centre."""
    xml = tmp_path / "block.xml"
    xml.write_text(
        '<mujoco><worldbody><body name="block"><geom type="box" size="0.02 0.03 0.05" '
        'pos="0 0 0.05" mass="0.2"/></body></worldbody></mujoco>'
    )
    spec = object_spec(str(xml))
    assert spec.name == "block"
    assert spec.half_height == pytest.approx(0.05)
    assert spec.radius == pytest.approx(np.hypot(0.02, 0.03))
    assert spec.body_offset == pytest.approx((0.0, 0.0, -0.05))
    scene = build_scene(SceneConfig(object=str(xml), object_yaw=0.4))
    assert scene.data.xpos[scene.object_body] == pytest.approx([0.55, 0.0, 0.0])
    assert scene.data.geom_xpos[scene.object_geoms[0]] == pytest.approx([0.55, 0.0, 0.05])
    with pytest.raises(ValueError, match="keeps its own mass"):
        TrialConfig(object=str(xml), object_mass=0.3)


def test_a_toml_object_table_and_set_object_keys(tmp_path, capsys):
    from graspsim.cli.config_flags import config_assignment, config_file

    mesh = _cylinder_file(tmp_path)
    toml = tmp_path / "run.toml"
    toml.write_text('[object]\npath = "cylinder.stl"\nmass = 0.4\nrest = "as_given"\n')
    values = config_file(str(toml))
    assert values == {"object": mesh, "object_mass": 0.4, "object_rest": "as_given"}
    assert config_assignment("object.friction=0.6") == ("object_friction", 0.6)
    config = dataclasses.replace(TrialConfig(**values), object_friction=0.6)
    assert "friction=0.6" in scene_object(config)
