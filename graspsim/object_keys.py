"""The key that names a file object and its options (:mod:`graspsim.user_objects`): a mesh's or
an MJCF file's path, and the options that differ from their defaults after a ``?``
(``mug.obj?mass=0.3&friction=0.6``, :func:`object_key`, :func:`parse_key`); the options
(:class:`ObjectOptions`), the one error of a bad file (:class:`ObjectError`) and the cache's
folder (:func:`cache_dir`)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from urllib.parse import parse_qsl, urlencode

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
