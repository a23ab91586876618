"""Benchmark of towel-roll trials: where a trial's time goes, against bare physics.

    python benchmarks/bench_trial.py [--seeds 17 3] [--repeats 3] [--procedure both]

For each seed and procedure ("avoidance": the whole-hand-aware default; "paper": no collision
rows, closing by joint) the trial runs ``--repeats`` times and the script prints medians of:

1. **The whole trial by phase** (placement, closing, synthesis, the lift test, the ε metric),
   each phase's time against the time spent inside MuJoCo's ``mj_step`` during that phase.
2. **The control phase per tick**: sensing (cells and contact grouping), the law, the hybrid
   layer (kinematics, tasks, limits, solve), physics (``mj_step`` × substeps) and the rest (the
   record's ground truth, the stop checks), then the control phase's time against a **bare
   replay**: the same servo commands stepped from the same start state with nothing between the
   steps (the physics does the same contact work, without the controller's cache traffic).

Times are CPU times of this thread (``time.thread_time``), which a shared machine's other load
does not inflate the way it does wall time; the wall-clock figures are printed beside them. The
phases are timed by wrapping the trial's phase functions and ``mujoco.mj_step`` in this process
(the trial's code is not changed; the wrappers cost well under 1 % of a tick); the per-tick
split comes from the trial's observer hook (:class:`graspsim.trial.TrialObserver`).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict
from collections.abc import Callable

import mujoco
import numpy as np

import graspsim.trial.closing as closing_module
import graspsim.trial.run as run_module
from graspsim.trial import Tick, TrialConfig, TrialObserver, run_trial

PARTS = ("sensing", "law", "qp", "physics")
PHASES = ("placement", "closing", "synthesis", "lift", "epsilon")
#: The phase functions the trial calls, by (module, name): wrapped to time them.
PHASE_FUNCTIONS = {
    "placement": (closing_module, "place"),
    "closing": (closing_module, "close"),
    "synthesis": (run_module, "synthesize"),
    "lift": (run_module, "lift_test"),
    "epsilon": (run_module, "grasp_epsilon"),
}


class PhaseClock:
    """CPU and wall time per phase, and the CPU time inside ``mj_step`` per phase."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = defaultdict(float)
        self.wall: dict[str, float] = defaultdict(float)
        self.physics: dict[str, float] = defaultdict(float)
        self.current = "other"

    def timed(self, phase: str, function: Callable) -> Callable:
        def wrapper(*args, **kwargs):
            outer, self.current = self.current, phase
            cpu, wall = time.thread_time(), time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.cpu[phase] += time.thread_time() - cpu
                self.wall[phase] += time.perf_counter() - wall
                self.current = outer

        return wrapper

    def timed_step(self, step: Callable) -> Callable:
        def wrapper(*args, **kwargs):
            begin = time.thread_time()
            step(*args, **kwargs)
            self.physics[self.current] += time.thread_time() - begin

        return wrapper


class Recorder(TrialObserver):
    """Keeps the control phase's start state, every tick's commands and timings, and the
    control phase's CPU time (from the first tick's start to the last tick's end)."""

    def __init__(self) -> None:
        self.model: mujoco.MjModel | None = None
        self.start: mujoco.MjData | None = None
        self.ticks: list[Tick] = []
        self.cpu_start = self.cpu_end = 0.0

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model = model
        self.start = mujoco.MjData(model)
        mujoco.mj_copyData(self.start, model, data)
        self.cpu_start = time.thread_time()

    def tick(self, tick: Tick) -> None:
        self.cpu_end = time.thread_time()
        self.ticks.append(tick)


def replay(recorder: Recorder, step: Callable) -> tuple[float, float]:
    """CPU and wall time of bare ``mj_step`` calls over the recorded commands from the recorded
    start state."""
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
    cpu, wall = time.thread_time(), time.perf_counter()
    for command in commands:
        data.ctrl[:] = command
        step(model, data)
    return time.thread_time() - cpu, time.perf_counter() - wall


