"""Benchmark of the collision-avoidance limit and the QP solve at a grasp.

    python benchmarks/bench_avoidance.py [--seed 3] [--object towel_roll] [--number 2000]

Places and closes the hand of one trial (avoidance on), then times, at that state: the broad
phase (``CollisionAvoidanceLimit.near``), the whole limit (broad phase, exact distance queries,
row Jacobians), and the solver (DAQP) on the tick's assembled QP with its rows. Medians over
``--number`` calls, microseconds; the machine is shared, so compare figures of one run only.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from graspsim.qp import assemble
from graspsim.qp.tasks import DampingTask, JointVelocityTask
from graspsim.trial import TrialConfig, TrialRobot
from graspsim.trial.closing import prepare


def median_us(function, number: int) -> float:
    times = []
    for _ in range(number):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--object", default="towel_roll")
    parser.add_argument("--number", type=int, default=2000)
    args = parser.parse_args()
    placement_rng, noise_rng = np.random.default_rng(args.seed).spawn(2)
    robot = TrialRobot(TrialConfig(object=args.object), noise_rng)
    prepare(robot, placement_rng)
    limit, configuration = robot.avoidance, robot.configuration
    configuration.update(robot.q_target)
    rows = limit.inequalities(configuration)
    print(
        f"{args.object}, seed {args.seed}, after the guarded close: {len(limit.pairs)} pairs, "
        f"{len(limit.near(robot.data))} past the broad phase, "
        f"{0 if rows is None else len(rows.bound)} rows"
    )
    broad = median_us(lambda: limit.near(robot.data), args.number)
    print(f"  broad phase:         {broad:7.1f} µs")
    whole = median_us(lambda: limit.inequalities(configuration), args.number)
    print(f"  whole limit:         {whole:7.1f} µs")
    # The tick's QP with the closing fingers asked to move on (so that rows can bite).
    tasks = [JointVelocityTask({int(v): 1.0 for v in robot.inner_vars}), DampingTask(1e-4)]
    problem = assemble(configuration, tasks, robot.limits)
    solve = median_us(lambda: robot.solver.solve_problem(problem), args.number)
    print(f"  QP solve:            {solve:7.1f} µs ({len(problem.bound)} rows)")


if __name__ == "__main__":
    main()
