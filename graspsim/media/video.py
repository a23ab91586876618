"""A trial's video: frames to an mp4 (H.264 through ffmpeg, from ``imageio-ffmpeg`` or the
``PATH``) or, without ffmpeg or for a ``.gif`` name, an animated GIF (Pillow), each frame labelled
with the seed, tick and time. Written atomically (:mod:`graspsim.files`); bad input or a failed
encoder is a :class:`~graspsim.media.snapshots.SnapshotError`.
"""

from __future__ import annotations

import io
import shutil
import subprocess
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from graspsim.files import write_atomically, write_with
from graspsim.media.snapshots import SnapshotError, font
from graspsim.render import VideoObserver

#: Video defaults: frames per second (with VideoObserver(every=5) at 50 Hz: twice real time).
FPS = 20


def label_frame(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` with ``text`` in its top-left corner on a dark box (a video's tick counter)."""
    image = Image.fromarray(np.asarray(frame, dtype=np.uint8))
    draw = ImageDraw.Draw(image)
    small = font(13)
    left, top, right, bottom = draw.textbbox((6, 4), text, font=small)
    draw.rectangle((left - 3, top - 2, right + 3, bottom + 2), fill=(0, 0, 0))
    draw.text((6, 4), text, fill=(255, 255, 255), font=small)
    return np.asarray(image)


def ffmpeg() -> str | None:
    """An ffmpeg executable (imageio-ffmpeg's, else one on the PATH), or None."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return shutil.which("ffmpeg")
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        return shutil.which("ffmpeg")


def video_path(path: Path) -> Path:
    """The file :func:`write_video` writes for ``path``: ``path`` itself for a ``.gif``, or an
    ``.mp4`` when ffmpeg is there; the ``.gif`` beside it for an ``.mp4`` without ffmpeg.
    SnapshotError for any other name."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise SnapshotError(f"a video is .mp4 or .gif, not {path.name!r}")
    if suffix == ".mp4" and ffmpeg() is None:
        return path.with_suffix(".gif")
    return path


def write_video(frames: Iterable[np.ndarray], path: Path, fps: float = FPS) -> Path:
    """Write ``frames`` (RGB uint8, one size) as a video at ``fps`` frames per second to
    :func:`video_path` of ``path``; returns the file written. SnapshotError without frames."""
    target = video_path(path)
    if target.suffix.lower() == ".mp4":
        _write_mp4(frames, target, fps)
    else:
        _write_gif(frames, target, fps)
    return target


def _write_gif(frames: Iterable[np.ndarray], path: Path, fps: float) -> None:
    images = [
        Image.fromarray(np.asarray(frame, dtype=np.uint8)).quantize(
            256, method=Image.Quantize.FASTOCTREE
        )
        for frame in frames
    ]
    if not images:
        raise SnapshotError("no frames to write")
    buffer = io.BytesIO()
    images[0].save(
        buffer,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000.0 / fps),
        loop=0,
    )
    write_atomically(path, buffer.getvalue())


def _write_mp4(frames: Iterable[np.ndarray], path: Path, fps: float) -> None:
    executable = ffmpeg()
    if executable is None:
        raise SnapshotError("no ffmpeg for an mp4 (pip install imageio-ffmpeg, or write a .gif)")
    iterator = iter(frames)
    first = next(iterator, None)
    if first is None:
        raise SnapshotError("no frames to write")
    write_with(path, lambda temporary: _encode_mp4(executable, first, iterator, temporary, fps))


def _encode_mp4(
    executable: str, first: np.ndarray, rest: Iterable[np.ndarray], path: Path, fps: float
) -> None:
    """Encode ``first`` and the ``rest`` of the frames with ffmpeg into ``path``; SnapshotError
    if ffmpeg fails."""
    height, width = first.shape[:2]
    command = [
        executable, "-loglevel", "error", "-y",
        "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", f"{fps}",
        "-i", "-",
        "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart",
        str(path),
    ]  # fmt: skip
    process = subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    assert process.stdin is not None
    try:
        for frame in _chain(first, rest):
            process.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
        process.stdin.close()
        error = process.stderr.read().decode(errors="replace") if process.stderr else ""
        if process.wait() != 0:
            raise SnapshotError(f"ffmpeg failed: {error.strip().splitlines()[-1:] or '?'}")
    finally:
        if process.poll() is None:
            process.kill()


def _chain(first: np.ndarray, rest) -> Iterable[np.ndarray]:
    yield first
    yield from rest


def write_trial_video(
    observer: VideoObserver, record: dict, path: Path, control_hz: float, fps: float = FPS
) -> Path | None:
    """The frames the ``observer`` kept of the trial of ``record``, each labelled with the seed,
    tick and trial time, written by :func:`write_video`; returns the file written
    (:func:`video_path` of ``path``), or None when the trial stopped before control (no
    frames, nothing written)."""
    states = observer.kept()
    if not states:
        return None
    seed, outcome = record.get("seed"), record.get("outcome")

    def labelled():
        for state, frame in zip(states, observer.frames(), strict=True):
            seconds = state.tick / control_hz
            yield label_frame(
                frame,
                f"seed {seed} ({outcome}): tick {state.tick}, {seconds:.2f} s; "
                "arrows: sensed normals",
            )

    return write_video(labelled(), path, fps)
