"""Run one grasp-synthesis trial headless and print what happened.

    python -m experiments.trial --object towel_roll --contacts 2 --law approx_null_space --seed 3 \\
        [--set speed_gain=0.02] [--config exp.toml] [--rerun trace.rrd] [--out record.json]
    python -m experiments.trial --from out/towel_roll_2 --seed 3 --rerun trace.rrd

Prints the outcome, controller ticks, initial and final hand orientation and the final
residuals (ground truth, eqs. 1-2), writes the record as JSON with ``--out`` and a rerun trace
with ``--rerun`` (open it with ``rerun trace.rrd``). Every TrialConfig field can be set with
``--set NAME=VALUE`` or a TOML ``--config`` file (see :mod:`graspsim.cli.config_flags` for the
precedence).

``--from OUT`` re-runs a trial of a finished batch: the configuration is OUT/run.json's (no
configuration flag may be given with it), the seed must be one of OUT/trials.jsonl, and the new
record is compared with the stored one, every field both hold but ``wall_s`` (and the batch's
``trace`` / ``trace_error`` notes); a field only one holds (the record schema changed since the
run) is named in a note, not compared. A match is said on stdout. A mismatch (the code changed
since the run, or the run's worker crashed) is one ``error:`` line on stderr naming the fields
that differ and exit code 1; the files asked for are still written, since they show what the
code does now.

Bad input is one error line and exit code 2, before anything is written; Ctrl-C is one line and
exit code 130, and leaves no file behind (each file is written to a temporary name beside it and
renamed into place).
"""

# ruff: noqa: E402 (the Ctrl-C guard below comes before the slow imports)

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path


def _interrupted_while_loading(signum, frame) -> None:
    print("\ninterrupted: nothing written", file=sys.stderr)
    os._exit(130)


if __name__ == "__main__":  # Ctrl-C while the modules load: one line, no traceback
    signal.signal(signal.SIGINT, _interrupted_while_loading)

import numpy as np

from graspsim.batch.records import RECORDS, BatchError, finite, read_records
from graspsim.batch.settings import config_fields, field_value
from graspsim.cli.config_flags import config_from_args, given_flags
from graspsim.cli.flags import add_trial_arguments
from graspsim.cli.parser import OneLineParser, output_path
from graspsim.files import write_atomically
from graspsim.trial import TrialConfig, TrialRecord, run_trial

#: Record fields a re-run is not expected to reproduce: the wall time, and what the batch adds
#: about its trace file.
NOT_COMPARED = ("wall_s", "trace", "trace_error", "snapshot_error")


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.trial",
        description="Run one grasp-synthesis trial of Platt, Grupen & Fagg (Sec. VII) headless.",
    )
    add_trial_arguments(parser, "trial seed (default 0; with --from, one of the run's seeds)")
    parser.add_argument(
        "--from",
        dest="from_run",
        type=output_path,
        metavar="OUT",
        help="re-run --seed of the batch in folder OUT with its configuration (OUT/run.json) "
        "and check the record against OUT/trials.jsonl; no configuration flag with it",
    )
    parser.add_argument(
        "--rerun", type=output_path, metavar="FILE.rrd", help="write a rerun trace here"
    )
    parser.add_argument(
        "--out", type=output_path, metavar="FILE.json", help="write the trial record (JSON) here"
    )
    parser.add_argument(
        "--video",
        type=output_path,
        metavar="FILE.mp4",
        help="render the control phase offscreen, every 5th tick at 20 fps (twice real time), "
        "the sensed normals as arrows: .mp4 (with ffmpeg, else a .gif beside it) or .gif",
    )
    return parser


def _writable(path: Path | None, parser: OneLineParser) -> None:
    """Refuse, before the trial runs, an output that cannot be written or would overwrite a file
    (nothing is created here: an interrupted trial leaves no empty file behind)."""
    if path is None:
        return
    if not str(path) or path.is_dir():
        parser.error(f"{path or repr('')} is a folder, not a file")
    if path.exists():
        parser.error(f"{path} exists: remove it or choose another name (it is not overwritten)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        parser.error(f"folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        parser.error(f"cannot write in folder {parent}")


def _configuration_flags(args) -> list[str]:
    """The configuration flags given on the command line (refused with ``--from``)."""
    given = [flag for flag, _ in given_flags(args).values()]
    if args.set:
        given.append("--set")
    if args.config is not None:
        given.append("--config")
    return given


def _from_run(parser: OneLineParser, args) -> tuple[TrialConfig, dict, list[str]]:
    """The configuration of run ``args.from_run``, the stored record of ``args.seed`` and the
    fields its run.json does not name (their defaults are used)."""
    out = args.from_run
    given = _configuration_flags(args)
    if given:
        parser.error(
            f"--from takes the configuration of {out / 'run.json'}: drop {', '.join(given)}"
        )
    run_path, records_path = out / "run.json", out / RECORDS
    if not out.is_dir():
        parser.error(f"--from {out}: not a folder")
    try:
        stored = json.loads(run_path.read_text())["config"]
        if not isinstance(stored, dict):
            raise TypeError
    except FileNotFoundError:
        parser.error(f"--from {out}: it has no run.json (not a batch run folder)")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError):
        parser.error(f"--from {out}: {run_path} is unreadable or has no configuration")
    try:
        values = {name: field_value(name, value) for name, value in stored.items()}
        config = TrialConfig(**values)
    except (TypeError, ValueError) as error:
        parser.error(f"--from {out}: {run_path}: {error}")
    missing = [name for name in config_fields() if name not in stored]
    try:
        records = {record["seed"]: record for record in read_records(records_path)}
    except BatchError as error:
        parser.error(f"--from {out}: {str(error).split('; refusing')[0]}")
    if args.seed not in records:
        held = f"{len(records)} seeds, {min(records)}..{max(records)}" if records else "none"
        parser.error(f"--from {out}: seed {args.seed} is not in {records_path} ({held})")
    return config, records[args.seed], missing


