"""Pictures of a scene without a display: offscreen rendering with ``mujoco.Renderer``, the sensed
contact normals drawn as arrows, and trial observers that keep the frames of a trial.

    frame = render(model, data, normals=Arrows.from_sensed(sensed))   # (480, 640, 3) uint8

    snapshots = SnapshotObserver()
    record = run_trial(config, seed, [snapshots])
    start, final = snapshots.start_frame(), snapshots.final_frame()

**Backend.** MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is imported. If the
variable is not set, the first render here sets it to ``egl`` (headless, no display) and uses
MuJoCo's EGL context, falling back to OSMesa (software) if EGL cannot make a context; if neither
works, :class:`RenderError` says so in one line. A ``MUJOCO_GL`` set by the user is respected
as it is (``glfw`` needs a display).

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

**Cost** (Mesa llvmpipe through EGL on the 2-core machine, CPU time, which holds under load):
the first renderer of a process about 0.3 s CPU (0.6-0.9 s wall: context, model upload), then
about 80 ms per 640×480 frame with shadows (35 ms without) and 70 ms per 480×360 frame.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.contact_sensing import SensedContacts
from graspsim.robot_index import FINGERS
from graspsim.trial.record import Tick, TrialObserver

#: Default frame size (pixels); the models' offscreen buffer is MuJoCo's default 640 × 480.
WIDTH, HEIGHT = 640, 480
#: Sensed-normal arrows: length (m), shaft radius (m), colour (RGBA).
ARROW_LENGTH = 0.06
ARROW_WIDTH = 0.004
ARROW_RGBA = (0.95, 0.1, 0.85, 1.0)
#: Shadow map size (pixels) of the renderers: MuJoCo's default 4096 nearly doubles a frame's
#: cost in software GL (llvmpipe: 135 against 74 ms at 640 x 480) for shadows that look the
#: same at these sizes.
SHADOW_SIZE = 2048
#: Backends tried, in order, when ``MUJOCO_GL`` is not set.
BACKENDS = ("egl", "osmesa")


class RenderError(RuntimeError):
    """Offscreen rendering is unavailable (no working OpenGL backend) or was misused."""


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


# -- the backend and the renderers ----------------------------------------------------------------

_backend: str | None = None
_renderers: dict[tuple[int, int, int], tuple[mujoco.MjModel, mujoco.Renderer]] = {}
_MAX_RENDERERS = 4
#: Set in a child forked after this process made a GL context: EGL does not survive a fork (a
#: render there blocks forever, old context or new), so such a child refuses to render.
_forked_after_gl = False


def _after_fork_in_child() -> None:
    global _forked_after_gl
    if _backend is not None:
        _forked_after_gl = True  # the parent's contexts stay untouched (freeing one would block)


os.register_at_fork(after_in_child=_after_fork_in_child)


def _context_class(name: str) -> type:
    """MuJoCo's GL context class of backend ``name``."""
    if name == "egl":
        from mujoco.egl import GLContext
    elif name == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


def _use_backend(name: str) -> None:
    """Make ``mujoco.Renderer`` create ``name`` contexts: what importing MuJoCo with
    ``MUJOCO_GL=name`` does (it reads the variable once, at import, and graspsim has imported
    it long before the first picture)."""
    from mujoco.rendering.classic import gl_context

    gl_context.GLContext = _context_class(name)


def _forget_pyopengl(platform_was_set: bool) -> None:
    """Undo a failed backend's PyOpenGL import so that the next one can choose its platform."""
    if not platform_was_set:
        os.environ.pop("PYOPENGL_PLATFORM", None)
    for name in [n for n in sys.modules if n == "OpenGL" or n.startswith("OpenGL.")]:
        del sys.modules[name]


def _make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """``mujoco.Renderer(model, height, width)`` with a :data:`SHADOW_SIZE` shadow map (a
    visual setting read once, when the context is made; the model's own is put back)."""
    quality = model.vis.quality
    shadowsize = quality.shadowsize
    quality.shadowsize = min(shadowsize, SHADOW_SIZE)
    try:
        return mujoco.Renderer(model, height, width)
    finally:
        quality.shadowsize = shadowsize


