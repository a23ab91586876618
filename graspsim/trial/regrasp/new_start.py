"""The new pre-grasp of a regrasp (:func:`plan`; step 3 of :mod:`graspsim.trial.regrasp`): the
trial's own sampler on the object where vision sees it, a draw kept when its approach is new,
its previewed close touches with every virtual finger away from the avoided faces, and a clear
way leads to it on the model."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from graspsim.pregrasp import PreGrasp, draw_line_angle, sample_pregrasp
from graspsim.scene import HOME_ARM_QPOS
from graspsim.trial.placement import LINE_ANGLE_DRAWS, PREGRASP_DRAWS
from graspsim.trial.regrasp.planner import Planner
from graspsim.trial.regrasp.ways import VIA_LIMIT_ROOM, _Ways
from graspsim.trial.robot import TrialRobot

#: On the way to the retreat pose the open hand keeps this far from the object and the table on
#: the model (m): the real hand lags its targets and its spread and fingers are still moving.
TRANSIT_CLEARANCE = 0.003
#: The new pre-grasp is entered from this far behind it along its approach (m).
RETREAT = 0.05
#: A new approach differs from every failed one by at least this (rad).
MIN_APPROACH_CHANGE = 0.1
#: Pre-grasp draws a regrasp's planner tries (place() tries PREGRASP_DRAWS for a first start; the
#: regrasp's checks are stricter).
REGRASP_DRAWS = 2 * PREGRASP_DRAWS
#: Three contacts: the palm normal's angle to the major axis of a start (mean, sd, low, high;
#: rad, :func:`graspsim.pregrasp.sample_pregrasp`): Fig. 6a's, and the regrasp's after a contact
#: on the top face.
FIG_6A_TILT = (1.0, 0.12, 0.7, 1.3)
STEEP_TILT = (0.45, 0.15, 0.15, 0.7)


@dataclass
class Planned:
    """A regrasp's plan: the pre-grasp, the arm poses of the way in (the via poses around the
    object if the straight way is not clear, :class:`_Ways`, the retreat pose :data:`RETREAT`
    behind the pre-grasp along its approach, the pre-grasp) and their names, what it avoided;
    or why there is none (``pregrasp`` None)."""

    pregrasp: PreGrasp | None
    path: list[np.ndarray] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    avoided: str = ""
    reason: str = ""


def plan(
    robot: TrialRobot,
    planner: Planner,
    rng: np.random.Generator,
    avoid: set[str],
    failed_approaches: Sequence[np.ndarray],
    seed_arm: np.ndarray,
) -> Planned:
    """A new pre-grasp (see :mod:`graspsim.trial.regrasp`, step 3), from the trial's placement
    stream."""
    cfg = robot.config
    base_xy = np.asarray(robot.scene.config.base_pos[:2])
    fallback: Planned | None = None
    line_angle = None
    # Three contacts that touched the top face: the tripod from nearer the axis, its fingers
    # reaching over the rim onto the side (the top grasp's contacts), instead of Fig. 6a's start.
    tilt = STEEP_TILT if cfg.contacts == 3 and "top" in avoid else FIG_6A_TILT
    # The way to the retreat pose keeps TRANSIT_CLEARANCE, or what the hand has now if less
    # (the back-off may have been cut short), less 2 mm,
    start_margin = min(TRANSIT_CLEARANCE, max(planner.hand_clearance_at(seed_arm) - 0.002, 0.0))
    ways = _Ways(planner, seed_arm, start_margin)
    for draw in range(REGRASP_DRAWS):
        if cfg.contacts == 2 and draw % LINE_ANGLE_DRAWS == 0:
            line_angle = draw_line_angle(rng)
        pre = sample_pregrasp(
            rng,
            planner.obj,
            planner.centre,
            cfg.contacts,
            base_xy,
            planner.surface_distance,
            planner.hand,
            line_angle,
            tilt,
        )
        if pre is None or _tried(pre, failed_approaches):
            continue
        pre, normals = planner.deepened(pre)
        if pre is None:
            continue
        on_avoided = bool(planner.faces_met(pre, normals) & avoid)
        if on_avoided and fallback is not None:
            continue
        planned = _way_in(planner, ways, pre, start_margin, avoid)
        if planned is None:
            continue
        if not on_avoided:
            return planned
        fallback = dataclasses.replace(
            planned, avoided=f"{planned.avoided} (no start without it: kept one on it)"
        )
    if fallback is not None:
        return fallback
    return Planned(
        None, reason=f"regrasp: no reachable, collision-free pre-grasp in {REGRASP_DRAWS} draws"
    )


def _tried(pre: PreGrasp, failed_approaches: Sequence[np.ndarray]) -> bool:
    """Whether the approach of ``pre`` is within :data:`MIN_APPROACH_CHANGE` of a failed one."""
    return any(
        np.arccos(np.clip(pre.approach @ a, -1.0, 1.0)) < MIN_APPROACH_CHANGE
        for a in failed_approaches
    )


def _way_in(
    planner: Planner, ways: _Ways, pre: PreGrasp, start_margin: float, avoid: set[str]
) -> Planned | None:
    """The plan to ``pre``: the retreat pose :data:`RETREAT` behind it and a clear way from the
    arm now through both (the open hand keeping ``start_margin``, or less if it will have less
    at the retreat pose); None when there is none."""
    back = pin.SE3(pre.palm.rotation, pre.palm.translation - RETREAT * pre.approach)
    # The pre-grasp's arm as place() solves it, then the retreat pose's from there; the
    # way from the arm now through both is checked on the model.
    arm = planner.arm_for(pre.palm, HOME_ARM_QPOS)
    retreat = None if arm is None else planner.arm_for(back, arm, room=VIA_LIMIT_ROOM)
    if retreat is None:
        return None
    if not planner.clear_between(retreat, arm):
        return None
    # Nor more than the hand will have at the retreat pose, less 2 mm.
    margin = min(start_margin, max(planner.hand_clearance_at(retreat) - 0.002, 0.0))
    way = ways.to(retreat, back, margin)
    if way is None:
        return None
    path, names = [*way[0], retreat, arm], [*way[1], "retreat", "pre-grasp"]
    return Planned(pre, path, avoided=",".join(sorted(avoid)), names=names)
