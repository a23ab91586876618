"""The lift test (beyond the paper): does a converged grasp hold the object when it is lifted?

The robot squeezes, the hold weld is released, the arm lifts and holds, all through
:meth:`TrialRobot.track` on the sensed contacts with a grip (:func:`graspsim.trial.robot.
grip_speeds`): the normal admittance regulates the grasp's total pressing force in the
balanced pattern of :func:`squeeze_shares`, so the fingers squeeze the object without pushing
it through the hand, at a force that follows the sensed load (``LIFT_SLIP_MARGIN``).
Per-finger regulation at 6 N each had no equilibrium for two contacts (F1 and F2 at 6 N each
against F3 at 6 N): the fingers carried the object through the hand at up to the admittance's
1 cm/s, which the test counted as slip (3 of the 52 converged towel-roll grasps of
``python -m experiments.towel_roll``).

For the record (ground truth, measurement only): the motion of the object relative to the palm
(``held``), how far the true contacts slid on the object, and for two contacts the balance about
the contact line at release (:func:`line_balance`): the gravity moment against the largest moment
the pads' friction cones can resist at their normal forces.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from graspsim.contact_sensing import SensedContacts
from graspsim.grasp_contacts import FINGER_GROUPS
from graspsim.ground_truth import true_contacts
from graspsim.robot_index import FINGERS
from graspsim.scene import Scene
from graspsim.trial.outcome import check_unstable
from graspsim.trial.robot import TrialRobot
from graspsim.validation import pose_in_palm, relative_motion

#: Squeeze force per (virtual) fingertip (N) and its settling time, lift height and speed, hold
#: time, and the largest slip relative to the palm that still counts as held.
LIFT_SQUEEZE_FORCE = 6.0
LIFT_SQUEEZE_S = 1.5
LIFT_HEIGHT = 0.10
LIFT_SPEED = 0.05
LIFT_HOLD_S = 2.0
LIFT_MAX_SLIP_M = 0.01
LIFT_MAX_SLIP_RAD = np.radians(10.0)
#: The grip follows the load (beyond the paper; a human grip's slip margin): the squeeze per
#: virtual finger is at least LIFT_SLIP_MARGIN times what Coulomb friction needs to carry the
#: load the fingertips sense, μ Σ N_i >= margin |Σ_i f_i| with Σ N_i = contacts × squeeze (the
#: net sensed force is the object's weight and inertia once it hangs in the hand; μ is the
#: pads' friction, the robot's own model), at most LIFT_MAX_SQUEEZE (the fingers' reach: their
#: 1.5 N·m servos at about 0.12 m). The towel roll (0.2 kg) never needs more than
#: LIFT_SQUEEZE_FORCE, the 0.8 kg detergent bottle about 12 N.
LIFT_SLIP_MARGIN = 3.0
LIFT_MAX_SQUEEZE = 12.0
#: The lift test adds MuJoCo's no-slip solver pass (``noslip_iterations``) to the scene's
#: physics: a held grasp should stick as Coulomb friction would, where the regularised friction
#: of the main solver lets a tangential load well inside the cone creep
#: (tests/test_holding.py measures both).
LIFT_NOSLIP_ITERATIONS = 10


@dataclass(frozen=True)
class LiftResult:
    """``held`` when the object moved less than ``LIFT_MAX_SLIP_M`` and ``LIFT_MAX_SLIP_RAD``
    relative to the palm; ``slip_m``, ``slip_rad`` that motion, ``lifted_m`` how far the object
    rose; ``contact_slip_m`` the largest distance a true contact point moved on the object (in
    the object frame; rolling moves it too); ``gravity_moment`` and ``moment_capacity`` (N·m,
    two contacts) the balance about the contact line at release (:func:`line_balance`);
    ``reason`` when the test could not finish (slips are then None)."""

    held: bool
    slip_m: float | None
    slip_rad: float | None
    lifted_m: float | None = None
    contact_slip_m: float | None = None
    gravity_moment: float | None = None
    moment_capacity: float | None = None
    reason: str = ""

    def to_json(self) -> dict:
        """The record's ``lift`` field (fields that are None or empty are left out)."""
        return {key: value for key, value in asdict(self).items() if value not in (None, "")}


@contextmanager
def lift_physics(model: mujoco.MjModel) -> Iterator[None]:
    """The lift test's solver options (``LIFT_NOSLIP_ITERATIONS``), restored afterwards (the
    compiled scene is shared by the trials of a process)."""
    saved = int(model.opt.noslip_iterations)
    model.opt.noslip_iterations = LIFT_NOSLIP_ITERATIONS
    try:
        yield
    finally:
        model.opt.noslip_iterations = saved


def squeeze_shares(active: np.ndarray, contacts: int, force: float) -> np.ndarray:
    """Per-finger squeeze (N): each virtual finger presses with ``force``, shared equally by its
    members that sense contact (all of them if none does), so that the setpoints balance
    (F1 and F2 at half the force each against F3 for two contacts, eqs. 1-2 at convergence)."""
    shares = np.zeros(len(FINGERS))
    for group in FINGER_GROUPS[contacts]:
        members = [i for i in group if active[i]] or list(group)
        shares[members] = force / len(members)
    return shares


def load_force(sensed: SensedContacts, contacts: int, mu: float, floor: float) -> float:
    """The squeeze per virtual finger the sensed load asks for (``LIFT_SLIP_MARGIN``), at least
    ``floor`` and at most ``LIFT_MAX_SQUEEZE`` (or ``floor`` if that is larger)."""
    load = float(np.linalg.norm(sensed.force_world[sensed.active].sum(axis=0)))
    need = min(LIFT_SLIP_MARGIN * load / (mu * contacts), LIFT_MAX_SQUEEZE)
    return max(floor, need)


