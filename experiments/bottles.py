"""Experiment 3 of the paper (Sec. VII C): two-contact grasp synthesis on the bottles.

    python -m experiments.bottles --object squirt          # 28 trials, Fig. 7
    python -m experiments.bottles --object detergent       # 31 trials, Fig. 8

Writes OUT/trials.jsonl, OUT/summary.json and the figures OUT/orientation.png and
OUT/residuals.png (OUT defaults to out/squirt_bottle or out/detergent_bottle); see
graspsim.batch.runs. Any TrialConfig field can be set with ``--set NAME=VALUE`` or ``--config
FILE.toml`` (see graspsim.cli.config_flags); OUT/run.json records the configuration the run used.
"""

from __future__ import annotations

import argparse
import sys

from graspsim.batch.experiment import Experiment
from graspsim.batch.experiment import experiment_name as name_of
from graspsim.cli.batch_command import add_batch_arguments, run_cli
from graspsim.cli.config_flags import StoreExplicit, config_from_args
from graspsim.cli.parser import OneLineParser

BOTTLES = {"squirt": "squirt_bottle", "detergent": "detergent_bottle"}
#: The paper's trial counts (Experiment 3).
DEFAULT_TRIALS = {"squirt_bottle": 28, "detergent_bottle": 31}


def bottle(value: str) -> str:
    """argparse type: squirt, detergent or their full object names."""
    name = BOTTLES.get(value, value)
    if name not in DEFAULT_TRIALS:
        raise argparse.ArgumentTypeError(
            f"unknown bottle {value!r} (known: squirt, detergent, squirt_bottle, detergent_bottle)"
        )
    return name


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.bottles",
        description="Two-contact grasp synthesis on the squirt and detergent bottles (Platt, "
        "Grupen & Fagg, Sec. VII, Experiment 3): many random starts, orientation histograms, "
        "mean residuals against controller step, force-closure and lift rates.",
    )
    parser.add_argument(
        "--object",
        action=StoreExplicit,
        type=bottle,
        required=True,
        help="squirt (Fig. 7) or detergent (Fig. 8)",
    )
    add_batch_arguments(
        parser,
        "number of trials (default 28 for squirt, 31 for detergent)",
        "out/squirt_bottle or out/detergent_bottle",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    config = config_from_args(parser, args)
    trials = args.trials or DEFAULT_TRIALS[args.object]
    return run_cli(parser, args, Experiment(name_of(config), config, trials, args.seed))


if __name__ == "__main__":
    sys.exit(main())
