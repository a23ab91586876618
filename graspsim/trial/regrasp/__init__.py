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
   at the planned pre-grasp on arrival; then, as place(), hold, settle and tare; unless vision
   sees the object moved since the plan (:data:`OBJECT_MOVED`: it places again), the guarded
   close (:func:`graspsim.trial.closing.close`; a close that felt nothing places again, up to
   :data:`CLOSING_REPLACEMENTS` times), and synthesis.

The record keeps every attempt (:class:`Attempt`); the top-level fields are the last attempt's.

The package, in the order of a regrasp: :mod:`~graspsim.trial.regrasp.faces` (step 1),
:mod:`~graspsim.trial.regrasp.planner` (the models the planning runs on, and :func:`preshape`,
the open hand's joints), :mod:`~graspsim.trial.regrasp.ways` and
:mod:`~graspsim.trial.regrasp.new_start` (step 3), :mod:`~graspsim.trial.regrasp.transit`
(steps 2 and 4) and :mod:`~graspsim.trial.regrasp.attempts` (the retry loop, :func:`regrasp`).
"""

from graspsim.trial.regrasp.attempts import (
    CLOSING_REPLACEMENTS,
    REGRASP_OUTCOMES,
    Attempt,
    _sensed_now,
    regrasp,
)
from graspsim.trial.regrasp.faces import END_FACE_ANGLE, SENSED_WINDOW, face_of, sensed_faces
from graspsim.trial.regrasp.new_start import (
    FIG_6A_TILT,
    MIN_APPROACH_CHANGE,
    REGRASP_DRAWS,
    RETREAT,
    STEEP_TILT,
    TRANSIT_CLEARANCE,
    Planned,
    plan,
)
from graspsim.trial.regrasp.planner import (
    DEEPER,
    END_FACE_BAND,
    LINE_DEVIATION,
    PAD_DEPTH,
    PATH_CHECKS,
    PREVIEW,
    PadPreview,
    Planner,
    preshape,
)
from graspsim.trial.regrasp.transit import (
    BACK_OFF,
    BACK_OFF_LIMIT_ROOM,
    BACK_OFFS,
    MOVE_GAIN,
    MOVE_S,
    MOVE_SPEED,
    MOVE_TOLERANCE,
    OBJECT_MOVED,
    OBJECT_TURNED,
    Transit,
    _goal_in_range,
    _leg,
    _palm_backed_off,
    move,
    transit,
)
from graspsim.trial.regrasp.ways import (
    CLEAR_RISES,
    HIGH_RISE,
    LIFT,
    OVER_RISES,
    VIA_LIMIT_ROOM,
    _Ways,
)

__all__ = [
    "BACK_OFF",
    "BACK_OFFS",
    "BACK_OFF_LIMIT_ROOM",
    "CLEAR_RISES",
    "CLOSING_REPLACEMENTS",
    "DEEPER",
    "END_FACE_ANGLE",
    "END_FACE_BAND",
    "FIG_6A_TILT",
    "HIGH_RISE",
    "LIFT",
    "LINE_DEVIATION",
    "MIN_APPROACH_CHANGE",
    "MOVE_GAIN",
    "MOVE_S",
    "MOVE_SPEED",
    "MOVE_TOLERANCE",
    "OBJECT_MOVED",
    "OBJECT_TURNED",
    "OVER_RISES",
    "PAD_DEPTH",
    "PATH_CHECKS",
    "PREVIEW",
    "REGRASP_DRAWS",
    "REGRASP_OUTCOMES",
    "RETREAT",
    "SENSED_WINDOW",
    "STEEP_TILT",
    "TRANSIT_CLEARANCE",
    "VIA_LIMIT_ROOM",
    "Attempt",
    "PadPreview",
    "Planned",
    "Planner",
    "Transit",
    "_Ways",
    "_goal_in_range",
    "_leg",
    "_palm_backed_off",
    "_sensed_now",
    "face_of",
    "move",
    "plan",
    "preshape",
    "regrasp",
    "sensed_faces",
    "transit",
]
