"""MuJoCo's ground truth about the grasp: for metrics, the palm-collision stop and tests only.

Nothing here may feed a controller (docs/design.md: only sensed quantities drive the robot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from graspsim.scene import Scene


@dataclass(frozen=True)
class TrueContacts:
    """Per finger (FINGERS order): force-weighted contact point, outward object normal, and the
    total force the object applies to the fingertip (world frame); ``touching`` marks fingers with
    at least one pad-object contact."""

    positions: np.ndarray
    normals: np.ndarray
    forces: np.ndarray
    touching: np.ndarray


@dataclass(frozen=True)
class Collisions:
    """Robot parts other than fingertip pads touching the object, and robot-table/floor contact;
    ``culprits`` names the robot geoms involved (empty when there is no collision)."""

    palm_object: bool
    robot_table: bool
    culprits: tuple[str, ...] = ()


class TipContacts(NamedTuple):
    """The fingertip-object contacts of one moment as MuJoCo holds them, read and not yet
    combined (:func:`combine_tip_contacts`): per fingertip-object contact its row in ``frames``
    and ``points`` (which hold every contact of the moment: one copy is cheaper than picking),
    its finger, its sign (+1 when the object is the contact's ``geom[0]``, the normal pointing
    object -> tip) and its force in the contact frame (``mj_contactForce``, 6 numbers); the
    frames hold 9 numbers a contact, the normal first, the points are in the world frame (a
    named tuple: made every tick, where a frozen dataclass's construction costs a microsecond)."""

    rows: list[int]
    fingers: list[int]
    signs: list[float]
    local: np.ndarray
    frames: np.ndarray
    points: np.ndarray


def read_tip_contacts(scene: Scene) -> TipContacts:
    """Copy the fingertip-object contacts out of ``data.contact`` with their forces: the part of
    :func:`true_contacts` that reads MuJoCo (a record that keeps them combines them later)."""
    model, data = scene.model, scene.data
    if not data.ncon:
        return TipContacts([], [], [], np.zeros((0, 6)), np.zeros((0, 9)), np.zeros((0, 3)))
    contact = data.contact
    sides, finger_of = scene.tip_object_sides, scene.robot.finger_of_geom
    rows, fingers, signs = [], [], []
    for c, (g0, g1) in enumerate(contact.geom.tolist()):
        side = sides[g0][g1]
        if side:  # +1: the object is geom[0], the tip geom[1] (the normal points object -> tip)
            rows.append(c)
            fingers.append(int(finger_of[g1 if side > 0 else g0]))
            signs.append(float(side))
    local = np.zeros((len(rows), 6))
    for i, c in enumerate(rows):
        mujoco.mj_contactForce(model, data, c, local[i])
    return TipContacts(rows, fingers, signs, local, contact.frame.copy(), contact.pos.copy())


def combine_tip_contacts(tips: TipContacts, fingers: int) -> TrueContacts:
    """Per finger (of ``fingers``): the force-weighted contact point, the outward object normal,
    the total force the object applies to the fingertip, whether it touches."""
    k = fingers
    weighted_pos = np.zeros((k, 3))
    normal_sum = np.zeros((k, 3))
    forces = np.zeros((k, 3))
    weight = np.zeros(k)
    for i, (row, finger, sign) in enumerate(zip(tips.rows, tips.fingers, tips.signs, strict=True)):
        local = tips.local[i]
        frame = tips.frames[row].reshape(3, 3)
        # The solver's force acts on geom[1] along +normal; the tip is geom[1] if sign = +1.
        forces[finger] += sign * (frame.T @ local[:3])
        w = max(local[0], 1e-9)
        weighted_pos[finger] += w * tips.points[row]
        normal_sum[finger] += w * sign * frame[0]
        weight[finger] += w
    touching = weight > 0
    positions = np.where(touching[:, None], weighted_pos / np.maximum(weight, 1e-12)[:, None], 0)
    norms = np.linalg.norm(normal_sum, axis=1, keepdims=True)
    normals = np.where(touching[:, None], normal_sum / np.maximum(norms, 1e-12), 0)
    return TrueContacts(positions, normals, forces, touching)


def true_contacts(scene: Scene) -> TrueContacts:
    """Fingertip-object contacts from ``data.contact`` and ``mj_contactForce``."""
    return combine_tip_contacts(read_tip_contacts(scene), len(scene.robot.tip_geoms))


def collisions(scene: Scene) -> Collisions:
    """Palm or finger links (not pads) on the object; any robot geom on the table or floor."""
    data = scene.data
    robot_geoms, tip_geoms = scene.robot.robot_geom_mask, scene.robot.tip_geom_mask
    object_mask, table_mask = scene.object_geom_mask, scene.environment_geom_mask
    palm = table = False
    if data.ncon:
        geoms = data.contact.geom[: data.ncon]
        g0, g1 = geoms[:, 0], geoms[:, 1]
        if not scene.stop_pairs[g0, g1].any():  # the usual tick: one lookup
            return Collisions(False, False)
        link0 = robot_geoms[g0] & ~tip_geoms[g0]
        link1 = robot_geoms[g1] & ~tip_geoms[g1]
        on_object = (link0 & object_mask[g1]) | (link1 & object_mask[g0])
        on_table = (robot_geoms[g0] & table_mask[g1]) | (robot_geoms[g1] & table_mask[g0])
        palm, table = bool(on_object.any()), bool(on_table.any())
        if palm or table:
            involved = geoms[on_object | on_table].ravel()
            names = {scene.model.geom(g).name for g in involved if robot_geoms[g]}
            return Collisions(palm, table, tuple(sorted(names)))
    return Collisions(palm, table)


def object_axis(scene: Scene) -> np.ndarray:
    """World direction of the object's major axis (its body z for the paper's objects, else the
    axis its model gives, :attr:`graspsim.model_files.ObjectSpec.major_axis`)."""
    rotation = scene.data.xmat[scene.object_body].reshape(3, 3)
    axis = scene.major_axis
    if axis[0] == 0.0 and axis[1] == 0.0 and axis[2] == 1.0:
        return rotation[:, 2].copy()
    return rotation @ axis


#: Tilt (rad) past which the object counts as tipped over, and the translation (m) past which
#: it counts as pushed away: either during synthesis is the ``tipped`` outcome.
TIPPED_TILT = np.radians(20.0)
MOVED_DISTANCE = 0.02


#: The fields of :meth:`ObjectMotion.to_json` and their types (the results' columns
#: ``object_motion_<field>``).
OBJECT_MOTION_FIELDS = {
    "translation_m": float,
    "tilt_rad": float,
    "yaw_rad": float,
    "max_tilt_rad": float,
    "max_translation_m": float,
    "tipped": bool,
    "net_horizontal_force_median_n": float,
    "net_horizontal_force_max_n": float,
}


class ObjectMotion:
    """How the object moved from a start (the control start): for the record only.

    Once per tick, :meth:`observe` (or :meth:`update`, which also takes the tick's contacts)
    keeps the largest tilt and translation, and :meth:`pushed` the net force the fingertips
    apply to the object (horizontal part, the part its support resists by friction and its
    footprint); :meth:`to_json` gives the translation (m), tilt (rad, the angle between the
    object's major axis now and at the start), yaw (rad, about the start's major axis), the
    largest tilt and translation, ``tipped`` (largest tilt > 20° or largest translation > 2 cm:
    :meth:`over`) and the net-force figures (N).
    """

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        data, body = scene.data, scene.object_body
        self.position0 = data.xpos[body].copy()
        self.rotation0 = data.xmat[body].reshape(3, 3).copy()
        self.net_forces: list[float] = []
        # The smallest cosine of the tilt and the largest squared translation so far: the tilt
        # and the translation are monotone in them, so their largest values follow at once.
        self._min_cosine = 1.0
        self._max_distance2 = 0.0
        self._start = self.position0.tolist()
        self._axis0 = self.rotation0[:, 2].tolist()

    @property
    def max_tilt(self) -> float:
        """The largest tilt so far (rad)."""
        return math.acos(min(max(self._min_cosine, -1.0), 1.0))

    @property
    def max_translation(self) -> float:
        """The largest translation so far (m)."""
        return math.sqrt(self._max_distance2)

    def _tilt(self) -> float:
        axis = self.scene.data.xmat[self.scene.object_body].reshape(3, 3)[:, 2]
        return float(np.arccos(np.clip(axis @ self.rotation0[:, 2], -1.0, 1.0)))

    def _translation(self) -> float:
        return float(np.linalg.norm(self.scene.data.xpos[self.scene.object_body] - self.position0))

    def update(self, truth: TrueContacts) -> None:
        """One tick: the object's pose now (:meth:`observe`) and the fingertips' forces
        (:meth:`pushed`)."""
        self.observe()
        self.pushed(truth.forces)

    def observe(self) -> None:
        """One tick of the object's pose: the cosine of its tilt and its squared translation,
        in plain floats (3-vectors: numpy's per-call cost would exceed the arithmetic)."""
        data, body = self.scene.data, self.scene.object_body
        (x, y, z), r = data.xpos[body].tolist(), data.xmat[body].tolist()
        (x0, y0, z0), (a0, a1, a2) = self._start, self._axis0
        # r is row-major: the major axis (z) is its third column.
        self._min_cosine = min(self._min_cosine, r[2] * a0 + r[5] * a1 + r[8] * a2)
        distance2 = (x - x0) ** 2 + (y - y0) ** 2 + (z - z0) ** 2
        self._max_distance2 = max(self._max_distance2, distance2)

    def pushed(self, forces: np.ndarray) -> None:
        """Keep the horizontal part of the net force of the fingertips' ``forces`` (per finger,
        the object's force on each tip, :attr:`TrueContacts.forces`) on the object."""
        net = -forces.sum(axis=0)  # the fingertips' force on the object
        self.net_forces.append(float(np.hypot(net[0], net[1])))

    def over(self) -> bool:
        """Whether the object has tipped past 20° or moved more than 2 cm so far."""
        return self.max_tilt > TIPPED_TILT or self.max_translation > MOVED_DISTANCE

    def to_json(self) -> dict:
        """The figures of the motion so far (the fields of :data:`OBJECT_MOTION_FIELDS`)."""
        data, body = self.scene.data, self.scene.object_body
        rotation = data.xmat[body].reshape(3, 3)
        relative = self.rotation0.T @ rotation
        forces = np.asarray(self.net_forces) if self.net_forces else np.zeros(1)
        return {
            "translation_m": self._translation(),
            "tilt_rad": self._tilt(),
            "yaw_rad": float(np.arctan2(relative[1, 0], relative[0, 0])),
            "max_tilt_rad": self.max_tilt,
            "max_translation_m": self.max_translation,
            "tipped": self.over(),
            "net_horizontal_force_median_n": float(np.median(forces)),
            "net_horizontal_force_max_n": float(forces.max()),
        }
