"""One grasp-synthesis trial (the paper's Section VII procedure), deterministic in its seed.

    record = run_trial(TrialConfig(object="towel_roll", contacts=2), seed=3)

The trial reads as its phases, one module each, all moving the robot through one
:class:`~graspsim.trial.robot.TrialRobot` and stopping on one check
(:func:`~graspsim.trial.outcome.check_stop`):

- :mod:`~graspsim.trial.placement`: a randomised, reachable, collision-free pre-grasp pose
  (:mod:`graspsim.pregrasp`), preshape, tare;
- :mod:`~graspsim.trial.closing`: the guarded close, re-placing the hand when it felt nothing;
- :mod:`~graspsim.trial.synthesis`: the law at ``control_hz`` through the hybrid layer, the
  physics at the model's finer step, until an :class:`~graspsim.trial.outcome.Outcome`;
- :mod:`~graspsim.trial.lift`: the lift test of converged grasps (beyond the paper);
- :mod:`~graspsim.trial.run`: :func:`run_trial`, the phases in order, and the record.

Observers (:class:`TrialObserver`) watch the control ticks (:class:`Tick`) without changing
them: the benchmark and recorders use them instead of patching the trial.
"""

from graspsim.trial.config import TrialConfig, substeps
from graspsim.trial.outcome import OUTCOMES, Outcome, Stop
from graspsim.trial.record import Tick, TrialObserver, TrialRecord
from graspsim.trial.robot import TrialRobot, scene_for
from graspsim.trial.run import run_trial

__all__ = [
    "OUTCOMES",
    "Outcome",
    "Stop",
    "Tick",
    "TrialConfig",
    "TrialObserver",
    "TrialRecord",
    "TrialRobot",
    "run_trial",
    "scene_for",
    "substeps",
]