def grip(
    robot: TrialRobot,
    seconds: float,
    force: float,
    carry: np.ndarray | None = None,
    follow_load: bool = True,
) -> str:
    """Hold the grasp for ``seconds`` with the grip at ``force`` per virtual finger (raised to
    what the sensed load asks for, :func:`load_force`, with ``follow_load``), the contacts
    carried at the world velocity ``carry``; returns the reason of an instability ("" if none)."""
    zero = np.zeros((len(FINGERS), 3))
    contacts = robot.config.contacts
    mu = float(robot.model.geom_friction[robot.scene.robot.tip_geoms[0]][0])
    for _ in range(round(seconds / robot.dt)):
        sensed = robot.sensor.read(robot.data)
        squeeze_force = load_force(sensed, contacts, mu, force) if follow_load else force
        squeeze = squeeze_shares(sensed.active, contacts, squeeze_force)
        robot.track(sensed, zero, squeeze=squeeze, carry=carry)
        robot.step()
        stop = check_unstable(robot.data)
        if stop is not None:
            return stop.reason
    return ""


def contacts_on_object(scene: Scene) -> list[np.ndarray | None]:
    """Each finger's true contact point in the object frame (None where it does not touch)."""
    truth = true_contacts(scene)
    rotation = scene.data.xmat[scene.object_body].reshape(3, 3)
    origin = scene.data.xpos[scene.object_body]
    return [
        rotation.T @ (truth.positions[i] - origin) if truth.touching[i] else None
        for i in range(len(FINGERS))
    ]


def contact_slip(before: list[np.ndarray | None], after: list[np.ndarray | None]) -> float | None:
    """The largest distance a finger's contact point moved on the object (fingers touching at
    both instants; None if there are none)."""
    moved = [
        np.linalg.norm(a - b)
        for a, b in zip(after, before, strict=True)
        if a is not None and b is not None
    ]
    return float(max(moved)) if moved else None


def line_balance(scene: Scene, contacts: int) -> tuple[float, float] | None:
    """Two contacts: (gravity moment, moment capacity) about the contact line (N·m), from the
    true contacts (ground truth, for the record).

    The line runs from the mean of F1's and F2's contact points to F3's, unit direction l. The
    gravity moment is ``|((c − p) × m g) · l|`` with ``c`` the object's centre of mass. A pad's
    force in MuJoCo's elliptic condim-4 cone, at the normal force N_i it has now, has tangential
    part t and torsion τ with ``|t|²/μ² + τ²/μ_t² ≤ N_i²``; its moment about the line is
    ``t · a_i + τ b_i`` with ``a_i`` the tangential part of ``l × (r_i − p)`` and
    ``b_i = n_i · l``, at most ``N_i √(μ² |a_i|² + μ_t² b_i²)``. The capacity is the sum over the
    pads: the torsional friction of the pads on the line and the sliding friction of pads off
    it (F1 and F2 side by side). It ignores that the same friction also carries the weight, so
    it is an upper bound. None for three contacts or without a contact on each side."""
    if contacts != 2:
        return None
    truth = true_contacts(scene)
    pair = [i for i in FINGER_GROUPS[2][0] if truth.touching[i]]
    single = FINGER_GROUPS[2][1][0]
    if not pair or not truth.touching[single]:
        return None
    start = truth.positions[pair].mean(axis=0)
    line = truth.positions[single] - start
    line /= max(np.linalg.norm(line), 1e-12)
    model, data = scene.model, scene.data
    weight = model.body_mass[scene.object_body] * model.opt.gravity
    moment = abs(float(np.cross(data.xipos[scene.object_body] - start, weight) @ line))
    friction = model.geom_friction[scene.robot.tip_geoms[0]]
    mu, mu_t = float(friction[0]), float(friction[1])
    capacity = 0.0
    for i in (*pair, single):
        normal = truth.normals[i]
        pressing = max(float(truth.forces[i] @ normal), 0.0)
        arm = np.cross(line, truth.positions[i] - start)
        arm -= (arm @ normal) * normal
        capacity += pressing * np.hypot(mu * np.linalg.norm(arm), mu_t * (normal @ line))
    return moment, float(capacity)


def lift_test(robot: TrialRobot) -> LiftResult:
    """Squeeze to ``LIFT_SQUEEZE_FORCE``, release the object, lift it ``LIFT_HEIGHT`` at
    ``LIFT_SPEED``, hold ``LIFT_HOLD_S``. Driven by the sensed contacts like the synthesis."""
    scene, data = robot.scene, robot.data
    up = np.array([0.0, 0.0, LIFT_SPEED])
    with lift_physics(robot.model):
        start_height = data.xpos[scene.object_body][2]
        reason = grip(robot, LIFT_SQUEEZE_S, LIFT_SQUEEZE_FORCE)
        if reason:
            return LiftResult(False, None, None, reason=reason)
        balance = line_balance(scene, robot.config.contacts)
        moment, capacity = balance if balance is not None else (None, None)
        scene.hold_object(False)
        before, on_object = pose_in_palm(scene), contacts_on_object(scene)
        reason = grip(robot, LIFT_HEIGHT / LIFT_SPEED, LIFT_SQUEEZE_FORCE, up) or grip(
            robot, LIFT_HOLD_S, LIFT_SQUEEZE_FORCE
        )
        if reason:
            return LiftResult(False, None, None, None, None, moment, capacity, reason)
    shift, angle = relative_motion(before, pose_in_palm(scene))
    lifted = float(data.xpos[scene.object_body][2] - start_height)
    held = shift < LIFT_MAX_SLIP_M and angle < LIFT_MAX_SLIP_RAD
    slid = contact_slip(on_object, contacts_on_object(scene))
    return LiftResult(bool(held), shift, angle, lifted, slid, moment, capacity)
