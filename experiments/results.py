"""Export the trial records of runs as one table, CSV or Parquet (the library:
:mod:`graspsim.batch.results`, which documents the columns).

    python -m experiments.results out/towel_roll_2 [OUT ...] --csv trials.csv
    python -m experiments.results out/towel_roll_2 --parquet history.parquet --history
    python -m experiments.results out/towel_roll_3_regrasps2 --csv attempts.csv --attempts
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from graspsim.batch.results import ResultsError, export, load, load_attempts, load_history
from graspsim.cli.parser import OneLineParser, output_path


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.results",
        description="Export the trial records of one or more runs as one table (one row per "
        "trial, nested fields flattened, each run's configuration as config_<field> columns), "
        "or their per-tick history in long format.",
    )
    parser.add_argument(
        "runs",
        nargs="+",
        type=Path,
        metavar="OUT",
        help="a run folder (e.g. out/towel_roll_2), its trials.jsonl, or a record JSON of "
        "`experiments.trial --out`",
    )
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument("--csv", type=output_path, metavar="FILE", help="write CSV here")
    target.add_argument(
        "--parquet", type=output_path, metavar="FILE", help="write Parquet here (pyarrow)"
    )
    parser.add_argument(
        "--history",
        action="store_true",
        help="export the per-tick history (run, seed, tick, eps_f_sensed, ...) instead of "
        "one row per trial",
    )
    parser.add_argument(
        "--attempts",
        action="store_true",
        help="export every attempt of every trial (run, seed, attempt, outcome, ticks, ...; "
        "a run with --regrasps) instead of one row per trial",
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="replace FILE if it exists (default: refuse)"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    fmt, path = ("csv", args.csv) if args.csv is not None else ("parquet", args.parquet)
    if path.is_dir():
        parser.error(f"{path} is a folder, not a file")
    if path.exists() and not args.overwrite:
        parser.error(f"{path} exists: pass --overwrite or choose another name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        parser.error(f"folder {parent} does not exist")
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            parser.error("--parquet needs pyarrow (pip install pyarrow), or use --csv")
    try:
        if args.history and args.attempts:
            parser.error("--history and --attempts exclude each other")
        if args.history:
            frame = load_history(args.runs)
        else:
            frame = load_attempts(args.runs) if args.attempts else load(args.runs)
        export(frame, path, fmt)
    except ResultsError as error:
        parser.error(str(error))
    except OSError as error:
        parser.error(f"cannot write {path}: {error.strerror or error}")
    except KeyboardInterrupt:
        print("\ninterrupted: nothing written", file=sys.stderr)
        return 130
    what = "ticks" if args.history else "attempts" if args.attempts else "trials"
    print(f"{len(frame)} {what} from {len(args.runs)} run(s) written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