def run(seed: int, avoidance: bool, repeats: int, step: Callable) -> dict:
    """Medians over ``repeats`` runs of one seed and procedure."""
    config = TrialConfig(object="towel_roll", contacts=2, avoidance=avoidance)
    runs = []
    for _ in range(repeats):
        clock = PhaseClock()
        saved = {name: getattr(module, name) for module, name in PHASE_FUNCTIONS.values()}
        for phase, (module, name) in PHASE_FUNCTIONS.items():
            setattr(module, name, clock.timed(phase, saved[name]))
        mujoco.mj_step = clock.timed_step(step)
        recorder = Recorder()
        try:
            cpu, wall = time.thread_time(), time.perf_counter()
            record = run_trial(config, seed, observers=[recorder])
            cpu, wall = time.thread_time() - cpu, time.perf_counter() - wall
        finally:
            mujoco.mj_step = step
            for module, name in PHASE_FUNCTIONS.values():
                setattr(module, name, saved[name])
        bare_cpu, bare_wall = replay(recorder, step)
        control_wall = sum(t.seconds["tick"] for t in recorder.ticks)
        runs.append(
            {
                "record": record,
                "cpu": cpu,
                "wall": wall,
                "physics": sum(clock.physics.values()),
                "phase_cpu": dict(clock.cpu),
                "phase_physics": dict(clock.physics),
                "control_cpu": recorder.cpu_end - recorder.cpu_start,
                "control_wall": control_wall,
                "bare_cpu": bare_cpu,
                "bare_wall": bare_wall,
                "ticks": recorder.ticks,
            }
        )
    return {"runs": runs, "seed": seed, "avoidance": avoidance}


def median(runs: list[dict], key: Callable[[dict], float]) -> float:
    return statistics.median(key(r) for r in runs)


def report(result: dict) -> None:
    runs = result["runs"]
    record = runs[-1]["record"]
    procedure = "avoidance on" if result["avoidance"] else "paper's procedure (no avoidance)"
    ticks = runs[-1]["ticks"]
    print(
        f"\n== seed {result['seed']}, {procedure}: {record.outcome}, {len(ticks)} control ticks, "
        f"medians of {len(runs)} runs"
    )
    cpu = median(runs, lambda r: r["cpu"])
    physics = median(runs, lambda r: r["physics"])
    wall = median(runs, lambda r: r["wall"])
    ratio = median(runs, lambda r: r["cpu"] / r["physics"])
    print(
        f"whole trial: {cpu:.3f} s CPU ({wall:.3f} s wall), inside mj_step {physics:.3f} s: "
        f"ratio {ratio:.2f}"
    )
    print(f"  {'phase':10s} {'CPU s':>8s} {'mj_step s':>10s} {'ratio':>6s}")
    for phase in PHASES:
        phase_cpu = median(runs, lambda r, p=phase: r["phase_cpu"].get(p, 0.0))
        phase_physics = median(runs, lambda r, p=phase: r["phase_physics"].get(p, 0.0))
        if phase_cpu == 0.0:
            continue
        ratio = f"{phase_cpu / phase_physics:6.2f}" if phase_physics else "     -"
        print(f"  {phase:10s} {phase_cpu:8.3f} {phase_physics:10.3f} {ratio}")
    if not ticks:
        return
    print("control phase, median per tick (last run, wall µs):")
    medians = {part: statistics.median(t.seconds[part] for t in ticks) * 1e6 for part in PARTS}
    rest = [t.seconds["tick"] - sum(t.seconds[p] for p in PARTS) for t in ticks]
    medians["rest"] = statistics.median(rest) * 1e6
    print("  " + "  ".join(f"{key} {value:.0f}" for key, value in medians.items()))
    paths = np.unique([t.qp_path for t in ticks], return_counts=True)
    print("  QP paths: " + ", ".join(f"{p} {c}" for p, c in zip(*paths, strict=True)))
    n = len(ticks)
    control = median(runs, lambda r: r["control_cpu"])
    bare = median(runs, lambda r: r["bare_cpu"])
    ratio = median(runs, lambda r: r["control_cpu"] / r["bare_cpu"])
    wall_ratio = median(runs, lambda r: r["control_wall"] / r["bare_wall"])
    print(
        f"control phase: {control / n * 1e6:.0f} µs CPU a tick against a bare replay of "
        f"{bare / n * 1e6:.0f} µs: ratio {ratio:.2f} (wall: {wall_ratio:.2f})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[17, 3])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--procedure",
        choices=("both", "avoidance", "paper"),
        default="both",
        help="avoidance: the default whole-hand-aware trial; paper: no collision rows",
    )
    args = parser.parse_args()
    procedures = {"both": (True, False), "avoidance": (True,), "paper": (False,)}[args.procedure]
    step = mujoco.mj_step
    run(args.seeds[0], procedures[0], 1, step)  # warm: scene compilation, caches
    for seed in args.seeds:
        for avoidance in procedures:
            report(run(seed, avoidance, args.repeats, step))


if __name__ == "__main__":
    main()
