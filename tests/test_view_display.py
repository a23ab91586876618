"""The live viewer (``experiments.view``) on a real X display, not a stand-in window: an Xvfb
server of the test's own, Mesa's software OpenGL, MuJoCo's passive viewer through GLFW, and
screenshots of the X root window (``XGetImage``, libX11 through ctypes, as ``xwd`` or
ImageMagick's ``import -window root`` take them).

The command must follow the trial tick by tick (the ticks it reports having shown are the
headless trial's, which it must not change), draw the scene and the sensed normals (magenta
arrows), move from one screenshot to the next (the hand and the tick in the corner), end by
itself with ``--exit``, and stop the trial with one line when its window is closed (the
``WM_DELETE_WINDOW`` message a window manager sends on a click on the close button).

Skipped, with the reason, where no X server can be started (no ``Xvfb``: Debian's ``xvfb``
package, which ``.ci/run`` installs as root; or Xvfb fails) or no X client library is there.
The stand-in tests of the viewer's logic are in ``test_render.py``; the corner text's thread is
tested here against a stand-in ``set_texts`` that waits for a frame, as MuJoCo's does.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import select
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from experiments import view
from graspsim.media import viewer as media_viewer
from graspsim.trial import TrialConfig, run_trial

ROOT = Path(__file__).resolve().parents[1]
#: A trial in contact (the arrows drawn) from the first tick that times out at MAX_TICKS:
#: 100 ticks at 50 Hz are 8 s of control at SPEED 0.25.
SEED, MAX_TICKS, SPEED, CONTROL_HZ = 3, 100, 0.25, 50
#: The X screen; the viewer's window takes two thirds of it (533 x 400) at its top left.
SCREEN = (800, 600)
#: Seconds between the two screenshots (12 control ticks at SPEED), and for the window to show
#: the scene and the command to end.
APART_S, SCENE_TIMEOUT_S, END_TIMEOUT_S = 1.0, 120.0, 120.0


class _Image(ctypes.Structure):
    """The head of Xlib's ``XImage``."""

    _fields_ = [
        ("width", ctypes.c_int),
        ("height", ctypes.c_int),
        ("xoffset", ctypes.c_int),
        ("format", ctypes.c_int),
        ("data", ctypes.POINTER(ctypes.c_uint8)),
        ("byte_order", ctypes.c_int),
        ("bitmap_unit", ctypes.c_int),
        ("bitmap_bit_order", ctypes.c_int),
        ("bitmap_pad", ctypes.c_int),
        ("depth", ctypes.c_int),
        ("bytes_per_line", ctypes.c_int),
        ("bits_per_pixel", ctypes.c_int),
        ("red_mask", ctypes.c_ulong),
        ("green_mask", ctypes.c_ulong),
        ("blue_mask", ctypes.c_ulong),
    ]


class _ClientMessage(ctypes.Structure):
    _fields_ = [
        ("type", ctypes.c_int),
        ("serial", ctypes.c_ulong),
        ("send_event", ctypes.c_int),
        ("display", ctypes.c_void_p),
        ("window", ctypes.c_ulong),
        ("message_type", ctypes.c_ulong),
        ("format", ctypes.c_int),
        ("data", ctypes.c_long * 5),
    ]


class _Event(ctypes.Union):
    _fields_ = [("xclient", _ClientMessage), ("pad", ctypes.c_long * 24)]


