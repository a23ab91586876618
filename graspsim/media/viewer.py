"""One trial live in MuJoCo's passive viewer (the command over it: ``python -m experiments.view``):
:class:`ViewerObserver` opens the window when control starts (placement and the guarded close run
before, headless) and control waits for its first frame; it then follows every control tick
(each synced to the window) at ``speed`` times real time at most, with the tick and the law's
mode in its corner, and stays on the final state (after the lift test of a converged grasp; the
corner then gives the ticks and the outcome) until it is closed. Closing the window stops the
trial (:class:`ViewerClosed`).

The window draws frames at its own pace (with Mesa's software OpenGL under Xvfb, a few a
second): each shows the latest tick. MuJoCo's ``Handle.set_texts`` waits for a frame, so the
corner text goes through a thread of its own; it must never be called under ``Handle.lock()``
(the lock is not re-entrant: ``set_texts`` would wait for a frame the lock holds back).

The arrows are the fingertip cells' sensed outward object normals at the sensed contact points
(:func:`graspsim.render.add_arrows`, the pictures' arrows), nothing of MuJoCo's contact list.
Without a display (:func:`display_error`) pictures come from :mod:`graspsim.render`
(``experiments.snapshots``).
"""

from __future__ import annotations

import os
import re
import threading
import time
import warnings
from collections.abc import Callable
from typing import Any

import mujoco

from graspsim.render import Arrows, add_arrows, free_camera
from graspsim.trial import Tick, TrialObserver, TrialRecord

NO_DISPLAY = (
    "no display (neither DISPLAY nor WAYLAND_DISPLAY is set): the viewer needs one; without a "
    "display, render pictures instead (graspsim.render, experiments.snapshots)"
)


#: How long closing waits for the viewer's thread to end, and control for the window's first
#: frame (s).
CLOSE_TIMEOUT_S, FIRST_FRAME_TIMEOUT_S = 10.0, 30.0


class ViewerClosed(Exception):
    """The viewer window was closed: the trial stops."""


