"""Pictures of a scene without a display: offscreen rendering with ``mujoco.Renderer``, the sensed
contact normals drawn as arrows, and trial observers that keep the frames of a trial.

    frame = render(model, data, normals=Arrows.from_sensed(sensed))   # (480, 640, 3) uint8

    snapshots = SnapshotObserver()
    record = run_trial(config, seed, [snapshots])
    start, final = snapshots.start_frame(), snapshots.final_frame()

Three modules, every name importable from here: :mod:`graspsim.render_backend` (the OpenGL
backend, EGL or OSMesa when ``MUJOCO_GL`` is not set, and the renderers kept for the process;
its cost), :mod:`graspsim.render_frame` (one frame: what is drawn, the camera's named views,
the arrows) and this one, the observers that keep a trial's states and render them on demand
(:class:`SnapshotObserver`, :class:`VideoObserver`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.render_backend import (
    BACKENDS,
    HEIGHT,
    SHADOW_SIZE,
    WIDTH,
    RenderError,
    backend,
    renderer_for,
)
from graspsim.render_frame import (
    ARROW_LENGTH,
    ARROW_RGBA,
    ARROW_WIDTH,
    DEFAULT_VIEW,
    HEIGHTS_AWAY,
    VIEWS,
    Arrows,
    View,
    _view,
    across_azimuth,
    add_arrows,
    free_camera,
    object_body,
    object_box,
    render,
)
from graspsim.trial.record import Tick, TrialObserver

__all__ = [
    "ARROW_LENGTH",
    "ARROW_RGBA",
    "ARROW_WIDTH",
    "BACKENDS",
    "DEFAULT_VIEW",
    "HEIGHT",
    "HEIGHTS_AWAY",
    "SHADOW_SIZE",
    "VIEWS",
    "WIDTH",
    "Arrows",
    "FrameState",
    "RenderError",
    "SnapshotObserver",
    "VideoObserver",
    "View",
    "across_azimuth",
    "add_arrows",
    "backend",
    "free_camera",
    "object_body",
    "object_box",
    "render",
    "renderer_for",
]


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
