"""Where a control tick's time goes, function by function (CPU time of this thread), against
each function's budget.

    python benchmarks/profile_tick.py [--seeds 17 3] [--no-avoidance]

Wraps the functions of the per-tick path in this process with a CPU-time counter (the trial's
code is not changed; each wrapper costs about a microsecond, so nested figures include their
children's wrappers) and runs towel-roll trials of the given seeds after a warm-up trial. Prints,
per control tick of synthesis, the CPU time spent in each function during synthesis, its budget
(``BUDGETS``, docs/results.md) and how often it is called, in the order of a tick. Nested
functions are indented under the phase of the tick that calls them (``track`` holds the hybrid
layer: ``assemble`` with the tasks and limits, then ``solve_problem``); the calls the record
makes after the last tick (``_finish_record``) are listed under it, per tick of the trial.
``TrialRobot.step``'s budget is 1.10 times a bare replay of the same servo commands, stepped
from the same start state with nothing between the steps, timed here after the trials. No
assertion: the figures are CPU times on a machine that may be shared; "over" marks a figure
above its budget.
"""

from __future__ import annotations

import argparse
import importlib
import time
from collections import Counter
from collections.abc import Callable

import mujoco
from bench_trial import Recorder, replay  # the bare replay's one definition (run as a script)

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
    ("graspsim.qp.solver", "assemble", 1),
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
    ("graspsim.trial.synthesis", "read_tip_contacts", 1),
    ("graspsim.ground_truth", "ObjectMotion.observe", 0),
    ("graspsim.trial.termination", "check_stop", 0),
    ("graspsim.trial.termination", "check_tipped", 0),
    ("graspsim.trial.force_schedule", "ForceSchedule.update", 0),
    ("graspsim.qp.limits.joint_position_limit", "JointPositionLimit.at_limit", 0),
    ("graspsim.trial.synthesis", "_finish_record", 0),
)
#: What ``_finish_record`` calls (listed under it): the record's ground truth, combined once.
FINISH = (
    "combine_tip_contacts",
    "grasp_contacts",
    "ObjectMotion.pushed",
)
#: The functions timed only inside ``_finish_record`` (module, qualified name).
FINISH_ONLY = (
    ("graspsim.trial.synthesis", "combine_tip_contacts"),
    ("graspsim.ground_truth", "ObjectMotion.pushed"),
)
#: CPU µs per control tick each function may take (docs/results.md, "Where a trial's time
#: goes"): the issue's split (hybrid layer 250, sensing 50, grouping 30, record 30, stop check
#: 10) with the hybrid layer's share per part; the per-tick lines plus the physics step at 1.10
#: times the bare replay and the law (unprofiled, ~30) make 2.0 times the bare replay for a
#: replay of 500 µs. ``_finish_record`` runs once, after the last tick (µs per tick of the trial).
BUDGETS = {
    "ContactSensor.read": 50,
    "grasp_contacts": 30,
    "TrialRobot.track": 250,
    "ContactMemory.update": 20,
    "ContactMemory.curvature_along": 15,
    "TrialRobot._joint_targets": 10,
    "Configuration.update": 15,
    "assemble": 130,
    "ContactTrackingTask.residual": 25,
    "NormalAdmittanceTask.residual": 10,
    "PadRollingTask.residual": 20,
    "ArmNormalTask.residual": 10,
    "JointPositionLimit.box": 5,
    "CollisionAvoidanceLimit.inequalities": 50,
    "CollisionAvoidanceLimit.near": 25,
    "QPSolver.solve_problem": 50,
    "_record": 30,
    "read_tip_contacts": 20,
    "ObjectMotion.observe": 5,
    "check_stop": 10,
    "check_tipped": 2,
    "ForceSchedule.update": 5,
    "JointPositionLimit.at_limit": 5,
    "_finish_record": 150,
}
#: The physics step's budget against the bare replay.
STEP_BUDGET = 1.10
SYNTHESIS, FINISHING, OTHER = "synthesis", "finish", "other"


class Profile:
    """CPU time and calls per (function, phase): synthesis's ticks, the record's finish, or
    the other phases (placement, closing: not reported)."""

    def __init__(self) -> None:
        self.totals: Counter = Counter()
        self.calls: Counter = Counter()
        self.phase = OTHER

    def wrap(self, module: str, name: str, phase: str | None = None) -> None:
        """Replace ``module.name`` by a wrapper adding its CPU time to ``(name, phase now)``;
        with ``phase``, the phase is that while the function runs."""
        owner = importlib.import_module(module)
        *path, attribute = name.split(".")
        for part in path:
            owner = getattr(owner, part)
        function: Callable = getattr(owner, attribute)

        def timed(*args, **kwargs):
            key, outer = (name, self.phase), self.phase
            if phase is not None:
                self.phase = phase
            begin = time.thread_time()
            try:
                return function(*args, **kwargs)
            finally:
                self.totals[key] += time.thread_time() - begin
                self.calls[key] += 1
                self.phase = outer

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
    profile = Profile()
    for module, name, _ in FUNCTIONS:
        phase = FINISHING if name == "_finish_record" else None
        profile.wrap(module, name, phase)
    for module, name in FINISH_ONLY:
        profile.wrap(module, name)
    profile.wrap("graspsim.trial.run", "synthesize", SYNTHESIS)
    ticks, bare, begin = 0, 0.0, time.thread_time()
    recorded = []
    for seed in args.seeds:
        commands = Recorder()
        ticks += run_trial(config, seed, observers=[commands]).ticks
        recorded.append(commands)
    whole = time.thread_time() - begin
    bare = sum(replay(commands, mujoco.mj_step)[0] for commands in recorded)
    procedure = "no avoidance" if args.no_avoidance else "avoidance on"
    procedure += f", {args.force_loop} force loop, object {'free' if args.free_object else 'held'}"
    print(
        f"towel roll, 2 contacts, {procedure}, seeds {args.seeds}: {ticks} control ticks, "
        f"{whole / ticks * 1e6:.0f} µs CPU a tick over the whole trials (placement and closing "
        f"included); a bare replay of the ticks' physics {bare / ticks * 1e6:.0f} µs a tick"
    )
    budgets = dict(BUDGETS, **{"TrialRobot.step": STEP_BUDGET * bare / ticks * 1e6})
    print(f"{'function':58s} {'µs/tick':>8s} {'budget':>7s} {'calls/tick':>10s}")

    def line(name: str, phase: str, depth: int, budget: float | None) -> None:
        key = (name, phase)
        if not profile.calls[key]:
            return
        figure = profile.totals[key] / ticks * 1e6
        label = "  " * depth + name
        limit = f"{budget:7.0f}" if budget is not None else "      -"
        over = "  over" if budget is not None and figure > budget else ""
        print(f"{label:58s} {figure:8.1f} {limit} {profile.calls[key] / ticks:10.2f}{over}")

    for _, name, depth in FUNCTIONS:
        line(name, SYNTHESIS, depth, budgets.get(name))
    for name in FINISH:
        line(name, FINISHING, 1, None)


if __name__ == "__main__":
    main()
