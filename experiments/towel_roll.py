"""Experiments 1 and 2 of the paper (Sec. VII A-B): grasp synthesis on the upright towel roll.

    python -m experiments.towel_roll --contacts 2          # 58 trials, Figs. 4 and 5
    python -m experiments.towel_roll --contacts 3          # 40 trials, Fig. 6
    python -m experiments.towel_roll --set speed_gain=0.02 --out out/towel_roll_2_gain_002

Writes OUT/trials.jsonl, OUT/summary.json and the figures OUT/orientation.png and
OUT/residuals.png (OUT defaults to out/towel_roll_2 or out/towel_roll_3); see graspsim.batch.runs.
Any TrialConfig field can be set with ``--set NAME=VALUE`` or ``--config FILE.toml`` (see
graspsim.cli.config_flags); OUT/run.json records the configuration the run used.
"""

from __future__ import annotations

import sys

from graspsim.batch.experiment import Experiment
from graspsim.batch.experiment import experiment_name as name_of
from graspsim.cli.batch_command import add_batch_arguments, run_cli
from graspsim.cli.config_flags import StoreExplicit, config_from_args
from graspsim.cli.parser import OneLineParser

#: The paper ran 58 two-contact trials (Fig. 4); it does not give the count for three contacts
#: (Fig. 6), so we run 40.
DEFAULT_TRIALS = {2: 58, 3: 40}


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.towel_roll",
        description="Grasp synthesis on the upright towel roll (Platt, Grupen & Fagg, Sec. VII, "
        "Experiments 1 and 2): many random starts, orientation histograms before and after, "
        "mean residuals against controller step, force-closure and lift rates.",
    )
    parser.add_argument(
        "--contacts",
        action=StoreExplicit,
        type=int,
        choices=(2, 3),
        default=2,
        help="2: F1+F2 as one virtual finger against F3 (Exp. 1, Figs. 4-5); "
        "3: tripod (Exp. 2, Fig. 6). Default 2",
    )
    add_batch_arguments(
        parser,
        "number of trials (default 58 for 2 contacts, 40 for 3)",
        "out/towel_roll_2 or out/towel_roll_3",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    config = config_from_args(parser, args, object="towel_roll")
    trials = args.trials or DEFAULT_TRIALS[config.contacts]
    return run_cli(parser, args, Experiment(name_of(config), config, trials, args.seed))


if __name__ == "__main__":
    sys.exit(main())
