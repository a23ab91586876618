"""Run one grasp-synthesis trial headless and print what happened.

    python -m experiments.trial --object towel_roll --contacts 2 --law approx_null_space --seed 3 \\
        [--rerun trace.rrd] [--out record.json]

Prints the outcome, controller ticks, initial and final hand orientation and the final residuals
(ground truth, eqs. 1-2), writes the record as JSON with ``--out`` and a rerun trace with
``--rerun`` (open it with ``rerun trace.rrd``).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

from controllers import LAWS
from experiments.cli import (
    OneLineParser,
    add_avoidance_argument,
    add_max_ticks_argument,
    non_negative_int,
    object_name,
    output_path,
    positive_float,
)
from graspsim.trial import TrialConfig, run_trial


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.trial",
        description="Run one grasp-synthesis trial of Platt, Grupen & Fagg (Sec. VII) headless.",
    )
    parser.add_argument(
        "--object",
        type=object_name,
        default="towel_roll",
        help="towel_roll (default), squirt_bottle (squirt) or detergent_bottle (detergent)",
    )
    parser.add_argument(
        "--contacts",
        type=int,
        choices=(2, 3),
        default=2,
        help="2: F1+F2 as one virtual finger against F3 (Exp. 1, 3); 3: tripod (Exp. 2)",
    )
    parser.add_argument(
        "--law",
        choices=sorted(LAWS),
        default="approx_null_space",
        help="grasp control law (default approx_null_space, eq. 25, the paper's experiments)",
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, help="trial seed (default 0)")
    add_max_ticks_argument(parser)
    parser.add_argument(
        "--rate", type=positive_float, default=50.0, help="controller rate in Hz (default 50)"
    )
    parser.add_argument(
        "--force",
        type=positive_float,
        default=1.0,
        help="inward normal force setpoint per fingertip in N (default 1)",
    )
    parser.add_argument("--no-noise", action="store_true", help="ideal load cells (no noise/bias)")
    parser.add_argument(
        "--free-object",
        action="store_true",
        help="the object stands free during synthesis instead of being held in place",
    )
    add_avoidance_argument(parser)
    parser.add_argument("--rerun", type=output_path, help="write a rerun trace (.rrd) here")
    parser.add_argument("--out", type=output_path, help="write the trial record (JSON) here")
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


def _write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then rename it into place: a kill
    leaves either no file or the whole one."""
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def _config(args) -> TrialConfig:
    return TrialConfig(
        object=args.object,
        contacts=args.contacts,
        law=args.law,
        control_hz=args.rate,
        max_ticks=args.max_ticks,
        force_setpoint=args.force,
        noise=not args.no_noise,
        hold_object=not args.free_object,
        avoidance=not args.no_avoidance,
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _writable(args.out, parser)
    _writable(args.rerun, parser)
    try:
        config = _config(args)
    except ValueError as error:
        parser.error(str(error))
    record = run_trial(config, args.seed)
    # The files first, then the report: a closed pipe on stdout must not lose them.
    written = []
    if args.out:
        _write_atomically(args.out, json.dumps(record.to_json(), indent=1, allow_nan=True) + "\n")
        written.append(f"record: {args.out}")
    if args.rerun:
        from graspsim.recording import write_trace

        temporary = args.rerun.with_name(f".{args.rerun.stem}.tmp{args.rerun.suffix}")
        write_trace(record, config, temporary)
        os.replace(temporary, args.rerun)
        written.append(f"trace: {args.rerun}  (open with: rerun {args.rerun})")
    try:
        print(_report(record))
        for line in written:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. "| head -1": the files are written, stop printing quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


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
    sys.exit(main())
