"""Where the MJCF files live and which objects exist.

The MJCF files' source is the repository's top-level ``models/`` folder; it is the package
``graspsim.models`` (``pyproject.toml`` maps the package to the folder), so a wheel carries the
files as package data in ``graspsim/models/`` and an editable install maps the package to the
checkout's folder. :data:`MODELS_DIR` is found through the installed package
(``importlib.resources``) either way; only a checkout imported without an install (or with an
editable install made before the mapping) falls back to its own ``models/``. Nothing writes
there at run time. The robot file ``models/wam_bhand/wam_bhand.xml`` is the single source of the
robot's kinematics: MuJoCo simulates it and Pinocchio builds the controller's kinematic model from
the same file. The layout is MuJoCo Menagerie's (docs/design.md, "The model files"): the robot and
the viewer's ``scene.xml`` in ``wam_bhand/``, the world in ``world.xml``, the table in ``table/``,
every object in ``objects/<name>/`` with its meshes in ``assets/``.

:func:`checkout_root` tells whether the package runs from a source checkout (and where it is),
for tools that write into the checkout (the regression references in ``tests/reference/``).

Object variants (the robustness sweep): ``variant_name("towel_roll", radius_scale=1.3)`` is the
key ``"towel_roll@radius=1.3,mass=1.0"``; :func:`object_spec` of such a key is the base object's
spec with its cross-section scaled (``radius`` and ``radius_scale``) and its ``mass_scale``, and
:func:`graspsim.scene.build_scene` builds that object (x and y of every geom stretched by the
radius scale, the height kept; every geom's mass times the mass scale). Since a variant is its own
key, everything that looks the object up by its scene's or trial's object name (the scene cache,
pre-grasp planning, the hand's model, validation) sees the same, changed object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from importlib import resources
from pathlib import Path

#: The package whose folder holds the MJCF files (the repository's ``models/``).
MODELS_PACKAGE = "graspsim.models"


def checkout_root() -> Path | None:
    """The root of the source checkout this package is imported from (the folder holding
    ``pyproject.toml``, ``models/`` and ``graspsim/``), or None when it runs from an installed
    copy (a wheel's install in ``site-packages``). An editable install runs from its checkout."""
    root = Path(__file__).resolve().parent.parent
    if (root / "pyproject.toml").is_file() and (root / "models" / "world.xml").is_file():
        return root
    return None


def _models_dir() -> Path:
    try:
        folder = resources.files(MODELS_PACKAGE)
    except ModuleNotFoundError as error:
        if error.name != MODELS_PACKAGE:
            raise
        # A checkout on sys.path that is not installed, or installed editable before
        # graspsim.models existed: its own models/ is the source.
        root = checkout_root()
        if root is None:
            raise ModuleNotFoundError(
                f"{MODELS_PACKAGE} (the MJCF files) is missing from this install of graspsim",
                name=MODELS_PACKAGE,
            ) from None
        return root / "models"
    if not isinstance(folder, Path):
        # MuJoCo and Pinocchio open the files by path.
        raise RuntimeError(f"{MODELS_PACKAGE} is not a folder on disk ({folder!r})")
    return folder


#: The folder of the MJCF files (see the module's docstring).
MODELS_DIR = _models_dir()
#: The world every scene is composed in: physics options, floor, light, camera.
WORLD_XML = MODELS_DIR / "world.xml"
#: The robot alone (MuJoCo and Pinocchio), with its ``home`` keyframe.
ROBOT_XML = MODELS_DIR / "wam_bhand" / "wam_bhand.xml"
#: The default scene as one file, for MuJoCo's viewer (the world, the robot, the table and the
#: towel roll where ``build_scene(SceneConfig())`` puts them; the compiled models are equal).
SCENE_XML = MODELS_DIR / "wam_bhand" / "scene.xml"
TABLE_XML = MODELS_DIR / "table" / "table.xml"
#: The objects' folder: one folder per object, ``<name>/<name>.xml`` and its ``assets/``.
OBJECTS_DIR = MODELS_DIR / "objects"


def object_xml(name: str) -> Path:
    """The MJCF of the built-in object ``name``: ``models/objects/<name>/<name>.xml``."""
    return OBJECTS_DIR / name / f"{name}.xml"


@dataclass(frozen=True)
class ObjectSpec:
    """An object of the paper's experiments.

    Attributes:
        name: body name in its MJCF and key in :data:`OBJECTS`.
        xml: path of the object's MJCF (one free body, frame at mid-height, z = major axis).
        half_height: distance from the body frame to the object's base (m).
        radius: radius of the circle that bounds the cross-section (m), for pre-grasp placement.
        radius_scale: how much a variant's cross-section (x, y) is stretched against the file's.
        mass_scale: how much a variant's mass (and inertia) is scaled against the file's.
        major_axis: the major axis in the body frame (the orientation metric's; z for the
            paper's objects).
        body_offset: the body frame's position relative to the resting centre (the point
            ``half_height`` above the table that the placement aims about; 0 for the paper's).
        analytic: whether graspsim/oracle_curvature.py knows the shape's curvature (the paper's
            objects only: a mesh has no analytic shape operator).
    """

    name: str
    xml: Path
    half_height: float
    radius: float
    radius_scale: float = 1.0
    mass_scale: float = 1.0
    major_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    body_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    analytic: bool = True


OBJECTS: dict[str, ObjectSpec] = {
    "towel_roll": ObjectSpec("towel_roll", object_xml("towel_roll"), 0.10, 0.05),
    "squirt_bottle": ObjectSpec("squirt_bottle", object_xml("squirt_bottle"), 0.11, 0.035),
    "detergent_bottle": ObjectSpec(
        "detergent_bottle", object_xml("detergent_bottle"), 0.125, 0.085
    ),
}


#: The shipped shapes beyond the paper's (models/objects/<name>/, made by
#: scripts/make_objects.py from trimesh primitives and booleans): name -> MJCF. Their geometry is
#: read from the files.
SHIPPED_OBJECTS: dict[str, Path] = {
    name: object_xml(name)
    for name in ("mug", "rounded_box", "hex_bottle", "egg", "cup", "flower_pot")
}

#: Separates a variant's base object from its scales in a variant key.
VARIANT_SEPARATOR = "@"


def known_objects() -> list[str]:
    """The names of the built-in objects: the paper's and the shipped shapes."""
    return [*OBJECTS, *SHIPPED_OBJECTS]


def object_spec(name: str) -> ObjectSpec:
    """The :class:`ObjectSpec` called ``name``: a built-in object, a :func:`variant_name` key of
    one of the paper's, a shipped shape (:data:`SHIPPED_OBJECTS`) or the path (key) of a mesh or
    MJCF file (graspsim/user_objects.py); a ``ValueError`` listing the known ones if not, one
    saying what is wrong with a file."""
    from graspsim import user_objects

    if name in SHIPPED_OBJECTS or user_objects.is_object_path(name):
        return _file_object_spec(name)
    base, separator, scales = name.partition(VARIANT_SEPARATOR)
    try:
        spec = OBJECTS[base]
    except KeyError:
        if base in SHIPPED_OBJECTS:
            raise ValueError(
                f"object variants are of the paper's objects ({', '.join(OBJECTS)}), not {base!r}"
            ) from None
        known = ", ".join(known_objects())
        raise ValueError(
            f"unknown object {name!r} (known: {known}, or a mesh .obj/.stl/.ply or MJCF .xml file)"
        ) from None
    if not separator:
        return spec
    radius_scale, mass_scale = _parse_scales(name, scales)
    return replace(
        spec, radius=spec.radius * radius_scale, radius_scale=radius_scale, mass_scale=mass_scale
    )


@lru_cache(maxsize=64)
def _file_object_spec(name: str) -> ObjectSpec:
    """The spec of a shipped shape or of a file object's key (see graspsim/user_objects.py)."""
    from graspsim import user_objects

    if name in SHIPPED_OBJECTS:
        xml = SHIPPED_OBJECTS[name]
    else:
        path, options = user_objects.parse_key(name)
        if user_objects.is_mesh_path(name):
            xml = user_objects.mesh_object_xml(path, options)
        elif options.non_default():
            raise user_objects.ObjectError(
                f"the MJCF object {path} keeps its own mass, friction and scale (the object "
                f"options {', '.join(options.non_default())} are for meshes)"
            )
        else:
            xml = path
    _, body = user_objects.load_object_mjcf(xml)
    geometry = user_objects.mjcf_geometry(xml)
    return ObjectSpec(
        body,
        xml,
        geometry.half_height,
        geometry.radius,
        major_axis=geometry.major_axis,
        body_offset=geometry.body_offset,
        analytic=False,
    )


def variant_name(base: str, radius_scale: float = 1.0, mass_scale: float = 1.0) -> str:
    """The key of ``base`` with its cross-section scaled by ``radius_scale`` and its mass by
    ``mass_scale``; ``base`` itself when both are 1. ValueError for an unknown base or a scale
    that is not a finite number > 0."""
    object_spec(base)
    if is_variant(base):
        raise ValueError(f"{base!r} is already a variant")
    if (radius_scale, mass_scale) == (1.0, 1.0):
        return base
    name = f"{base}{VARIANT_SEPARATOR}radius={float(radius_scale)!r},mass={float(mass_scale)!r}"
    object_spec(name)  # checks the scales
    return name


def is_variant(name: str) -> bool:
    """Whether ``name`` is a variant key (see :func:`variant_name`)."""
    return VARIANT_SEPARATOR in name


def _parse_scales(name: str, scales: str) -> tuple[float, float]:
    values = {}
    for item in scales.split(","):
        key, _, text = item.partition("=")
        try:
            values[key] = float(text)
        except ValueError:
            values[key] = math.nan
    if set(values) != {"radius", "mass"} or not all(
        math.isfinite(v) and v > 0 for v in values.values()
    ):
        raise ValueError(
            f"bad object variant {name!r}: expected <object>@radius=<r>,mass=<m> with finite "
            "scales > 0"
        )
    return values["radius"], values["mass"]
