"""Where a control tick's time goes, function by function (CPU time of this thread).

    python benchmarks/profile_tick.py [--seeds 17 3] [--no-avoidance]

Wraps the functions of the per-tick path in this process with a CPU-time counter (the trial's
code is not changed; each wrapper costs about a microsecond, so nested figures include their
children's wrappers) and runs towel-roll trials of the given seeds after a warm-up trial. Prints,
per control tick, the CPU time spent in each function and how often it is called, largest first.
Nested functions are indented under the phase of the tick that calls them (``track`` holds the
hybrid layer: ``assemble`` with the tasks and limits, then ``solve_problem``).
"""

from __future__ import annotations

import argparse
import importlib
import time
from collections import Counter
from collections.abc import Callable

from graspsim.trial import TrialConfig, run_trial

#: (module, qualified name, depth in the tick's call tree) of every timed function.
FUNCTIONS = (
    ("graspsim.contact_sensing", "ContactSensor.read", 0),
    ("graspsim.trial.synthesis", "grasp_contacts", 0),
    ("graspsim.trial.robot", "TrialRobot.track", 0),
    ("graspsim.contact_memory", "ContactMemory.update", 1),
    ("graspsim.contact_memory", "ContactMemory.curvature_along", 1),
    ("graspsim.trial.robot", "TrialRobot._joint_targets", 1),
    ("graspsim.qp.configuration", "Configuration.update", 1),
    ("graspsim.trial.robot", "assemble", 1),
    ("graspsim.qp.tasks.contact_tracking", "ContactTrackingTask.residual", 2),
    ("graspsim.qp.tasks.normal_admittance", "NormalAdmittanceTask.residual", 2),
    ("graspsim.qp.tasks.pad_rolling", "PadRollingTask.residual", 2),
    ("graspsim.qp.tasks.arm_normal", "ArmNormalTask.residual", 2),
    ("graspsim.qp.limits.joint_position_limit", "JointPositionLimit.box", 2),
    ("graspsim.qp.limits.collision_avoidance", "CollisionAvoidanceLimit.inequalities", 2),
    ("graspsim.qp.limits.collision_avoidance", "CollisionAvoidanceLimit.near", 3),
    ("graspsim.qp.solver", "QPSolver.solve_problem", 1),
    ("graspsim.trial.robot", "TrialRobot.step", 0),
    ("graspsim.trial.synthesis", "_record", 0),
    ("graspsim.trial.synthesis", "check_stop", 0),
    ("graspsim.trial.synthesis", "check_tipped", 0),
    ("graspsim.trial.force_schedule", "ForceSchedule.update", 0),
    ("graspsim.qp.limits.joint_position_limit", "JointPositionLimit.at_limit", 0),
)


def wrap(totals: Counter, calls: Counter, module: str, name: str) -> None:
    """Replace ``module.name`` by a wrapper adding its CPU time to ``totals[name]``."""
    owner = importlib.import_module(module)
    *path, attribute = name.split(".")
    for part in path:
        owner = getattr(owner, part)
    function: Callable = getattr(owner, attribute)

    def timed(*args, **kwargs):
        begin = time.thread_time()
        try:
            return function(*args, **kwargs)
        finally:
            totals[name] += time.thread_time() - begin
            calls[name] += 1

    setattr(owner, attribute, timed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[17, 3])
    parser.add_argument("--no-avoidance", action="store_true", help="the paper's procedure")
    parser.add_argument(
        "--force-loop",
        choices=("paper", "scheduled"),
        default="paper",
        help="the force loop's preset (docs/design.md 1.2.1; default paper, the held object's)",
    )
    parser.add_argument("--free-object", action="store_true", help="the object stands free")
    args = parser.parse_args()
    config = TrialConfig(
        object="towel_roll",
        contacts=2,
        validate=False,
        avoidance=not args.no_avoidance,
        force_loop=args.force_loop,
        hold_object=not args.free_object,
    )
    run_trial(config, args.seeds[0])  # warm-up: scene compilation, caches
    totals, calls = Counter(), Counter()
    for module, name, _ in FUNCTIONS:
        wrap(totals, calls, module, name)
    ticks, begin = 0, time.thread_time()
    for seed in args.seeds:
        ticks += run_trial(config, seed).ticks
    whole = time.thread_time() - begin
    procedure = "no avoidance" if args.no_avoidance else "avoidance on"
    procedure += f", {args.force_loop} force loop, object {'free' if args.free_object else 'held'}"
    print(
        f"towel roll, 2 contacts, {procedure}, seeds {args.seeds}: {ticks} control ticks, "
        f"{whole / ticks * 1e6:.0f} µs CPU a tick over the whole trials (placement and closing "
        "included)"
    )
    print(f"{'function':58s} {'µs/tick':>8s} {'calls/tick':>10s}")
    for _, name, depth in FUNCTIONS:
        if calls[name]:
            label = "  " * depth + name
            print(f"{label:58s} {totals[name] / ticks * 1e6:8.1f} {calls[name] / ticks:10.2f}")


if __name__ == "__main__":
    main()
