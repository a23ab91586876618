"""The control laws side by side on the paper's experiments, on the same seeds (the command over
it: ``python -m experiments.compare``).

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

import json
from pathlib import Path

import numpy as np

from controllers import LAW_SPECS
from graspsim.batch.experiment import DEFAULT_LAW, SEED_STRIDE, Experiment
from graspsim.batch.pool import TrialRunner
from graspsim.batch.records import RECORDS
from graspsim.batch.runs import run_batch
from graspsim.files import write_atomically
from graspsim.trial import TrialConfig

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


def curvature_error(path: Path) -> dict:
    """Pooled over the trials in ``path`` (a ``trials.jsonl``), the per-tick median relative
    errors of the estimated shape operators (the history's ``curvature_error``): their median,
    and how many ticks had a curved contact to measure."""
    values = []
    for line in path.read_text().splitlines():
        history = json.loads(line).get("history") or {}
        values.extend(v for v in history.get("curvature_error", []) if v is not None)
    return {"median": float(np.median(values)) if values else None, "ticks": len(values)}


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


def row_name_clash(curvature: str, laws: tuple[str, ...]) -> str | None:
    """A row name two of the rows would share (a row and its folder are named by the law's
    spec), or None."""
    names = [row_name for row_name, _, _ in compared_rows(curvature, laws)]
    clash = sorted({n for n in names if names.count(n) > 1})
    return clash[0] if clash else None


def run_comparison(
    planned: list[tuple[str, str, str, str, TrialConfig]],
    out: Path,
    trials: int,
    seed: int,
    workers: int | None = None,
    resume: bool = False,
    quiet: bool = False,
    executor: TrialRunner | None = None,
) -> str:
    """Run (or, with ``resume``, finish) each planned row, ``(experiment, row name, law,
    curvature source, configuration)``, as a batch in ``out/<experiment>/<row name>``, and
    write ``out/compare.md`` and ``out/compare.json``; returns the Markdown table."""
    rows = []
    for name, row_name, law, curvature, config in planned:
        label = name if law == DEFAULT_LAW else f"{name}_{row_name}"
        summary = run_batch(
            Experiment(label, config, trials, seed),
            out / name / row_name,
            workers=workers,
            resume=resume,
            quiet=quiet,
            executor=executor,
        )
        rows.append(row(name, row_name, summary, law))
        if curvature == "estimated" and law == "null_space":
            error = curvature_error(out / name / row_name / RECORDS)
            rows[-1]["curvature_error_median"] = error["median"]
            rows[-1]["curvature_error_ticks"] = error["ticks"]
    table = markdown(rows, trials, seed)
    write_atomically(out / "compare.md", table.encode())
    write_atomically(out / "compare.json", (json.dumps(rows, indent=1) + "\n").encode())
    return table
