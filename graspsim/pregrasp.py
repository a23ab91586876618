"""Randomised pre-grasp poses: the paper's "randomly selected configuration relative to the object".

The object's pose and model are known as if from vision. The palm faces the object along a
random approach from the robot's side. Draws whose open hand would already touch the object or
the table are rejected by the trial (a planner with the object's model from vision does the same).

Two contacts (Fig. 4a): the angle between the contact line (F3 to F1/F2, the palm's y axis) and
the major axis is drawn first, uniformly over [0, π/2], and the hand is placed for it: the
approach orthogonal to the line, aimed at the middle of a chord of the object along the line that
fits between the open pads, backed off along the approach until the open hand clears the object
and the table, and kept only if a preview of the guarded close on the model brings a pad of each
virtual finger onto the object. With open pads only 0.126 m apart and the roll 0.2 m tall, small
angles are the paper's rim-straddling starts: one contact on the top face, the other on the
side. Angles below about 0.15 rad have no such placement (the upper pad would not be over the top
face), so the trial draws another angle. Three contacts (Fig. 6a): the angle between the palm
normal and the major axis is drawn near 1 rad, the palm rolled at random and aimed near the axis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from graspsim.model_files import ObjectSpec
from graspsim.posing import look_at_rotation

#: Spread of the preshape: F1/F2 beside each other against F3, or the three-finger tripod.
PRESHAPE_SPREAD = {2: 0.0, 3: np.pi / 3}


@dataclass(frozen=True)
class PreGrasp:
    """A sampled start: palm pose (world), hand spread, the approach (palm normal) and the
    intended contact line (palm y axis), both world unit vectors."""

    palm: pin.SE3
    spread: float
    approach: np.ndarray
    line: np.ndarray


#: How far outside the object the aiming ray starts (m).
RAY_START = 0.5
#: Palm site to the end of a straight fingertip pad (finger reach 0.114 m + pad radius 0.012 m).
FINGERTIP_END = 0.126
#: Palm site to the centre of a straight fingertip pad, along the palm normal (m).
FINGERTIP_REACH = 0.114
#: Two contacts: the largest approach elevation below the horizontal (rad).
MAX_ELEVATION = 1.2
#: Chords of the object along the contact line that the open pads (0.126 m apart) can straddle
#: with room to spare, and that give the grasp some size (m).
MIN_SPAN = 0.03
MAX_SPAN = 0.11
#: Random points of the object tried for a chord that fits.
AIM_DRAWS = 400
#: Pad centres start up to this far beyond the chord's midpoint, along the approach (m).
MAX_TIP_DEPTH = 0.02
#: The open hand keeps a clearance drawn in this range from the object and the table (m), backed
#: off along its approach in steps of at least BACK_OFF_STEP, at most MAX_BACK_OFF in all.
MIN_CLEARANCE = 0.002
MAX_CLEARANCE = 0.01
BACK_OFF_STEP = 0.002
MAX_BACK_OFF = 0.15
#: Along its normal the palm stays at least this far from the object (m), so that the fingertip
#: ends reach at most 5 cm past the surface the palm faces and the palm keeps room while the
#: contacts move.
MIN_STANDOFF = FINGERTIP_END - 0.05
#: The palm, knuckles and wrist keep at least this far from the object (m), for the same reason.
MIN_PALM_CLEARANCE = 0.03

#: ``surface_distance(start, direction)``: ray distance to the object's surface, None on a miss.
SurfaceDistance = Callable[[np.ndarray, np.ndarray], "float | None"]


class HandModel(Protocol):
    """What placing the hand needs of the hand and the object's model
    (:class:`graspsim.posing.OpenHandModel`)."""

    def clearance(self, palm: pin.SE3) -> float:
        """Signed distance of the open hand at ``palm`` to the object and the table."""
        ...

    def palm_clearance(self, palm: pin.SE3) -> float:
        """Signed distance of the palm, knuckles and wrist (no fingers) to the object."""
        ...

    def closing_touch(self, palm: pin.SE3) -> np.ndarray:
        """Per finger, the inner angle at which its pad would meet the object, or inf."""
        ...


def _ray_exit(start: np.ndarray, direction: np.ndarray, radius: float, half_height: float) -> float:
    """Distance from ``start`` (inside the bounding cylinder, axis z through the origin) along
    ``direction`` to the cylinder's surface."""
    exits = []
    dxy, pxy = direction[:2], start[:2]
    a, b, c = dxy @ dxy, 2 * pxy @ dxy, pxy @ pxy - radius**2
    if a > 1e-12:
        exits.append((-b + np.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a))
    if abs(direction[2]) > 1e-12:
        exits.append((np.sign(direction[2]) * half_height - start[2]) / direction[2])
    return float(min(t for t in exits if t >= 0))


