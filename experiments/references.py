"""The regression references of ``tests/test_experiments_regression.py``: reduced runs of every
experiment under both procedures, and their regeneration.

    python -m experiments.batch --regenerate-references
"""

from __future__ import annotations

import sys
from pathlib import Path

from experiments.batch import run_batch
from experiments.cli import (
    OneLineParser,
    add_executor_arguments,
    add_workers_argument,
    executor_from_args,
)
from experiments.pool import TrialRunner
from experiments.records import RECORDS, latest, read_records, write_json
from experiments.summary import Experiment
from graspsim.trial import TrialConfig

REFERENCE_DIR = Path(__file__).resolve().parent.parent / "tests" / "reference"

#: The reduced runs of tests/test_experiments_regression.py: seeds 0..REGRESSION_TRIALS-1.
REGRESSION_TRIALS = 10
REGRESSION_EXPERIMENTS = {
    "towel_roll_2": TrialConfig(object="towel_roll", contacts=2),
    "towel_roll_3": TrialConfig(object="towel_roll", contacts=3),
    "squirt_bottle": TrialConfig(object="squirt_bottle", contacts=2),
    "detergent_bottle": TrialConfig(object="detergent_bottle", contacts=2),
    "towel_roll_2_no_avoidance": TrialConfig(object="towel_roll", contacts=2, avoidance=False),
    "towel_roll_3_no_avoidance": TrialConfig(object="towel_roll", contacts=3, avoidance=False),
    "squirt_bottle_no_avoidance": TrialConfig(object="squirt_bottle", avoidance=False),
    "detergent_bottle_no_avoidance": TrialConfig(object="detergent_bottle", avoidance=False),
}


def regression_experiment(name: str) -> Experiment:
    return Experiment(name, REGRESSION_EXPERIMENTS[name], REGRESSION_TRIALS, seed=0)


def reference_of(summary: dict, records: list[dict]) -> dict:
    """What a regression reference keeps of a reduced run."""
    by_seed = latest(records)
    ordered = [by_seed[seed] for seed in sorted(by_seed)]
    return {
        "experiment": summary["experiment"],
        "regenerate": "python -m experiments.batch --regenerate-references",
        "bin_edges": summary["orientation"]["bin_edges"],
        "initial": summary["orientation"]["initial"],
        "final": summary["orientation"]["final"],
        "outcomes": summary["outcomes"],
        "trials": [
            {
                "seed": r["seed"],
                "outcome": r["outcome"],
                "ticks": r["ticks"],
                "orientation_final": r.get("orientation_final"),
            }
            for r in ordered
        ],
    }


def run_regression(
    name: str, out: Path, workers: int = 2, executor: TrialRunner | None = None
) -> tuple[dict, list[dict]]:
    """A reduced run into ``out`` (no figures); returns (summary, records)."""
    summary = run_batch(
        regression_experiment(name),
        out,
        workers=workers,
        quiet=True,
        figures=False,
        executor=executor,
    )
    return summary, read_records(Path(out) / RECORDS)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m experiments.batch",
        description="The experiments' batch runner. Run experiments with experiments.towel_roll, "
        "experiments.bottles or experiments.compare; this command regenerates the regression "
        "references in tests/reference/ of the repository.",
    )
    parser.add_argument(
        "--regenerate-references",
        action="store_true",
        help=f"rerun the reduced runs (seeds 0..{REGRESSION_TRIALS - 1} of each experiment) "
        "and overwrite tests/reference/*.json",
    )
    add_workers_argument(parser)
    add_executor_arguments(parser)
    args = parser.parse_args(argv)
    if not args.regenerate_references:
        parser.error("nothing to do: pass --regenerate-references (see --help)")
    executor = executor_from_args(parser, args)
    import tempfile

    REFERENCE_DIR.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in REGRESSION_EXPERIMENTS:
            summary, records = run_regression(name, Path(tmp) / name, args.workers, executor)
            path = REFERENCE_DIR / f"{name}.json"
            write_json(path, reference_of(summary, records))
            print(
                f"{path}: outcomes {summary['outcomes']}, final {summary['orientation']['final']}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
