"""How a trial ends, and the one stop check every phase that moves the robot runs."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import mujoco
import numpy as np

from graspsim.ground_truth import ObjectMotion, collisions
from graspsim.scene import Scene


class Outcome(StrEnum):
    """A trial's outcome (the conditions are in ``docs/design.md`` and the README)."""

    CONVERGED = "converged"
    PALM_COLLISION = "palm_collision"
    TABLE_COLLISION = "table_collision"
    CONTACT_LOST = "contact_lost"
    JOINT_LIMIT = "joint_limit"
    BLOCKED = "blocked"
    TIPPED = "tipped"
    TIMEOUT = "timeout"
    UNSTABLE = "unstable"
    #: The control law raised (or returned unusable velocities): the reason is its message.
    ERROR = "error"


#: The outcomes in their reporting order (the summary's keys).
OUTCOMES: tuple[str, ...] = tuple(outcome.value for outcome in Outcome)


@dataclass(frozen=True)
class Stop:
    """An outcome that ends a phase, and why (``reason`` names links, warnings, pairs)."""

    outcome: Outcome
    reason: str = ""


def check_stop(scene: Scene) -> Stop | None:
    """The stop check after every physics tick of closing, synthesis: the simulation went
    unstable (a MuJoCo warning, NaN), or a palm/finger link touches the object (the paper's
    operator stop) or the robot touches the table (ground truth: the operator's eyes)."""
    unstable = check_unstable(scene.data)
    if unstable is not None:
        return unstable
    hits = collisions(scene)
    if hits.palm_object or hits.robot_table:
        outcome = Outcome.PALM_COLLISION if hits.palm_object else Outcome.TABLE_COLLISION
        return Stop(outcome, ", ".join(hits.culprits))
    return None


def check_unstable(data: mujoco.MjData) -> Stop | None:
    """The part of the stop check the lift test uses (it lifts the object, so contact of the
    fingers' links with it is no longer a stop)."""
    if data.warning.number.any():
        warned = np.flatnonzero(data.warning.number)
        names = ", ".join(mujoco.mjtWarning(int(w)).name for w in warned)
        return Stop(Outcome.UNSTABLE, f"MuJoCo warning: {names}")
    if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
        return Stop(Outcome.UNSTABLE, "NaN in the state")
    return None


def check_tipped(motion: ObjectMotion) -> Stop | None:
    """The free-standing object knocked over or pushed away during synthesis (tilted past 20°
    or moved more than 2 cm, ground truth: the operator's eyes): a failed grasp."""
    if not motion.over():
        return None
    return Stop(
        Outcome.TIPPED,
        f"object tilted {np.degrees(motion.max_tilt):.0f}°, moved "
        f"{1e3 * motion.max_translation:.0f} mm",
    )
