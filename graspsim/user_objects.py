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

Three modules, every name importable from here: :mod:`graspsim.object_keys` (the key, the
options, the error, the cache's folder), :mod:`graspsim.mesh_objects` (a mesh: checked, at rest,
decomposed, written as MJCF) and :mod:`graspsim.mjcf_objects` (an MJCF body: checked, its resting
geometry).
"""

from graspsim.mesh_objects import (
    CACHE_VERSION,
    COACD_MAX_PIECES,
    COACD_SEED,
    COACD_THRESHOLD,
    COLLISION_GROUP,
    CONVEX_SHARE,
    MESH_BODY,
    VISUAL_GROUP,
    _digest,
    _obj_text,
    convex_pieces,
    load_mesh,
    mesh_object_xml,
    rest_transform,
    write_mesh_object,
)
from graspsim.mjcf_objects import (
    MAJOR_AXIS_NUMERIC,
    ObjectGeometry,
    _surface_points,
    load_object_mjcf,
    mjcf_geometry,
)
from graspsim.object_keys import (
    AXES,
    DEFAULT_DENSITY,
    DEFAULT_FRICTION,
    MAX_EXTENT,
    MESH_SUFFIXES,
    MIN_EXTENT,
    MJCF_SUFFIXES,
    OPTIONS_SEPARATOR,
    REST_POSES,
    ObjectError,
    ObjectOptions,
    _number,
    cache_dir,
    is_mesh_path,
    is_object_path,
    object_key,
    parse_key,
)

__all__ = [
    "AXES",
    "CACHE_VERSION",
    "COACD_MAX_PIECES",
    "COACD_SEED",
    "COACD_THRESHOLD",
    "COLLISION_GROUP",
    "CONVEX_SHARE",
    "DEFAULT_DENSITY",
    "DEFAULT_FRICTION",
    "MAJOR_AXIS_NUMERIC",
    "MAX_EXTENT",
    "MESH_BODY",
    "MESH_SUFFIXES",
    "MIN_EXTENT",
    "MJCF_SUFFIXES",
    "OPTIONS_SEPARATOR",
    "REST_POSES",
    "VISUAL_GROUP",
    "ObjectError",
    "ObjectGeometry",
    "ObjectOptions",
    "_digest",
    "_number",
    "_obj_text",
    "_surface_points",
    "cache_dir",
    "convex_pieces",
    "is_mesh_path",
    "is_object_path",
    "load_mesh",
    "load_object_mjcf",
    "mesh_object_xml",
    "mjcf_geometry",
    "object_key",
    "parse_key",
    "rest_transform",
    "write_mesh_object",
]
