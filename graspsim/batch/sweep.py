"""The robustness sweep: how the closed loop degrades, one factor at a time away from the
defaults (the command over it: ``python -m experiments.robustness``).

    python -m experiments.robustness [--factors noise,friction] [--trials 20] [--law NAME]
        [--contacts 2,3] [--seed 0] [--workers W] [--out out/robustness] [--resume]

For the towel roll with 2 and 3 contacts (eq. 25 by default, ``--law`` for the others), each
factor of :data:`FACTORS` is set to each of its levels with every other factor at its default
(the perturbation models are documented in ``graspsim/trial/config.py`` and the modules named
there):

- ``noise``: the load cells' noise and offset σ times {0, 1, 3, 10} (``noise_scale``);
- ``drift``: the cells' offset drifting linearly after the tare at {0, 0.0003, 0.001, 0.003,
  0.01, 0.03} N/s (``bias_drift``; fault levels, not a data-sheet figure);
- ``threshold``: the force above which a finger counts as in contact, {0.05, 0.1, 0.2, 0.4} N
  (``contact_threshold``);
- ``dropout``: a share {0, 5, 20 %} of the cells' readings lost, the last one delivered again
  (``dropout``);
- ``friction``: the pads' μ {0.4, 0.7, 1.0} (``friction``; 1.0 is the model's);
- ``radius``: the object's cross-section times {0.7, 1.0, 1.3} (``object_scale``; in the
  simulated object and in the robot's model of it alike);
- ``mass``: the object's mass times {0.7, 1.0, 1.3} (``mass_scale``);
- ``rate``: the control rate {25, 50, 100} Hz. What is given in ticks (the timeout, the 25 ticks
  of convergence, of lost contact, the contact memory, the joint-limit stall) is scaled with the
  rate so that it lasts as long as at 50 Hz; ``graspsim/trial/termination.py``'s ``BLOCKED_TICKS``
  is a constant and is not.

Every cell (factor, level, contact count) is an ordinary batch of
:func:`graspsim.batch.runs.run_batch` (parallel on ``--workers`` processes, a progress bar, faults
recorded as ``unstable``, ``--resume`` continues it) in ``OUT/<factor>/<level>/<contacts>``.
The default level of every factor is the same configuration, the baseline: it runs once, in
``OUT/baseline/<contacts>``, and its row appears under every factor.

Outputs: ``OUT/robustness.csv`` and ``OUT/robustness.json`` (one row per cell: factor, level,
contacts, trials, converged, the converged share with its Wilson 95 % interval, median ticks and
seconds to convergence, median final orientation of the converged trials, the lift share of the
converged trials, the outcomes, the folder), written atomically; ``OUT/robustness_<factor>.png``
(converged share against level with the intervals, one line per contact count); and
``OUT/timing.json`` (wall time)."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from controllers import LAW_SPECS
from graspsim.batch.experiment import DEFAULT_LAW, Experiment
from graspsim.batch.pool import TrialRunner
from graspsim.batch.runs import run_batch
from graspsim.files import write_atomically, write_with
from graspsim.trial import TrialConfig

#: The object of the sweep (the paper's Experiments 1 and 2).
OBJECT = "towel_roll"
#: z of the two-sided 95 % normal quantile, for the Wilson interval.
Z95 = 1.959963984540054
#: The control rate every tick count of the defaults is meant for (Hz).
BASE_HZ = 50.0
#: TrialConfig fields counted in control ticks (scaled with the rate by the ``rate`` factor).
TICK_FIELDS = ("max_ticks", "converge_ticks", "lost_ticks", "memory_ticks", "limit_ticks")


def _with_rate(config: TrialConfig, hz: float) -> TrialConfig:
    """``config`` at ``hz``, every tick count scaled to last as long as at :data:`BASE_HZ`."""
    if hz == config.control_hz:
        return config
    # lost_ticks None is the force loop's count (TrialConfig.force_loop_settings).
    counts = {name: getattr(config, name) for name in TICK_FIELDS}
    counts["lost_ticks"] = config.force_loop_settings().lost_ticks
    ticks = {name: max(1, round(count * hz / config.control_hz)) for name, count in counts.items()}
    return dataclasses.replace(config, control_hz=hz, **ticks)


@dataclass(frozen=True)
class Factor:
    """One factor of the sweep: its levels, its default, and how a level changes a config."""

    name: str
    label: str
    levels: tuple[float, ...]
    default: float
    apply: Callable[[TrialConfig, float], TrialConfig]

    def config(self, base: TrialConfig, level: float) -> TrialConfig:
        """``base`` with this factor at ``level`` (``base`` itself at the default level)."""
        return base if level == self.default else self.apply(base, level)


def _field(name: str) -> Callable[[TrialConfig, float], TrialConfig]:
    return lambda config, level: dataclasses.replace(config, **{name: level})


#: The factors, in the table's order: name, axis label, levels, default level, what a level sets.
_FACTOR_TABLE = (
    ("noise", "load-cell noise and offset σ (× Nano17)", (0, 1, 3, 10), 1, "noise_scale"),
    (
        "drift",
        "offset drift after the tare (N/s)",
        (0, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2),
        0,
        "bias_drift",
    ),
    ("threshold", "contact threshold (N)", (0.05, 0.1, 0.2, 0.4), 0.1, "contact_threshold"),
    ("dropout", "share of readings lost", (0, 0.05, 0.2), 0, "dropout"),
    ("friction", "pad friction μ", (0.4, 0.7, 1.0), 1.0, "friction"),
    ("radius", "object cross-section (× 5 cm radius)", (0.7, 1.0, 1.3), 1.0, "object_scale"),
    ("mass", "object mass (× 0.2 kg)", (0.7, 1.0, 1.3), 1.0, "mass_scale"),
    ("rate", "control rate (Hz)", (25, 50, 100), 50, "control_hz"),
)
FACTORS: dict[str, Factor] = {
    name: Factor(
        name, label, levels, default, _with_rate if field == "control_hz" else _field(field)
    )
    for name, label, levels, default, field in _FACTOR_TABLE
}

#: Columns of the table, in order.
COLUMNS = (
    "factor",
    "level",
    "default",
    "contacts",
    "trials",
    "converged",
    "converged_share",
    "ci_low",
    "ci_high",
    "median_ticks",
    "median_seconds",
    "median_orientation_final",
    "lift_share",
    "outcomes",
    "folder",
)


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial share (95 % by default); (nan, nan) for no trials."""
    if trials <= 0:
        return math.nan, math.nan
    share = successes / trials
    scale = 1.0 + z * z / trials
    centre = (share + z * z / (2 * trials)) / scale
    half = z / scale * math.sqrt(share * (1 - share) / trials + z * z / (4 * trials * trials))
    # The bounds are exactly 0 and 1 when none or all succeed (rounding would put them a hair off,
    # on the wrong side of the share).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def level_name(level: float) -> str:
    """A level as a folder name and table entry: ``0.003``, ``1``, ``25``."""
    return f"{level:g}"


