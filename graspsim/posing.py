"""Putting the hand somewhere: palm poses about an object and the arm configuration that reaches
them (IK on the robot's own Pinocchio model)."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from graspsim.kinematics import RobotKinematics
from graspsim.model_files import object_spec
from graspsim.robot_index import ARM_SLICE, FINGERS, HAND_SLICE
from graspsim.scene import HOME_ARM_QPOS, Scene

PALM_SITE = "bhand_palm_site"
#: The body whose subtree moves rigidly with the palm while the hand is open (wrist flange on).
HAND_ROOT_BODY = "wam_link7"
#: Distances beyond this (m) are not resolved by :class:`OpenHandModel`.
CLEARANCE_DISTMAX = 0.2
#: Inner joint angles (rad) at which :meth:`OpenHandModel.closing_touch` previews the close; the
#: pads of straight fingers meet on the palm axis near 0.7 rad.
CLOSING_PREVIEW = np.linspace(0.0, 1.2, 25)


def look_at_rotation(approach: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """World rotation of a palm whose normal (local z) points along ``approach``.

    The palm's local y (from F3 towards F1/F2) is the horizontal direction perpendicular to the
    approach, turned by ``roll`` about the approach.
    """
    z = np.asarray(approach, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll), np.sin(roll)
    return np.column_stack([c * x + s * y, -s * x + c * y, z])


def arm_configuration_for_palm(
    kinematics: RobotKinematics,
    palm_target: pin.SE3,
    hand_qpos: np.ndarray | None = None,
    arm_seed: np.ndarray = HOME_ARM_QPOS,
) -> tuple[np.ndarray, float]:
    """Arm joints that put ``bhand_palm_site`` at ``palm_target``; returns (arm q, pose error)."""
    q0 = np.zeros(kinematics.model.nq)
    q0[ARM_SLICE] = arm_seed
    if hand_qpos is not None:
        q0[HAND_SLICE] = hand_qpos
    arm_joints = np.arange(q0.size)[ARM_SLICE]
    q, error = kinematics.solve_ik(
        kinematics.frame_id(PALM_SITE), palm_target, q0, joints=arm_joints
    )
    return q[ARM_SLICE], error


def place_palm(scene: Scene, kinematics: RobotKinematics, palm_target: pin.SE3) -> float:
    """Reset ``scene`` with the arm at the IK solution for ``palm_target``; returns the IK error.

    This is the start of a trial (the robot moved there before the object was touched), not a
    teleport during grasping.
    """
    arm, error = arm_configuration_for_palm(kinematics, palm_target)
    scene.reset(arm)
    return error


def finger_reach(kinematics: RobotKinematics) -> float:
    """Distance along the palm normal from ``bhand_palm_site`` to a fingertip centre, fingers
    straight (from the robot model)."""
    kinematics.update(np.zeros(kinematics.model.nq))
    palm = kinematics.placement(kinematics.frame_id(PALM_SITE))
    tip = kinematics.placement(kinematics.frame_id("f3_tip_site"))
    return float(palm.actInv(tip).translation[2])


def palm_over_object(scene: Scene, kinematics: RobotKinematics, tip_depth: float) -> pin.SE3:
    """Palm facing down over the object, straight fingertips ``tip_depth`` below its top."""
    obj = object_spec(scene.config.object)
    top = scene.config.table_pos[2] + 2 * obj.half_height
    height = top - tip_depth + finger_reach(kinematics)
    return pin.SE3(
        look_at_rotation(np.array([0.0, 0.0, -1.0])),
        np.array([*scene.config.object_xy, height]),
    )


class OpenHandModel:
    """The open hand against the object's model: clearance and a preview of the guarded close.

    A planner's queries on the scene's model with the object at its resting pose (as vision
    would know it), not the simulation: the geoms of the wrist and the hand (the subtree of
    :data:`HAND_ROOT_BODY`, rigid while the fingers are open at ``spread``) are posed from a palm
    pose on a private ``MjData``, and ``mj_geomDistance`` measures them against the object's and
    the table's geoms. The arm below the wrist is not posed (no IK here); the trial checks it
    after IK.
    """

    def __init__(self, scene: Scene, spread: float, preview: np.ndarray | None = None) -> None:
        """``preview``: the inner angles (rad) the closing previews step through (default
        :data:`CLOSING_PREVIEW`)."""
        self._preview = CLOSING_PREVIEW if preview is None else np.asarray(preview, dtype=float)
        model = scene.model
        self._model = model
        self._data = mujoco.MjData(model)
        root = model.body(HAND_ROOT_BODY).id
        hand_body = np.array([_descends(model, body, root) for body in range(model.nbody)])
        robot = scene.robot
        self._hand = np.flatnonzero(robot.robot_geom_mask & hand_body[model.geom_bodyid])
        self._object = scene.object_geoms
        self._others = np.r_[scene.object_geoms, scene.table_geoms]
        # Per finger: its moving geoms (links and pad), the pad first.
        self._fingers = []
        for finger in FINGERS:
            first = model.body(f"{finger}_proximal").id
            moving = [g for g in self._hand if _descends(model, model.geom_bodyid[g], first)]
            pad = model.geom(f"{finger}_tip_pad").id
            self._fingers.append(np.array([pad] + [g for g in moving if g != pad]))
        self._moving = np.concatenate(self._fingers)
        self._rigid = np.setdiff1d(self._hand, self._moving)
        self._rotations, self._positions = [], []
        for inner in self._preview:
            rotation, position = self._local_poses(scene, spread, inner)
            self._rotations.append(rotation)
            self._positions.append(position)

    def _local_poses(
        self, scene: Scene, spread: float, inner: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Poses of the hand's geoms in the palm site frame with the inner joints at ``inner``."""
        model, data = self._model, self._data
        mujoco.mj_resetData(model, data)
        hand = scene.robot.hand_qpos
        data.qpos[hand[[0, 3]]] = spread
        data.qpos[hand[[1, 4, 6]]] = inner
        data.qpos[hand[[2, 5, 7]]] = inner / 3.0
        mujoco.mj_kinematics(model, data)
        site = model.site(PALM_SITE).id
        palm_rotation = data.site_xmat[site].reshape(3, 3)
        palm_position = data.site_xpos[site]
        rotation = palm_rotation.T @ data.geom_xmat[self._hand].reshape(-1, 3, 3)
        position = (data.geom_xpos[self._hand] - palm_position) @ palm_rotation
        return rotation, position

    def _pose(self, palm: pin.SE3, step: int) -> None:
        data = self._data
        rotation, position = palm.rotation, palm.translation
        data.geom_xmat[self._hand] = (rotation @ self._rotations[step]).reshape(-1, 9)
        data.geom_xpos[self._hand] = position + self._positions[step] @ rotation.T

    def _distance(self, geoms: np.ndarray, others: np.ndarray) -> float:
        return min(
            mujoco.mj_geomDistance(self._model, self._data, int(g), int(o), CLEARANCE_DISTMAX, None)
            for g in geoms
            for o in others
        )

    def clearance(self, palm: pin.SE3) -> float:
        """Smallest signed distance (m, negative when overlapping) of the open hand at ``palm``
        to the object and the table, capped at :data:`CLEARANCE_DISTMAX`."""
        self._pose(palm, 0)
        return self._distance(self._hand, self._others)

    def palm_clearance(self, palm: pin.SE3) -> float:
        """Like :meth:`clearance`, for the palm, the knuckles and the wrist only (no fingers),
        to the object only."""
        self._pose(palm, 0)
        return self._distance(self._rigid, self._object)

    def pad_to_object(self, finger: int, fromto: np.ndarray) -> tuple[float, np.ndarray | None]:
        """The signed distance (m) of ``finger``'s pad to the object's model as posed now, and the
        object's outward unit normal there (from the nearest points, ``mj_geomDistance``'s
        witness segment, written into ``fromto``), ``None`` when the pad overlaps the model."""
        pad = int(self._fingers[finger][0])
        best, direction = np.inf, np.zeros(3)
        for geom in self._object:
            distance = mujoco.mj_geomDistance(
                self._model, self._data, pad, int(geom), CLEARANCE_DISTMAX, fromto
            )
            if distance < best:
                best, direction = distance, fromto[:3] - fromto[3:]
        length = float(np.linalg.norm(direction))
        return best, (direction / length if best > 0.0 and length > 1e-9 else None)

    def closing_touch(self, palm: pin.SE3) -> np.ndarray:
        """Per finger (FINGERS order), the inner angle of :data:`CLOSING_PREVIEW` at which its pad
        first meets the object as all fingers close together from ``palm``, or ``inf`` when it
        does not within the preview or one of its links (or the pad, the table) gets there
        first."""
        touch = np.full(len(FINGERS), np.inf)
        open_fingers = list(range(len(FINGERS)))
        for step in range(1, len(self._preview)):
            self._pose(palm, step)
            for finger in list(open_fingers):
                geoms = self._fingers[finger]
                pad_hit = self._distance(geoms[:1], self._object) <= 0.0
                blocked = self._distance(geoms[1:], self._others) <= 0.0 or (
                    self._distance(geoms[:1], self._others) <= 0.0 and not pad_hit
                )
                if pad_hit or blocked:
                    open_fingers.remove(finger)
                    if pad_hit and not blocked:
                        touch[finger] = self._preview[step]
            if not open_fingers:
                break
        return touch

    def closing_normals(self, palm: pin.SE3, reach: float = 0.003) -> np.ndarray:
        """Per finger (FINGERS order), the object's outward unit normal (world) where its pad
        first comes within ``reach`` (m) of the object's model as all fingers close together
        from ``palm`` over the preview's inner angles, NaN for a pad that does not. Only the
        pads are previewed (unlike :meth:`closing_touch`, a link in the way does not count: in
        the trial the collision avoidance makes room for it). The normal is read from the
        nearest points of the pad and the object (``mj_geomDistance``'s witness segment) at
        that step, or at the step before when the pad already overlaps, so it is defined; a pad
        that overlaps the object from the start has none. A planner's query, for the regrasp
        (:mod:`graspsim.trial.regrasp`)."""
        normals = np.full((len(FINGERS), 3), np.nan)
        fromto = np.zeros(6)
        before: list[np.ndarray | None] = [None] * len(FINGERS)
        done = np.zeros(len(FINGERS), dtype=bool)
        for step in range(len(self._preview)):
            self._pose(palm, step)
            for finger in np.flatnonzero(~done):
                best, here = self.pad_to_object(finger, fromto)
                if best <= reach:
                    done[finger] = True
                    normal = here if here is not None else before[finger]
                    if normal is not None:
                        normals[finger] = normal
                before[finger] = here
            if done.all():
                break
        return normals


def _descends(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    """Whether ``body`` is ``ancestor`` or lies in its subtree."""
    while body not in (0, ancestor):
        body = model.body_parentid[body]
    return body == ancestor