def sample_pregrasp(
    rng: np.random.Generator,
    obj: ObjectSpec,
    centre: np.ndarray,
    contacts: int,
    robot_xy: np.ndarray,
    surface_distance: SurfaceDistance | None = None,
    hand: HandModel | None = None,
    line_angle: float | None = None,
    tilt: tuple[float, float, float, float] = (1.0, 0.12, 0.7, 1.3),
) -> PreGrasp | None:
    """Draw a palm pose about the object centred at ``centre``, approached from the robot's side.

    ``surface_distance(start, direction)`` gives the distance from a world point along a unit
    direction to the object's surface (None if the ray misses): the object's model as known from
    vision. Without it the object's bounding cylinder stands in. ``hand`` answers clearance and
    closing-preview queries on the model (two contacts only; without it neither is checked).
    ``line_angle`` is the two-contact start's contact-line angle to the major axis (drawn with
    :func:`draw_line_angle` when None). ``tilt``: three contacts, the palm normal's angle to
    the major axis is drawn from a normal distribution (mean, sd) clipped to [low, high] (rad;
    default Fig. 6a's start, about 1 rad; a regrasp may ask for another, graspsim/trial/regrasp/).
    Returns None when no aim was found.
    """
    towards_object = np.asarray(centre[:2], dtype=float) - np.asarray(robot_xy, dtype=float)
    azimuth0 = np.arctan2(towards_object[1], towards_object[0])
    azimuth = azimuth0 + rng.uniform(-0.5, 0.5)
    if contacts == 2:
        angle = draw_line_angle(rng) if line_angle is None else line_angle
        return _two_contact_pregrasp(rng, obj, centre, azimuth, angle, surface_distance, hand)
    return _three_contact_pregrasp(rng, obj, centre, azimuth, surface_distance, tilt)


def draw_line_angle(rng: np.random.Generator) -> float:
    """The angle (rad) between a two-contact start's contact line and the major axis: uniform
    over [0, π/2] as in Fig. 4a."""
    return float(rng.uniform(0.0, np.pi / 2))


def _two_contact_pregrasp(
    rng: np.random.Generator,
    obj: ObjectSpec,
    centre: np.ndarray,
    azimuth: float,
    angle: float,
    surface_distance: SurfaceDistance | None,
    hand: HandModel | None,
) -> PreGrasp | None:
    """The contact line first, then a hand that closes along it (Fig. 4a's broad start).

    The open fingers close in the palm's y-z plane, their pads moving mostly along the palm's y
    axis (F3 towards F1/F2) and a little back towards the palm, so the contact line is about the
    palm's y axis ``line``, at the given ``angle`` θ to the major axis. The approach is
    orthogonal to it, with an elevation below the horizontal of at most θ; the line then tilts
    partly sideways, across the approach, rather than only along it. The pads can only meet
    surfaces that face them along the line, and as they close they also move back, away from a
    surface that faces the palm, so small angles are rim-straddling starts: one pad above the top
    face, the other beside the flank that the line tilts towards, where the approach is tangent to
    the object. The aim is the midpoint of a chord of the object along ``line`` through a random
    point of the object, the chord between MIN_SPAN and MAX_SPAN long so that the open pads can
    straddle it; the pads' centres start level with it or up to MAX_TIP_DEPTH beyond, and the
    hand is then backed off along the approach until it clears the object and the table; the palm
    must keep MIN_STANDOFF along its normal from the object, and the palm, knuckles and wrist
    MIN_PALM_CLEARANCE from it (room for the moving contacts). The placement is kept if the
    previewed close brings a pad of each virtual finger onto the object before its links touch
    anything; otherwise another chord is drawn, up to AIM_DRAWS times.
    """
    approach, line = _contact_line(rng, azimuth, angle)
    centre = np.asarray(centre, dtype=float)
    rotation = np.column_stack([np.cross(line, approach), line, approach])
    for _ in range(AIM_DRAWS):
        chord = _chord(_aim_point(rng, obj, centre), line, obj, centre, surface_distance)
        if chord is None or not MIN_SPAN <= chord[1] <= MAX_SPAN:
            continue
        palm = _palm_over_chord(rng, *chord, rotation, approach)
        margin = rng.uniform(MIN_CLEARANCE, MAX_CLEARANCE)
        palm = _backed_off(palm, approach, margin, hand)
        if palm is None or _standoff(palm, surface_distance) < MIN_STANDOFF:
            continue
        if hand is not None and hand.palm_clearance(palm) < MIN_PALM_CLEARANCE:
            continue
        if _both_ends_touched(palm, hand):
            return PreGrasp(palm, PRESHAPE_SPREAD[2], approach, line)
    return None


