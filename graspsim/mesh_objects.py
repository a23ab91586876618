"""An object of one's own from a triangle mesh (:mod:`graspsim.user_objects`): the mesh loaded
and checked (:func:`load_mesh`), put at rest (:func:`rest_transform`), decomposed into convex
pieces (:func:`convex_pieces`, cached), and written as an object's MJCF
(:func:`write_mesh_object`; :func:`mesh_object_xml` from the cache or made now)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from graspsim.files import write_atomically, write_with
from graspsim.mjcf_objects import MAJOR_AXIS_NUMERIC
from graspsim.object_keys import MAX_EXTENT, MIN_EXTENT, ObjectError, ObjectOptions, cache_dir

#: A mesh whose volume is at least this share of its convex hull's is taken as convex (its hull).
CONVEX_SHARE = 0.98
#: CoACD's parameters (its concavity threshold, the most pieces, its random seed).
COACD_THRESHOLD = 0.06
COACD_MAX_PIECES = 12
COACD_SEED = 0
#: Version of the cache's layout and of the generated MJCF (part of the cache's hash).
CACHE_VERSION = 1
#: Geom groups: collision pieces (not drawn by MuJoCo's default view options) and the visual mesh.
COLLISION_GROUP = 3
VISUAL_GROUP = 1
#: Body name of an object generated from a mesh.
MESH_BODY = "user_object"


def load_mesh(path: Path, scale: float = 1.0):
    """The mesh of ``path`` scaled to metres, checked: ObjectError for a missing, unreadable,
    empty or non-watertight mesh, or one whose largest extent is outside
    [MIN_EXTENT, MAX_EXTENT]."""
    import trimesh

    if not path.is_file():
        raise ObjectError(f"no such object file: {path}")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=True)
    except Exception as error:  # trimesh raises many kinds for a broken file
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ObjectError(f"cannot read the mesh {path}: {message}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ObjectError(f"the mesh {path} has no triangles")
    mesh = loaded
    mesh.apply_scale(scale)
    extent = float(mesh.extents.max())
    if not MIN_EXTENT <= extent <= MAX_EXTENT:
        hint = "millimetres? give scale = 0.001" if extent > MAX_EXTENT else "give its scale"
        raise ObjectError(
            f"the mesh {path} is {extent:.3g} m across once scaled by {scale:g}; an object must "
            f"be {MIN_EXTENT:g} to {MAX_EXTENT:g} m across ({hint})"
        )
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    if not mesh.is_watertight:
        raise ObjectError(
            f"the mesh {path} is not watertight (its volume and inertia are undefined): close its "
            "holes, or give an MJCF file"
        )
    if not mesh.is_winding_consistent:
        raise ObjectError(f"the mesh {path} has inconsistent face winding")
    if mesh.volume < 0:
        mesh.invert()
    if mesh.volume < (MIN_EXTENT / 2) ** 3:
        raise ObjectError(f"the mesh {path} encloses almost no volume ({mesh.volume:.3g} m³)")
    return mesh


def rest_transform(mesh, rest: str) -> np.ndarray:
    """4x4 transform putting ``mesh`` at rest on the plane z = 0: its most stable pose
    (``trimesh``'s quasi-static stable poses, the most probable) or its own orientation."""
    if rest == "stable":
        transforms, probabilities = mesh.compute_stable_poses()
        if len(transforms):
            return np.asarray(transforms[int(np.argmax(probabilities))], dtype=float)
    transform = np.eye(4)
    transform[2, 3] = -mesh.bounds[0, 2]
    return transform


def _digest(path: Path, scale: float) -> str:
    content = hashlib.sha256(path.read_bytes()).hexdigest()
    settings = json.dumps(
        [CACHE_VERSION, scale, CONVEX_SHARE, COACD_THRESHOLD, COACD_MAX_PIECES, COACD_SEED]
    )
    return hashlib.sha256(f"{content}:{settings}".encode()).hexdigest()[:24]


def convex_pieces(mesh, cache: Path | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces ``(vertices, faces)`` of ``mesh`` (in its frame): its hull when it is convex
    enough (:data:`CONVEX_SHARE`), else CoACD's decomposition; read from ``cache/pieces.npz``
    when there, written there otherwise."""
    stored = None if cache is None else cache / "pieces.npz"
    if stored is not None and stored.is_file():
        with np.load(stored) as saved:
            count = int(saved["count"])
            return [(saved[f"v{i}"], saved[f"f{i}"]) for i in range(count)]
    hull = mesh.convex_hull
    if mesh.volume >= CONVEX_SHARE * hull.volume:
        pieces = [(np.asarray(hull.vertices), np.asarray(hull.faces))]
    else:
        import coacd

        coacd.set_log_level("error")
        parts = coacd.run_coacd(
            coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
            threshold=COACD_THRESHOLD,
            max_convex_hull=COACD_MAX_PIECES,
            seed=COACD_SEED,
        )
        pieces = [(np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64)) for v, f in parts]
    if stored is not None:
        arrays = {"count": np.array(len(pieces))}
        for i, (v, f) in enumerate(pieces):
            arrays[f"v{i}"], arrays[f"f{i}"] = v, f
        stored.parent.mkdir(parents=True, exist_ok=True)
        # Atomic, under a unique temporary name: concurrent trials may fill the same cache.
        write_with(stored, lambda temporary: np.savez(temporary, **arrays))
    return pieces


def _obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    lines = [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class _Inertial:
    """A generated object's mass (kg), centre of mass and inertia (body frame), major axis."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    axis: np.ndarray


def write_mesh_object(
    mesh,
    pieces: list[tuple[np.ndarray, np.ndarray]],
    options: ObjectOptions,
    folder: Path,
    name: str = MESH_BODY,
    rgba: tuple[float, float, float, float] = (0.85, 0.55, 0.3, 1.0),
    comment: str = "",
    meshdir: str = "",
) -> Path:
    """Write the MJCF of ``mesh`` (with its convex ``pieces``, both in the file's frame, metres)
    into ``folder`` as ``<name>.xml`` with its meshes ``<name>_visual.obj`` and
    ``<name>_piece_<i>.obj`` (in its subfolder ``meshdir``, the compiler's, when given: the
    shipped objects keep theirs in ``assets/``); returns the MJCF's path.

    The body's frame is the resting object's centre (the middle of its bounding box at rest),
    its z up; the mesh rests by ``options.rest``; its mass is ``options.mass`` or density times
    volume, its centre of mass and inertia the whole mesh's; its major axis (the custom numeric
    :data:`MAJOR_AXIS_NUMERIC`) is ``options.axis``."""
    placed, transform = _at_rest(mesh, options.rest)
    inertial = _inertial(placed, transform, options)
    (folder / meshdir).mkdir(parents=True, exist_ok=True)
    files = {f"{name}_visual.obj": _obj_text(placed.vertices, placed.faces)}
    for i, (vertices, faces) in enumerate(pieces):
        moved = vertices @ transform[:3, :3].T + transform[:3, 3]
        files[f"{name}_piece_{i}.obj"] = _obj_text(moved, faces)
    for file_name, text in files.items():
        write_atomically(folder / meshdir / file_name, text)
    text = _mjcf_text(name, options, list(files), len(pieces), inertial, rgba, comment, meshdir)
    xml = folder / f"{name}.xml"
    write_atomically(xml, text)
    return xml


def _at_rest(mesh, rest_pose: str):
    """A copy of ``mesh`` at rest (``rest_pose``) with the middle of its bounding box at the
    origin, and the 4x4 transform from the file's frame to that body frame."""
    rest = rest_transform(mesh, rest_pose)
    placed = mesh.copy()
    placed.apply_transform(rest)
    low, high = placed.bounds
    centre = 0.5 * (low + high)
    to_body = np.eye(4)
    to_body[:3, 3] = -centre
    transform = to_body @ rest
    placed.apply_translation(-centre)
    return placed, transform


def _inertial(placed, transform: np.ndarray, options: ObjectOptions) -> _Inertial:
    """The mass properties of the mesh ``placed`` at rest and its major axis by ``options``."""
    volume = float(placed.volume)
    mass = options.mass if options.mass is not None else options.density * volume
    com = placed.center_mass
    inertia = placed.moment_inertia * (mass / (volume * 1.0)) / placed.density
    # trimesh's moment_inertia is for its density (1 by default): scaled to the mass.
    if options.axis == "inertia":
        moments, vectors = np.linalg.eigh(inertia)
        axis = vectors[:, int(np.argmin(moments))]
    else:
        axis = transform[:3, :3] @ np.eye(3)["xyz".index(options.axis)]
    axis = axis / np.linalg.norm(axis)
    if axis[np.argmax(np.abs(axis))] < 0:
        axis = -axis
    return _Inertial(mass, com, inertia, axis)


def _mjcf_text(
    name: str,
    options: ObjectOptions,
    files: list[str],
    piece_count: int,
    inertial: _Inertial,
    rgba: tuple[float, float, float, float],
    comment: str,
    meshdir: str,
) -> str:
    """The MJCF of a generated object: its meshes ``files``, ``piece_count`` collision pieces,
    the whole mesh for pictures, the ``inertial``, the major axis as a custom numeric."""
    mass, com, inertia, axis = inertial.mass, inertial.com, inertial.inertia, inertial.axis
    meshes = "\n".join(f'    <mesh name="{Path(f).stem}" file="{f}"/>' for f in files)
    pieces_xml = "\n".join(
        f'      <geom name="{name}_piece_{i}" mesh="{name}_piece_{i}" class="{name}_collision"/>'
        for i in range(piece_count)
    )
    full = " ".join(
        f"{v:.9g}"
        for v in (inertia[0, 0], inertia[1, 1], inertia[2, 2], *inertia[[0, 0, 1], [1, 2, 2]])
    )
    numbers = " ".join(f"{v:.9g}" for v in axis)
    return f"""<!--
  {comment or f"Generated by graspsim.user_objects from a mesh (options: {asdict(options)})."}
  Body {name}: frame at the centre of the resting object's bounding box, z up; collision pieces
  (group {COLLISION_GROUP}, not drawn) and the whole mesh for pictures (group {VISUAL_GROUP}).
-->
<mujoco model="{name}">
  <compiler angle="radian"{f' meshdir="{meshdir}"' if meshdir else ""} autolimits="true"/>
  <default>
    <default class="{name}_collision">
      <geom type="mesh" contype="1" conaffinity="1" condim="3" group="{COLLISION_GROUP}"
            friction="{options.friction:.9g} 0.005 0.0001" rgba="{" ".join(map(str, rgba))}"/>
    </default>
  </default>
  <custom>
    <numeric name="{MAJOR_AXIS_NUMERIC}" data="{numbers}"/>
  </custom>
  <asset>
{meshes}
  </asset>
  <worldbody>
    <body name="{name}">
      <freejoint name="{name}_free"/>
      <inertial pos="{com[0]:.9g} {com[1]:.9g} {com[2]:.9g}" mass="{mass:.9g}"
                fullinertia="{full}"/>
{pieces_xml}
      <geom name="{name}_visual" type="mesh" mesh="{name}_visual" contype="0" conaffinity="0"
            group="{VISUAL_GROUP}" rgba="{" ".join(map(str, rgba))}"/>
    </body>
  </worldbody>
</mujoco>
"""


def mesh_object_xml(path: Path, options: ObjectOptions) -> Path:
    """The MJCF of the mesh at ``path`` with ``options``, from the cache or made now (the
    decomposition cached by the file's content hash, see the module's docstring)."""
    if not path.is_file():
        raise ObjectError(f"no such object file: {path}")
    try:
        digest = _digest(path, float(options.scale))
    except OSError as error:
        raise ObjectError(f"cannot read the mesh {path}: {error.strerror or error}") from None
    folder = cache_dir() / "objects" / digest
    variant = hashlib.sha256(json.dumps(asdict(options), sort_keys=True).encode()).hexdigest()
    xml = folder / f"object_{variant[:12]}" / f"{MESH_BODY}.xml"
    if xml.is_file():
        return xml
    mesh = load_mesh(path, options.scale)
    try:
        pieces = convex_pieces(mesh, folder)
    except OSError as error:
        raise ObjectError(f"cannot write the object cache {folder}: {error.strerror}") from None
    return write_mesh_object(
        mesh,
        pieces,
        options,
        xml.parent,
        comment=f"Generated from {path.name} ({asdict(options)}).",
    )
