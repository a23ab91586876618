"""Watch one grasp-synthesis trial live in MuJoCo's passive viewer, the sensed contact normals
drawn as arrows.

    python -m experiments.view --object towel_roll --contacts 2 --seed 3 [--speed 0.5]

The flags are :mod:`experiments.trial`'s (``--object``, ``--contacts``, ``--law``, ``--seed``,
``--max-ticks``, ``--rate``, ``--force``, ``--no-noise``, ``--free-object``,
``--no-avoidance``, ``--set NAME=VALUE``, ``--config FILE.toml``) and ``--speed`` (the
real-time factor). The window opens when control starts (placement and the guarded close run
before, headless), follows every control tick at ``--speed`` times real time with the tick
and the law's mode in its corner, and stays open on the final state (after the lift test of a
converged grasp) until it is closed, unless ``--exit``. Closing the window stops the trial.

The arrows are the fingertip cells' sensed outward object normals at the sensed contact points
(:func:`graspsim.render.add_arrows`, the pictures' arrows), nothing of MuJoCo's contact list.

Without a display (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` set) it is one error line and
exit code 2, as for bad input; pictures without a display come from :mod:`graspsim.render`
(``experiments.snapshots``).
"""

from __future__ import annotations

import os
import re
import sys
import time
import warnings
from collections.abc import Callable
from typing import Any

import mujoco

from experiments.cli import (
    OneLineParser,
    add_trial_arguments,
    config_from_args,
    positive_float,
)
from graspsim.render import Arrows, add_arrows, free_camera
from graspsim.trial import Tick, TrialObserver, TrialRecord, run_trial

NO_DISPLAY = (
    "no display (neither DISPLAY nor WAYLAND_DISPLAY is set): the viewer needs one; without a "
    "display, render pictures instead (graspsim.render, experiments.snapshots)"
)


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


def _launch_passive(model: mujoco.MjModel, data: mujoco.MjData) -> Any:
    import mujoco.viewer

    return mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)


class ViewerObserver(TrialObserver):
    """Shows the control phase of a trial in a passive viewer: the window opens at control's
    start (``launch(model, data)``, by default ``mujoco.viewer.launch_passive``), each tick
    draws the sensed normals into the viewer's user scene and syncs it, paced to ``speed``
    times real time; a closed window raises :class:`ViewerClosed` from the next tick."""

    def __init__(
        self,
        speed: float = 1.0,
        launch: Callable[[mujoco.MjModel, mujoco.MjData], Any] = _launch_passive,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.speed, self.launch, self.clock, self.sleep = speed, launch, clock, sleep
        self.handle: Any = None
        self.ticks = 0
        self._timestep = 0.0
        self._started = 0.0

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.handle = self.launch(model, data)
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
        self._started = self.clock()

    def tick(self, tick: Tick) -> None:
        handle = self.handle
        if handle is None:
            return
        if not handle.is_running():
            raise ViewerClosed(f"viewer closed at tick {tick.index}")
        self.ticks = tick.index
        with handle.lock():
            scene = handle.user_scn
            if scene is not None:
                scene.ngeom = 0
                add_arrows(scene, Arrows.from_sensed(tick.sensed))
            if hasattr(handle, "set_texts"):
                corner = mujoco.mjtGridPos.mjGRID_TOPLEFT
                text = f"{tick.index}\n{tick.mode}"
                handle.set_texts((None, corner, "tick\nmode", text))
        handle.sync()
        # Pace: tick k is shown no earlier than k control periods (over speed) after the start.
        due = self._started + tick.index * tick.substeps * self._timestep / self.speed
        wait = due - self.clock()
        if wait > 0:
            self.sleep(wait)

    def finish(self, wait: bool = True) -> None:
        """Show the state the trial ended in; with ``wait``, until the window is closed."""
        handle = self.handle
        if handle is None:
            return
        if handle.is_running():
            handle.sync()
        while wait and handle.is_running():
            self.sleep(0.05)


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.view",
        description="Watch one grasp-synthesis trial in MuJoCo's passive viewer (needs a "
        "display), the sensed contact normals drawn as arrows.",
    )
    add_trial_arguments(parser, "trial seed (default 0)")
    parser.add_argument(
        "--speed",
        type=positive_float,
        default=1.0,
        help="playback speed as a multiple of real time (default 1; 0.25 is four times slower)",
    )
    parser.add_argument(
        "--exit",
        action="store_true",
        help="close the window when the trial ends (default: keep it)",
    )
    return parser


def _report(record: TrialRecord) -> str:
    reason = f" ({record.reason})" if record.reason else ""
    return (
        f"{record.object} contacts={record.contacts} law={record.law} seed={record.seed}: "
        f"{record.outcome}{reason} after {record.ticks} ticks"
    )


def main(argv: list[str] | None = None, launch: Callable | None = None) -> int:
    """The command; ``launch`` replaces ``mujoco.viewer.launch_passive`` (tests)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    config = config_from_args(parser, args)
    if launch is None:
        problem = display_error()
        if problem is not None:
            parser.error(problem)
        launch = _launch_passive
    observer = ViewerObserver(args.speed, launch)
    try:
        record = run_trial(config, args.seed, [observer])
    except ViewerClosed as closed:
        print(f"{closed}: trial stopped")
        return 0
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    print(_report(record))
    sys.stdout.flush()
    observer.finish(wait=not args.exit)
    return 0


if __name__ == "__main__":
    sys.exit(main())