def has_display() -> bool:
    """Whether a window can open: an X11 or Wayland display is named."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def display_error() -> str | None:
    """Why no window can open here, or None: no display named, no glfw, or GLFW cannot
    initialise on the display (the viewer would fail in its own thread, out of reach)."""
    if not has_display():
        return NO_DISPLAY
    try:
        import glfw
        import mujoco.viewer  # noqa: F401 (loads GLFW for the viewer)
    except (ImportError, RuntimeError) as error:
        return f"cannot open MuJoCo's viewer: {error}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ready = glfw.init()
    if not ready:
        display = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY")
        messages = [re.sub(r"^\(\d+\) b'(.*)'$", r"\1", str(w.message)) for w in caught]
        detail = "; ".join(messages) or "glfw.init failed"
        return f"cannot open a window on display {display!r}: {detail}"
    return None


def launch_passive(model: mujoco.MjModel, data: mujoco.MjData) -> Any:
    import mujoco.viewer

    return mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)


class _CornerText:
    """Puts the latest corner text on a viewer from a thread of its own. MuJoCo's
    ``Handle.set_texts`` waits until the window has drawn the text set before (a frame: 0.2-0.3 s
    with Mesa's software OpenGL under Xvfb), which the control loop must not do each tick; here
    a tick only leaves its text, and the thread shows the newest one when the window is ready."""

    def __init__(self, handle: Any) -> None:
        self._handle = handle
        self._pending: tuple[str, str] | None = None
        self._busy = self._stopping = False
        self._changed = threading.Condition()
        self._thread = threading.Thread(target=self._run, name="viewer-texts", daemon=True)
        self._thread.start()

    def show(self, labels: str, values: str) -> None:
        with self._changed:
            self._pending = (labels, values)
            self._changed.notify_all()

    def _run(self) -> None:
        corner = mujoco.mjtGridPos.mjGRID_TOPLEFT
        while True:
            with self._changed:
                while self._pending is None and not self._stopping:
                    self._changed.wait()
                if self._pending is None:
                    return
                (labels, values), self._pending = self._pending, None
                self._busy = True
            try:
                if self._handle.is_running():  # set_texts spins forever once the window is gone
                    self._handle.set_texts((None, corner, labels, values))
            finally:
                with self._changed:
                    self._busy = False
                    self._changed.notify_all()

    def flush(self, timeout: float) -> bool:
        """Wait until the newest text has been handed to the viewer; False on timeout."""
        with self._changed:
            return self._changed.wait_for(lambda: self._pending is None and not self._busy, timeout)

    def first_frame(self, timeout: float) -> bool:
        """Wait until the window has drawn a frame (software OpenGL takes seconds over its
        first), so that the control ticks do not run past a window still blank; False on
        timeout. A text is taken by the frame after it, so the second of two waits for one."""
        self.show("tick\nmode", "0\nstarting")
        self.flush(timeout)
        self.show("tick\nmode", "0\nstarting")
        return self.flush(timeout)

    def stop(self, timeout: float) -> None:
        with self._changed:
            self._stopping = True
            self._changed.notify_all()
        self._thread.join(timeout)


class ViewerObserver(TrialObserver):
    """Shows the control phase of a trial in a passive viewer: the window opens at control's
    start (``launch(model, data)``, by default ``mujoco.viewer.launch_passive``), each tick
    draws the sensed normals into the viewer's user scene, puts the tick and the law's mode in
    the corner and syncs it, paced to ``speed`` times real time; a closed window raises
    :class:`ViewerClosed` from the next tick.

    ``texts_thread``: set the corner text from a thread of its own (:class:`_CornerText`), as
    MuJoCo's viewer needs; by default for ``mujoco.viewer.launch_passive`` only, so that a
    stand-in window (tests) gets each text at once."""

    def __init__(
        self,
        speed: float = 1.0,
        launch: Callable[[mujoco.MjModel, mujoco.MjData], Any] = launch_passive,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
        texts_thread: bool | None = None,
    ) -> None:
        self.speed, self.launch, self.clock, self.sleep = speed, launch, clock, sleep
        self.texts_thread = launch is launch_passive if texts_thread is None else texts_thread
        self._texts: _CornerText | None = None
        self.handle: Any = None
        self.ticks = 0
        #: The control ticks synced to the open window, in order.
        self.shown: list[int] = []
        self._timestep = 0.0
        self._started = 0.0
        self._threads: list[threading.Thread] = []

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        before = set(threading.enumerate())
        self.handle = self.launch(model, data)
        # The viewer's own thread (mujoco.viewer runs the window in one): close() joins it, as
        # an interpreter that exits while that thread still draws can crash (X errors, SIGSEGV).
        self._threads = [thread for thread in threading.enumerate() if thread not in before]
        if self.texts_thread and hasattr(self.handle, "set_texts"):
            self._texts = _CornerText(self.handle)
        camera = free_camera(model, data)
        with self.handle.lock():
            cam = self.handle.cam
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = camera.lookat
            cam.azimuth, cam.elevation, cam.distance = (
                camera.azimuth,
                camera.elevation,
                camera.distance,
            )
        self._timestep = float(model.opt.timestep)
        self.handle.sync()
        if self._texts is not None:
            self._texts.first_frame(FIRST_FRAME_TIMEOUT_S)
        self._started = self.clock()

    def tick(self, tick: Tick) -> None:
        handle = self.handle
        if handle is None:
            return
        if not handle.is_running():
            raise ViewerClosed(f"viewer closed at tick {tick.index}")
        self.ticks = tick.index
        # The user scene is edited under the viewer's lock; set_texts and sync take that lock
        # themselves (a plain mutex: taking it twice in one thread deadlocks), so after it.
        with handle.lock():
            scene = handle.user_scn
            if scene is not None:
                scene.ngeom = 0
                add_arrows(scene, Arrows.from_sensed(tick.sensed))
        self._show_text("tick\nmode", f"{tick.index}\n{tick.mode}")
        handle.sync()
        if handle.is_running():
            self.shown.append(tick.index)
        # Pace: tick k is shown no earlier than k control periods (over speed) after the start.
        due = self._started + tick.index * tick.substeps * self._timestep / self.speed
        wait = due - self.clock()
        if wait > 0:
            self.sleep(wait)

    def _show_text(self, labels: str, values: str) -> None:
        if self._texts is not None:
            self._texts.show(labels, values)
        elif hasattr(self.handle, "set_texts"):
            corner = mujoco.mjtGridPos.mjGRID_TOPLEFT
            self.handle.set_texts((None, corner, labels, values))

    def finish(self, record: TrialRecord | None = None, wait: bool = True) -> None:
        """Show the state the trial ended in (after the lift test of a converged grasp), its
        outcome in the corner when ``record`` is given; with ``wait``, until the window is
        closed, else close it."""
        handle = self.handle
        if handle is None:
            return
        if handle.is_running():
            if record is not None:
                with handle.lock():
                    scene = handle.user_scn
                    if scene is not None:  # the arrows were the last tick's, before the lift
                        scene.ngeom = 0
                self._show_text("ticks\noutcome", f"{record.ticks}\n{_outcome(record)}")
            handle.sync()
            if self._texts is not None:
                self._texts.flush(CLOSE_TIMEOUT_S)
        while wait and handle.is_running():
            self.sleep(0.05)
        self.close()

    def close(self) -> None:
        """Close the window (if open) and wait for the viewer's thread to end."""
        handle = self.handle
        if handle is None:
            return
        if self._texts is not None:
            self._texts.stop(CLOSE_TIMEOUT_S)
        if hasattr(handle, "close"):
            handle.close()
        for thread in self._threads:
            thread.join(CLOSE_TIMEOUT_S)

    def shown_line(self) -> str:
        """What the window showed: the control ticks synced to it while it was open."""
        shown = self.shown
        if not shown:
            return "viewer: no control tick shown"
        whole = shown == list(range(shown[0], shown[-1] + 1))
        ticks = f"ticks {shown[0]}-{shown[-1]}" if whole else f"{len(shown)} ticks (with gaps)"
        return f"viewer: showed {ticks}, then the final state"


def _outcome(record: TrialRecord) -> str:
    lift = record.lift
    if lift is None:
        return f"{record.outcome}"
    return f"{record.outcome}, lift {'held' if lift.get('held') else 'failed'}"