def differences(new: dict, stored: dict) -> list[str]:
    """The record fields (but :data:`NOT_COMPARED`) that both JSON records hold and in which
    they differ."""
    keys = (set(new) & set(stored)) - set(NOT_COMPARED)
    return sorted(key for key in keys if new[key] != stored[key])


def unmatched(new: dict, stored: dict) -> list[str]:
    """The record fields (but :data:`NOT_COMPARED`) only one of the records holds (a field the
    code added or dropped since the run): they cannot be compared."""
    return sorted((set(new) ^ set(stored)) - set(NOT_COMPARED))


def _json_record(record: TrialRecord) -> dict:
    """The record as ``trials.jsonl`` holds it (non-finite numbers as null, tuples as lists)."""
    return json.loads(json.dumps(finite(record.to_json(with_history=True)), allow_nan=False))


def main(argv: list[str] | None = None) -> int:
    if signal.getsignal(signal.SIGINT) is _interrupted_while_loading:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    parser = build_parser()
    args = parser.parse_args(argv)
    _writable(args.out, parser)
    _writable(args.rerun, parser)
    video = None
    video_errors: tuple[type[Exception], ...] = ()
    if args.video is not None:
        from graspsim.media.snapshots import SnapshotError
        from graspsim.media.video import video_path
        from graspsim.render import RenderError

        video_errors = (SnapshotError, RenderError)

        try:
            video = video_path(args.video)
        except SnapshotError as error:
            parser.error(f"--video: {error}")
        _writable(video, parser)
    stored = None
    if args.from_run is not None:
        config, stored, missing = _from_run(parser, args)
    else:
        config = config_from_args(parser, args)
        missing = []
    written = []
    try:
        observers = []
        if video is not None:
            from graspsim.render import VideoObserver

            observers.append(VideoObserver())
        record = run_trial(config, args.seed, observers)
        # The files first, then the report: a closed pipe on stdout must not lose them.
        if args.out:
            text = json.dumps(record.to_json(), indent=1, allow_nan=True) + "\n"
            write_atomically(args.out, text)
            written.append(f"record: {args.out}")
        if args.rerun:
            from graspsim.recording import write_trace

            write_trace(record, config, args.rerun)
            written.append(f"trace: {args.rerun}  (open with: rerun {args.rerun})")
        if video is not None:
            from graspsim.media.video import write_trial_video

            made = write_trial_video(observers[0], _json_record(record), video, config.control_hz)
            written.append(
                "video: none (the trial stopped before control)"
                if made is None
                else f"video: {made}" + ("" if made == args.video else " (no ffmpeg: a GIF)")
            )
    except KeyboardInterrupt:  # every file is written whole or not at all (graspsim.files)
        kept = "; ".join(written) if written else "nothing"
        print(f"\ninterrupted: {kept} written", file=sys.stderr)
        return 130
    except OSError as error:
        parser.error(f"cannot write {error.filename or 'the output'}: {error.strerror or error}")
    except video_errors as error:
        parser.error(f"--video: {error}")
    lines = [_report(record)]
    if settings := _settings(config):
        lines.append(f"settings (not the defaults): {settings}")
    lines.extend(written)
    mismatch = None
    if stored is not None:
        new = _json_record(record)
        changed = differences(new, stored)
        source = f"{args.from_run / RECORDS}"
        if changed:
            mismatch = (
                f"error: the re-run of seed {args.seed} does not reproduce its record in {source}"
                f" ({', '.join(changed)} differ; stored outcome {stored.get('outcome')}, "
                f"{stored.get('ticks')} ticks)"
                + ("; the files written show the re-run" if written else "")
            )
        else:
            lines.append(f"matches the stored record of seed {args.seed} in {source}")
        if only_one := unmatched(new, stored):
            lines.append(f"note: not compared (in one record only): {', '.join(only_one)}")
        if missing:
            lines.append(f"note: run.json names no {', '.join(missing)}: defaults used")
    try:
        print("\n".join(lines))
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. "| head -1": the files are written, stop printing quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    if mismatch:
        print(mismatch, file=sys.stderr)
        return 1
    return 0


def _settings(config: TrialConfig) -> str:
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


def _report(record) -> str:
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


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # before the trial started (imports, the flags)
        print("\ninterrupted: nothing written", file=sys.stderr)
        sys.exit(130)
