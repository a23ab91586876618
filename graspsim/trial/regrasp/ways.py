"""The ways from where a failed attempt left the arm to a new start's retreat pose, on the
model (:class:`_Ways`; step 3 of :mod:`graspsim.trial.regrasp`)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from graspsim.scene import HOME_ARM_QPOS
from graspsim.trial.regrasp.planner import Planner

#: After backing off the hand rises this far (m), away from the table; the way to a new start
#: goes by its retreat pose raised this far when the straight way is not clear.
LIFT = 0.06
#: The way to a new start may go by way of the palm raised by one of these from where it is
#: (m, on the arm's branch), by way of the home pose (the palm 17 cm above the towel roll's
#: top, facing down) or that pose raised HIGH_RISE, and by way of the retreat pose raised by
#: one of OVER_RISES (:class:`_Ways`).
CLEAR_RISES = (0.10, 0.20)
HIGH_RISE = 0.10
OVER_RISES = (LIFT, 2.5 * LIFT)
#: The way in's arm poses before the pre-grasp keep this far from the joint limits (rad).
VIA_LIMIT_ROOM = 0.02


class _Ways:
    """The ways from the arm now (``seed``) to a retreat pose, on the model: joint-space lines
    of :func:`move` through via poses, each line checked (:meth:`Planner.clear_between`).

    The joint-space line from where a failed attempt left the arm straight to a new start
    often sweeps the hand through the object (every one of the 146 reachable draws of seed 9
    of the three-contact towel roll, after its ``joint_limit``): the new start may need the
    wrist turned over or the elbow on the other side. So the way may first go to a *hub* clear
    of the object, reached from the arm now by lines that are the same for every draw (checked
    once): the arm now itself; the palm raised by one of :data:`CLEAR_RISES` on the arm's own
    branch ("up"); the home pose, the palm facing down above the object, or that pose raised
    :data:`HIGH_RISE` ("high"), straight or by way of an "up". From a hub it goes to the retreat
    pose straight or by way of the retreat pose raised by one of :data:`OVER_RISES` ("above
    the retreat"). Hubs are tried nearest first."""

    def __init__(self, planner: Planner, seed: np.ndarray, margin: float) -> None:
        self.planner, self.margin = planner, margin
        clear = planner.clear_between
        # Each hub: its arm pose, the via poses to it and their names.
        self.hubs: list[tuple[np.ndarray, list[np.ndarray], list[str]]] = [(seed, [], [])]
        palm = planner.palm_at(seed)
        ups = []
        for rise in CLEAR_RISES:
            raised = pin.SE3(palm.rotation, palm.translation + rise * planner.up)
            up = planner.arm_for(raised, seed, room=VIA_LIMIT_ROOM, anywhere=False)
            if up is not None and planner.straight(seed, up) and clear(seed, up, margin):
                ups.append(up)
                self.hubs.append((up, [up], ["up"]))
        home = np.asarray(HOME_ARM_QPOS, dtype=float)
        top = planner.palm_at(home)
        lifted = pin.SE3(top.rotation, top.translation + HIGH_RISE * planner.up)
        high = planner.arm_for(lifted, home, room=VIA_LIMIT_ROOM, anywhere=False)
        for name, pose in (("home", home), ("high", high)):
            if pose is None:
                continue
            for via in ([], *([up] for up in ups)):
                if clear(via[-1] if via else seed, pose, margin):
                    self.hubs.append((pose, [*via, pose], ["up"] * len(via) + [name]))
                    break

    def to(
        self, retreat: np.ndarray, back: pin.SE3, margin: float
    ) -> tuple[list[np.ndarray], list[str]] | None:
        """The via poses and their names of the first clear way from the arm now to the arm
        ``retreat`` (the palm at ``back``), the open hand keeping ``margin`` from the object
        and the table on the legs into it; None when none is clear."""
        planner = self.planner
        overs: list[np.ndarray | None] = []
        for rise in OVER_RISES:
            above = pin.SE3(back.rotation, back.translation + rise * planner.up)
            over = planner.arm_for(above, retreat, room=VIA_LIMIT_ROOM, anywhere=False)
            ok = over is not None and planner.clear_between(over, retreat, margin)
            overs.append(over if ok else None)
        for hub, via, names in self.hubs:
            if planner.clear_between(hub, retreat, margin):
                return via, names
            for over in overs:
                if over is not None and planner.clear_between(hub, over, margin):
                    return [*via, over], [*names, "above the retreat"]
        return None
