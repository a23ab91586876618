"""The control laws side by side on the paper's experiments, on the same seeds.

    python -m experiments.compare [--trials 10] [--workers W] [--out out/compare]
        [--laws force,switching,approx_null_space,null_space] [--curvature oracle|estimated|both]
        [--experiments towel_roll_2,towel_roll_3,squirt_bottle,detergent_bottle]

Runs ``force`` (eq. 3), ``switching`` (eq. 18), ``approx_null_space`` (eq. 25, the paper's
experiments) and ``null_space`` (eq. 7, which needs the object's curvature: "oracle curvature")
on the towel roll with 2 and 3 contacts and on both bottles, trial seeds 0..N-1 for every pair, and
writes OUT/compare.md and OUT/compare.json (outcomes, median ticks to convergence, final true
residuals, Ferrari-Canny ε, lift rate). Each (experiment, law) pair is an ordinary batch in
OUT/<experiment>/<law>/ (trials.jsonl, summary.json, figures), so ``--resume`` continues an
interrupted comparison.

``--curvature`` says where ``null_space`` gets its shape operators: the object's analytic ones
("oracle", row ``null_space``), estimated from the sensed contacts ("estimated", row
``null_space_estimated``, with the estimate's median relative error against the analytic
operator under the table), or both rows (the default).

``--laws`` also takes installed laws by name and laws of one's own, ``module:NAME`` or
``path/to/file.py:NAME`` (controllers/registry.py; e.g. ``--laws
force,approx_null_space,~/laws/scheduled.py:SPEC``): each is a row named by its spec's name, after
the paper's laws, checked before any trial runs. ``--experiments`` runs a subset of the four.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from controllers import LAW_SPECS
from controllers.registry import LawError
from graspsim.batch.experiment import DEFAULT_LAW, SEED_STRIDE, Experiment
from graspsim.batch.records import RECORDS, BatchError
from graspsim.batch.runs import run_batch
from graspsim.cli.config_flags import add_config_arguments, config_from_args
from graspsim.cli.flags import (
    add_avoidance_argument,
    add_executor_arguments,
    add_max_ticks_argument,
    add_workers_argument,
    executor_from_args,
)
from graspsim.cli.parser import OneLineParser, non_negative_int, output_path, positive_int
from graspsim.files import write_atomically

LAWS_COMPARED = ("force", "switching", "approx_null_space", "null_space")
#: The null-space law's rows: its curvature source and the row's name (its batch folder).
CURVATURE_ROWS = {"oracle": "null_space", "estimated": "null_space_estimated"}
LABELS = {
    "force": "force (eq. 3)",
    "switching": "switching (eq. 18)",
    "approx_null_space": "approx_null_space (eq. 25)",
    "null_space": "null_space (eq. 7, oracle curvature)",
    "null_space_estimated": "null_space (eq. 7, estimated curvature)",
}
EXPERIMENTS = {
    "towel_roll_2": ("towel_roll", 2),
    "towel_roll_3": ("towel_roll", 3),
    "squirt_bottle": ("squirt_bottle", 2),
    "detergent_bottle": ("detergent_bottle", 2),
}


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


def curvature_error(path: Path) -> dict:
    """Pooled over the trials in ``path`` (a ``trials.jsonl``), the per-tick median relative
    errors of the estimated shape operators (the history's ``curvature_error``): their median,
    and how many ticks had a curved contact to measure."""
    values = []
    for line in path.read_text().splitlines():
        history = json.loads(line).get("history") or {}
        values.extend(v for v in history.get("curvature_error", []) if v is not None)
    return {"median": float(np.median(values)) if values else None, "ticks": len(values)}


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


def row(experiment: str, law: str, summary: dict, reference: str | None = None) -> dict:
    """One line of the table from a batch summary (``law``: the row's name, a law or
    ``null_space_estimated``; ``reference``: the law the row ran, for its label)."""
    conv = summary["convergence"]
    unsupported = [
        reason
        for reason in summary["reasons"]
        if "shape_operators" in reason or "needs surface curvature" in reason
    ]
    return {
        "experiment": experiment,
        "law": law,
        "label": label(law, reference or law),
        "trials": summary["trials"],
        "outcomes": {k: v for k, v in summary["outcomes"].items() if v},
        "converged": conv["converged"],
        "median_ticks": conv["ticks"]["median"],
        "eps_f_final_median": conv["eps_f_final"]["median"],
        "eps_m_final_median": conv["eps_m_final"]["median"],
        "epsilon_median": summary["force_closure"]["epsilon"]["median"],
        "force_closure_rate": summary["force_closure"]["rate"],
        "lift_rate": summary["lift"]["rate"],
        "orientation_final_median": conv["orientation_final"]["median"],
        "note": "the trial gives the law no shape operators: every trial fails"
        if unsupported
        else "",
    }


def label(row_name: str, law: str) -> str:
    """A row's label: the paper's law and its equation, or another law's name and the equation
    its spec gives."""
    if row_name in LABELS:
        return LABELS[row_name]
    return f"{row_name} ({LAW_SPECS[law].equation})"


def _cell(value, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def markdown(rows: list[dict], trials: int, seed: int) -> str:
    seeds = f"seeds {seed * SEED_STRIDE}..{seed * SEED_STRIDE + trials - 1}"
    lines = [
        f"Laws compared on the same {trials} trials per experiment ({seeds}); ε_f, ε_m: median "
        "final true residuals of the converged trials; ε: median Ferrari-Canny quality of the "
        "converged grasps; FC and lift: share of converged trials in force closure / holding the "
        "object in the lift test. Made by `python -m experiments.compare`.",
        "",
        "| experiment | law | converged | outcomes | median ticks | ε_f | ε_m | ε | FC | lift |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        outcomes = ", ".join(f"{k} {v}" for k, v in r["outcomes"].items())
        lines.append(
            f"| {r['experiment']} | {r['label']} | {r['converged']}/{r['trials']} | {outcomes} "
            f"| {_cell(r['median_ticks'], '.0f')} | {_cell(r['eps_f_final_median'], '.2g')} "
            f"| {_cell(r['eps_m_final_median'], '.2g')} | {_cell(r['epsilon_median'], '.3f')} "
            f"| {_cell(r['force_closure_rate'], '.0%')} | {_cell(r['lift_rate'], '.0%')} |"
        )
    errors = [r for r in rows if r.get("curvature_error_ticks")]
    if errors:
        lines.append("")
        lines.extend(
            f"Estimated curvature, {r['experiment']}: median relative error "
            f"|Ŝ − S|_F / |S|_F against the analytic shape operator "
            f"{_cell(r['curvature_error_median'], '.0%')} over {r['curvature_error_ticks']} ticks "
            "with a curved contact."
            for r in errors
        )
    notes = sorted({(r["label"], r["note"]) for r in rows if r["note"]})
    if notes:
        lines.append("")
        lines.extend(f"Note: {label}: {note}." for label, note in notes)
    return "\n".join(lines) + "\n"


def compared_rows(
    curvature: str, laws: tuple[str, ...] = LAWS_COMPARED
) -> list[tuple[str, str, str]]:
    """(row name, law, curvature source) of each row of an experiment: the ``laws`` (a law of
    one's own named by :meth:`controllers.registry.LawRegistry.label`), the null-space law once
    per curvature source asked for."""
    rows = []
    for law in laws:
        if law != "null_space":
            rows.append((LAW_SPECS.label(law), law, "oracle"))
            continue
        for source in ("oracle", "estimated"):
            if curvature in (source, "both"):
                rows.append((CURVATURE_ROWS[source], law, source))
    return rows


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
    rows_named = [row_name for row_name, _, _ in compared_rows(args.curvature, args.laws)]
    if clash := sorted({n for n in rows_named if rows_named.count(n) > 1}):
        parser.error(
            f"--laws: two rows would be named {clash[0]} (a row and its folder are named by the "
            "law's spec): give each law of one's own a LawSpec name of its own"
        )
    executor = executor_from_args(parser, args)
    rows = []
    try:
        for name, row_name, law, curvature, config in planned:
            label = name if law == DEFAULT_LAW else f"{name}_{row_name}"
            summary = run_batch(
                Experiment(label, config, args.trials, args.seed),
                args.out / name / row_name,
                workers=args.workers,
                resume=args.resume,
                quiet=args.quiet,
                executor=executor,
            )
            rows.append(row(name, row_name, summary, law))
            if curvature == "estimated" and law == "null_space":
                error = curvature_error(args.out / name / row_name / RECORDS)
                rows[-1]["curvature_error_median"] = error["median"]
                rows[-1]["curvature_error_ticks"] = error["ticks"]
        table = markdown(rows, args.trials, args.seed)
        write_atomically(args.out / "compare.md", table.encode())
        write_atomically(args.out / "compare.json", (json.dumps(rows, indent=1) + "\n").encode())
    except BatchError as error:
        parser.error(str(error))
    except OSError as error:
        parser.error(f"cannot write in --out {args.out}: {error.strerror or error}")
    except KeyboardInterrupt:
        print(
            "\ninterrupted: finished trials are kept; continue with the same command and --resume",
            file=sys.stderr,
        )
        return 130
    print(table, end="")
    print(f"written: {args.out / 'compare.md'}, {args.out / 'compare.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
