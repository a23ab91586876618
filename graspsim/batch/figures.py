"""The experiments' figures (headless, matplotlib's Agg backend), to hold beside the paper's:

- ``orientation.png``: hand orientation before (a) and after (b) grasp synthesis, counts of trials
  per bin over [0, π/2] (Figs. 4 and 6); in (b) the converged trials are stacked under the others
  (the paper's operator-stopped trials are our palm collisions). Each panel's title says how many
  trials it counts (a trial without an orientation, a crashed one, is in neither). A run with
  regrasps (``--regrasps N``) shows three panels: (a) the first attempt's start, (b) the end of
  the first attempt, (c) the end after at most N regrasps.
- ``residuals.png``: mean true ε_f (a) and ε_m (b) against controller step over the converged
  trials (Figs. 5, 7 and 8: the paper averages the trials of the main peak), the step on a log
  axis so that the first few hundred steps, where the residuals fall, are not squeezed by the
  slowest trial. A trial's history is held at its final value once it has converged, up to the
  longest converged trial, and over ticks without a true grasp (a true contact flickering) at
  its previous value.

Both are written atomically (:func:`graspsim.files.write_atomically`).
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from graspsim.batch.summary import mean_residuals
from graspsim.files import write_atomically

TITLES = {
    "towel_roll": "towel roll",
    "squirt_bottle": "squirt bottle",
    "detergent_bottle": "detergent bottle",
}


def _title(summary: dict) -> str:
    name = TITLES.get(summary["object"], summary["object"])
    law = summary["law"].rsplit("/", 1)[-1]  # a file law: its file's name and NAME
    return f"{name}, {summary['contacts']} contacts, {law}"


def _save(figure: Figure, path: Path) -> Path:
    """Save ``figure`` as PNG atomically and close it."""
    buffer = io.BytesIO()
    try:
        figure.savefig(buffer, format="png", dpi=110)
    finally:
        plt.close(figure)
    write_atomically(path, buffer.getvalue())
    return path


def _trials(count: int) -> str:
    return f"{count} trial{'' if count == 1 else 's'}"


def orientation_plot(summary: dict) -> Figure:
    """Orientation histograms before and after, from ``summary['orientation']``."""
    orientation = summary["orientation"]
    edges = np.asarray(orientation["bin_edges"])
    centres, widths = (edges[:-1] + edges[1:]) / 2, np.diff(edges) * 0.9
    regrasp = summary.get("regrasp")
    # With regrasps: (a) the first attempt's start, (b) its end, (c) the end after the regrasps.
    panels = [("(b) after", orientation["final"], orientation["final_converged"])]
    initial = orientation["initial"]
    if regrasp:
        first = regrasp["orientation"]
        initial = first["initial"]
        panels = [
            ("(b) first attempt", first["first_final"], first["first_final_converged"]),
            (
                f"(c) within {regrasp['regrasps']} regrasps",
                orientation["final"],
                orientation["final_converged"],
            ),
        ]
    figure, axes = plt.subplots(
        1, 1 + len(panels), figsize=(4.5 * (1 + len(panels)), 3.6), sharey=True
    )
    axes[0].bar(centres, initial, widths, color="tab:grey")
    axes[0].set_title(f"(a) before: {_trials(int(np.sum(initial)))}")
    for axis, (label, final, final_converged) in zip(axes[1:], panels, strict=True):
        converged = np.asarray(final_converged)
        others = np.asarray(final) - converged
        axis.bar(centres, converged, widths, color="tab:blue", label="converged")
        axis.bar(centres, others, widths, bottom=converged, color="tab:orange", label="stopped")
        axis.set_title(f"{label}: {_trials(int(np.sum(final)))}, {int(converged.sum())} converged")
        axis.legend(loc="upper center" if regrasp else "upper left", frameon=False)
    for axis in axes:
        axis.set_xlim(edges[0], edges[-1])
        axis.set_xlabel("orientation (rad)")
    axes[0].set_ylabel("trials")
    axes[0].yaxis.set_major_locator(MaxNLocator(integer=True))
    notes = [
        f"{count} without {which} orientation"
        for count, which in (
            (orientation["missing_initial"], "a start"),
            (orientation["missing_final"], "a final"),
        )
        if count
    ]
    figure.suptitle(f"{_title(summary)}: {', '.join([_trials(summary['trials']), *notes])}")
    figure.tight_layout()
    return figure


def residuals_plot(summary: dict, records: list[dict]) -> Figure:
    """Mean true ε_f and ε_m against controller step (log axis) over the converged trials."""
    means = mean_residuals(records)
    figure, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for axis, key, label in zip(
        axes, ("eps_f", "eps_m"), ("(a) force residual ε_f", "(b) moment residual ε_m"), strict=True
    ):
        values = means[key]
        if values.size:
            axis.plot(np.arange(1, values.size + 1), values, color="tab:blue")
            axis.set_xscale("log")
            axis.set_xlim(1, max(values.size, 2))
            axis.set_xlabel("controller step (log scale)")
        else:
            axis.text(0.5, 0.5, "no converged trials", ha="center", transform=axis.transAxes)
            axis.set_xlabel("controller step")
        axis.set_title(label)
        axis.set_ylim(bottom=0)
    axes[0].set_ylabel("mean over converged trials")
    figure.suptitle(
        f"{_title(summary)}: {means['trials']} converged trial"
        f"{'' if means['trials'] == 1 else 's'} (true residuals)"
    )
    figure.tight_layout()
    return figure


def orientation_figure(summary: dict, path: Path) -> Path:
    """``orientation_plot`` written to ``path``."""
    return _save(orientation_plot(summary), path)


def residuals_figure(summary: dict, records: list[dict], path: Path) -> Path:
    """``residuals_plot`` written to ``path``."""
    return _save(residuals_plot(summary, records), path)


def write_figures(summary: dict, records: list[dict], out: Path) -> list[Path]:
    """Both figures into ``out`` (atomically; OSError if they cannot be written)."""
    out = Path(out)
    return [
        orientation_figure(summary, out / "orientation.png"),
        residuals_figure(summary, records, out / "residuals.png"),
    ]
