"""Regrasp: after a failed attempt, open the hand, back off along the approach, and place again
from a new pre-grasp chosen with what the failed attempt sensed (``TrialConfig.regrasps``).

The paper runs each start once (Sec. VII) and stops a trial that does not converge. An operator
who watched it fail would open the hand, pull back and try again from elsewhere; this module does
that, within the rule of docs/design.md section 2 (only sensed quantities, the robot's model and
the object's model as from vision drive the robot):

1. **What the attempt sensed.** The last sensed contact of each fingertip (positions and outward
   normals from its load cell, :mod:`graspsim.contact_sensing`, as the trace of the attempt kept
   them) is classified by the face of the object's model it lies on: an *end face* when its
   normal is within 45° of the major axis of the object as vision knows it (top: along +axis,
   bottom: along −axis), else the side. A failed attempt that had a contact on an end face (the
   paper's Experiment 2 failure: one pad on the top face, the law driving the other two towards
   the far end) marks that face to be avoided.
2. **Opening and backing off** through the hybrid layer (the QP with every limit, avoidance
   included, :func:`move`): the inner joints open to their lower limit, then the palm backs off
   along its current normal by the first reachable of :data:`BACK_OFFS` (an IK target from the
   encoders, on the planner's copy of the robot's model, from the arm now only and its line
   straight, :data:`LINE_DEVIATION`), then the hand rises :data:`LIFT` if that is straight and
   clear of the object. Every tick runs the trial's stop check; the object is moved by nothing
   but the robot (held by its weld as in every trial by default).
3. **The new pre-grasp** (:func:`plan`): the trial's own pre-grasp sampler
   (:func:`graspsim.pregrasp.sample_pregrasp`, the next draws of the trial's placement stream),
   with the object's model where vision sees it after the back-off (:class:`Planner`: a failed
   attempt may have pushed it on its weld) on a private copy of the model (rays, the closing
   preview of the pads, :meth:`PadPreview.closing_sweep`, the open hand's clearance, the whole
   robot's collision check). A draw is kept if its approach differs by at least
   :data:`MIN_APPROACH_CHANGE` from every failed attempt's; moved in along its approach by one
   of :data:`DEEPER`, the previewed close sweeps a pad of every virtual finger
   :data:`PAD_DEPTH` into the model, none of them (nor the palm's aim) on an avoided face; its
   arm and the retreat pose :data:`RETREAT` behind it are reachable; and a way from the arm now
   to the retreat pose (straight, or around the object by way of via poses, :class:`_Ways`)
   and in to the pre-grasp is clear on the model. A tripod that touched the top face draws its
   palm normal nearer the axis (:data:`STEEP_TILT`). When no draw within
   :data:`REGRASP_DRAWS` passes the face rule, the regrasp keeps the first that passes the
   others (the record says so).
4. **Going there**: the arm through the planned poses, the spread to the preshape, the targets
   at the planned pre-grasp on arrival; then, as place(), hold, settle and tare, and the guarded
   close (:func:`graspsim.trial.closing.close`; a close that felt nothing places again, up to
   :data:`CLOSING_REPLACEMENTS` times), and synthesis.

The record keeps every attempt (:class:`Attempt`); the top-level fields are the last attempt's.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from controllers import LAW_SPECS, LawSpec
from graspsim.contact_memory import ContactMemory
from graspsim.grasp_contacts import FINGER_GROUPS
from graspsim.ground_truth import collisions
from graspsim.kinematics import RobotKinematics
from graspsim.model_files import object_spec
from graspsim.posing import (
    PALM_SITE,
    OpenHandModel,
    arm_configuration_for_palm,
)
from graspsim.pregrasp import PRESHAPE_SPREAD, PreGrasp, draw_line_angle, sample_pregrasp
from graspsim.robot_index import ARM_SLICE, FINGERS, HAND_SLICE
from graspsim.scene import HOME_ARM_QPOS
from graspsim.trial.closing import close
from graspsim.trial.outcome import Outcome, Stop, check_stop
from graspsim.trial.placement import (
    LINE_ANGLE_DRAWS,
    OBJECT_GEOM_GROUPS,
    PREGRASP_DRAWS,
    PREGRASP_LIMIT_ROOM,
    TARE_SETTLE_S,
)
from graspsim.trial.record import TrialObserver
from graspsim.trial.robot import TrialRobot
from graspsim.trial.synthesis import SynthesisResult, synthesize

#: The outcomes after which a trial regrasps (the others are the operator's stop, a collision,
#: or a simulation failure, or success).
REGRASP_OUTCOMES = frozenset(
    {Outcome.BLOCKED, Outcome.CONTACT_LOST, Outcome.JOINT_LIMIT, Outcome.TIMEOUT}
)
#: The palm backs off this far along its normal after opening (m).
BACK_OFF = 0.10
#: The back-off's arm pose keeps this far from the joint limits (rad; the failed attempt may
#: have ended at one, ``joint_limit``).
BACK_OFF_LIMIT_ROOM = 0.0
#: After backing off the hand rises this far (m), away from the table; the way to a new start
#: goes by its retreat pose raised this far when the straight way is not clear.
LIFT = 0.06
#: A back-off or a lift is a joint-space line on which the palm keeps within this of the
#: straight line it asks for (m). The back-off's IK from the arm now may fail near a limit
#: (where a failed attempt ends, ``joint_limit``); from the home pose it found the wrist turned
#: over, and the line there swung the hand round the roll and dragged it 6 cm on its weld
#: (seed 9 of the three-contact towel roll).
LINE_DEVIATION = 0.01
#: The back-off's distances along the palm normal, the first reachable taken (m).
BACK_OFFS = (BACK_OFF, BACK_OFF / 2, BACK_OFF / 4, BACK_OFF / 10)
#: The way to a new start may go by way of the palm raised by one of these from where it is
#: (m, on the arm's branch), by way of the home pose (the palm 17 cm above the towel roll's
#: top, facing down) or that pose raised HIGH_RISE, and by way of the retreat pose raised by
#: one of OVER_RISES (:class:`_Ways`).
CLEAR_RISES = (0.10, 0.20)
HIGH_RISE = 0.10
OVER_RISES = (LIFT, 2.5 * LIFT)
#: The way in's arm poses before the pre-grasp keep this far from the joint limits (rad).
VIA_LIMIT_ROOM = 0.02
#: On the way to the retreat pose the open hand keeps this far from the object and the table on
#: the model (m): the real hand lags its targets and its spread and fingers are still moving.
TRANSIT_CLEARANCE = 0.003
#: Points at which a joint-space line of the way in is checked on the model.
PATH_CHECKS = 12
#: The new pre-grasp is entered from this far behind it along its approach (m).
RETREAT = 0.05
#: A contact normal within this angle of the major axis lies on an end face.
END_FACE_ANGLE = np.radians(45.0)
#: The palm's aim ray hits an end face when its hit lies within this of the model's top or
#: bottom plane (m).
END_FACE_BAND = 0.005
#: A new approach differs from every failed one by at least this (rad).
MIN_APPROACH_CHANGE = 0.1
#: Joint-space moves: gain (1/s), speed cap (rad/s), arrival tolerance (rad), time cap (s).
MOVE_GAIN = 4.0
MOVE_SPEED = 0.5
MOVE_TOLERANCE = 3e-3
MOVE_S = 12.0
#: The closing preview's inner angles (rad): the guarded close's whole range (0.6 rad/s for
#: ``max_closing_s`` = 4 s reaches the inner joints' upper limit, 2.44 rad).
PREVIEW = np.linspace(0.0, 2.4, 49)
#: Pre-grasp draws a regrasp's planner tries (place() tries PREGRASP_DRAWS for a first start; the
#: regrasp's checks are stricter).
REGRASP_DRAWS = 2 * PREGRASP_DRAWS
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
#: Three contacts: the palm normal's angle to the major axis of a start (mean, sd, low, high;
#: rad, :func:`graspsim.pregrasp.sample_pregrasp`): Fig. 6a's, and the regrasp's after a contact
#: on the top face.
FIG_6A_TILT = (1.0, 0.12, 0.7, 1.3)
STEEP_TILT = (0.45, 0.15, 0.15, 0.7)
#: A regrasp whose close felt nothing places again, up to this many times (prepare() does the
#: same for the first attempt).
CLOSING_REPLACEMENTS = 3
#: Fingertip contacts are read from the last this many ticks of the failed attempt's trace.
SENSED_WINDOW = 50


@dataclass
class Attempt:
    """One attempt of a trial: how it ended, after how many control ticks, its start and final
    orientation (rad, docs/design.md section 4), its pre-grasp's approach (world unit vector),
    and for a regrasp the control ticks its transit took and what the planner avoided."""

    outcome: str
    ticks: int
    orientation_initial: float
    orientation_final: float
    reason: str = ""
    approach: list[float] = field(default_factory=list)
    transit_ticks: int = 0
    avoided: str = ""
    sensed_faces: str = ""

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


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


def sensed_faces(trace: Sequence[dict], axis: np.ndarray) -> list[str]:
    """The faces ("top", "bottom", "side") of the object on which the fingertips last sensed
    contact over the last :data:`SENSED_WINDOW` ticks of ``trace`` (sensed normals from the
    load cells, the major ``axis`` from vision), one entry per finger that sensed one."""
    faces = []
    window = list(trace)[-SENSED_WINDOW:]
    for finger in range(len(FINGERS)):
        normal = None
        for entry in reversed(window):
            if entry["sensed_active"][finger]:
                normal = np.asarray(entry["sensed_normals"][finger], dtype=float)
                break
        if normal is not None:
            faces.append(face_of(normal, axis))
    return faces


def face_of(normal: np.ndarray, axis: np.ndarray) -> str:
    """The face of an outward ``normal``: "top" or "bottom" within :data:`END_FACE_ANGLE` of
    ±``axis``, else "side"."""
    along = float(np.dot(normal, axis) / max(np.linalg.norm(normal), 1e-12))
    if along >= np.cos(END_FACE_ANGLE):
        return "top"
    if along <= -np.cos(END_FACE_ANGLE):
        return "bottom"
    return "side"


# -- moving through the hybrid layer -----------------------------------------------------------


def _goal_in_range(robot: TrialRobot, goal: np.ndarray) -> np.ndarray:
    limit = robot.joint_limit
    return np.clip(goal, limit.lower + limit.margin, limit.upper - limit.margin)


def move(robot: TrialRobot, goal: np.ndarray, seconds: float) -> tuple[Stop | None, int, bool]:
    """Drive the servo targets towards the joint targets ``goal`` (actuated order) through the
    QP with every limit of the trial (velocity, joint range, the locked spread, the collision
    avoidance), a proportional joint-velocity request capped at :data:`MOVE_SPEED`, then the
    physics of the tick and the trial's stop check. Returns (the stop if one came, the control
    ticks taken, whether the targets arrived within :data:`MOVE_TOLERANCE`)."""
    goal = _goal_in_range(robot, goal)
    locked = {robot.spread_var} if robot.config.contacts == 2 else set()
    ticks = 0
    for ticks in range(1, round(seconds / robot.dt) + 1):
        # One factor for every joint: the targets move along the straight joint-space line.
        wanted = MOVE_GAIN * (goal - robot.q_target)
        wanted[list(locked)] = 0.0
        wanted *= min(1.0, MOVE_SPEED / max(float(np.abs(wanted).max()), 1e-12))
        robot.drive({int(j): float(wanted[j]) for j in range(len(goal)) if j not in locked})
        robot.step()
        stop = check_stop(robot.scene)
        if stop is not None:
            return stop, ticks, False
        remaining = np.abs(goal - robot.q_target)
        if locked:
            remaining[list(locked)] = 0.0
        if remaining.max() < MOVE_TOLERANCE:
            robot.q_velocity = np.zeros_like(robot.q_velocity)
            return None, ticks, True
    return None, ticks, False


def _leg(robot: TrialRobot, goal: np.ndarray, result: Transit, what: str) -> bool | None:
    """One leg of the transit (:func:`move` for :data:`MOVE_S`), its ticks added to
    ``result``; None after a stop (recorded in ``result`` as "``what``: reason"), else whether
    the targets arrived."""
    stop, ticks, arrived = move(robot, goal, MOVE_S)
    result.ticks += ticks
    if stop is not None:
        result.stop = Stop(stop.outcome, f"{what}: {stop.reason}")
        return None
    return arrived


# -- planning on the object's model -------------------------------------------------------------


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
        joint = int(model.body_jntadr[body])
        free = model.body_jntnum[body] == 1 and model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE
        self._object_qpos = int(model.jnt_qposadr[joint]) if free else None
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
            adr = self._object_qpos
            model.qpos0[adr : adr + 7] = robot.data.qpos[adr : adr + 7]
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
        hand = (
            robot.robot.coupling[HAND_SLICE, robot.spread_var]
            * PRESHAPE_SPREAD[robot.config.contacts]
        )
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
        hand = (
            robot.robot.coupling[HAND_SLICE, robot.spread_var]
            * PRESHAPE_SPREAD[robot.config.contacts]
        )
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
        q[HAND_SLICE] = (
            robot.robot.coupling[HAND_SLICE, robot.spread_var]
            * PRESHAPE_SPREAD[robot.config.contacts]
        )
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


def plan(
    robot: TrialRobot,
    planner: Planner,
    rng: np.random.Generator,
    avoid: set[str],
    failed_approaches: Sequence[np.ndarray],
    seed_arm: np.ndarray,
) -> Planned:
    """A new pre-grasp (see the module docstring, step 3), from the trial's placement stream."""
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
        if pre is None:
            continue
        if any(
            np.arccos(np.clip(pre.approach @ a, -1.0, 1.0)) < MIN_APPROACH_CHANGE
            for a in failed_approaches
        ):
            continue
        pre, normals = planner.deepened(pre)
        if pre is None:
            continue
        faces = planner.faces_met(pre, normals)
        on_avoided = bool(faces & avoid)
        if on_avoided and fallback is not None:
            continue
        back = pin.SE3(pre.palm.rotation, pre.palm.translation - RETREAT * pre.approach)
        # The pre-grasp's arm as place() solves it, then the retreat pose's from there; the
        # way from the arm now through both is checked on the model.
        arm = planner.arm_for(pre.palm, HOME_ARM_QPOS)
        retreat = None if arm is None else planner.arm_for(back, arm, room=VIA_LIMIT_ROOM)
        if retreat is None:
            continue
        if not planner.clear_between(retreat, arm):
            continue
        # Nor more than the hand will have at the retreat pose, less 2 mm.
        margin = min(start_margin, max(planner.hand_clearance_at(retreat) - 0.002, 0.0))
        way = ways.to(retreat, back, margin)
        if way is None:
            continue
        path, names = [*way[0], retreat, arm], [*way[1], "retreat", "pre-grasp"]
        planned = Planned(pre, path, avoided=",".join(sorted(avoid)), names=names)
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


