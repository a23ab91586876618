"""The control laws side by side on the paper's experiments, on the same seeds (the comparison,
its rows and its files: :mod:`graspsim.batch.comparison`).

    python -m experiments.compare [--trials 10] [--workers W] [--out out/compare]
        [--laws force,switching,approx_null_space,null_space] [--curvature oracle|estimated|both]
        [--experiments towel_roll_2,towel_roll_3,squirt_bottle,detergent_bottle]

Writes OUT/compare.md and OUT/compare.json; each (experiment, law) pair is an ordinary batch in
OUT/<experiment>/<law>/, so ``--resume`` continues an interrupted comparison. ``--laws`` also
takes installed laws by name and laws of one's own, ``module:NAME`` or ``path/to/file.py:NAME``
(controllers/registry.py), checked before any trial runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from controllers import LAW_SPECS
from controllers.registry import LawError
from graspsim.batch.comparison import (
    EXPERIMENTS,
    LAWS_COMPARED,
    compared_rows,
    row_name_clash,
    run_comparison,
)
from graspsim.batch.experiment import SEED_STRIDE
from graspsim.cli.batch_command import guarded
from graspsim.cli.config_flags import add_config_arguments, config_from_args
from graspsim.cli.flags import (
    add_avoidance_argument,
    add_executor_arguments,
    add_max_ticks_argument,
    add_workers_argument,
    executor_from_args,
)
from graspsim.cli.parser import OneLineParser, non_negative_int, output_path, positive_int


def _law_list(value: str) -> tuple[str, ...]:
    """argparse type: comma-separated laws, the paper's of ``LAWS_COMPARED`` (in the table's
    order), then any other law by name or reference (in the order given; loaded here, one error
    line if one cannot be)."""
    names = [name.strip() for name in value.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"no law in {value!r} (known: {', '.join(LAWS_COMPARED)})")
    others = []
    for name in names:
        if name in LAWS_COMPARED:
            continue
        try:
            law = LAW_SPECS.canonical(name)
            LAW_SPECS[law]
        except LawError as error:
            raise argparse.ArgumentTypeError(
                f"{error} (compared by name: {', '.join(LAWS_COMPARED)})"
            ) from None
        if law not in others:
            others.append(law)
    return (*(law for law in LAWS_COMPARED if law in names), *others)


def _experiment_list(value: str) -> tuple[str, ...]:
    """argparse type: a comma-separated subset of :data:`EXPERIMENTS` (in their order)."""
    names = [name.strip() for name in value.split(",") if name.strip()]
    unknown = [name for name in names if name not in EXPERIMENTS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown experiment {', '.join(unknown) or repr(value)} "
            f"(known: {', '.join(EXPERIMENTS)})"
        )
    return tuple(name for name in EXPERIMENTS if name in names)


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.compare",
        description="Compare the force, switching, approx_null_space and null_space (oracle "
        "curvature) laws on the towel roll (2 and 3 contacts) and both bottles, same seeds.",
    )
    parser.add_argument(
        "--trials", type=positive_int, default=10, help="trials per law and experiment (10)"
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="base seed, as in the experiments"
    )
    add_workers_argument(parser)
    parser.add_argument(
        "--out", type=output_path, default=Path("out/compare"), help="output folder (out/compare)"
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue an interrupted comparison in OUT"
    )
    parser.add_argument(
        "--laws",
        type=_law_list,
        default=LAWS_COMPARED,
        help=f"comma-separated laws to compare (default: {','.join(LAWS_COMPARED)}); also an "
        "installed law's name or one's own, MODULE:NAME or PATH.py:NAME",
    )
    parser.add_argument(
        "--experiments",
        type=_experiment_list,
        default=tuple(EXPERIMENTS),
        help=f"comma-separated experiments to run (default: {','.join(EXPERIMENTS)})",
    )
    parser.add_argument(
        "--curvature",
        choices=("oracle", "estimated", "both"),
        default="both",
        help="shape operators of the null_space law (eq. 7): the object's analytic ones "
        "(oracle), estimated from the sensed contacts (estimated), or a row of each (both, the "
        "default)",
    )
    add_avoidance_argument(parser)
    add_max_ticks_argument(parser)
    add_config_arguments(parser)
    add_executor_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.trials > SEED_STRIDE:  # before anything is created
        parser.error(f"argument --trials: at most {SEED_STRIDE} trials per run")
    # Every configuration first: a refused --set is one error line before any trial runs.
    planned = [
        (
            name,
            row_name,
            law,
            curvature,
            config_from_args(
                parser, args, object=obj, contacts=contacts, law=law, curvature=curvature
            ),
        )
        for name, (obj, contacts) in EXPERIMENTS.items()
        if name in args.experiments
        for row_name, law, curvature in compared_rows(args.curvature, args.laws)
    ]
    if clash := row_name_clash(args.curvature, args.laws):
        parser.error(
            f"--laws: two rows would be named {clash} (a row and its folder are named by the "
            "law's spec): give each law of one's own a LawSpec name of its own"
        )
    executor = executor_from_args(parser, args)
    table = guarded(
        parser,
        args.out,
        lambda: run_comparison(
            planned,
            args.out,
            args.trials,
            args.seed,
            args.workers,
            args.resume,
            args.quiet,
            executor,
        ),
    )
    if table is None:
        return 130
    print(table, end="")
    print(f"written: {args.out / 'compare.md'}, {args.out / 'compare.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
