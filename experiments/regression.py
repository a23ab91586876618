"""The portable regression of the experiments, as a command.

    python -m experiments.regression                    # the suite's reduced runs, checked
    python -m experiments.regression --seed 3           # on another seed base (false alarms)
    python -m experiments.regression --set state_jitter=1e-12   # under a last-bit perturbation
    python -m experiments.regression --demonstrate      # planted regressions it must catch
    python -m experiments.regression --regenerate       # new references (from a checkout)

Each experiment of :data:`graspsim.batch.references.REGRESSION_EXPERIMENTS` runs its first
``--trials`` seeds (10, as ``tests/test_experiments_regression.py``) and five statistical checks
compare them with the reference run of ``tests/reference/`` (outcomes, near-target share, final
and initial orientation histograms, converged tick quartiles; :mod:`graspsim.batch.
regression_checks`: a check fires at p < 0.002, at most 1 % false alarms per experiment under
numerical noise). Where the platform fingerprint is the reference's, the records must also
match seed by seed; elsewhere the differing seeds are listed as information. The report is
printed and written to ``OUT/report.json``; the exit code is 1 if a check fired (0 otherwise,
2 for bad input).

``--demonstrate`` plants, one at a time, changes a regression must catch (the law's speed gain
halved; the contact tracking's sign flipped on the world x axis; the two-contact starts narrowed
to the old placement's 1.35-1.57 rad; collision avoidance off) and reports which checks fired for
each (:mod:`graspsim.batch.planted`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from graspsim.batch.planted import demonstrate
from graspsim.batch.records import BatchError
from graspsim.batch.references import (
    REFERENCE_TRIALS,
    REGRESSION_EXPERIMENTS,
    REGRESSION_TRIALS,
    NotACheckout,
    check_suite,
    regenerate,
)
from graspsim.batch.regression_checks import ALPHA
from graspsim.cli.config_flags import add_config_arguments
from graspsim.cli.flags import add_executor_arguments, add_workers_argument, executor_from_args
from graspsim.cli.parser import OneLineParser, output_path, positive_int
from graspsim.files import write_json
from graspsim.trial import TrialConfig

DEFAULT_OUT = Path("out/regression")


def build_parser() -> OneLineParser:
    """The command's flags (``python -m experiments.regression --help``)."""
    parser = OneLineParser(
        prog="python -m experiments.regression",
        description="The portable regression of the experiments' results: reduced runs checked "
        f"statistically against tests/reference/ (a check fires at p < {ALPHA}); "
        "--demonstrate shows it catching planted regressions, --regenerate writes new "
        "references.",
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--demonstrate",
        action="store_true",
        help="plant each of: speed gain halved, tracking sign flipped on x, narrowed starts, "
        "avoidance off; report which checks fire",
    )
    mode.add_argument(
        "--regenerate",
        action="store_true",
        help=f"rerun the reference runs ({REFERENCE_TRIALS} seeds of each experiment) and "
        "overwrite tests/reference/*.json of this checkout",
    )
    parser.add_argument(
        "--trials",
        type=positive_int,
        default=REGRESSION_TRIALS,
        help=f"seeds per experiment of the reduced run (default {REGRESSION_TRIALS})",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="base seed of the reduced runs (default 0, the reference's; another measures "
        "the false alarms of fully independent trials)",
    )
    parser.add_argument(
        "--only",
        metavar="NAME[,NAME]",
        default=None,
        help="check only these experiments (default all: " + ", ".join(REGRESSION_EXPERIMENTS),
    )
    parser.add_argument(
        "--out", type=output_path, default=DEFAULT_OUT, help=f"default {DEFAULT_OUT}"
    )
    add_workers_argument(parser, default=2)
    add_executor_arguments(parser)
    add_config_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    executor = executor_from_args(parser, args)
    names = _selected(parser, args.only)
    try:
        if args.regenerate:
            for path in regenerate(args.workers, executor):
                print(f"wrote {path}")
            return 0
        if args.demonstrate:
            report = {"demonstration": demonstrate(args.out, args.workers, executor, args.trials)}
            write_json(args.out / "demonstration.json", report)
            return 0
        configs = _configs(parser, names, args)
        report = check_suite(configs, args.out, args.workers, executor, args.trials, args.seed)
    except (BatchError, NotACheckout, OSError) as error:
        parser.error(str(error))
    return _print_report(report)


def _selected(parser: OneLineParser, only: str | None) -> list[str]:
    """The experiments ``--only`` names (all of them without it); a parser error for a name
    that is not one."""
    names = list(REGRESSION_EXPERIMENTS)
    if only:
        names = [n.strip() for n in only.split(",") if n.strip()]
        unknown = [n for n in names if n not in REGRESSION_EXPERIMENTS]
        if unknown:
            parser.error(f"argument --only: unknown experiment {unknown[0]!r}")
    return names


def _configs(
    parser: OneLineParser, names: list[str], args: argparse.Namespace
) -> dict[str, TrialConfig]:
    """Each experiment's configuration with the ``--config`` file's and the ``--set`` values
    over it; a parser error for a value it refuses."""
    overrides = dict(args.config or {})
    overrides.update(dict(args.set))
    configs = {}
    for name in names:
        try:
            configs[name] = dataclasses.replace(REGRESSION_EXPERIMENTS[name], **overrides)
        except (TypeError, ValueError) as error:
            parser.error(str(error))
    return configs


def _print_report(report: dict) -> int:
    """Print which experiments' checks fired; the exit code (1 if any check fired, else 0)."""
    fired = [e["experiment"] for e in report["experiments"] if e["fired"]]
    print(f"checks fired in {len(fired)} of {len(report['experiments'])} experiments")
    print(json.dumps({"fired": fired, "paired_ticks_fired": report["paired_ticks"]["fired"]}))
    return 1 if fired or report["paired_ticks"]["fired"] else 0


if __name__ == "__main__":
    sys.exit(main())