class X11:
    """A client of one X display (libX11): screenshots of the root window, and closing
    windows as a window manager asks them to."""

    ZPIXMAP, CLIENT_MESSAGE = 2, 33

    def __init__(self, display: str) -> None:
        name = ctypes.util.find_library("X11") or "libX11.so.6"
        try:
            x = ctypes.CDLL(name)
        except OSError as error:
            pytest.skip(f"no X client library (libX11): {error}")
        ulong, voidp, ptr = ctypes.c_ulong, ctypes.c_void_p, ctypes.POINTER
        x.XOpenDisplay.restype, x.XOpenDisplay.argtypes = voidp, [ctypes.c_char_p]
        x.XDefaultRootWindow.restype, x.XDefaultRootWindow.argtypes = ulong, [voidp]
        x.XGetImage.restype = ptr(_Image)
        x.XGetImage.argtypes = [voidp, ulong, ctypes.c_int, ctypes.c_int]
        x.XGetImage.argtypes += [ctypes.c_uint, ctypes.c_uint, ulong, ctypes.c_int]
        x.XInternAtom.restype = ulong
        x.XInternAtom.argtypes = [voidp, ctypes.c_char_p, ctypes.c_int]
        x.XQueryTree.argtypes = [voidp, ulong, ptr(ulong), ptr(ulong)]
        x.XQueryTree.argtypes += [ptr(ptr(ulong)), ptr(ctypes.c_uint)]
        x.XFetchName.argtypes = [voidp, ulong, ptr(ctypes.c_char_p)]
        x.XSendEvent.argtypes = [voidp, ulong, ctypes.c_int, ctypes.c_long, ptr(_Event)]
        x.XFlush.argtypes = x.XCloseDisplay.argtypes = x.XFree.argtypes = [voidp]
        self.x = x
        self.connection = x.XOpenDisplay(display.encode())
        assert self.connection, f"cannot open display {display}"
        self.root = x.XDefaultRootWindow(self.connection)

    def close(self) -> None:
        self.x.XCloseDisplay(self.connection)

    def screenshot(self) -> np.ndarray:
        """The root window as an (height, width, 3) uint8 RGB array."""
        width, height = SCREEN
        image = self.x.XGetImage(self.connection, self.root, 0, 0, width, height, ~0, self.ZPIXMAP)
        assert image, "XGetImage failed"
        head = image.contents
        try:
            assert head.bits_per_pixel == 32, f"{head.bits_per_pixel} bits per pixel"
            size = head.bytes_per_line * head.height
            raw = np.ctypeslib.as_array(head.data, shape=(size,)).copy()
            words = raw.view("<u4" if head.byte_order == 0 else ">u4")
            words = words.reshape(head.height, -1)[:, : head.width]
            channels = []
            for mask in (head.red_mask, head.green_mask, head.blue_mask):
                shift = (mask & -mask).bit_length() - 1
                channels.append((words & mask) >> shift)
            return np.stack(channels, axis=-1).astype(np.uint8)
        finally:
            self.x.XFree(head.data)
            self.x.XFree(image)

    def close_windows(self, title_part: str) -> list[str]:
        """Ask each top-level window whose title contains ``title_part`` to close (a
        ``WM_DELETE_WINDOW`` client message, as a window manager sends); the titles asked."""
        x, connection = self.x, self.connection
        root, parent, count = ctypes.c_ulong(), ctypes.c_ulong(), ctypes.c_uint()
        children = ctypes.POINTER(ctypes.c_ulong)()
        x.XQueryTree(
            connection,
            self.root,
            ctypes.byref(root),
            ctypes.byref(parent),
            ctypes.byref(children),
            ctypes.byref(count),
        )
        protocols = x.XInternAtom(connection, b"WM_PROTOCOLS", 0)
        delete = x.XInternAtom(connection, b"WM_DELETE_WINDOW", 0)
        asked = []
        for i in range(count.value):
            name = ctypes.c_char_p()
            if not x.XFetchName(connection, children[i], ctypes.byref(name)) or not name.value:
                continue
            title = name.value.decode(errors="replace")
            if title_part in title:
                event = _Event()
                event.xclient.type, event.xclient.window = self.CLIENT_MESSAGE, children[i]
                event.xclient.message_type, event.xclient.format = protocols, 32
                event.xclient.data[0] = delete
                x.XSendEvent(connection, children[i], 0, 0, ctypes.byref(event))
                asked.append(title)
        if children:
            x.XFree(children)
        x.XFlush(connection)
        return asked


