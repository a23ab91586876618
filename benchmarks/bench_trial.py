"""Benchmark of one towel-roll trial: per-tick cost split and the ratio to bare physics.

    python benchmarks/bench_trial.py [--seed 17] [--repeats 3]

Prints, per controller tick, the median time spent in sensing, the control law, the QP layer
(Pinocchio Jacobians + solve), physics (mj_step x substeps) and the rest (outcome checks, ground
truth for the record), then the control phase's wall time and its ratio to bare ``mj_step``
calls that replay the same trajectory: the same start state and the same actuator commands at
every physics step, measured in the same run (so the physics does the same contact work).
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


class _RecordingMujoco:
    """Stands in for the ``mujoco`` module inside graspsim.trial and records every command."""

    def __init__(self, commands: list) -> None:
        self._commands = commands

    def __getattr__(self, name: str):
        return getattr(mujoco, name)

    def mj_step(self, model, data) -> None:
        self._commands.append(data.ctrl.copy())
        mujoco.mj_step(model, data)


def run_once(config: TrialConfig, seed: int, record: bool) -> tuple[float, dict, int, tuple]:
    store: dict[str, list[float]] = defaultdict(list)
    original_laws = trial_module.LAWS
    trial_module.LAWS = {
        **original_laws,
        config.law: timed(store, "law", original_laws[config.law]),
    }
    commands: list = []
    try:
        trial = _Trial(config, seed)
        trial.prepare()
        start = mujoco.MjData(trial.model)
        mujoco.mj_copyData(start, trial.model, trial.data)
        if record:
            trial_module.mujoco = _RecordingMujoco(commands)
        else:
            trial.sensor.read = timed(store, "sensing", trial.sensor.read)
            trial._track = timed(store, "qp_layer", trial._track)
            trial._physics_ticks = timed(store, "physics", trial._physics_ticks)
            if trial.avoidance is not None:
                limit = trial.avoidance
                limit.inequalities = timed(store, "avoidance", limit.inequalities)
        control_start = time.perf_counter()
        _, ticks, _ = trial.control()
        control_wall = time.perf_counter() - control_start
    finally:
        trial_module.LAWS = original_laws
        trial_module.mujoco = mujoco
    return control_wall, store, ticks, (trial.model, start, commands)


def replay(model: mujoco.MjModel, start: mujoco.MjData, commands: list) -> float:
    """Time bare mj_step calls over the recorded commands from the recorded start state."""
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, start)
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
    _, _, ticks, (model, start, commands) = run_once(config, args.seed, record=True)
    walls, ratios, bares = [], [], []
    for _ in range(args.repeats):
        control_wall, store, ticks, _ = run_once(config, args.seed, record=False)
        bare = replay(model, start, commands)
        walls.append(control_wall)
        bares.append(bare)
        ratios.append(control_wall / bare)
    procedure = "no avoidance" if args.no_avoidance else "avoidance on"
    print(
        f"towel roll, 2 contacts, seed {args.seed}, {procedure}: {ticks} controller ticks, "
        f"{len(commands)} steps"
    )
    print("median per-tick cost (last run), microseconds:")
    per_tick = {key: statistics.median(store[key][-ticks:]) * 1e6 for key in store}
    avoidance = per_tick.pop("avoidance", None)
    per_tick["rest"] = control_wall / ticks * 1e6 - sum(per_tick.values())
    for key in ("sensing", "law", "qp_layer", "physics", "rest"):
        print(f"  {key:10s} {per_tick[key]:8.1f}")
    if avoidance is not None:
        print(f"  (of the QP layer, collision avoidance rows: {avoidance:.1f})")
    print(f"bare mj_step replay: median {statistics.median(bares) / ticks * 1e6:.1f} µs per tick")
    print(f"control phase wall time: median {statistics.median(walls):.3f} s over {args.repeats}")
    print(f"ratio to the bare replay: median {statistics.median(ratios):.2f} (goal <= 1.5)")


if __name__ == "__main__":
    main()
