"""Randomised pre-grasp poses: the paper's "randomly selected configuration relative to the object".

The object's pose is known as if from vision. The palm faces the object along a random
approach, a few millimetres to centimetres outside the object's bounding cylinder, rolled about
the approach at random and shifted across the fingers' plane at random. Draws whose open hand
would already touch the object or the table are rejected by the trial (a planner with the
object's model from vision does the same). For two contacts the roll, which sets the initial
angle between the contact line (F3 to F1/F2, the palm's y axis) and the major axis, is drawn over
[0, π/2] as in Fig. 4a; for three contacts the angle between the palm normal and the major axis
is drawn near 1 rad (Fig. 6a). Known limitation: with open fingers only 0.126 m apart, the
collision-free draws that survive for the towel roll have the contact line near π/2 (measured
initial orientations 1.35-1.57 rad), so Fig. 4a's broad start is not reproduced yet.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from graspsim.model_files import ObjectSpec
from graspsim.posing import look_at_rotation

#: Spread of the preshape: F1/F2 beside each other against F3, or the three-finger tripod.
PRESHAPE_SPREAD = {2: 0.0, 3: np.pi / 3}


@dataclass(frozen=True)
class PreGrasp:
    """A sampled start: palm pose (world) and hand spread."""

    palm: pin.SE3
    spread: float
    approach: np.ndarray
    roll: float


#: How far outside the object the aiming ray starts (m).
RAY_START = 0.5
#: Palm site to the end of a straight fingertip pad (finger reach 0.114 m + pad radius 0.012 m).
FINGERTIP_END = 0.126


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
    surface_distance: Callable[[np.ndarray, np.ndarray], float | None] | None = None,
) -> PreGrasp | None:
    """Draw a palm pose about the object centred at ``centre``, approached from the robot's side.

    ``surface_distance(start, direction)`` gives the distance from a world point along a unit
    direction to the object's surface (None if the ray misses): the object's model as known from
    vision. Without it the object's bounding cylinder stands in. Returns None when the drawn aim
    misses the object.
    """
    towards_object = np.asarray(centre[:2], dtype=float) - np.asarray(robot_xy, dtype=float)
    azimuth0 = np.arctan2(towards_object[1], towards_object[0])
    azimuth = azimuth0 + rng.uniform(-0.5, 0.5)
    if contacts == 2:
        # Angle of the approach below the horizontal, and the roll that sets the contact line.
        elevation = rng.uniform(0.0, 1.2)
        roll = rng.uniform(0.0, np.pi / 2)
    else:
        from_vertical = float(np.clip(rng.normal(1.0, 0.12), 0.7, 1.3))
        elevation = np.pi / 2 - from_vertical
        roll = rng.uniform(-np.pi, np.pi)
    approach = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            -np.sin(elevation),
        ]
    )
    # Aim at a random point of the object's surface facing the palm (rims included), and let the
    # open fingertips reach up to a few centimetres past it.
    # The tripod closes around the object, so for three contacts aim near its axis.
    spread_xy = 0.7 if contacts == 2 else 0.2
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
    return PreGrasp(pin.SE3(rotation, palm_pos), PRESHAPE_SPREAD[contacts], approach, roll)