# -- the regrasp --------------------------------------------------------------------------------


def _palm_backed_off(robot: TrialRobot, kin: RobotKinematics, distance: float) -> pin.SE3:
    """The palm's pose now (encoders through the robot's model) moved back along its normal."""
    q = robot.data.qpos[robot.robot.robot_qpos].copy()
    kin.update(q)
    palm = kin.placement(kin.frame_id(PALM_SITE))
    return pin.SE3(palm.rotation, palm.translation - distance * palm.rotation[:, 2])


def _fresh_memory(robot: TrialRobot) -> None:
    """A new attempt starts with empty contact memory and the force schedule light."""
    cfg = robot.config
    estimates = cfg.curvature == "estimated" and LAW_SPECS[cfg.law].needs_curvature
    robot.contact_memory = ContactMemory(len(FINGERS), cfg.memory_ticks, shapes=estimates)
    robot.schedule = robot.new_schedule()


@dataclass
class Transit:
    """How a regrasp's transit went: the stop that ended it (a collision), or why it could
    not go on (``failure``), and the control ticks it took."""

    stop: Stop | None = None
    failure: str = ""
    ticks: int = 0
    planned: Planned | None = None


def transit(
    robot: TrialRobot,
    planner: Planner,
    rng: np.random.Generator,
    avoid: set[str],
    failed_approaches: Sequence[np.ndarray],
) -> Transit:
    """Open the hand, back off along the palm normal, plan the new pre-grasp and go there (in
    along its approach), then settle and tare the load cells as place() does."""
    result = Transit()
    # 1. Open the hand, then back off along the palm's normal, the spread held: no finger
    # still round the object drags it on its soft weld as the palm retreats. The back-off is
    # the IK from the arm now, on its branch, its joint-space line straight (LINE_DEVIATION).
    seed = robot.q_target[robot.arm_vars].copy()
    for distance in BACK_OFFS:
        arm = planner.arm_for(
            _palm_backed_off(robot, planner.kin, distance),
            seed,
            room=BACK_OFF_LIMIT_ROOM,
            anywhere=False,
        )
        if arm is not None and planner.straight(seed, arm):
            break
    else:
        result.failure = "regrasp: no arm pose to back off to"
        return result
    goal = robot.q_target.copy()
    goal[robot.inner_vars] = robot.joint_limit.lower[robot.inner_vars]
    if _leg(robot, goal, result, "opening") is None:
        return result
    goal[robot.arm_vars] = arm
    if _leg(robot, goal, result, "backing off") is None:
        return result
    # 2. Up, away from the table, before the hand turns to the new start, if that is clear of
    # the object where vision sees it now (on a palm that faces the side of the roll, the
    # fingers would drag it up by its top rim).
    planner.observe()
    palm = _palm_backed_off(robot, planner.kin, 0.0)
    seed = robot.q_target[robot.arm_vars].copy()
    arm = planner.arm_for(
        pin.SE3(palm.rotation, palm.translation + LIFT * planner.up),
        seed,
        room=BACK_OFF_LIMIT_ROOM,
        anywhere=False,
    )
    if arm is not None and planner.straight(seed, arm) and planner.clear_between(seed, arm):
        goal = robot.q_target.copy()
        goal[robot.arm_vars] = arm
        if _leg(robot, goal, result, "lifting") is None:
            return result
    # 3. Plan from what was sensed, on the object where vision sees it now (the hand is off
    # it), then the retreat pose and in along the approach.
    planner.observe()
    planned = plan(robot, planner, rng, avoid, failed_approaches, robot.q_target[robot.arm_vars])
    result.planned = planned
    if planned.pregrasp is None:
        result.failure = planned.reason
        return result
    for arm, what in zip(planned.path, planned.names, strict=True):
        goal = robot.q_target.copy()
        goal[robot.arm_vars] = arm
        goal[robot.spread_var] = planned.pregrasp.spread
        goal[robot.inner_vars] = robot.joint_limit.lower[robot.inner_vars]
        arrived = _leg(robot, goal, result, f"to the {what} pose")
        if arrived is None:
            return result
        if not arrived and what != "pre-grasp":
            result.failure = f"regrasp: the arm did not reach the {what} pose"
            return result
    # 4. As place(): hold there with the hand open, settle, tare; a fresh contact memory. The
    # move's approach is exponential and stops within MOVE_TOLERANCE of its goal, which left
    # the palm about 1 mm short of the pre-grasp along the approach: on arrival the targets
    # take the planned arm itself (the previewed close is from there). The collision
    # avoidance may have held the arm short of the pre-grasp (a link nearer the object than
    # its minimum distance there): the start is then where it stopped.
    start = planned.path[-1] if arrived else robot.q_target[robot.arm_vars]
    robot.hold(np.array(start, dtype=float), planned.pregrasp.spread)
    robot.settle(TARE_SETTLE_S)
    robot.sensor.tare(robot.data)
    _fresh_memory(robot)
    return result


