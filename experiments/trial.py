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

import os
import signal
import sys
from pathlib import Path


def _interrupted_while_loading(signum, frame) -> None:
    print("\ninterrupted: nothing written", file=sys.stderr)
    os._exit(130)


if __name__ == "__main__":  # Ctrl-C while the modules load: one line, no traceback
    signal.signal(signal.SIGINT, _interrupted_while_loading)

from graspsim.batch.records import RECORDS
from graspsim.batch.reproduce import check_lines, read_run
from graspsim.cli.config_flags import config_from_args, given_flags
from graspsim.cli.flags import add_trial_arguments
from graspsim.cli.one_trial import report, run_with_outputs, settings, unwritable
from graspsim.cli.parser import OneLineParser, output_path
from graspsim.trial import TrialConfig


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
    """Refuse, before the trial runs, an output that cannot be written or would overwrite a
    file."""
    if path is not None and (problem := unwritable(path)) is not None:
        parser.error(problem)


def _from_run(parser: OneLineParser, args) -> tuple[TrialConfig, dict, list[str]]:
    """The configuration of run ``args.from_run``, the stored record of ``args.seed`` and the
    fields its run.json does not name; no configuration flag may come with it."""
    out = args.from_run
    given = [flag for flag, _ in given_flags(args).values()]
    given += ["--set"] * bool(args.set) + ["--config"] * (args.config is not None)
    if given:
        parser.error(
            f"--from takes the configuration of {out / 'run.json'}: drop {', '.join(given)}"
        )
    try:
        return read_run(out, args.seed)
    except ValueError as error:
        parser.error(f"--from {out}: {error}")


def _video(parser: OneLineParser, args) -> tuple[Path | None, tuple[type[Exception], ...]]:
    """The video file of ``--video`` (a GIF beside it without ffmpeg), checked, and the errors
    that making it can raise; (None, ()) without ``--video``."""
    if args.video is None:
        return None, ()
    from graspsim.media.snapshots import SnapshotError
    from graspsim.media.video import video_path
    from graspsim.render import RenderError

    try:
        video = video_path(args.video)
    except SnapshotError as error:
        parser.error(f"--video: {error}")
    _writable(video, parser)
    return video, (SnapshotError, RenderError)


def main(argv: list[str] | None = None) -> int:
    if signal.getsignal(signal.SIGINT) is _interrupted_while_loading:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    parser = build_parser()
    args = parser.parse_args(argv)
    _writable(args.out, parser)
    _writable(args.rerun, parser)
    video, video_errors = _video(parser, args)
    stored, missing = None, []
    if args.from_run is not None:
        config, stored, missing = _from_run(parser, args)
    else:
        config = config_from_args(parser, args)
    written: list[str] = []
    try:  # the files first, then the report: a closed pipe on stdout must not lose them
        record = run_with_outputs(
            config, args.seed, written, args.out, args.rerun, video, asked_video=args.video
        )
    except KeyboardInterrupt:  # every file is written whole or not at all (graspsim.files)
        kept = "; ".join(written) if written else "nothing"
        print(f"\ninterrupted: {kept} written", file=sys.stderr)
        return 130
    except OSError as error:
        parser.error(f"cannot write {error.filename or 'the output'}: {error.strerror or error}")
    except video_errors as error:
        parser.error(f"--video: {error}")
    lines = [report(record)]
    if changed := settings(config):
        lines.append(f"settings (not the defaults): {changed}")
    lines.extend(written)
    mismatch = None
    if stored is not None:
        checked, mismatch = check_lines(
            record, stored, missing, args.seed, args.from_run / RECORDS, bool(written)
        )
        lines.extend(checked)
    try:
        print("\n".join(lines))
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. "| head -1": the files are written, stop printing quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    if mismatch:
        print(mismatch, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # before the trial started (imports, the flags)
        print("\ninterrupted: nothing written", file=sys.stderr)
        sys.exit(130)