@dataclass(frozen=True)
class Cell:
    """One (factor, level, contacts) cell and the batch it reads."""

    factor: Factor
    level: float
    contacts: int
    config: TrialConfig
    folder: Path  # relative to OUT

    @property
    def baseline(self) -> bool:
        return self.level == self.factor.default


def plan(
    factors: Sequence[str], contacts: Sequence[int], base: Callable[[int], TrialConfig]
) -> list[Cell]:
    """The cells of a sweep over ``factors`` and ``contacts``; ``base(contacts)`` is the default
    configuration of a contact count."""
    cells = []
    for name in factors:
        factor = FACTORS[name]
        for level in factor.levels:
            for k in contacts:
                default = base(k)
                config = factor.config(default, level)
                if config == default:
                    folder = Path("baseline") / str(k)
                else:
                    folder = Path(name) / level_name(level) / str(k)
                cells.append(Cell(factor, level, k, config, folder))
    return cells


def _number(value) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def row(cell: Cell, summary: dict) -> dict:
    """The table's row of ``cell`` from its batch summary."""
    trials = summary["trials"]
    conv = summary["convergence"]
    converged = conv["converged"]
    low, high = wilson_interval(converged, trials)
    ticks = conv["ticks"]["median"]
    return {
        "factor": cell.factor.name,
        "level": cell.level,
        "default": cell.baseline,
        "contacts": cell.contacts,
        "trials": trials,
        "converged": converged,
        "converged_share": converged / trials if trials else None,
        "ci_low": _number(low),
        "ci_high": _number(high),
        "median_ticks": ticks,
        "median_seconds": None if ticks is None else ticks / cell.config.control_hz,
        "median_orientation_final": conv["orientation_final"]["median"],
        "lift_share": summary["lift"]["rate"],
        "outcomes": {name: n for name, n in summary["outcomes"].items() if n},
        "folder": cell.folder.as_posix(),
    }


