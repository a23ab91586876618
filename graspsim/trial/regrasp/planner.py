"""The regrasp's planner (step 3 of :mod:`graspsim.trial.regrasp`): the object's model where
vision sees it and the robot's model on a private copy of the scene's model (:class:`Planner`:
rays, IK, straight and clear joint-space lines, the open hand's clearance), and the preview of
the guarded close's pads (:class:`PadPreview`). Nothing here touches the simulation."""

from __future__ import annotations

import copy
import dataclasses

import mujoco
import numpy as np
import pinocchio as pin

from graspsim.grasp_contacts import FINGER_GROUPS
from graspsim.ground_truth import collisions
from graspsim.kinematics import RobotKinematics
from graspsim.model_files import object_spec
from graspsim.posing import (
    PALM_SITE,
    OpenHandModel,
    arm_configuration_for_palm,
)
from graspsim.pregrasp import PRESHAPE_SPREAD, PreGrasp
from graspsim.robot_index import ARM_SLICE, FINGERS, HAND_SLICE
from graspsim.scene import HOME_ARM_QPOS
from graspsim.trial.placement import OBJECT_GEOM_GROUPS, PREGRASP_LIMIT_ROOM
from graspsim.trial.regrasp.faces import face_of
from graspsim.trial.robot import TrialRobot

#: A back-off or a lift is a joint-space line on which the palm keeps within this of the
#: straight line it asks for (m). The back-off's IK from the arm now may fail near a limit
#: (where a failed attempt ends, ``joint_limit``); from the home pose it found the wrist turned
#: over, and the line there swung the hand round the roll and dragged it 6 cm on its weld
#: (seed 9 of the three-contact towel roll).
LINE_DEVIATION = 0.01
#: Points at which a joint-space line of the way in is checked on the model.
PATH_CHECKS = 12
#: The palm's aim ray hits an end face when its hit lies within this of the model's top or
#: bottom plane (m).
END_FACE_BAND = 0.005
#: The closing preview's inner angles (rad): the guarded close's whole range (0.6 rad/s for
#: ``max_closing_s`` = 4 s reaches the inner joints' upper limit, 2.44 rad).
PREVIEW = np.linspace(0.0, 2.4, 49)
#: A previewed pad meets the object when its sweep passes at least this far into the object's
#: model (m). The guarded close stops a finger at its first sensed touch and a pad that passes
#: beside the object is never felt: a preview that counted a pad within 2 mm of the model as
#: touching let pads through whose closest approach was 0.1 mm off it, and the real pads
#: passed 0.1-1.4 mm beside the roll (seed 9 of the three-contact towel roll, two of its three
#: closes after the regrasp). The margin covers what the preview does not model: the real
#: pads' sweep was 0.25 mm from the preview's at the same palm pose, and the object creeps back
#: on its weld by about 0.5 mm over a transit.
PAD_DEPTH = 0.002
#: How far (m) the planner moves a drawn start in along its approach for the previewed close to
#: reach the object (the three-contact draws aim the tips 0-5 cm past the surface, and their
#: pads often pass beside it).
DEEPER = (0.0, 0.01, 0.02, 0.03)


def preshape(robot: TrialRobot) -> np.ndarray:
    """The hand's joint positions (HAND_SLICE) at the preshape spread of the trial's contacts
    (:data:`graspsim.pregrasp.PRESHAPE_SPREAD`), the inner joints open."""
    return (
        robot.robot.coupling[HAND_SLICE, robot.spread_var] * PRESHAPE_SPREAD[robot.config.contacts]
    )


class PadPreview(OpenHandModel):
    """:class:`graspsim.posing.OpenHandModel` with the regrasp's preview of the guarded close:
    per pad, where it first meets the object's model and how far its sweep would pass into it
    (the real close stops a finger at its first sensed touch; a pad whose whole sweep stays
    outside the model, or only grazes it, is never felt)."""

    def closing_sweep(self, palm: pin.SE3, depth: float) -> tuple[np.ndarray, np.ndarray]:
        """As all fingers close together from ``palm`` over the preview's inner angles, per
        finger (FINGERS order): the object's outward unit normal (world) where its pad first
        meets the object's model (read, as
        :meth:`~graspsim.posing.OpenHandModel.closing_normals` does, from the nearest points
        at the step before the overlap), and the pad's smallest signed distance to the model
        over the sweep (m, negative inside; the sweep of a pad stops once it is ``depth`` in).
        NaN normals for a pad that does not meet the model or overlaps it from the start."""
        normals = np.full((len(FINGERS), 3), np.nan)
        deepest = np.full(len(FINGERS), np.inf)
        fromto = np.zeros(6)
        before: list[np.ndarray | None] = [None] * len(FINGERS)
        met = np.zeros(len(FINGERS), dtype=bool)
        for step in range(len(self._preview)):
            self._pose(palm, step)
            for finger in np.flatnonzero(deepest > -depth):
                best, here = self.pad_to_object(finger, fromto)
                deepest[finger] = min(deepest[finger], best)
                if met[finger]:
                    continue
                if best <= 0.0:
                    met[finger] = True
                    if before[finger] is not None:
                        normals[finger] = before[finger]
                before[finger] = here
            if (deepest <= -depth).all():
                break
        return normals, deepest


