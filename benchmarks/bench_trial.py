"""Benchmark of one towel-roll trial: per-tick cost split and the ratio to bare physics.

    python benchmarks/bench_trial.py [--seed 4] [--repeats 3]

Prints, per controller tick, the median time spent in sensing, the control law, the QP layer
(Pinocchio Jacobians + solve), physics (mj_step x substeps) and the rest (outcome checks, ground
truth for the record), then the trial's wall time and its ratio to the time of the same number of
bare ``mj_step`` calls on the same scene from the same start, measured in the same run.
Timing wrappers are installed around the trial's parts, so the split costs a little itself.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict

import mujoco

import graspsim.trial as trial_module
from graspsim.trial import TrialConfig, _Trial


def timed(store: dict, key: str, function):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        result = function(*args, **kwargs)
        store[key].append(time.perf_counter() - start)
        return result

    return wrapper


def run_once(config: TrialConfig, seed: int) -> tuple[float, dict, int, int]:
    store: dict[str, list[float]] = defaultdict(list)
    original_laws = trial_module.LAWS
    trial_module.LAWS = {
        **original_laws,
        config.law: timed(store, "law", original_laws[config.law]),
    }
    try:
        trial = _Trial(config, seed)
        trial.sensor.read = timed(store, "sensing", trial.sensor.read)
        trial._track = timed(store, "qp_layer", trial._track)
        trial._physics_ticks = timed(store, "physics", trial._physics_ticks)
        trial.start()
        trial.close()
        control_start = time.perf_counter()
        _, ticks, _ = trial.control()
        control_wall = time.perf_counter() - control_start
    finally:
        trial_module.LAWS = original_laws
    store["control_wall"] = [control_wall]
    return control_wall, store, ticks, trial.substeps


def bare_physics(config: TrialConfig, seed: int, steps: int) -> float:
    trial = _Trial(config, seed)
    trial.start()
    trial.close()
    model, data = trial.model, trial.data
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    config = TrialConfig(object="towel_roll", contacts=2, max_ticks=1500)
    walls, ratios = [], []
    for _ in range(args.repeats):
        control_wall, store, ticks, substeps = run_once(config, args.seed)
        bare = bare_physics(config, args.seed, ticks * substeps)
        walls.append(control_wall)
        ratios.append(control_wall / bare)
    print(f"towel roll, 2 contacts, seed {args.seed}: {ticks} controller ticks x {substeps} steps")
    print("median per-tick cost (last run), microseconds:")
    per_tick = {}
    # qp_layer includes the Pinocchio Jacobians and the solve.
    for key in ("sensing", "law", "qp_layer", "physics"):
        per_tick[key] = statistics.median(store[key][-ticks:]) * 1e6
    accounted = sum(per_tick.values())
    per_tick["rest"] = control_wall / ticks * 1e6 - accounted
    for key, value in per_tick.items():
        print(f"  {key:10s} {value:8.1f}")
    print(f"control phase wall time: median {statistics.median(walls):.3f} s over {args.repeats}")
    print(
        f"ratio to bare mj_step for the same {ticks * substeps} steps: "
        f"median {statistics.median(ratios):.2f} (goal <= 1.5)"
    )


if __name__ == "__main__":
    main()
