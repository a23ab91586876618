"""Two-contact grasp synthesis on the shipped shapes beyond the paper (or on objects of one's own):
a short batch per object and a contact sheet of its final grasps.

    python -m experiments.objects                          # mug, rounded_box, hex_bottle, egg
    python -m experiments.objects --object mug --trials 24 --seed 1
    python -m experiments.objects --object path/to/part.stl --set object.scale=0.001

Each object's run goes to OUT/<object> (OUT defaults to out/objects; a file object's folder is its
file's stem; ``_<law>``, ``_held``, ``_no_avoidance`` appended for a non-default run):
trials.jsonl, summary.json, the figures, snapshots/ and contact_sheet.png, as for any batch
(graspsim.batch.runs); the command ends with a table of the objects' outcomes
(:func:`format_table`): per object the grasps that converged **and held** in the lift (the headline
rate: converged means held, issue 30), the converged ones, those the table stopped
(:func:`blocked_by_table`) and the pad friction the law's end of the grasp assumed
(:func:`assumed_pad_friction`). Any TrialConfig field can be set with ``--set NAME=VALUE`` or
``--config FILE.toml`` (a mesh's make in its ``[object]`` table); the contacts are two.
"""

from __future__ import annotations

import inspect
import re
import sys
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from controllers import LAW_SPECS
from graspsim.batch.experiment import SEED_STRIDE, Experiment, variant_suffix
from graspsim.batch.records import RECORDS, BatchError, latest, read_records
from graspsim.batch.runs import run_batch
from graspsim.cli.batch_command import add_batch_arguments, report
from graspsim.cli.config_flags import config_from_args
from graspsim.cli.flags import executor_from_args
from graspsim.cli.parser import OneLineParser, object_name
from graspsim.model_files import SHIPPED_OBJECTS
from graspsim.trial import OUTCOMES, TrialConfig
from graspsim.user_objects import is_object_path

#: Trials per object by default: over 20, as issue 24's targets ask.
DEFAULT_TRIALS = 24
#: The objects run when none is given: the shipped shapes of issue 24's targets. The tapered cup
#: and flower pot (also shipped) are left to ``--object``: the default law cannot finish them
#: (``--law friction_end`` does; docs/results.md, "Objects beyond the paper").
DEFAULT_OBJECTS = ("mug", "rounded_box", "hex_bottle", "egg")
#: The table's geoms (models/table/table.xml): its top and its four legs. A world geom of a
#: ``blocked`` trial's pair ("robot geom/world geom", the avoidance's rows at their bound) that
#: is one of these is the table's; ``support_plane`` rows are not (held plane rows do not count
#: towards ``blocked``, docs/design.md section 7).
TABLE_GEOM = re.compile(r"table_(top|leg_[pm]{2})")
#: The law parameter of the friction-aware end of the grasp (controllers/friction_end.py).
PAD_FRICTION = "pad_friction"


@dataclass(frozen=True)
class ObjectRow:
    """One object's line of the table (:func:`object_row`)."""

    name: str
    trials: int
    #: Trials whose outcome is ``converged``.
    converged: int
    #: Converged trials whose lift test held the object (the headline: converged means held).
    held: int
    #: Trials the table stopped (:func:`blocked_by_table`).
    by_table: int
    #: The pad friction the law's end of the grasp assumed; None for a law without one.
    pad_friction: float | None
    #: Counts of the outcomes other than ``converged`` (the nonzero ones, in reporting order).
    others: dict[str, int]


def table_pairs(reason: str) -> list[str]:
    """The "robot geom/world geom" pairs of a stop's ``reason`` whose world geom is the table's
    (:data:`TABLE_GEOM`), in the reason's order."""
    pairs = [part.strip() for part in (reason or "").split(",")]
    return [p for p in pairs if "/" in p and TABLE_GEOM.fullmatch(p.rpartition("/")[2])]


def blocked_by_table(record: Mapping) -> bool:
    """Whether the table stopped the trial of ``record``: outcome ``blocked`` with a pair of the
    table among its reason's (``f3_tip_pad/table_top``; a block by the object's pairs alone is
    not the table's), or the collision stop ``table_collision`` (the robot touched the table)."""
    outcome = record.get("outcome")
    if outcome == "table_collision":
        return True
    return outcome == "blocked" and bool(table_pairs(str(record.get("reason") or "")))


