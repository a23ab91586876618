"""Objects of one's own: a triangle mesh (``.obj``, ``.stl``, ``.ply``) or an MJCF file with one
body becomes a graspable object.

A mesh is loaded and checked with ``trimesh`` (not empty, watertight after filling small holes,
between :data:`MIN_EXTENT` and :data:`MAX_EXTENT` across once scaled to metres), put at rest on
the table (its most stable pose, ``trimesh``'s quasi-static stable poses, or as given), and
decomposed into convex pieces with ``coacd`` when it is not convex (its volume below
:data:`CONVEX_SHARE` of its hull's). The pieces collide (geom group :data:`COLLISION_GROUP`, not
drawn); the whole mesh is kept for pictures and traces (group :data:`VISUAL_GROUP`, no
collisions). Mass (``density`` times the mesh's volume unless given), centre of mass and inertia
come from the whole mesh.

The decomposition is cached in :func:`cache_dir` (``$GRASPSIM_CACHE``, else
``$XDG_CACHE_HOME/graspsim``, else ``~/.cache/graspsim``) under ``objects/<hash>/``, the hash of
the file's content, its scale and the decomposition's parameters, so a second run of the same file
skips ``coacd``; the generated MJCF (pieces, visual mesh, inertial, the options' friction) is
written beside it.

An object is named by a key: the file's path, and the options that differ from their defaults
after a ``?`` (``mug.obj?mass=0.3&friction=0.6``), built by :func:`object_key` from a trial
configuration's ``object_*`` fields. :func:`graspsim.model_files.object_spec` of such a key gives
its :class:`graspsim.model_files.ObjectSpec`: the MJCF, its resting centre's height and bounding
radius, the body frame's offset from that centre, and its major axis (the body's principal axis
of least inertia, or the axis the options give). Everything the trial knows about the object is
taken from that model (placement rays, the open hand's clearance and the collision avoidance's
distances on the collision pieces); only the simulation knows its mass and friction.

Bad input raises :class:`ObjectError` (a ``ValueError``) with one line saying what is wrong.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from urllib.parse import parse_qsl, urlencode

import mujoco
import numpy as np

from graspsim.files import write_atomically, write_with

#: File suffixes of a triangle mesh and of an MJCF file.
MESH_SUFFIXES = (".obj", ".stl", ".ply")
MJCF_SUFFIXES = (".xml",)
#: Separates a key's path from its options.
OPTIONS_SEPARATOR = "?"
#: Defaults: water's density (kg/m³) and a μ of 0.8 (the towel roll's) against the table.
DEFAULT_DENSITY = 1000.0
DEFAULT_FRICTION = 0.8
#: How the object rests on the table: its most stable pose, or the file's orientation (z up).
REST_POSES = ("stable", "as_given")
#: The major axis: the principal axis of least inertia, or an axis of the file's frame.
AXES = ("inertia", "x", "y", "z")
#: The largest extent of a mesh, in metres after its scale, must lie in this range (the hand
#: grasps chords of 3 to 11 cm; a mesh 100 times too large or small is refused).
MIN_EXTENT = 0.01
MAX_EXTENT = 1.0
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
#: Name of the custom numeric in an object's MJCF that gives its major axis in the body frame.
MAJOR_AXIS_NUMERIC = "graspsim_major_axis"
#: Body name of an object generated from a mesh.
MESH_BODY = "user_object"


class ObjectError(ValueError):
    """A mesh or MJCF file that cannot be an object; the message is one line."""


@dataclass(frozen=True)
class ObjectOptions:
    """How to make an object of a file (the trial configuration's ``object_*`` fields).

    Attributes:
        mass: kg; None: ``density`` times the mesh's volume (an MJCF file keeps its own).
        density: kg/m³, for the mass when it is not given.
        friction: sliding μ of the object's geoms (the pads' own μ governs pad contacts).
        scale: factor from the file's units to metres (0.001 for a mesh in millimetres).
        rest: "stable" (the most stable pose) or "as_given" (the file's z up).
        axis: "inertia" (principal axis of least inertia) or "x", "y", "z" of the file's frame.
    """

    mass: float | None = None
    density: float = DEFAULT_DENSITY
    friction: float = DEFAULT_FRICTION
    scale: float = 1.0
    rest: str = "stable"
    axis: str = "inertia"

    def __post_init__(self) -> None:
        for name in ("density", "friction", "scale") + (("mass",) if self.mass is not None else ()):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ObjectError(f"object {name} must be a finite number > 0, got {value!r}")
        if self.rest not in REST_POSES:
            raise ObjectError(
                f"object rest must be one of {', '.join(REST_POSES)}, got {self.rest!r}"
            )
        if self.axis not in AXES:
            raise ObjectError(f"object axis must be one of {', '.join(AXES)}, got {self.axis!r}")

    def non_default(self) -> dict:
        """The options that differ from the defaults."""
        default = ObjectOptions()
        return {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if getattr(self, f.name) != getattr(default, f.name)
        }


def is_object_path(name: str) -> bool:
    """Whether ``name`` names a file object (a mesh or MJCF path, or a key of one)."""
    path = name.partition(OPTIONS_SEPARATOR)[0]
    return Path(path).suffix.lower() in (*MESH_SUFFIXES, *MJCF_SUFFIXES)


def is_mesh_path(name: str) -> bool:
    """Whether ``name`` names a triangle mesh (by its suffix)."""
    return Path(name.partition(OPTIONS_SEPARATOR)[0]).suffix.lower() in MESH_SUFFIXES


def object_key(path: str, options: ObjectOptions | None = None) -> str:
    """The key of the object made of ``path`` with ``options`` (the path alone at defaults)."""
    changed = (options or ObjectOptions()).non_default()
    if not changed:
        return path
    return path + OPTIONS_SEPARATOR + urlencode({k: repr(v) for k, v in changed.items()})


def parse_key(key: str) -> tuple[Path, ObjectOptions]:
    """The path and options of an object key (see :func:`object_key`); ObjectError if bad."""
    path, _, query = key.partition(OPTIONS_SEPARATOR)
    values: dict = {}
    known = {f.name for f in fields(ObjectOptions)}
    for name, text in parse_qsl(query, keep_blank_values=True):
        if name not in known:
            raise ObjectError(f"unknown object option {name!r} in {key!r}")
        values[name] = text.strip("'\"") if name in ("rest", "axis") else _number(name, text)
    return Path(path), ObjectOptions(**values)


def _number(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ObjectError(f"object {name} must be a number, got {text!r}") from None


def cache_dir() -> Path:
    """Where decompositions and generated MJCF files are cached: ``$GRASPSIM_CACHE``, else
    ``$XDG_CACHE_HOME/graspsim``, else ``~/.cache/graspsim``."""
    if os.environ.get("GRASPSIM_CACHE"):
        return Path(os.environ["GRASPSIM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "graspsim"


# -- meshes ---------------------------------------------------------------------------------------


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
    rest = rest_transform(mesh, options.rest)
    placed = mesh.copy()
    placed.apply_transform(rest)
    low, high = placed.bounds
    centre = 0.5 * (low + high)
    to_body = np.eye(4)
    to_body[:3, 3] = -centre
    transform = to_body @ rest
    placed.apply_translation(-centre)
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
    (folder / meshdir).mkdir(parents=True, exist_ok=True)
    files = {f"{name}_visual.obj": _obj_text(placed.vertices, placed.faces)}
    for i, (vertices, faces) in enumerate(pieces):
        moved = vertices @ transform[:3, :3].T + transform[:3, 3]
        files[f"{name}_piece_{i}.obj"] = _obj_text(moved, faces)
    for file_name, text in files.items():
        write_atomically(folder / meshdir / file_name, text)
    meshes = "\n".join(f'    <mesh name="{Path(f).stem}" file="{f}"/>' for f in files)
    pieces_xml = "\n".join(
        f'      <geom name="{name}_piece_{i}" mesh="{name}_piece_{i}" class="{name}_collision"/>'
        for i in range(len(pieces))
    )
    full = " ".join(
        f"{v:.9g}"
        for v in (inertia[0, 0], inertia[1, 1], inertia[2, 2], *inertia[[0, 0, 1], [1, 2, 2]])
    )
    numbers = " ".join(f"{v:.9g}" for v in axis)
    text = f"""<!--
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
    xml = folder / f"{name}.xml"
    write_atomically(xml, text)
    return xml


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


# -- MJCF objects ---------------------------------------------------------------------------------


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