def _contact_line(
    rng: np.random.Generator, azimuth: float, angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(approach, line)`` of a two-contact start (world unit vectors): the approach from
    ``azimuth`` with an elevation below the horizontal drawn up to ``angle`` (at most
    MAX_ELEVATION), and orthogonal to it the contact line at ``angle`` to the major axis, tilted
    to either side across the approach and pointing either way."""
    elevation = rng.uniform(0.0, min(angle, MAX_ELEVATION))
    horizontal = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    approach = np.cos(elevation) * horizontal + np.array([0.0, 0.0, -np.sin(elevation)])
    # The plane orthogonal to the approach: its horizontal direction and its steepest one.
    across = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
    steepest = np.cross(approach, across)
    # |line · z| = sin(tilt) cos(elevation) = cos(angle).
    tilt = np.arcsin(np.clip(np.cos(angle) / np.cos(elevation), -1.0, 1.0))
    tilt_sign = 1.0 if rng.uniform() < 0.5 else -1.0
    line = tilt_sign * np.cos(tilt) * across + np.sin(tilt) * steepest
    if rng.uniform() < 0.5:
        line = -line
    return approach, line


def _aim_point(rng: np.random.Generator, obj: ObjectSpec, centre: np.ndarray) -> np.ndarray:
    """A random point (world) of the box that bounds the object about ``centre``: where a
    chord along the contact line is tried."""
    inside = np.array(
        [
            rng.uniform(-1.0, 1.0) * obj.radius,
            rng.uniform(-1.0, 1.0) * obj.radius,
            rng.uniform(-1.0, 1.0) * obj.half_height,
        ]
    )
    return centre + inside


def _palm_over_chord(
    rng: np.random.Generator,
    middle: np.ndarray,
    span: float,
    rotation: np.ndarray,
    approach: np.ndarray,
) -> pin.SE3:
    """The palm (orientation ``rotation``) with its pads' centres level with the chord's
    ``middle`` or up to MAX_TIP_DEPTH beyond it along ``approach``, shifted at random within
    the room the open pads leave around a chord of length ``span`` (before any backing off)."""
    slack = 0.5 * (MAX_SPAN - span)
    shift = rotation @ np.array([rng.uniform(-0.01, 0.01), rng.uniform(-slack, slack), 0.0])
    depth = rng.uniform(0.0, MAX_TIP_DEPTH)
    return pin.SE3(rotation, middle + shift - (FINGERTIP_REACH - depth) * approach)


def _backed_off(
    palm: pin.SE3, approach: np.ndarray, margin: float, hand: HandModel | None
) -> pin.SE3 | None:
    """``palm`` moved back along ``approach`` until the open hand is ``margin`` clear of the
    object and the table (the clearance is a signed distance, so each step backs off at least the
    overlap), or None when that takes more than MAX_BACK_OFF (the table in the way)."""
    if hand is None:
        return palm
    backed = 0.0
    clearance = hand.clearance(palm)
    while clearance < margin:
        step = max(margin - clearance, BACK_OFF_STEP)
        backed += step
        if backed > MAX_BACK_OFF:
            return None
        palm = pin.SE3(palm.rotation, palm.translation - step * approach)
        clearance = hand.clearance(palm)
    return palm


def _standoff(palm: pin.SE3, surface_distance: SurfaceDistance | None) -> float:
    """Distance from the palm along its normal to the object (inf if it misses or unknown)."""
    if surface_distance is None:
        return np.inf
    hit = surface_distance(palm.translation, palm.rotation[:, 2])
    return np.inf if hit is None else float(hit)


def _both_ends_touched(palm: pin.SE3, hand: HandModel | None) -> bool:
    """Whether the previewed close brings a pad of F1/F2 and the pad of F3 onto the object."""
    if hand is None:
        return True
    touch = np.isfinite(hand.closing_touch(palm))
    return bool(touch[:2].any() and touch[2])


def _chord(
    point: np.ndarray,
    line: np.ndarray,
    obj: ObjectSpec,
    centre: np.ndarray,
    surface_distance: SurfaceDistance | None,
) -> tuple[np.ndarray, float] | None:
    """Midpoint (world) and length of the object's chord along ``line`` through ``point``, from
    two rays coming in from outside along ±line; None when the line misses the object."""
    if surface_distance is None:
        local = point - centre
        if np.hypot(*local[:2]) > obj.radius or abs(local[2]) > obj.half_height:
            return None
        ends = [
            point + sign * _ray_exit(local, sign * line, obj.radius, obj.half_height) * line
            for sign in (1.0, -1.0)
        ]
    else:
        ends = []
        for sign in (1.0, -1.0):
            outside = point + sign * RAY_START * line
            hit = surface_distance(outside, -sign * line)
            if hit is None:
                return None
            ends.append(outside - sign * hit * line)
    span = float(np.linalg.norm(ends[0] - ends[1]))
    return 0.5 * (ends[0] + ends[1]), span


def _three_contact_pregrasp(
    rng: np.random.Generator,
    obj: ObjectSpec,
    centre: np.ndarray,
    azimuth: float,
    surface_distance: SurfaceDistance | None,
    tilt: tuple[float, float, float, float] = (1.0, 0.12, 0.7, 1.3),
) -> PreGrasp | None:
    """The tripod's start: the angle between the palm normal and the major axis near 1 rad
    (Fig. 6a), rolled at random, aimed near the axis with the open fingertips reaching up to a
    few centimetres past the aimed surface point."""
    mean, sd, low, high = tilt
    from_vertical = float(np.clip(rng.normal(mean, sd), low, high))
    elevation = np.pi / 2 - from_vertical
    roll = rng.uniform(-np.pi, np.pi)
    approach = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            -np.sin(elevation),
        ]
    )
    # The tripod closes around the object, so aim near its axis.
    spread_xy = 0.2
    inside = np.array(
        [
            rng.uniform(-spread_xy, spread_xy) * obj.radius,
            rng.uniform(-spread_xy, spread_xy) * obj.radius,
            rng.uniform(-1.0, 1.0) * obj.half_height,
        ]
    )
    if surface_distance is None:
        surface = inside - _ray_exit(inside, -approach, obj.radius, obj.half_height) * approach
    else:
        outside = np.asarray(centre, dtype=float) + inside - RAY_START * approach
        hit = surface_distance(outside, approach)
        if hit is None:
            return None
        surface = outside + hit * approach - np.asarray(centre, dtype=float)
    depth = rng.uniform(0.0, 0.05)
    rotation = look_at_rotation(approach, roll=roll)
    shift = rotation @ np.array([rng.uniform(-0.01, 0.01), rng.uniform(-0.05, 0.05), 0.0])
    palm_pos = np.asarray(centre, dtype=float) + surface - (FINGERTIP_END - depth) * approach
    palm_pos += shift
    return PreGrasp(
        pin.SE3(rotation, palm_pos), PRESHAPE_SPREAD[3], approach, rotation[:, 1].copy()
    )