@pytest.fixture(scope="module")
def display() -> Iterator[str]:
    """An Xvfb server of the module's own (a free display number: ``-displayfd``)."""
    if shutil.which("Xvfb") is None:
        pytest.skip("no X server can be started: Xvfb is missing (Debian's xvfb package)")
    read_end, write_end = os.pipe()
    width, height = SCREEN
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_end), "-screen", "0", f"{width}x{height}x24", "-br"],
        pass_fds=(write_end,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    os.close(write_end)
    number = b""
    deadline = time.monotonic() + 15
    while not number.endswith(b"\n") and time.monotonic() < deadline:
        ready, _, _ = select.select([read_end], [], [], 0.5)
        if ready:
            chunk = os.read(read_end, 16)
            if not chunk:
                break
            number += chunk
    os.close(read_end)
    if not number.strip().isdigit():
        server.kill()
        _, err = server.communicate()
        detail = err.decode(errors="replace").strip().splitlines()[-1:] or ["no display number"]
        pytest.skip(f"no X server can be started: Xvfb failed ({detail[0]})")
    try:
        yield f":{int(number)}"
    finally:
        server.terminate()
        server.wait(10)


@pytest.fixture
def x11(display: str) -> Iterator[X11]:
    client = X11(display)
    yield client
    client.close()


def _view(display: str, max_ticks: int, *extra: str) -> subprocess.Popen:
    argv = ["--seed", str(SEED), "--max-ticks", str(max_ticks), "--speed", str(SPEED), *extra]
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=display, MUJOCO_GL="glfw", LIBGL_ALWAYS_SOFTWARE="1")
    return subprocess.Popen(
        [sys.executable, "-m", "experiments.view", *argv],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _arrow_pixels(shot: np.ndarray) -> int:
    """Pixels of the sensed-normal arrows' magenta (graspsim.render.ARROW_RGBA, shaded)."""
    r, g, b = (shot[..., i].astype(int) for i in range(3))
    return int(np.sum((r > 150) & (g < 100) & (b > 120)))


def _is_scene(shot: np.ndarray) -> bool:
    """The viewer's picture of the scene with the arrows, not a blank or unpainted screen:
    a lit window over a fifth of the screen in many shades, magenta arrows in it."""
    lit = float(np.mean(shot.sum(axis=-1) > 30))
    if lit < 0.2 or _arrow_pixels(shot) < 50:
        return False
    sample = shot[::2, ::2].reshape(-1, 3).astype(np.int32)  # (cheap: the viewer shares the CPU)
    shades = len(np.unique(sample[:, 0] << 16 | sample[:, 1] << 8 | sample[:, 2]))
    return shades > 500


def _wait_for_scene(x11: X11, process: subprocess.Popen) -> np.ndarray:
    deadline = time.monotonic() + SCENE_TIMEOUT_S
    while time.monotonic() < deadline:
        if process.poll() is not None:
            out, err = process.communicate()
            pytest.fail(f"the viewer ended before it showed the scene: {out}{err}")
        shot = x11.screenshot()
        if _is_scene(shot):
            return shot
        time.sleep(0.5)
    process.kill()
    pytest.fail(f"no scene on the display within {SCENE_TIMEOUT_S:g} s")


def test_the_viewer_follows_the_trial_on_an_x_display(x11, display):
    assert x11.screenshot().max() == 0, "the screen is blank before the viewer"
    started = time.monotonic()
    process = _view(display, MAX_TICKS, "--exit")
    try:
        first = _wait_for_scene(x11, process)
        time.sleep(APART_S)
        second = x11.screenshot()
        out, err = process.communicate(timeout=END_TIMEOUT_S)
    finally:
        if process.poll() is None:
            process.kill()
    took = time.monotonic() - started
    assert process.returncode == 0, err
    assert err.strip() == "", err
    # It ended by itself (--exit), after showing every tick of the headless trial's, no faster
    # than --speed allows, and closed its window.
    reference = run_trial(TrialConfig(max_ticks=MAX_TICKS), SEED)
    assert out.splitlines() == [
        view._report(reference),
        f"viewer: showed ticks 1-{reference.ticks}, then the final state",
    ], out
    assert took > MAX_TICKS / CONTROL_HZ / SPEED, f"{took:.1f} s: faster than --speed"
    assert x11.screenshot().max() == 0, "the window is still there"
    # Two pictures of the scene a second apart, both during control (the arrows drawn), that
    # differ in the scene (the hand moved) and in the corner's text (the tick).
    assert _is_scene(second), "the second screenshot does not show the scene"
    changed = np.abs(first.astype(int) - second.astype(int)).sum(axis=-1) > 30
    corner, values = changed[:60, :200], changed[:30, 50:200]  # the text; the tick's value
    assert changed.sum() - corner.sum() > 1000, f"{changed.sum()} pixels changed"
    assert values.sum() > 5, f"the tick in the corner did not change ({values.sum()} pixels)"


def test_closing_the_window_stops_the_trial_with_one_line(x11, display):
    process = _view(display, 10 * MAX_TICKS)  # no --exit: only the closed window ends it
    try:
        _wait_for_scene(x11, process)
        asked = x11.close_windows("MuJoCo")
        closed = time.monotonic()
        out, err = process.communicate(timeout=30)
        took = time.monotonic() - closed
    finally:
        if process.poll() is None:
            process.kill()
    assert asked, "no MuJoCo window on the display"
    assert process.returncode == 0, err
    assert err.strip() == "", err
    (line,) = out.splitlines()
    assert line.startswith("viewer closed at tick ") and line.endswith(": trial stopped"), line
    tick = int(line.split()[4].rstrip(":"))
    assert 1 <= tick < 10 * MAX_TICKS, line
    assert took < 15, f"{took:.1f} s from the close to the end"


class _SlowTexts:
    """MuJoCo's ``set_texts`` as it behaves: each call waits for the window's next frame."""

    def __init__(self, frame_s: float) -> None:
        self.frame_s, self.shown = frame_s, []

    def is_running(self) -> bool:
        return True

    def set_texts(self, texts) -> None:
        time.sleep(self.frame_s)
        self.shown.append(texts[3])


def test_the_corner_text_does_not_hold_up_the_ticks():
    """(No display.) A tick leaves its text and goes on; the thread shows the newest one."""
    handle = _SlowTexts(frame_s=0.1)
    texts = media_viewer._CornerText(handle)
    started = time.monotonic()
    for index in range(1, 51):
        texts.show("tick", str(index))
    assert time.monotonic() - started < 0.05, "a tick waited for a frame"
    assert texts.flush(timeout=5)
    texts.stop(timeout=5)
    assert handle.shown[-1] == "50" and len(handle.shown) < 5, handle.shown