def _new_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` on the process's backend, choosing the backend on first use."""
    global _backend
    if _backend is not None:
        return _make_renderer(model, width, height)
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested:
        try:
            if requested in ("egl", "osmesa", "glfw"):
                _use_backend(requested)
            renderer = _make_renderer(model, width, height)
        except Exception as error:
            raise RenderError(
                f"offscreen rendering failed with MUJOCO_GL={requested}: "
                f"{type(error).__name__}: {_first_line(error)}"
            ) from error
        _backend = requested
        return renderer
    failures = []
    for name in BACKENDS:
        platform_was_set = "PYOPENGL_PLATFORM" in os.environ
        try:
            _use_backend(name)
            renderer = _make_renderer(model, width, height)
        except Exception as error:
            failures.append(f"{name}: {type(error).__name__}: {_first_line(error)}")
            _forget_pyopengl(platform_was_set)
            continue
        os.environ["MUJOCO_GL"] = name  # child processes start on the working backend
        _backend = name
        return renderer
    raise RenderError(
        "offscreen rendering unavailable (no display needed, but neither EGL nor OSMesa "
        f"could make an OpenGL context: {'; '.join(failures)}); install libegl1 or "
        "libosmesa6, or set MUJOCO_GL"
    )


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else "(no message)"


def backend() -> str | None:
    """The OpenGL backend the renderers of this process use (None before the first)."""
    return _backend


def renderer_for(
    model: mujoco.MjModel, width: int = WIDTH, height: int = HEIGHT
) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``model`` at ``width`` × ``height``, kept for the process (a
    context costs far more than a frame). :class:`RenderError` if offscreen GL is unavailable
    or the size exceeds the model's offscreen buffer."""
    offwidth, offheight = model.vis.global_.offwidth, model.vis.global_.offheight
    if not (0 < width <= offwidth and 0 < height <= offheight):
        raise RenderError(
            f"frame size {width}x{height} outside the model's offscreen buffer "
            f"{offwidth}x{offheight}"
        )
    if _forked_after_gl:
        raise RenderError(
            "cannot render in a process forked after its parent rendered (GL does not survive "
            "a fork): render in a spawned process (the batch runner spawns its workers for "
            "--snapshots)"
        )
    key = (id(model), width, height)
    cached = _renderers.get(key)
    if cached is not None and cached[0] is model:
        return cached[1]
    renderer = _new_renderer(model, width, height)
    if len(_renderers) >= _MAX_RENDERERS:
        _, oldest = _renderers.pop(next(iter(_renderers)))
        oldest.close()
    _renderers[key] = (model, renderer)  # the model is kept so that its id stays its own
    return renderer


# -- one frame -------------------------------------------------------------------------------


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


# -- frames of a trial ----------------------------------------------------------------------------


@dataclass(frozen=True)
class FrameState:
    """What a frame of a trial shows: the joint positions after a control tick (``tick``, 0 for
    the state control starts from) and the contacts the cells sensed at that tick."""

    tick: int
    time: float
    qpos: np.ndarray
    normals: Arrows


class _FrameObserver(TrialObserver):
    """Keeps the model and a reference to the live data of the control phase, and renders the
    states its subclasses keep on a scratch ``MjData`` (never the trial's). The camera's
    azimuth is fixed at control's start, so all frames of a trial share one view."""

    def __init__(self, view: str, width: int, height: int, shadows: bool) -> None:
        _view(view)
        self.view, self.width, self.height, self.shadows = view, width, height, shadows
        self.model: mujoco.MjModel | None = None
        self.azimuth: float | None = None
        self._live: mujoco.MjData | None = None
        self._scratch: mujoco.MjData | None = None
        self._start: tuple[np.ndarray, float] | None = None

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self._live = model, data
        self._start = (data.qpos.copy(), float(data.time))
        self.azimuth = free_camera(model, data, self.view).azimuth

    def _state_after(self, tick: Tick) -> FrameState:
        """The state after ``tick`` (the live data now) with the contacts it sensed."""
        data = self._live
        assert data is not None, "a tick before control_started"
        return FrameState(
            tick.index, float(data.time), data.qpos.copy(), Arrows.from_sensed(tick.sensed)
        )

    def _state_before(self, tick: Tick) -> FrameState:
        """The state control started from, with the contacts the first tick sensed in it."""
        assert self._start is not None, "a tick before control_started"
        qpos, time = self._start
        return FrameState(0, time, qpos, Arrows.from_sensed(tick.sensed))

    def render(self, state: FrameState) -> np.ndarray:
        """The frame of ``state``: its joint positions through ``mj_forward`` on a scratch
        ``MjData``, the trial's camera, its sensed normals as arrows."""
        model = self.model
        assert model is not None, "nothing observed yet"
        if self._scratch is None or self._scratch.qpos.shape != state.qpos.shape:
            self._scratch = mujoco.MjData(model)
        scratch = self._scratch
        scratch.qpos[:] = state.qpos
        scratch.time = state.time
        mujoco.mj_forward(model, scratch)
        return render(
            model,
            scratch,
            state.normals,
            self.view,
            self.width,
            self.height,
            self.azimuth,
            self.shadows,
        )


class SnapshotObserver(_FrameObserver):
    """Keeps the state control starts from and the state after the last tick (the final grasp,
    before any lift test), and renders them on demand: :meth:`start_frame`, :meth:`final_frame`.

    The start frame shows the first tick's sensed normals (sensed in that very state), the
    final frame those of the last tick. A trial that stopped before control (no pre-grasp, a
    collision or nothing felt while closing) has no ticks: :meth:`capture_end` then keeps the
    state it ended in as its final frame (no arrows), and there is no start frame.
    """

    def __init__(
        self,
        view: str = DEFAULT_VIEW,
        width: int = WIDTH,
        height: int = HEIGHT,
        shadows: bool = True,
    ) -> None:
        super().__init__(view, width, height, shadows)
        self.start: FrameState | None = None
        self.final: FrameState | None = None

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        super().control_started(model, data)
        self.start = self.final = None

    def tick(self, tick: Tick) -> None:
        if self.start is None:
            self.start = self._state_before(tick)
        self.final = self._state_after(tick)

    def capture_end(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """After ``run_trial``: if control never ticked, keep the state in ``data`` (the trial's
        scene, :func:`graspsim.trial.scene_for`) as the final one, without arrows."""
        if self.final is not None:
            return
        self.model = model
        self.azimuth = free_camera(model, data, self.view).azimuth
        empty = np.zeros((0, 3))
        self.final = FrameState(-1, float(data.time), data.qpos.copy(), Arrows(empty, empty))

    def start_frame(self) -> np.ndarray | None:
        """Control's start with the first sensed normals, or None (no control phase)."""
        return None if self.start is None else self.render(self.start)

    def final_frame(self) -> np.ndarray | None:
        """The final grasp with the last sensed normals, or None (nothing captured)."""
        return None if self.final is None else self.render(self.final)


class VideoObserver(_FrameObserver):
    """Keeps the state of every ``every``-th control tick (and control's start and the last
    tick) and renders them one at a time on demand: ``for frame in video.frames(): ...``.

    A state is the joint positions and three arrows: frames are rendered while they are
    written, so a long trial does not hold its video in memory.
    """

    def __init__(
        self,
        every: int = 5,
        view: str = DEFAULT_VIEW,
        width: int = 480,
        height: int = 360,
        shadows: bool = True,
    ) -> None:
        if every < 1:
            raise RenderError(f"every must be >= 1, got {every}")
        super().__init__(view, width, height, shadows)
        self.every = every
        self.states: list[FrameState] = []
        self._last: FrameState | None = None

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        super().control_started(model, data)
        self.states, self._last = [], None

    def tick(self, tick: Tick) -> None:
        if not self.states:
            self.states.append(self._state_before(tick))
        state = self._state_after(tick)
        if tick.index % self.every == 0:
            self.states.append(state)
            self._last = None
        else:
            self._last = state

    def kept(self) -> list[FrameState]:
        """The states of the frames, in order: control's start, every ``every``-th tick, the
        last tick."""
        return self.states + ([self._last] if self._last is not None else [])

    def __len__(self) -> int:
        """How many frames :meth:`frames` gives."""
        return len(self.kept())

    def frames(self) -> Iterator[np.ndarray]:
        """The frames of :meth:`kept`, rendered one at a time."""
        for state in self.kept():
            yield self.render(state)