def converged_and_held(record: Mapping) -> bool:
    """Converged, and its lift test held the object (a converged trial without a lift test, or
    whose test could not finish, is not held: the rule of the summary's ``lift.held``)."""
    lift = record.get("lift")
    return (
        record.get("outcome") == "converged" and isinstance(lift, dict) and bool(lift.get("held"))
    )


def assumed_pad_friction(law: str, law_params: Mapping[str, object]) -> float | None:
    """The pad friction in effect for ``law`` run with ``law_params`` (a TrialConfig's): the
    trial's ``law_params`` over the spec's ``closed_loop_params`` over the law function's default
    (the order a trial merges them in); None for a law without a ``pad_friction`` parameter."""
    spec = LAW_SPECS[law]
    parameter = inspect.signature(spec.law).parameters.get(PAD_FRICTION)
    if parameter is None:
        return None
    params = {**spec.closed_loop_params, **law_params}
    value = params.get(PAD_FRICTION, parameter.default)
    return None if value is inspect.Parameter.empty else float(value)


def planned_records(experiment: Experiment, records: Iterable[dict]) -> list[dict]:
    """The records a run's summary counts: of each planned seed the last record, by seed."""
    last = latest(records)
    return [last[seed] for seed in experiment.seeds() if seed in last]


def object_row(name: str, config: TrialConfig, records: Iterable[Mapping]) -> ObjectRow:
    """The table's row of object ``name`` run with ``config`` from its ``records`` (one per
    trial: :func:`planned_records`)."""
    records = list(records)
    outcomes = Counter(r["outcome"] for r in records)
    order = [*OUTCOMES, *sorted(set(outcomes) - set(OUTCOMES))]
    return ObjectRow(
        name=name,
        trials=len(records),
        converged=outcomes["converged"],
        held=sum(converged_and_held(r) for r in records),
        by_table=sum(blocked_by_table(r) for r in records),
        pad_friction=assumed_pad_friction(config.law, config.law_params),
        others={k: outcomes[k] for k in order if k != "converged" and outcomes[k]},
    )


def _count(count: int, total: int) -> str:
    rate = f"{100 * count / total:3.0f} %" if total else "  - %"
    return f"{count:>4} ({rate})"


#: The table's columns after the object's name: (header, width).
COLUMNS = (
    ("trials", 6),
    ("converged and held", 18),
    ("converged", 12),
    ("blocked by table", 16),
    ("pad_friction", 12),
)
#: The table's header (:func:`format_table`).
HEADER = f"{'object':<16} " + "  ".join(f"{h:>{w}}" for h, w in COLUMNS) + "  other outcomes"


def format_table(rows: Iterable[ObjectRow]) -> str:
    """The objects' table: per object its trials, the converged grasps the lift held (the
    headline rate), the converged ones, the trials the table stopped (``blocked`` against it or
    ``table_collision``), the pad friction the end of the grasp assumed ("-": the law has none)
    and the other outcomes."""
    lines = [HEADER]
    for row in rows:
        mu = "-" if row.pad_friction is None else f"{row.pad_friction:g}"
        others = ", ".join(f"{k} {v}" for k, v in row.others.items()) or "-"
        cells = (
            row.trials,
            _count(row.held, row.trials),
            _count(row.converged, row.trials),
            row.by_table,
            mu,
        )
        line = "  ".join(f"{c:>{w}}" for c, (_, w) in zip(cells, COLUMNS, strict=True))
        lines.append(f"{row.name:<16} {line}  {others}")
    return "\n".join(lines)


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.objects",
        description="Two-contact grasp synthesis (approx_null_space by default) on the shipped "
        "shapes (mug, rounded_box, hex_bottle, egg) or the objects given: a batch per object "
        "with a contact sheet of its final grasps, and a table of their outcomes: converged "
        "and held in the lift (the headline), converged, blocked by the table, and the pad "
        "friction the law's end of the grasp assumed ('-': the law has none).",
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
        parser, f"trials per object (default {DEFAULT_TRIALS})", "out/objects/<object>[_<law>]"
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
        # One folder per object and variant: a --law friction_end run does not meet the
        # default law's records of the same object (variant_suffix: _<law>, _held, ...).
        out = root / (folder_name(name) + variant_suffix(config))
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
        try:
            records = planned_records(experiment, read_records(out / RECORDS))
        except BatchError as error:
            parser.error(str(error))
        rows.append(object_row(folder_name(name), config, records))
    print("\n" + format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
