"""MuJoCo's ground truth about the grasp: for metrics, the palm-collision stop and tests only.

Nothing here may feed a controller (docs/design.md: only sensed quantities drive the robot).
"""

from __future__ import annotations

from dataclasses import dataclass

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


def true_contacts(scene: Scene) -> TrueContacts:
    """Fingertip-object contacts from ``data.contact`` and ``mj_contactForce``."""
    model, data = scene.model, scene.data
    tip_geoms = scene.robot.tip_geoms
    k = len(tip_geoms)
    weighted_pos = np.zeros((k, 3))
    normal_sum = np.zeros((k, 3))
    forces = np.zeros((k, 3))
    weight = np.zeros(k)
    if data.ncon:
        geoms = data.contact.geom[: data.ncon]
        object_mask, tip_mask = scene.object_geom_mask, scene.robot.tip_geom_mask
        # sign +1: object is geom[0], the tip geom[1] (the normal points object -> tip).
        forward = object_mask[geoms[:, 0]] & tip_mask[geoms[:, 1]]
        backward = object_mask[geoms[:, 1]] & tip_mask[geoms[:, 0]]
        local = np.zeros(6)
        finger_of = scene.robot.finger_of_geom
        for c in np.flatnonzero(forward | backward).tolist():
            sign = 1.0 if forward[c] else -1.0
            finger = int(finger_of[geoms[c, 1] if forward[c] else geoms[c, 0]])
            mujoco.mj_contactForce(model, data, c, local)
            frame = data.contact.frame[c].reshape(3, 3)
            # The solver's force acts on geom[1] along +normal; the tip is geom[1] if sign = +1.
            forces[finger] += sign * (frame.T @ local[:3])
            w = max(local[0], 1e-9)
            weighted_pos[finger] += w * data.contact.pos[c]
            normal_sum[finger] += w * sign * frame[0]
            weight[finger] += w
    touching = weight > 0
    positions = np.where(touching[:, None], weighted_pos / np.maximum(weight, 1e-12)[:, None], 0)
    norms = np.linalg.norm(normal_sum, axis=1, keepdims=True)
    normals = np.where(touching[:, None], normal_sum / np.maximum(norms, 1e-12), 0)
    return TrueContacts(positions, normals, forces, touching)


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

    :meth:`update` once per tick keeps the largest tilt and translation, and the net force the
    fingertips apply to the object (horizontal part, the part its support resists by friction
    and its footprint); :meth:`to_json` gives the translation (m), tilt (rad, the angle between
    the object's major axis now and at the start), yaw (rad, about the start's major axis), the
    largest tilt and translation, ``tipped`` (largest tilt > 20° or largest translation > 2 cm:
    :meth:`over`) and the net-force figures (N).
    """

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        data, body = scene.data, scene.object_body
        self.position0 = data.xpos[body].copy()
        self.rotation0 = data.xmat[body].reshape(3, 3).copy()
        self.max_tilt = 0.0
        self.max_translation = 0.0
        self.net_forces: list[float] = []

    def _tilt(self) -> float:
        axis = self.scene.data.xmat[self.scene.object_body].reshape(3, 3)[:, 2]
        return float(np.arccos(np.clip(axis @ self.rotation0[:, 2], -1.0, 1.0)))

    def _translation(self) -> float:
        return float(np.linalg.norm(self.scene.data.xpos[self.scene.object_body] - self.position0))

    def update(self, truth: TrueContacts) -> None:
        self.max_tilt = max(self.max_tilt, self._tilt())
        self.max_translation = max(self.max_translation, self._translation())
        net = -truth.forces.sum(axis=0)  # the fingertips' force on the object
        self.net_forces.append(float(np.hypot(net[0], net[1])))

    def over(self) -> bool:
        """Whether the object has tipped past 20° or moved more than 2 cm so far."""
        return self.max_tilt > TIPPED_TILT or self.max_translation > MOVED_DISTANCE

    def to_json(self) -> dict:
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
