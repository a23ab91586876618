"""How the closed loop degrades: one factor at a time away from the defaults, on the towel roll
with 2 and 3 contacts (the sweep, its factors and its outputs: :mod:`graspsim.batch.sweep`).

    python -m experiments.robustness [--factors noise,friction] [--trials 20] [--law NAME]
        [--contacts 2,3] [--seed 0] [--workers W] [--out out/robustness] [--resume]

Writes OUT/robustness.{csv,json}, a figure per factor OUT/robustness_<factor>.png and
OUT/timing.json; every cell is a batch in its own folder (``--resume`` continues them). Bad
input: one error line, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from graspsim.batch.experiment import DEFAULT_LAW
from graspsim.batch.sweep import FACTORS, OBJECT, plan, row_line, run_sweep
from graspsim.cli.batch_command import guarded
from graspsim.cli.flags import (
    add_avoidance_argument,
    add_executor_arguments,
    add_law_argument,
    add_max_ticks_argument,
    add_workers_argument,
    executor_from_args,
)
from graspsim.cli.parser import OneLineParser, non_negative_int, output_path, positive_int
from graspsim.trial import TrialConfig


def _factor_list(value: str) -> list[str]:
    names = [name.strip() for name in value.split(",") if name.strip()]
    unknown = [name for name in names if name not in FACTORS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown factor {', '.join(unknown) or value!r} (known: {', '.join(FACTORS)})"
        )
    return list(dict.fromkeys(names))


def _contact_list(value: str) -> list[int]:
    try:
        counts = [int(v) for v in value.split(",") if v.strip()]
    except ValueError:
        counts = []
    if not counts or any(k not in (2, 3) for k in counts):
        raise argparse.ArgumentTypeError(f"contacts must be 2, 3 or 2,3, got {value!r}")
    return sorted(set(counts))


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.robustness",
        description="One factor at a time away from the defaults (towel roll, 2 and 3 contacts): "
        "load-cell noise, offset drift, contact threshold, dropped readings, pad friction, object "
        "radius and mass, control rate. Writes OUT/robustness.{csv,json} and a figure per factor.",
    )
    parser.add_argument(
        "--factors",
        type=_factor_list,
        default=list(FACTORS),
        help=f"comma-separated subset of {','.join(FACTORS)} (default: all)",
    )
    parser.add_argument("--trials", type=positive_int, default=20, help="trials per cell (20)")
    add_law_argument(parser, DEFAULT_LAW)
    parser.add_argument(
        "--contacts", type=_contact_list, default=[2, 3], help="contact counts (2,3)"
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="base seed, as in the experiments"
    )
    add_workers_argument(parser)
    parser.add_argument(
        "--out",
        type=output_path,
        default=Path("out/robustness"),
        help="output folder (out/robustness)",
    )
    parser.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    add_avoidance_argument(parser)
    add_max_ticks_argument(parser)
    add_executor_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)

    def base(contacts: int) -> TrialConfig:
        return TrialConfig(
            object=OBJECT,
            contacts=contacts,
            law=args.law,
            max_ticks=args.max_ticks,
            avoidance=not args.no_avoidance,
        )

    try:  # the law's parameters and outputs checked before any trial (one error line)
        base(args.contacts[0])
    except ValueError as error:
        parser.error(str(error))
    executor = executor_from_args(parser, args)
    start = time.perf_counter()
    rows = guarded(
        parser,
        args.out,
        lambda: run_sweep(
            plan(args.factors, args.contacts, base),
            args.trials,
            args.out,
            args.seed,
            args.workers,
            args.resume,
            args.quiet,
            args.law,
            executor=executor,
        ),
    )
    if rows is None:
        return 130
    for r in rows:
        print(row_line(r))
    print(
        f"written: {args.out / 'robustness.csv'}, {args.out / 'robustness.json'}, figures "
        f"{args.out}/robustness_<factor>.png ({time.perf_counter() - start:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
