"""A one-trial command (``experiments.trial``): the checks of its outputs before the trial, the
trial with its files, and the lines printed after it."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from graspsim.batch.reproduce import json_record
from graspsim.batch.settings import config_fields
from graspsim.files import write_atomically
from graspsim.trial import TrialConfig, TrialRecord, run_trial


def unwritable(path: Path) -> str | None:
    """Why ``path`` cannot be written as a new file, or None: a folder, an existing file (never
    overwritten), a missing or read-only folder. Nothing is created here (an interrupted trial
    leaves no empty file behind)."""
    if not str(path) or path.is_dir():
        return f"{path or repr('')} is a folder, not a file"
    if path.exists():
        return f"{path} exists: remove it or choose another name (it is not overwritten)"
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        return f"folder {parent} does not exist"
    if not os.access(parent, os.W_OK):
        return f"cannot write in folder {parent}"
    return None


def run_with_outputs(
    config: TrialConfig,
    seed: int,
    written: list[str],
    record_path: Path | None = None,
    trace_path: Path | None = None,
    video: Path | None = None,
    asked_video: Path | None = None,
) -> TrialRecord:
    """The trial, then the files asked for (each whole or not at all: :mod:`graspsim.files`),
    each named in ``written`` as it is written: the record as JSON, the rerun trace, the video
    (``video``, a GIF where ``asked_video`` wanted an mp4 and there is no ffmpeg)."""
    observers = []
    if video is not None:
        from graspsim.render import VideoObserver

        observers.append(VideoObserver())
    record = run_trial(config, seed, observers)
    if record_path:
        text = json.dumps(record.to_json(), indent=1, allow_nan=True) + "\n"
        write_atomically(record_path, text)
        written.append(f"record: {record_path}")
    if trace_path:
        from graspsim.recording import write_trace

        write_trace(record, config, trace_path)
        written.append(f"trace: {trace_path}  (open with: rerun {trace_path})")
    if video is not None:
        from graspsim.media.video import write_trial_video

        made = write_trial_video(observers[0], json_record(record), video, config.control_hz)
        written.append(
            "video: none (the trial stopped before control)"
            if made is None
            else f"video: {made}" + ("" if made == asked_video else " (no ffmpeg: a GIF)")
        )
    return record


def settings(config: TrialConfig) -> str:
    """The fields of ``config`` that differ from TrialConfig's defaults (object, contacts and
    law are in the report's first line)."""
    default = TrialConfig()
    shown = ("object", "contacts", "law")
    changed = [
        f"{name}={getattr(config, name)!r}"
        for name in config_fields()
        if name not in shown and getattr(config, name) != getattr(default, name)
    ]
    return ", ".join(changed)


def report(record: TrialRecord) -> str:
    """The lines printed about a finished trial."""
    lines = [
        f"{record.object} contacts={record.contacts} law={record.law}"
        f"{' (oracle curvature)' if record.oracle_curvature else ''} seed={record.seed}: "
        f"{record.outcome}{f' ({record.reason})' if record.reason else ''}"
        f" after {record.ticks} ticks",
        f"orientation {record.orientation_initial:.3f} -> {record.orientation_final:.3f} rad; "
        f"eps_f {record.eps_f_final:.3g}, eps_m {record.eps_m_final:.3g} (ground truth); "
        f"wall {record.wall_s:.2f} s",
    ]
    for number, attempt in enumerate(record.attempts, start=1):
        start, end = attempt["orientation_initial"], attempt["orientation_final"]
        lines.append(
            f"attempt {number}: {attempt['outcome']} after {attempt['ticks']} ticks, "
            f"orientation {start:.3f} -> {end:.3f} rad"
            + (f", after {attempt['transit_ticks']} ticks of regrasp" if number > 1 else "")
            + (f"; avoided {attempt['avoided']}" if attempt.get("avoided") else "")
        )
    if record.lift is not None:
        lift = record.lift
        epsilon = "n/a" if record.epsilon is None else f"{record.epsilon:.3g}"
        if lift["slip_m"] is None:
            outcome = f"NOT held ({lift.get('reason', 'lift test failed')})"
        else:
            held = "held" if lift["held"] else "NOT held"
            slip = f"{lift['slip_m'] * 1000:.1f} mm, {np.degrees(lift['slip_rad']):.1f} deg"
            outcome = f"{held} (slip {slip})"
        lines.append(f"validation: Ferrari-Canny epsilon {epsilon}; lift {outcome}")
    return "\n".join(lines)
