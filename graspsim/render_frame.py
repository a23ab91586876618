"""One offscreen picture of a scene (:func:`render`), for :mod:`graspsim.render`: the named
views of a free camera aimed at the grasp, and the sensed contact normals drawn as arrows.

**What is drawn.** The scene as simulated after a control tick (robot and object where MuJoCo
has them: a picture of the world, not something the robot uses), and on top only what the
fingertip cells sensed: an arrow per finger in contact, from the sensed contact point along the
sensed outward normal of the object (:data:`ARROW_RGBA`, magenta). Nothing of MuJoCo's contact
list (ground truth) is drawn.

**Camera.** A free camera (``mujoco.MjvCamera``; the models define no close-up camera) aimed
between the object and the fingertips, from one of the named :data:`VIEWS`. The default,
``across``, looks square to the line between the virtual fingers, from the side away from the
robot: the fingertips are left and right of the object and the tilt of the contact line
against the object's vertical axis (the paper's orientation) shows undistorted. The
observers fix its azimuth at control's start, so a trial's frames share one view. ``front``,
``side`` and ``top`` are fixed world views.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.contact_sensing import SensedContacts
from graspsim.render_backend import HEIGHT, WIDTH, RenderError, renderer_for
from graspsim.robot_index import FINGERS

#: Sensed-normal arrows: length (m), shaft radius (m), colour (RGBA).
ARROW_LENGTH = 0.06
ARROW_WIDTH = 0.004
ARROW_RGBA = (0.95, 0.1, 0.85, 1.0)


@dataclass(frozen=True)
class View:
    """A free camera aimed at the grasp: ``azimuth`` and ``elevation`` in degrees (MuJoCo's
    free-camera convention: the direction the camera looks in), ``distance`` in metres.
    ``azimuth`` None means across the grasp (see :func:`across_azimuth`)."""

    azimuth: float | None
    elevation: float
    distance: float


#: Named views. The robot stands at the world origin, the object on the table along +x.
VIEWS: dict[str, View] = {
    "across": View(azimuth=None, elevation=-20.0, distance=0.45),
    "front": View(azimuth=180.0, elevation=-20.0, distance=0.6),
    "side": View(azimuth=90.0, elevation=-15.0, distance=0.6),
    "top": View(azimuth=180.0, elevation=-80.0, distance=0.6),
}
#: The view of the pictures of a trial.
DEFAULT_VIEW = "across"
#: The camera stays at least this many object heights away (the bottles are taller).
HEIGHTS_AWAY = 2.2


@dataclass(frozen=True)
class Arrows:
    """Arrows to draw: ``starts`` and ``ends`` ``(k, 3)`` in world coordinates (m)."""

    starts: np.ndarray
    ends: np.ndarray
    rgba: tuple[float, float, float, float] = ARROW_RGBA
    width: float = ARROW_WIDTH

    @classmethod
    def normals(
        cls,
        positions: np.ndarray,
        normals: np.ndarray,
        active: np.ndarray,
        length: float = ARROW_LENGTH,
    ) -> Arrows:
        """One arrow per active contact: from its point along its unit normal, ``length`` long."""
        keep = np.asarray(active, dtype=bool)
        starts = np.asarray(positions, dtype=float)[keep]
        return cls(starts, starts + length * np.asarray(normals, dtype=float)[keep])

    @classmethod
    def from_sensed(cls, sensed: SensedContacts, length: float = ARROW_LENGTH) -> Arrows:
        """The sensed outward normals of the fingers in contact."""
        return cls.normals(sensed.positions, sensed.normals, sensed.active, length)

    def __len__(self) -> int:
        return len(self.starts)


def object_body(model: mujoco.MjModel) -> int:
    """The body the camera aims at: the free-floating body (the object), else the world."""
    free = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    return int(model.jnt_bodyid[free[0]]) if len(free) else 0


def object_box(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, float]:
    """The centre of the object's world bounding box (from its geoms' boxes) and its height."""
    geoms = np.flatnonzero(model.geom_bodyid == object_body(model))
    if len(geoms) == 0:
        return data.xipos[object_body(model)].copy(), 0.0
    rotations = data.geom_xmat[geoms].reshape(-1, 3, 3)
    centres = data.geom_xpos[geoms] + np.einsum("gij,gj->gi", rotations, model.geom_aabb[geoms, :3])
    halves = np.einsum("gij,gj->gi", np.abs(rotations), model.geom_aabb[geoms, 3:])
    low, high = (centres - halves).min(axis=0), (centres + halves).max(axis=0)
    return 0.5 * (low + high), float(high[2] - low[2])


def _tip_positions(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """``(3, 3)`` world positions of the fingertip pad centres (the robot's own kinematics)."""
    return np.array([data.site_xpos[model.site(f"{f}_tip_site").id] for f in FINGERS])


def across_azimuth(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """The azimuth (degrees) that looks across the grasp: square to the horizontal line from
    the F1-F2 midpoint to F3 (the virtual fingers of a two-contact grasp), from the side away
    from the robot, so that the fingertips are left and right of the object and the tilt of
    the contact line against the object's vertical axis (the paper's orientation) is seen
    undistorted. :data:`VIEWS` ``front`` when that line is (nearly) vertical."""
    tips = _tip_positions(model, data)
    line = tips[2] - 0.5 * (tips[0] + tips[1])
    if np.hypot(line[0], line[1]) < 1e-3:
        return float(VIEWS["front"].azimuth)
    look = np.array([-line[1], line[0]])
    if look[0] > 0 or (look[0] == 0 and look[1] > 0):
        look = -look  # the camera on the far side of the object (+x), looking back
    return float(np.degrees(np.arctan2(look[1], look[0])))


def free_camera(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    view: str = DEFAULT_VIEW,
    azimuth: float | None = None,
) -> mujoco.MjvCamera:
    """A free camera of the named :data:`VIEWS` aimed midway between the centre of the
    object's bounding box and the fingertips in ``data``, at the view's distance or more for a
    tall object (:data:`HEIGHTS_AWAY` times its height); ``azimuth`` (degrees) overrides the
    view's (the observers keep the one of control's start for a whole trial)."""
    spec = _view(view)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    centre, height = object_box(model, data)
    camera.lookat[:] = 0.5 * (centre + _tip_positions(model, data).mean(axis=0))
    if azimuth is None:
        azimuth = across_azimuth(model, data) if spec.azimuth is None else spec.azimuth
    camera.azimuth, camera.elevation = azimuth, spec.elevation
    camera.distance = max(spec.distance, HEIGHTS_AWAY * height)
    return camera


def _view(name: str) -> View:
    if name not in VIEWS:
        raise RenderError(f"unknown view {name!r} (known: {', '.join(VIEWS)})")
    return VIEWS[name]


def add_arrows(scene: mujoco.MjvScene, arrows: Arrows) -> int:
    """Append ``arrows`` to ``scene`` as user geoms (``mjGEOM_ARROW``); returns how many fit.

    MuJoCo draws an arrow geom over half the length of its connector (the renderer scales the
    shaft and head by a sixth of ``size[2]``), so the connector runs twice as far: the arrow
    drawn ends at ``end``."""
    rgba = np.asarray(arrows.rgba, dtype=np.float32)
    added = 0
    for start, end in zip(arrows.starts, arrows.ends, strict=True):
        if scene.ngeom >= scene.maxgeom:
            break
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
        )
        start = np.asarray(start, dtype=float)
        reach = start + 2.0 * (np.asarray(end, dtype=float) - start)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, arrows.width, start, reach)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1
        added += 1
    return added


def render(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    normals: Arrows | None = None,
    view: str = DEFAULT_VIEW,
    width: int = WIDTH,
    height: int = HEIGHT,
    azimuth: float | None = None,
    shadows: bool = True,
) -> np.ndarray:
    """The scene in ``data`` (its kinematics as computed, e.g. by ``mj_forward``) seen from the
    named ``view`` (``azimuth`` overriding its azimuth), with ``normals`` drawn as arrows: an
    ``(height, width, 3)`` uint8 RGB array. ``data`` is only read. Without ``shadows`` a frame
    costs less than half (software GL)."""
    camera = free_camera(model, data, view, azimuth)
    renderer = renderer_for(model, width, height)
    renderer.update_scene(data, camera=camera)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
    if normals is not None:
        add_arrows(renderer.scene, normals)
    return renderer.render()
