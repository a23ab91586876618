"""A batch command's command line: the flags every batch command shares
(:func:`add_batch_arguments`), the run (:func:`run_cli`: errors as one line and exit code 2,
Ctrl-C as one line and 130; :func:`guarded` for a command that runs several batches) and its
terminal report (:func:`report`)."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from graspsim.batch.experiment import DEFAULT_LAW, SEED_STRIDE, Experiment
from graspsim.batch.records import RECORDS, BatchError
from graspsim.batch.runs import run_batch
from graspsim.cli.config_flags import add_config_arguments
from graspsim.cli.flags import (
    add_avoidance_argument,
    add_curvature_argument,
    add_executor_arguments,
    add_law_argument,
    add_max_ticks_argument,
    add_object_hold_arguments,
    add_regrasps_argument,
    add_workers_argument,
    executor_from_args,
)
from graspsim.cli.parser import OneLineParser, non_negative_int, output_path, positive_int

T = TypeVar("T")

#: What a command that runs several batches says on Ctrl-C.
INTERRUPTED = "\ninterrupted: finished trials are kept; continue with the same command and --resume"


def guarded(parser: OneLineParser, out: Path, run: Callable[[], T]) -> T | None:
    """``run()``, batches into ``out``, its failures one line and exit code 2 (a BatchError as
    it says, an OSError as "cannot write in --out OUT: ..."); on Ctrl-C :data:`INTERRUPTED` on
    stderr and None (the command then exits 130)."""
    try:
        return run()
    except BatchError as error:
        parser.error(str(error))
    except OSError as error:
        parser.error(f"cannot write in --out {out}: {error.strerror or error}")
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return None


#: How a run's default output folder is named (graspsim.batch.experiment.experiment_name).
OUT_SUFFIXES = (
    "_<law> for another law, _held with --hold-object, _no_avoidance appended; --set and "
    "--config do not change it: give such a run its own --out"
)


def add_batch_arguments(parser: argparse.ArgumentParser, trials_help: str, out_help: str) -> None:
    """The flags every experiment script shares; ``out_help`` names the command's default
    output folders (e.g. "out/towel_roll_2 or out/towel_roll_3")."""
    parser.add_argument("--trials", type=positive_int, help=trials_help)
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help=f"base seed S: trial i runs with seed S*{SEED_STRIDE}+i (default 0: seeds 0, 1, ...)",
    )
    add_law_argument(parser, DEFAULT_LAW)
    add_workers_argument(parser)
    add_executor_arguments(parser)
    add_curvature_argument(parser)
    add_regrasps_argument(parser)
    parser.add_argument(
        "--out",
        type=output_path,
        help=f"output folder (default {out_help}; {OUT_SUFFIXES})",
    )
    parser.add_argument(
        "--rerun",
        action="store_true",
        help="also write a rerun trace per trial, OUT/traces/seed_<seed>.rrd (slower)",
    )
    parser.add_argument(
        "--snapshots",
        action="store_true",
        help="also render each trial's start and final grasp offscreen, OUT/snapshots/seed_"
        "<seed>_{start,final}.png, and a contact sheet of the final grasps, "
        "OUT/contact_sheet.png (about 0.2 s CPU per trial)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in OUT: skip the seeds already in OUT/trials.jsonl (the "
        "configuration must be the run's, OUT/run.json)",
    )
    add_object_hold_arguments(parser)
    add_avoidance_argument(parser)
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bar (the final summary is still printed)"
    )
    add_max_ticks_argument(parser)
    add_config_arguments(parser)


def _fmt(value, spec: str = ".2g") -> str:
    return "-" if value is None else format(value, spec)


def report(summary: dict, out: Path, timing: dict | None = None) -> str:
    """A few lines for the terminal."""
    outcomes = ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items() if v)
    conv = summary["convergence"]
    lines = [f"{summary['experiment']}: {summary['trials']} trials: {outcomes}"]
    if conv["converged"]:
        near = conv["near_target"]
        lines.append(
            f"converged {conv['converged']}: ticks median {_fmt(conv['ticks']['median'], '.0f')}"
            f" (mean {_fmt(conv['ticks']['mean'], '.0f')}); final orientation median "
            f"{_fmt(conv['orientation_final']['median'], '.2f')} rad, "
            f"{near['converged_within']} within {near['tolerance']} of {near['target']:.2f}; "
            f"eps_f median {_fmt(conv['eps_f_final']['median'])}, "
            f"eps_m median {_fmt(conv['eps_m_final']['median'])}"
        )
        fc, lift = summary["force_closure"], summary["lift"]
        lines.append(
            f"force closure {fc['force_closure']}/{fc['converged']} "
            f"(epsilon median {_fmt(fc['epsilon']['median'], '.3g')}), "
            f"lift held {lift['held']}/{lift['converged']}"
        )
    regrasp = summary.get("regrasp")
    if regrasp:
        first, within = regrasp["first_attempt"], regrasp["within"]
        lines.append(
            f"regrasp: converged {first['converged']} on the first attempt, {within['converged']}"
            f" within {regrasp['regrasps']} regrasps ({first['near_target']} / "
            f"{within['near_target']} near the target); {regrasp['regrasped']} trials regrasped"
        )
    edges = summary["orientation"]["bin_edges"]
    lines.append(f"orientation bins {edges[0]:.2f}..{edges[-1]:.2f} rad, {len(edges) - 1} bins:")
    below = summary["orientation"]["initial_below"]
    lines.append(
        f"  initial {summary['orientation']['initial']}  (below pi/8: {below['pi/8']}, "
        f"below pi/4: {below['pi/4']} of {summary['trials']})"
    )
    lines.append(f"  final   {summary['orientation']['final']}")
    if timing:
        lines.append(
            f"wall {timing['wall_s_this_session']:.1f} s for {timing['trials_this_session']} "
            f"trials on {timing['workers']} workers"
        )
    lines.append(f"results: {out}/summary.json, {out}/trials.jsonl, {out}/*.png")
    quoted = shlex.quote(str(out))
    lines.append(
        f"a trial's trace: python -m experiments.trial --from {quoted} --seed N --rerun "
        f"trace.rrd; as a table: python -m experiments.results {quoted} --csv trials.csv"
    )
    return "\n".join(lines)


def run_cli(parser: OneLineParser, args: argparse.Namespace, experiment: Experiment) -> int:
    """Run an experiment from parsed flags; errors become one line and exit code 2."""
    out = args.out or Path("out") / experiment.name
    if experiment.trials > SEED_STRIDE:
        parser.error(f"argument --trials: at most {SEED_STRIDE} trials per run")
    executor = executor_from_args(parser, args)
    try:
        summary = run_batch(
            experiment,
            out,
            workers=args.workers,
            resume=args.resume,
            rerun=args.rerun,
            quiet=args.quiet,
            executor=executor,
            snapshots=args.snapshots,
        )
    except BatchError as error:
        parser.error(str(error))
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the finished trials are in {out / RECORDS}; "
            "continue with the same command and --resume",
            file=sys.stderr,
        )
        return 130
    timing = json.loads((out / "timing.json").read_text())
    try:
        print(report(summary, out, timing))
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. "| head -1": the run's files are written, stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
