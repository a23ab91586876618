"""A mesh object's mass properties as graspsim/user_objects.py writes them into its MJCF: the
inertia is the mesh's for its mass (a solid box's closed form), whether the mass is given or
comes from the density, and whatever the box's orientation in the file."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import trimesh

from graspsim.user_objects import ObjectOptions, write_mesh_object

#: Edges of the box (m): three different lengths, so that its three moments differ.
EDGES = (0.12, 0.07, 0.04)


def _box_moments(mass: float, edges: tuple[float, float, float]) -> list[float]:
    """A solid box's principal moments about its centre, m (b² + c²) / 12 and its cyclic
    permutations, in ascending order."""
    a, b, c = edges
    return sorted(mass * (y * y + z * z) / 12.0 for y, z in ((b, c), (c, a), (a, b)))


def _compiled_object(tmp_path, mesh: trimesh.Trimesh, options: ObjectOptions):
    xml = write_mesh_object(mesh, [(mesh.vertices, mesh.faces)], options, tmp_path / "object")
    model = mujoco.MjModel.from_xml_path(str(xml))
    return model, model.body("user_object").id


def _turned_box() -> trimesh.Trimesh:
    """The box turned 30° about z (off-diagonal products of inertia in the file's frame)."""
    box = trimesh.creation.box(extents=EDGES)
    box.apply_transform(trimesh.transformations.rotation_matrix(math.radians(30), [0, 0, 1]))
    return box


@pytest.mark.parametrize(
    ("options", "mass"),
    [
        (ObjectOptions(mass=0.35, rest="as_given"), 0.35),
        # density × volume: 700 kg/m³ × 0.12 × 0.07 × 0.04 m³ = 0.2352 kg
        (ObjectOptions(density=700.0, rest="as_given"), 700.0 * 0.12 * 0.07 * 0.04),
    ],
    ids=["mass_given", "mass_from_density"],
)
def test_a_mesh_box_gets_the_closed_form_inertia_of_its_mass(tmp_path, options, mass):
    model, body = _compiled_object(tmp_path, _turned_box(), options)
    assert model.body_mass[body] == pytest.approx(mass, rel=1e-9)
    np.testing.assert_allclose(
        sorted(model.body_inertia[body]), _box_moments(mass, EDGES), rtol=1e-6
    )


def test_the_written_inertia_is_trimeshs_moment_of_inertia_scaled_to_the_mass(tmp_path):
    """The MJCF's full inertia tensor (in the file's frame, the box's centre at the body's
    origin) is trimesh's, computed for density 1, times mass / volume."""
    box = _turned_box()
    mass = 0.35
    model, body = _compiled_object(tmp_path, box, ObjectOptions(mass=mass, rest="as_given"))
    reference = box.moment_inertia * mass / box.volume  # trimesh: density 1 kg/m³ by default
    # The compiled model keeps the principal moments and the principal frame's rotation.
    frame = np.zeros(9)
    mujoco.mju_quat2Mat(frame, model.body_iquat[body])
    frame = frame.reshape(3, 3)
    tensor = frame @ np.diag(model.body_inertia[body]) @ frame.T
    np.testing.assert_allclose(tensor, reference, rtol=1e-6, atol=1e-12)
    assert abs(reference[0, 1]) > 1e-5  # the turn makes the tensor non-diagonal
