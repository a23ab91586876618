"""Benchmark of one towel-roll trial: per-tick cost split and the ratio to bare physics.

    python benchmarks/bench_trial.py [--seed 17] [--repeats 3] [--no-avoidance]

Watches the trial through its observer hook (graspsim.trial.TrialObserver; nothing is patched)
and prints, per controller tick, the median time spent in sensing (cells and contact grouping),
the control law, the hybrid layer (Pinocchio Jacobians, tasks, limits, solve), physics
(mj_step x substeps) and the rest (outcome checks, ground truth for the record), then the
control phase's time (the sum of its ticks) and its ratio to bare ``mj_step`` calls that replay
the same commands from the same start state, measured in the same run (so the physics does the
same contact work). Medians and ratios over ``--repeats`` runs; the machine is shared, so
compare figures of one run only.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from graspsim.trial import Tick, TrialConfig, TrialObserver, run_trial

PARTS = ("sensing", "law", "qp", "physics")


class Recorder(TrialObserver):
    """Keeps the start state and every tick's commands and timings."""

    def __init__(self) -> None:
        self.model: mujoco.MjModel | None = None
        self.start: mujoco.MjData | None = None
        self.ticks: list[Tick] = []

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model = model
        self.start = mujoco.MjData(model)
        mujoco.mj_copyData(self.start, model, data)

    def tick(self, tick: Tick) -> None:
        self.ticks.append(tick)


def replay(recorder: Recorder) -> float:
    """Time bare mj_step calls over the recorded commands from the recorded start state."""
    model = recorder.model
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, recorder.start)
    commands = []
    for tick in recorder.ticks:
        ctrl = tick.ctrl_before.copy()
        increment = (tick.setpoint - ctrl) / tick.substeps
        for _ in range(tick.substeps):
            ctrl += increment
            commands.append(ctrl.copy())
    begin = time.perf_counter()
    for command in commands:
        data.ctrl[:] = command
        mujoco.mj_step(model, data)
    return time.perf_counter() - begin


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=17)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--no-avoidance", action="store_true", help="the paper's procedure (no collision rows)"
    )
    args = parser.parse_args()
    config = TrialConfig(
        object="towel_roll", contacts=2, validate=False, avoidance=not args.no_avoidance
    )
    walls, bares, ratios, split = [], [], [], []
    for _ in range(args.repeats):
        recorder = Recorder()
        run_trial(config, args.seed, observers=[recorder])
        control = sum(t.seconds["tick"] for t in recorder.ticks)
        bare = replay(recorder)
        walls.append(control)
        bares.append(bare)
        ratios.append(control / bare)
        split.append(recorder.ticks)
    ticks = split[-1]
    n = len(ticks)
    procedure = "no avoidance" if args.no_avoidance else "avoidance on"
    print(f"towel roll, 2 contacts, seed {args.seed}, {procedure}: {n} controller ticks")
    print("median per-tick cost (last run), microseconds:")
    medians = {part: statistics.median(t.seconds[part] for t in ticks) * 1e6 for part in PARTS}
    rest = [t.seconds["tick"] - sum(t.seconds[p] for p in PARTS) for t in ticks]
    medians["rest"] = statistics.median(rest) * 1e6
    for key, value in medians.items():
        print(f"  {key:10s} {value:8.1f}")
    paths = np.unique([t.qp_path for t in ticks], return_counts=True)
    print("QP paths: " + ", ".join(f"{p} {c}" for p, c in zip(*paths, strict=True)))
    print(f"bare mj_step replay: median {statistics.median(bares) / n * 1e6:.1f} µs per tick")
    print(f"control phase: median {statistics.median(walls):.3f} s over {args.repeats} runs")
    print(f"ratio to the bare replay: median {statistics.median(ratios):.2f} (goal <= 1.5)")


if __name__ == "__main__":
    main()