class Planner:
    """The object's model at its pose as vision sees it (:meth:`observe`) and the robot's
    model, on a private copy of the scene's model and its own ``MjData``: rays, the open
    hand's clearance and closing preview, the whole arm's collision check at an IK solution.
    Nothing here touches the simulation."""

    def __init__(self, robot: TrialRobot) -> None:
        scene = robot.scene
        self.robot = robot
        # A private copy of the model whose reference configuration puts the object where
        # vision sees it: the planner's MjData (and OpenHandModel's, reset to it) then hold the
        # object there, and the simulation's model stays untouched.
        self.model = copy.copy(scene.model)
        self.data = mujoco.MjData(self.model)
        self.scene = dataclasses.replace(scene, model=self.model, data=self.data)
        obj = object_spec(robot.config.object)
        table = scene.config
        self.obj = obj
        model, body = self.model, scene.object_body
        self._object_qpos = scene.object_qpos
        # The object's centre in its body frame, from its resting pose (the sampler's centre).
        mujoco.mj_resetData(model, self.data)
        mujoco.mj_kinematics(model, self.data)
        resting = np.array([*table.object_xy, table.table_pos[2] + obj.half_height])
        rotation = self.data.xmat[body].reshape(3, 3)
        self._centre_in_body = rotation.T @ (resting - self.data.xpos[body])
        self.up = np.array([0.0, 0.0, 1.0])
        self._ray_geom = np.zeros(1, dtype=np.int32)
        # The planner's own copy of the robot's model: its queries leave the trial's untouched.
        self.kin = RobotKinematics(table.base_pos, table.base_quat)
        self.observe()

    def observe(self) -> None:
        """Take the object's pose as vision sees it now (the simulation's, read once): a failed
        attempt may have pushed it, held on its soft weld or standing free (seed 26 of the
        two-contact towel roll: 2.9 cm after its timeout, and it creeps back only about 0.5 mm
        in 10 s, so the resting pose put every previewed pad 2-3 cm off the roll). The model's
        reference configuration, the planner's ``MjData``, the hand models, the major axis and
        the centre follow."""
        robot, model, data = self.robot, self.model, self.data
        body = robot.scene.object_body
        if self._object_qpos is not None:
            model.qpos0[self._object_qpos] = robot.data.qpos[self._object_qpos]
        mujoco.mj_resetData(model, data)
        mujoco.mj_forward(model, data)
        spread = PRESHAPE_SPREAD[robot.config.contacts]
        # The sampler's queries on the hand are place()'s (its closing preview included); the
        # pads' preview of the regrasp runs over the close's whole range.
        self.hand = OpenHandModel(self.scene, spread)
        self.pads = PadPreview(self.scene, spread, PREVIEW)
        rotation = data.xmat[body].reshape(3, 3)
        self.axis = rotation[:, 2].copy()
        self.centre = data.xpos[body] + rotation @ self._centre_in_body

    def surface_distance(self, start: np.ndarray, direction: np.ndarray) -> float | None:
        scene = self.scene
        hit = mujoco.mj_ray(
            scene.model, self.data, start, direction, OBJECT_GEOM_GROUPS, 0, -1, self._ray_geom
        )
        return hit if hit >= 0 and scene.object_geom_mask[self._ray_geom[0]] else None

    def arm_for(
        self,
        palm: pin.SE3,
        seed: np.ndarray,
        room: float = PREGRASP_LIMIT_ROOM,
        anywhere: bool = True,
    ) -> np.ndarray | None:
        """The IK arm for ``palm`` from ``seed`` (and, if ``anywhere``, from the home pose when
        that fails), None unless exact and away from the limits. A move from where the arm is
        (``anywhere`` False) stays on the seed's branch: the home pose's may be the wrist
        turned over, and the joint-space line to it swings the hand about."""
        robot, kin = self.robot, self.kin
        hand = preshape(robot)
        for start in (seed, HOME_ARM_QPOS) if anywhere else (seed,):
            arm, error = arm_configuration_for_palm(kin, palm, hand, arm_seed=start)
            left = np.minimum(arm - kin.lower[ARM_SLICE], kin.upper[ARM_SLICE] - arm)
            if error <= 1e-3 and left.min() >= room:
                return arm
        return None

    def palm_at(self, arm: np.ndarray) -> pin.SE3:
        """The palm's pose with the arm at ``arm`` (the planner's copy of the robot's model)."""
        kin = self.kin
        q = np.zeros(kin.model.nq)
        q[ARM_SLICE] = arm
        kin.update(q)
        return kin.placement(kin.frame_id(PALM_SITE)).copy()

    def straight(self, start: np.ndarray, end: np.ndarray) -> bool:
        """Whether the palm stays within :data:`LINE_DEVIATION` of the straight line between
        its poses at arm ``start`` and ``end`` along the joint-space line between them (at
        :data:`PATH_CHECKS` points): a back-off or a lift that goes where it says."""
        a, b = self.palm_at(start).translation, self.palm_at(end).translation
        for t in np.linspace(0.0, 1.0, PATH_CHECKS + 1)[1:-1]:
            palm = self.palm_at(start + t * (end - start)).translation
            if np.linalg.norm(palm - (a + t * (b - a))) > LINE_DEVIATION:
                return False
        return True

    def clear_at(self, arm: np.ndarray) -> bool:
        """Whether the robot at ``arm`` with the hand open touches neither the object's model
        (no link, palm or pad) nor the table (place()'s check, on the model)."""
        robot, scene, data = self.robot, self.scene, self.data
        mujoco.mj_resetData(scene.model, data)
        data.qpos[robot.robot.arm_qpos] = arm
        hand = preshape(robot)
        data.qpos[robot.robot.hand_qpos] = hand
        mujoco.mj_forward(scene.model, data)
        hits = collisions(scene)
        if hits.palm_object or hits.robot_table:
            return False
        geoms = data.contact.geom[: data.ncon]
        tips, on_object = robot.robot.tip_geom_mask, scene.object_geom_mask
        pads = (tips[geoms[:, 0]] & on_object[geoms[:, 1]]) | (
            tips[geoms[:, 1]] & on_object[geoms[:, 0]]
        )
        return not pads.any()

    def hand_clearance_at(self, arm: np.ndarray) -> float:
        """The open hand's clearance (m) from the object and the table with the arm at ``arm``
        (its palm pose through the planner's copy of the robot's model)."""
        robot, kin = self.robot, self.kin
        q = np.zeros(kin.model.nq)
        q[ARM_SLICE] = arm
        q[HAND_SLICE] = preshape(robot)
        kin.update(q)
        return self.hand.clearance(kin.placement(kin.frame_id(PALM_SITE)))

    def clear_between(self, start: np.ndarray, end: np.ndarray, margin: float = 0.0) -> bool:
        """Whether the straight joint-space line from arm ``start`` to ``end`` (the way
        :func:`move` goes) is clear on the model, checked at :data:`PATH_CHECKS` points: no
        contact of the robot, and the open hand at least ``margin`` (m) from the object and
        the table."""
        for t in np.linspace(0.0, 1.0, PATH_CHECKS + 1)[1:]:
            arm = start + t * (end - start)
            if not self.clear_at(arm):
                return False
            if margin > 0 and self.hand_clearance_at(arm) < margin:
                return False
        return True

    def deepened(self, pre: PreGrasp) -> tuple[PreGrasp | None, np.ndarray]:
        """``pre``, or ``pre`` moved in along its approach by the first of :data:`DEEPER` after
        which the previewed close (:meth:`PadPreview.closing_sweep`) sweeps a pad of every
        virtual finger at least :data:`PAD_DEPTH` into the object's model (the guarded close
        would then feel it), and the preview's normals where the pads first meet the model;
        (None, normals) when none does."""
        contacts = self.robot.config.contacts
        normals = np.full((len(FINGERS), 3), np.nan)
        for depth in DEEPER:
            palm = pin.SE3(pre.palm.rotation, pre.palm.translation + depth * pre.approach)
            normals, deepest = self.pads.closing_sweep(palm, PAD_DEPTH)
            touched = np.isfinite(normals).all(axis=1) & (deepest <= -PAD_DEPTH)
            if all(touched[list(group)].any() for group in FINGER_GROUPS[contacts]):
                return dataclasses.replace(pre, palm=palm), normals
        return None, normals

    def faces_met(self, pre: PreGrasp, normals: np.ndarray) -> set[str]:
        """The faces of the object's model the start ``pre`` puts the hand on: the face the
        palm's normal aims at (its ray's hit, an end face within :data:`END_FACE_BAND` of the
        model's top or bottom plane) and the faces where the previewed close brings a pad
        (``normals``, :meth:`PadPreview.closing_sweep`)."""
        faces = {face_of(n, self.axis) for n in normals if np.isfinite(n).all()}
        hit = self.surface_distance(pre.palm.translation, pre.approach)
        if hit is not None:
            height = float((pre.palm.translation + hit * pre.approach - self.centre) @ self.axis)
            if height >= self.obj.half_height - END_FACE_BAND:
                faces.add("top")
            elif height <= -self.obj.half_height + END_FACE_BAND:
                faces.add("bottom")
            else:
                faces.add("side")
        return faces
