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


def _exit_distance(direction: np.ndarray, radius: float, half_height: float) -> float:
    """Distance from the centre along ``direction`` to the bounding cylinder's surface."""
    horizontal = np.linalg.norm(direction[:2])
    side = radius / horizontal if horizontal > 1e-9 else np.inf
    cap = half_height / abs(direction[2]) if abs(direction[2]) > 1e-9 else np.inf
    return float(min(side, cap))


#: Half the free gap between F3 and F1/F2 when open (proximal joints ±75 mm, links ≈ 12 mm).
FINGER_GAP_HALF = 0.063


def _finger_plane_shift(rng: np.random.Generator, obj: ObjectSpec, palm_y: np.ndarray) -> float:
    """Offset of the palm along its y axis (F3 -> F1/F2) from the object's centre.

    If the object's extent along palm y fits between the open fingers, the offset keeps it there;
    otherwise it moves F1/F2 past the object's far end (they close onto an end face, F3 onto the
    side: the paper's starts with "one contact on the top").
    """
    along_axis = abs(float(palm_y[2]))  # the object's major axis is world z
    extent = obj.half_height * along_axis + obj.radius * np.sqrt(max(0.0, 1 - along_axis**2))
    room = FINGER_GAP_HALF - extent - 0.003
    if room > 0:
        return float(rng.uniform(-room, room))
    return float(extent - FINGER_GAP_HALF + rng.uniform(0.005, 0.03)) * np.sign(palm_y[2] or 1.0)


def sample_pregrasp(
    rng: np.random.Generator,
    obj: ObjectSpec,
    centre: np.ndarray,
    contacts: int,
    robot_xy: np.ndarray,
) -> PreGrasp:
    """Draw a palm pose about the object centred at ``centre``, approached from the robot's side."""
    towards_object = np.asarray(centre[:2], dtype=float) - np.asarray(robot_xy, dtype=float)
    azimuth0 = np.arctan2(towards_object[1], towards_object[0])
    azimuth = azimuth0 + rng.uniform(-0.5, 0.5)
    if contacts == 2:
        # Angle of the approach below the horizontal, and the roll that sets the contact line.
        elevation = rng.uniform(0.0, 0.9)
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
    height_offset = rng.uniform(-0.3, 0.3) * obj.half_height
    aim = np.asarray(centre, dtype=float) + np.array([0.0, 0.0, height_offset])
    standoff = _exit_distance(-approach, obj.radius, obj.half_height) + rng.uniform(0.02, 0.06)
    rotation = look_at_rotation(approach, roll=roll)
    shift = rotation @ np.array(
        [rng.uniform(-0.01, 0.01), _finger_plane_shift(rng, obj, rotation[:, 1]), 0.0]
    )
    palm_pos = aim - standoff * approach + shift
    return PreGrasp(pin.SE3(rotation, palm_pos), PRESHAPE_SPREAD[contacts], approach, roll)
