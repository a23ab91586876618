"""The retry loop of the regrasp (:func:`regrasp`; :mod:`graspsim.trial.regrasp`): while an
attempt ends in :data:`REGRASP_OUTCOMES`, read the faces it sensed, place again (the transit,
the guarded close, up to :data:`CLOSING_REPLACEMENTS` placements) and run synthesis; every
attempt recorded (:class:`Attempt`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from controllers import LawSpec
from graspsim.trial.closing import close
from graspsim.trial.outcome import Outcome, Stop
from graspsim.trial.record import TrialObserver
from graspsim.trial.regrasp.faces import sensed_faces
from graspsim.trial.regrasp.planner import Planner
from graspsim.trial.regrasp.transit import Transit, transit
from graspsim.trial.robot import TrialRobot
from graspsim.trial.synthesis import SynthesisResult, synthesize

#: The outcomes after which a trial regrasps (the others are the operator's stop, a collision,
#: or a simulation failure, or success).
REGRASP_OUTCOMES = frozenset(
    {Outcome.BLOCKED, Outcome.CONTACT_LOST, Outcome.JOINT_LIMIT, Outcome.TIMEOUT}
)
#: A regrasp whose close felt nothing places again, up to this many times (prepare() does the
#: same for the first attempt).
CLOSING_REPLACEMENTS = 3


@dataclass
class Attempt:
    """One attempt of a trial: how it ended, after how many control ticks, its start and final
    orientation (rad, docs/design.md section 4), its pre-grasp's approach (world unit vector),
    and for a regrasp the control ticks its transit took and what the planner avoided."""

    outcome: str
    ticks: int
    orientation_initial: float
    orientation_final: float
    reason: str = ""
    approach: list[float] = field(default_factory=list)
    transit_ticks: int = 0
    avoided: str = ""
    sensed_faces: str = ""

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def regrasp(
    robot: TrialRobot,
    rng: np.random.Generator,
    spec: LawSpec,
    law_params: dict,
    observers: Sequence[TrialObserver],
    synthesis: SynthesisResult,
    first: Attempt,
    initial_contacts: list[dict],
) -> tuple[SynthesisResult, list[Attempt], float, list[dict]]:
    """Regrasp after ``synthesis`` (the first attempt, recorded in ``first``) while the last
    attempt ended in :data:`REGRASP_OUTCOMES`, up to ``robot.config.regrasps`` times. Returns the
    last attempt's synthesis, every attempt, and the last attempt's start orientation and true
    start contacts (for the record)."""
    attempts = [first]
    orientation_initial = first.orientation_initial
    planner = Planner(robot)
    avoid: set[str] = set()
    failed = [np.asarray(first.approach)] if first.approach else []
    for _ in range(robot.config.regrasps):
        if synthesis.outcome not in REGRASP_OUTCOMES:
            break
        avoid |= _faces_to_avoid(robot, planner, synthesis, attempts[-1])
        moved, stop = _place_again(robot, planner, rng, avoid, failed)
        if moved.stop is not None or moved.failure:
            synthesis = _not_placed(robot, moved, synthesis, attempts)
            break
        pre = moved.planned.pregrasp
        orientation_initial = robot.orientation()
        initial_contacts = robot.true_contacts()
        if stop is not None:
            synthesis = SynthesisResult(stop.outcome, 0, float("nan"), stop.reason)
        else:
            synthesis = synthesize(robot, spec, law_params, observers)
        attempts.append(
            Attempt(
                str(synthesis.outcome),
                synthesis.ticks,
                orientation_initial,
                robot.orientation(),
                synthesis.reason,
                approach=pre.approach.tolist(),
                transit_ticks=moved.ticks,
                avoided=moved.planned.avoided,
            )
        )
        failed.append(pre.approach)
    return synthesis, attempts, orientation_initial, initial_contacts


def _faces_to_avoid(
    robot: TrialRobot, planner: Planner, synthesis: SynthesisResult, last: Attempt
) -> set[str]:
    """The end faces the failed attempt sensed a contact on (its trace's last readings, or the
    cells' reading now when the trace has none), the faces recorded in ``last``."""
    planner.observe()
    faces = sensed_faces(synthesis.trace, planner.axis)
    if not faces:
        faces = sensed_faces([_sensed_now(robot)], planner.axis)
    last.sensed_faces = ",".join(faces)
    return {face for face in faces if face != "side"}


def _place_again(
    robot: TrialRobot,
    planner: Planner,
    rng: np.random.Generator,
    avoid: set[str],
    failed: list[np.ndarray],
) -> tuple[Transit, Stop | None]:
    """The transit to a new start and the guarded close, placed again (avoiding its approach
    too, appended to ``failed``) while the close feels nothing, or without closing when vision
    sees the object moved since the plan (:attr:`Transit.object_moved`), up to
    :data:`CLOSING_REPLACEMENTS` placements: the last transit (its ticks those of all) and the
    close's stop."""
    transit_ticks, stop = 0, None
    for placement in range(CLOSING_REPLACEMENTS):
        moved = transit(robot, planner, rng, avoid, failed)
        transit_ticks += moved.ticks
        if moved.stop is not None or moved.failure:
            break
        if moved.object_moved and placement < CLOSING_REPLACEMENTS - 1:
            # Vision sees the object away from where the plan saw it (it rode on the open
            # hand, or the hand pushed it): the previewed close is not this one. Place again
            # on the object where it is; the approach was not at fault.
            continue
        stop = close(robot)
        if stop is None or stop.outcome != Outcome.CONTACT_LOST:
            break
        # The close felt nothing: place again (avoiding this approach too), as prepare() does.
        failed.append(moved.planned.pregrasp.approach)
    moved.ticks = transit_ticks
    return moved, stop


def _not_placed(
    robot: TrialRobot, moved: Transit, synthesis: SynthesisResult, attempts: list[Attempt]
) -> SynthesisResult:
    """The robot could not place again: the trial ends with the transit's collision (a new
    attempt), or with the last attempt's outcome (the reason says why it did not go on)."""
    if moved.stop is not None:
        reason = f"regrasp transit: {moved.stop.reason}"
        synthesis = SynthesisResult(moved.stop.outcome, 0, synthesis.size, reason)
        attempts.append(
            Attempt(
                synthesis.outcome,
                0,
                float("nan"),
                robot.orientation(),
                synthesis.reason,
                transit_ticks=moved.ticks,
            )
        )
    else:
        attempts[-1].reason = f"{attempts[-1].reason}; {moved.failure}".strip("; ")
        synthesis.reason = attempts[-1].reason
    return synthesis


def _sensed_now(robot: TrialRobot) -> dict:
    """A trace-like entry of the cells' reading now."""
    sensed = robot.sensor.read(robot.data)
    return {"sensed_active": sensed.active, "sensed_normals": sensed.normals}