def write_table(rows: list[dict], out: Path) -> list[Path]:
    """``OUT/robustness.csv`` and ``OUT/robustness.json``, each written atomically."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        outcomes = "; ".join(f"{name} {n}" for name, n in r["outcomes"].items())
        writer.writerow({**r, "outcomes": outcomes} | {k: "" for k in COLUMNS if r[k] is None})
    csv_path, json_path = out / "robustness.csv", out / "robustness.json"
    write_atomically(csv_path, buffer.getvalue())
    write_atomically(json_path, json.dumps(rows, indent=1, allow_nan=False) + "\n")
    return [csv_path, json_path]


def _nan(value: float | None) -> float:
    return math.nan if value is None else value


def write_figures(rows: list[dict], out: Path, law: str) -> list[Path]:
    """One figure per factor, ``OUT/robustness_<factor>.png``: the converged share against the
    level with its Wilson 95 % interval, one line per contact count. Levels are evenly spaced."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for name in dict.fromkeys(r["factor"] for r in rows):
        factor = FACTORS[name]
        ours = [r for r in rows if r["factor"] == name]
        levels = list(dict.fromkeys(r["level"] for r in ours))
        figure, axes = plt.subplots(figsize=(5.0, 3.4))
        for offset, k in zip((-0.04, 0.04), sorted({r["contacts"] for r in ours}), strict=False):
            line = sorted((r for r in ours if r["contacts"] == k), key=lambda r: r["level"])
            x = [levels.index(r["level"]) + offset for r in line]
            share = [_nan(r["converged_share"]) for r in line]
            low = [max(0.0, v - _nan(r["ci_low"])) for v, r in zip(share, line, strict=True)]
            high = [max(0.0, _nan(r["ci_high"]) - v) for v, r in zip(share, line, strict=True)]
            trials = "/".join(sorted({str(r["trials"]) for r in line}))
            axes.errorbar(
                x,
                share,
                yerr=[low, high],
                marker="o",
                capsize=3,
                label=f"{k} contacts ({trials} trials)",
            )
        labels = [level_name(v) + (" (default)" if v == factor.default else "") for v in levels]
        axes.set_xticks(range(len(levels)), labels)
        axes.set_xlabel(factor.label)
        axes.set_ylabel("converged share (Wilson 95 %)")
        axes.set_ylim(-0.03, 1.03)
        axes.set_xlim(-0.4, len(levels) - 0.6)
        axes.grid(alpha=0.3)
        axes.legend(fontsize=8, loc="best")
        axes.set_title(f"towel roll, {law}: {name}", fontsize=10)
        figure.tight_layout()
        path = out / f"robustness_{name}.png"
        write_with(path, lambda temporary, figure=figure: figure.savefig(temporary, dpi=110))
        plt.close(figure)
        paths.append(path)
    return paths


def run_sweep(
    cells: list[Cell],
    trials: int,
    out: Path,
    seed: int = 0,
    workers: int | None = None,
    resume: bool = False,
    quiet: bool = False,
    law: str = DEFAULT_LAW,
    executor: TrialRunner | None = None,
) -> list[dict]:
    """Run (or, with ``resume``, finish) every cell's batch and write the table and figures;
    returns the rows. A cell shared by several rows (the baseline) runs once. ``executor``: the
    trials' runner (default the process pool; :mod:`graspsim.batch.ray_executor` for Ray)."""
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    summaries: dict[Path, dict] = {}
    distinct = list(dict.fromkeys(cell.folder for cell in cells))
    for cell in cells:
        if cell.folder in summaries:
            continue
        if not quiet:
            print(
                f"cell {len(summaries) + 1}/{len(distinct)}: {cell.folder.as_posix()}",
                file=sys.stderr,
                flush=True,
            )
        name = f"{cell.factor.name}={level_name(cell.level)} k={cell.contacts}"
        if cell.baseline:
            name = f"baseline k={cell.contacts}"
        summaries[cell.folder] = run_batch(
            Experiment(name, cell.config, trials, seed),
            out / cell.folder,
            workers=workers,
            resume=resume,
            quiet=quiet,
            figures=False,
            executor=executor,
        )
    rows = [row(cell, summaries[cell.folder]) for cell in cells]
    write_table(rows, out)
    write_figures(rows, out, LAW_SPECS.label(law))
    wall = time.perf_counter() - start
    timing = {"wall_s_this_session": wall, "workers": workers, "cells": len(distinct)}
    write_atomically(out / "timing.json", json.dumps(timing, indent=1) + "\n")
    return rows


def row_line(r: dict) -> str:
    """A table row as the command prints it."""
    interval = "-" if r["ci_low"] is None else f"[{r['ci_low']:.2f}, {r['ci_high']:.2f}]"
    return (
        f"{r['factor']:9} {level_name(r['level']):>6} k={r['contacts']}: "
        f"{r['converged']}/{r['trials']} converged {interval}, median ticks "
        f"{r['median_ticks'] if r['median_ticks'] is not None else '-'}, lift "
        f"{'-' if r['lift_share'] is None else format(r['lift_share'], '.0%')}"
    )