def regrasp(
    robot: TrialRobot,
    rng: np.random.Generator,
    spec: LawSpec,
    law_params: dict,
    observers: Sequence[TrialObserver],
    synthesis: SynthesisResult,
    first: Attempt,
    initial_contacts: list[dict],
) -> tuple[SynthesisResult, list[Attempt], float, list[dict]]:
    """Regrasp after ``synthesis`` (the first attempt, recorded in ``first``) while the last
    attempt ended in :data:`REGRASP_OUTCOMES`, up to ``robot.config.regrasps`` times. Returns the
    last attempt's synthesis, every attempt, and the last attempt's start orientation and true
    start contacts (for the record)."""
    attempts = [first]
    orientation_initial = first.orientation_initial
    planner = Planner(robot)
    avoid: set[str] = set()
    failed = [np.asarray(first.approach)] if first.approach else []
    for _ in range(robot.config.regrasps):
        if synthesis.outcome not in REGRASP_OUTCOMES:
            break
        planner.observe()
        faces = sensed_faces(synthesis.trace, planner.axis)
        if not faces:
            faces = sensed_faces([_sensed_now(robot)], planner.axis)
        attempts[-1].sensed_faces = ",".join(faces)
        avoid |= {face for face in faces if face != "side"}
        transit_ticks, stop = 0, None
        for _ in range(CLOSING_REPLACEMENTS):
            moved = transit(robot, planner, rng, avoid, failed)
            transit_ticks += moved.ticks
            if moved.stop is not None or moved.failure:
                break
            stop = close(robot)
            if stop is None or stop.outcome != Outcome.CONTACT_LOST:
                break
            # The close felt nothing: place again (avoiding this approach too), as prepare() does.
            failed.append(moved.planned.pregrasp.approach)
        moved.ticks = transit_ticks
        if moved.stop is not None or moved.failure:
            # The robot could not place again: the trial ends with the transit's collision, or
            # with the last attempt's outcome (the reason says why it did not go on).
            if moved.stop is not None:
                reason = f"regrasp transit: {moved.stop.reason}"
                synthesis = SynthesisResult(moved.stop.outcome, 0, synthesis.size, reason)
                attempts.append(
                    Attempt(
                        synthesis.outcome,
                        0,
                        float("nan"),
                        robot.orientation(),
                        synthesis.reason,
                        transit_ticks=moved.ticks,
                    )
                )
            else:
                attempts[-1].reason = f"{attempts[-1].reason}; {moved.failure}".strip("; ")
                synthesis.reason = attempts[-1].reason
            break
        pre = moved.planned.pregrasp
        orientation_initial = robot.orientation()
        initial_contacts = robot.true_contacts()
        if stop is not None:
            synthesis = SynthesisResult(stop.outcome, 0, float("nan"), stop.reason)
        else:
            synthesis = synthesize(robot, spec, law_params, observers)
        attempts.append(
            Attempt(
                str(synthesis.outcome),
                synthesis.ticks,
                orientation_initial,
                robot.orientation(),
                synthesis.reason,
                approach=pre.approach.tolist(),
                transit_ticks=moved.ticks,
                avoided=moved.planned.avoided,
            )
        )
        failed.append(pre.approach)
    return synthesis, attempts, orientation_initial, initial_contacts


def _sensed_now(robot: TrialRobot) -> dict:
    """A trace-like entry of the cells' reading now."""
    sensed = robot.sensor.read(robot.data)
    return {"sensed_active": sensed.active, "sensed_normals": sensed.normals}
