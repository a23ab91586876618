"""Two-contact grasp synthesis on the shipped shapes beyond the paper (or on objects of one's own):
a short batch per object and a contact sheet of its final grasps.

    python -m experiments.objects                          # mug, rounded_box, hex_bottle, egg
    python -m experiments.objects --object mug --trials 24 --seed 1
    python -m experiments.objects --object path/to/part.stl --set object.scale=0.001

Each object's run goes to OUT/<object> (OUT defaults to out/objects; a file object's folder is
its file's stem): trials.jsonl, summary.json, the figures, snapshots/ and contact_sheet.png, as
for any batch (graspsim.batch.runs); the command ends with a table of the objects' outcomes. Any
TrialConfig field can be set with ``--set NAME=VALUE`` or ``--config FILE.toml`` (a mesh's make in
its ``[object]`` table); the contacts are two.
"""

from __future__ import annotations

import sys
from pathlib import Path

from graspsim.batch.experiment import SEED_STRIDE, Experiment
from graspsim.batch.records import BatchError
from graspsim.batch.runs import run_batch
from graspsim.cli.batch_command import add_batch_arguments, report
from graspsim.cli.config_flags import config_from_args
from graspsim.cli.flags import executor_from_args
from graspsim.cli.parser import OneLineParser, object_name
from graspsim.model_files import SHIPPED_OBJECTS
from graspsim.user_objects import is_object_path

#: Trials per object by default: over 20, as issue 24's targets ask.
DEFAULT_TRIALS = 24
#: The objects run when none is given: the shipped shapes of issue 24's targets. The tapered cup
#: and flower pot (also shipped) are left to ``--object``: the default law cannot finish them
#: (``--law friction_end`` does; docs/results.md, "Objects beyond the paper").
DEFAULT_OBJECTS = ("mug", "rounded_box", "hex_bottle", "egg")


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.objects",
        description="Two-contact grasp synthesis (approx_null_space by default) on the shipped "
        "shapes (mug, rounded_box, hex_bottle, egg) or the objects given: a batch per object "
        "with a contact sheet of its final grasps, and a table of their outcomes.",
    )
    parser.add_argument(
        "--object",
        action="append",
        type=object_name,
        default=None,
        help="an object (a name, or a mesh .obj/.stl/.ply or MJCF .xml file); repeatable "
        f"(default: {', '.join(DEFAULT_OBJECTS)}; shipped too: "
        f"{', '.join(sorted(set(SHIPPED_OBJECTS) - set(DEFAULT_OBJECTS)))})",
    )
    add_batch_arguments(
        parser, f"trials per object (default {DEFAULT_TRIALS})", "out/objects/<object>"
    )
    return parser


def folder_name(name: str) -> str:
    """The run folder of an object: its name, or a file's stem."""
    return Path(name).stem if is_object_path(name) else name


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    objects = args.object or list(DEFAULT_OBJECTS)
    trials = args.trials or DEFAULT_TRIALS
    if trials > SEED_STRIDE:
        parser.error(f"argument --trials: at most {SEED_STRIDE} trials per run")
    root = args.out or Path("out") / "objects"
    executor = executor_from_args(parser, args)
    configs = {}
    for name in objects:
        # The object of the loop overrides --config's and --set's.
        args.set = [(k, v) for k, v in args.set if k != "object"] + [("object", name)]
        configs[name] = config_from_args(parser, args, contacts=2)
    rows = []
    for name, config in configs.items():
        out = root / folder_name(name)
        experiment = Experiment(folder_name(name), config, trials, args.seed)
        try:
            summary = run_batch(
                experiment,
                out,
                workers=args.workers,
                resume=args.resume,
                rerun=args.rerun,
                quiet=args.quiet,
                executor=executor,
                snapshots=True,  # the contact sheet is the point of this command
            )
        except BatchError as error:
            parser.error(str(error))
        print(report(summary, out))
        counts = summary["outcomes"]
        rows.append((folder_name(name), summary["trials"], counts, summary["lift"]))
    print(f"\n{'object':<16} trials  converged  held  other outcomes")
    for name, count, outcomes, lift in rows:
        others = ", ".join(f"{k} {v}" for k, v in outcomes.items() if v and k != "converged")
        converged = outcomes.get("converged", 0)
        print(
            f"{name:<16} {count:>6}  {converged:>4} ({100 * converged / count:3.0f} %)  "
            f"{lift['held']:>4}  {others or '-'}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
