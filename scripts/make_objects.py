"""Generate the shipped shapes beyond the paper's objects: models/objects/<name>/<name>.xml and
its meshes in models/objects/<name>/assets/.

    python scripts/make_objects.py            # needs trimesh, coacd and manifold3d (booleans)

Each shape is built from trimesh primitives and booleans (no downloads), then made an object by
the same code as a user's mesh (graspsim.user_objects: rest on its most stable face, convex
pieces by CoACD where it is not convex, inertia from the whole mesh), with the mass and colour
given here. The shapes:

- mug: a cylindrical cup (8 cm across, 10 cm tall, 5 mm wall, 8 mm base) with a ring handle;
- rounded_box: a 7 x 5 x 12 cm box with its edges rounded to 1 cm (a convex hull of spheres);
- hex_bottle: a hexagonal prism (7 cm across the corners, corners rounded to 5 mm) 15 cm tall,
  a conical shoulder, a neck and a cap, 21 cm in all;
- egg: an egg-shaped solid of revolution 13 cm long and 9 cm across (rests on its side);
- cup: a paper cup as a solid frustum, 6 cm across at the bottom, 9 cm at the top, 11 cm tall
  (walls 7.8° off vertical), standing on its narrow end as a cup does;
- flower_pot: a cone frustum, 10 cm across at the bottom, 14 cm at the top, 12 cm tall (walls
  9.5° off vertical), standing on its narrow end.

The two frustums are convex (one collision piece each); their most stable pose would be the wide
end, so they rest as built (``rest="as_given"``), narrow end down.

The files are committed; run this again after changing a shape or graspsim.user_objects' output
(tests/test_shipped_shapes.py rebuilds the two frustums, which need no booleans, and compares
them with the committed files byte for byte).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from graspsim.user_objects import ObjectOptions, convex_pieces, write_mesh_object

#: The shipped objects' folder of the checkout (models/objects/, one folder per object).
OUT = Path(__file__).resolve().parent.parent / "models" / "objects"
#: Each object's mesh folder, its MJCF's meshdir (as MuJoCo Menagerie keeps assets).
MESHDIR = "assets"


def mug() -> trimesh.Trimesh:
    radius, height, wall, base = 0.04, 0.10, 0.005, 0.008
    outer = trimesh.creation.cylinder(radius, height, sections=64)
    inner = trimesh.creation.cylinder(radius - wall, height, sections=64)
    inner.apply_translation([0.0, 0.0, base])
    cup = outer.difference(inner)
    handle = trimesh.creation.torus(0.028, 0.006, major_sections=48, minor_sections=16)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([radius + 0.006, 0.0, 0.0])
    return cup.union(handle)


def rounded_box() -> trimesh.Trimesh:
    half, rim = np.array([0.035, 0.025, 0.06]), 0.01
    ball = trimesh.creation.icosphere(subdivisions=2, radius=rim)
    corners = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * (half - rim)
    points = np.concatenate([ball.vertices + corner for corner in corners])
    return trimesh.convex.convex_hull(points)


def hex_bottle() -> trimesh.Trimesh:
    corner, rim, height = 0.035, 0.005, 0.15
    angles = np.arange(6) * np.pi / 3
    post = trimesh.creation.cylinder(rim, height, sections=24)
    offsets = (corner - rim) * np.column_stack([np.cos(angles), np.sin(angles), np.zeros(6)])
    points = np.concatenate([post.vertices + offset for offset in offsets])
    body = trimesh.convex.convex_hull(points)
    body.apply_translation([0.0, 0.0, height / 2])
    shoulder = trimesh.creation.cone(corner * np.cos(np.pi / 6), 0.05, sections=48)
    shoulder.apply_translation([0.0, 0.0, height - 0.001])
    neck = trimesh.creation.cylinder(0.012, 0.04, sections=32)
    neck.apply_translation([0.0, 0.0, height + 0.035])
    cap = trimesh.creation.cylinder(0.015, 0.02, sections=32)
    cap.apply_translation([0.0, 0.0, height + 0.05])
    return trimesh.boolean.union([body, shoulder, neck, cap])


def egg() -> trimesh.Trimesh:
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    v = sphere.vertices
    # An egg: 9 cm across, the blunt half 5.5 cm long, the pointed half 7.5 cm.
    z = np.where(v[:, 2] > 0, 0.075, 0.055) * v[:, 2]
    taper = 1.0 - 0.12 * np.clip(v[:, 2], 0.0, 1.0)
    v = np.column_stack([0.045 * v[:, 0] * taper, 0.045 * v[:, 1] * taper, z])
    return trimesh.Trimesh(v, sphere.faces, process=True)


def frustum(bottom: float, top: float, height: float, sections: int = 64) -> trimesh.Trimesh:
    """A solid cone frustum (convex: the hull of its two rims), ``bottom`` and ``top`` its
    diameters, its narrow or wide end on z = 0 as given."""
    angles = np.arange(sections) * 2 * np.pi / sections
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    rims = [
        np.column_stack([0.5 * diameter * ring, np.full(sections, z)])
        for diameter, z in ((bottom, 0.0), (top, height))
    ]
    return trimesh.convex.convex_hull(np.concatenate(rims))


def cup() -> trimesh.Trimesh:
    return frustum(0.06, 0.09, 0.11)


def flower_pot() -> trimesh.Trimesh:
    return frustum(0.10, 0.14, 0.12)


#: name -> (builder, its make, colour): the mug, box and bottle stand upright as built (their
#: most stable pose is on a side), major axis z; the egg lies on its most stable side, its major
#: axis the principal axis of least inertia (its length); the cup and the flower pot stand on
#: their narrow ends as built (their most stable pose is the wide end), major axis z.
SHAPES = {
    "mug": (mug, ObjectOptions(mass=0.3, rest="as_given", axis="z"), (0.85, 0.85, 0.8, 1.0)),
    "rounded_box": (
        rounded_box,
        ObjectOptions(mass=0.25, rest="as_given", axis="z"),
        (0.85, 0.6, 0.25, 1.0),
    ),
    "hex_bottle": (
        hex_bottle,
        ObjectOptions(mass=0.35, rest="as_given", axis="z"),
        (0.35, 0.7, 0.45, 1.0),
    ),
    "egg": (egg, ObjectOptions(mass=0.25), (0.95, 0.88, 0.72, 1.0)),
    # A light paper cup with some water in it.
    "cup": (cup, ObjectOptions(mass=0.15, rest="as_given", axis="z"), (0.95, 0.95, 0.92, 1.0)),
    # A terracotta pot with some soil in it.
    "flower_pot": (
        flower_pot,
        ObjectOptions(mass=0.4, rest="as_given", axis="z"),
        (0.78, 0.42, 0.25, 1.0),
    ),
}


def write_shape(name: str, out: Path = OUT) -> Path:
    """Build the shape ``name`` of :data:`SHAPES` and write it into ``out/<name>/``; returns its
    MJCF's path."""
    build, options, rgba = SHAPES[name]
    mesh = build()
    assert mesh.is_watertight, name
    pieces = convex_pieces(mesh)
    xml = write_mesh_object(
        mesh,
        pieces,
        options,
        out / name,
        name=name,
        rgba=rgba,
        comment=f"{name}: generated by scripts/make_objects.py (trimesh primitives and "
        f"booleans), {options.mass} kg, rest {options.rest}, {len(pieces)} convex piece(s). "
        "Do not edit by hand.",
        meshdir=MESHDIR,
    )
    print(f"{xml.relative_to(out.parent.parent)}: {len(pieces)} piece(s), {mesh.extents} m")
    return xml


def main(out: Path = OUT) -> None:
    for name in SHAPES:
        write_shape(name, out)


if __name__ == "__main__":
    main()
