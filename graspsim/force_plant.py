"""The force loop's plant, measured: what the normal admittance regulates, on the simulated robot.

Each control tick (``dt`` = 1 / ``control_hz``) the hybrid layer asks each tracked pad to move
along the contact's outward normal at ``v_n = k_a (N − N*)`` (graspsim/qp/tasks/
normal_admittance.py), the QP's velocities are integrated into the servo targets, and the
position servos (``kp``, ``kv`` of models/wam_bhand/wam_bhand.xml) move the joints. Between the
servo target and the force sits a chain of compliances in series, and a first-order discrete loop::

    N_{k+1} − N* = (1 − g) (N_k − N*),   g = k_a dt K_series,   τ = −1 / ln(1 − g) ticks.

This module measures that chain on a held object (the object's weld on, the law off: every
tangential velocity zero) and the loop's response, as a study of the plant (the command is
experiments/force_loop.py):

- :func:`measure_stiffness`: the change of the contact's normal deflection between two fixed
  setpoints, split into the elements of the chain: the hand's servos (spread and flexion:
  encoder minus setpoint through the tip Jacobian, along the normal), the fingers' coupling
  (the outer joint's equality), the arm's servos likewise, the pad's penetration (MuJoCo's
  contact ``dist``) and the object's give on its weld; ``K = ΔN / Δdeflection`` per element and
  in series;
- :func:`step_response`: the sensed force after a setpoint step, fitted by
  :func:`fit_step` against :func:`model_response`;
- :func:`period2_run`: the period-2 (half the control rate) component of a held contact's force
  (:func:`period2_amplitude`) at a given servo lead and admittance gain; the servo lead
  ``q_target + ℓ ẋ`` multiplies the loop gain at that frequency by :func:`lead_factor`;
- :func:`tipping_parts`: over a free-object trial, the tipping moment of the sensed contact
  forces about the object's base (graspsim/trial/force_schedule.py ``tipping_moment``), split
  into the part of the normal forces and that of the tangential (friction) forces
  (:func:`moment_parts`).

Ground truth (MuJoCo's contacts, the object's pose, the encoders against the servo setpoints)
is read here for measurement only; no controller reads this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from scipy.optimize import minimize_scalar

from graspsim.contact_sensing import SensedContacts
from graspsim.model_files import object_spec
from graspsim.robot_index import ARM_SLICE, FINGERS
from graspsim.trial.closing import prepare
from graspsim.trial.config import TrialConfig
from graspsim.trial.outcome import check_stop
from graspsim.trial.robot import TrialRobot, scene_for
from graspsim.trial.run import run_trial

#: The elements of the chain, in the order of :attr:`ContactStiffness.deflections`.
ELEMENTS = ("hand servos", "finger coupling", "arm servos", "pad contact", "object weld")
#: Ticks at each setpoint of the stiffness measurement, and the last ones averaged.
HOLD_TICKS, AVERAGE_TICKS = 150, 50
#: Ticks held at the low setpoint before a step, and recorded after it.
PRE_STEP_TICKS, STEP_TICKS = 120, 100
#: Ticks let settle at the setpoint before the period-2 window, and the window.
SETTLE_TICKS, WINDOW_TICKS = 100, 150
#: Ticks of a free-object trial the tipping moment is averaged over.
TIPPING_TICKS = 200
#: A step response on which a QP bound or row held on more than this share of the ticks is not
#: the isolated loop (:attr:`LoopComparison.isolated`).
ISOLATED_SHARE = 0.1


# -- the pure functions of the loop model -------------------------------------------------------


def time_constant(gain: float) -> float:
    """The time constant (ticks) of ``e_{k+1} = (1 − g) e_k``: ``τ = −1 / ln(1 − g)``, for a
    loop gain ``0 < g < 1`` (inf at 0; NaN outside [0, 1), where the loop does not decay
    monotonically)."""
    if not 0.0 <= gain < 1.0:
        return float("nan")
    return float("inf") if gain == 0.0 else float(-1.0 / np.log1p(-gain))


def model_response(
    initial: float,
    setpoint: float,
    gain: float,
    ticks: int,
    delay: int = 0,
    integral: float = 0.0,
) -> np.ndarray:
    """The discrete loop's force after a setpoint step, ticks 0 .. ``ticks − 1``, shifted by
    ``delay`` ticks (``F_k = F_0`` for ``k ≤ delay``). Proportional (``integral = 0``), the
    first-order response ``F_k = N* + (F_0 − N*) (1 − g)^max(k − delay, 0)``; with the PI
    admittance ``v_n = k_a (e + Σ e dt / T_i)`` (``r = dt / T_i``,
    the integral starting from 0 at the step, unclipped) the recursion
    ``e_{k+1} = e_k − g (e_k + r Σ_{j≤k} e_j)``."""
    k = np.maximum(np.arange(ticks) - delay, 0)
    if integral == 0.0:
        return setpoint + (initial - setpoint) * (1.0 - gain) ** k
    errors = np.empty(ticks)
    error, accumulated = initial - setpoint, 0.0
    for tick in range(ticks):
        errors[tick] = error
        accumulated += error
        error = error - gain * (error + integral * accumulated)
    return setpoint + errors[k]


def overshoot(forces: Sequence[float], setpoint: float) -> float:
    """The largest excursion past ``setpoint`` after a step from ``forces[0]``, as a share of
    the step (0 for a response that never passes it)."""
    values = np.asarray(forces, dtype=float)
    step = setpoint - values[0]
    return float(max(np.max((values - setpoint) * np.sign(step)), 0.0) / abs(step))


@dataclass(frozen=True)
class StepFit:
    """An exponential fitted to a step response: ``F_k = final + (F_0' − final)
    exp(−max(k − delay, 0) / tau)``, ``tau`` in ticks, ``rms`` the fit's residual (N)."""

    tau: float
    delay: int
    final: float
    initial: float
    rms: float


def _fit_with_delay(forces: np.ndarray, delay: int) -> StepFit:
    k = np.maximum(np.arange(len(forces)) - delay, 0)

    def solve(log_tau: float) -> tuple[float, np.ndarray]:
        basis = np.exp(-k / np.exp(log_tau))
        design = np.column_stack([np.ones_like(basis), basis])
        coef, *_ = np.linalg.lstsq(design, forces, rcond=None)
        return float(np.sum((design @ coef - forces) ** 2)), coef

    # Coarse grid on log τ (0.2 to 2000 ticks), then a bounded refinement around its best.
    grid = np.linspace(np.log(0.2), np.log(2000.0), 200)
    best = int(np.argmin([solve(x)[0] for x in grid]))
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    result = minimize_scalar(
        lambda x: solve(x)[0], bounds=(low, high), method="bounded", options={"xatol": 1e-9}
    )
    sse, (final, amplitude) = solve(float(result.x))
    return StepFit(
        float(np.exp(result.x)),
        delay,
        float(final),
        float(final + amplitude),
        float(np.sqrt(sse / len(forces))),
    )


def fit_step(forces: Sequence[float], delays: Sequence[int] = (0, 1)) -> StepFit:
    """The least-squares exponential (:class:`StepFit`; final value and amplitude free) of a
    step response ``forces[k]``, tick 0 being the last reading before the loop acted on the new
    setpoint; of the ``delays`` tried, the one with the smallest residual."""
    values = np.asarray(forces, dtype=float)
    if len(values) < 4:
        raise ValueError(f"a step response needs at least 4 ticks, got {len(values)}")
    return min((_fit_with_delay(values, d) for d in delays), key=lambda fit: fit.rms)


def period2_amplitude(forces: Sequence[float]) -> float:
    """The amplitude (N) of the period-2 component (half the control rate: 25 Hz at 50 Hz) of
    a per-tick force series: half the RMS of the second difference
    ``N_k − (N_{k−1} + N_{k+1}) / 2`` over the interior ticks. A pure alternation
    ``c + a (−1)^k`` gives ``|a|``; a constant or a linear trend gives 0; white noise of σ
    gives ``σ √1.5 / 2 ≈ 0.61 σ``."""
    values = np.asarray(forces, dtype=float)
    if len(values) < 3:
        raise ValueError(f"the period-2 amplitude needs at least 3 ticks, got {len(values)}")
    second = values[1:-1] - 0.5 * (values[:-2] + values[2:])
    return float(0.5 * np.sqrt(np.mean(second**2)))


def servo_leads(model: mujoco.MjModel) -> np.ndarray:
    """``ℓ = (kv + joint damping) / kp`` (s) of each position actuator of ``model``: the lag of
    a PD servo on a ramp, by which TrialRobot.step leads its setpoint."""
    dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    return (-model.actuator_biasprm[:, 2] + model.dof_damping[dofs]) / model.actuator_gainprm[:, 0]


def lead_factor(lead: float | np.ndarray, dt: float) -> float | np.ndarray:
    """How much the setpoint lead ``ℓ x`` multiplies the loop gain at period 2: a velocity that
    alternates ``±x`` moves the setpoint by ``x dt`` from the integration plus ``2 ℓ x`` from
    the lead's swing, a factor ``1 + 2 ℓ / dt`` over the lead-free ``x dt``."""
    return 1.0 + 2.0 * np.asarray(lead) / dt


def moment_parts(
    positions: np.ndarray,
    normals: np.ndarray,
    forces: np.ndarray,
    active: np.ndarray,
    base: np.ndarray,
) -> tuple[float, float, float]:
    """``(total, normal part, tangential part)`` of the tipping moment (N·m) about ``base`` of
    the horizontal contact forces of the ``active`` rows: ``|Σ (r_i − b) × F_i,h|`` (the
    horizontal moment, as graspsim/trial/force_schedule.py ``tipping_moment``), of ``F_i``
    itself, of its normal part ``(F_i·n_i) n_i`` and of its tangential part (the rest)."""
    use = np.asarray(active, dtype=bool)
    arms = np.asarray(positions)[use] - np.asarray(base)
    force = np.asarray(forces, dtype=float)[use]
    normal = np.asarray(normals, dtype=float)[use]
    along = np.sum(force * normal, axis=1, keepdims=True) * normal

    def horizontal_moment(part: np.ndarray) -> float:
        flat = part.copy()
        flat[:, 2] = 0.0
        moment = np.cross(arms, flat).sum(axis=0)
        return float(np.hypot(moment[0], moment[1]))

    return horizontal_moment(force), horizontal_moment(along), horizontal_moment(force - along)


# -- the held contact ---------------------------------------------------------------------------


def fixed_setpoint_config(config: TrialConfig, setpoint: float) -> TrialConfig:
    """``config`` with every contact regulated to ``setpoint`` (the balance schedule off:
    ``min_force_setpoint = force_setpoint``, graspsim/trial/force_schedule.py)."""
    return replace(config, force_setpoint=setpoint, min_force_setpoint=setpoint)


def set_setpoint(robot: TrialRobot, setpoint: float) -> None:
    """Regulate every contact of ``robot`` to ``setpoint`` from the next tick on."""
    robot.config = fixed_setpoint_config(robot.config, setpoint)
    robot.schedule = robot.new_schedule()


def held_robot(config: TrialConfig, seed: int) -> tuple[TrialRobot, SensedContacts] | None:
    """A trial robot of ``config`` placed and closed on its object as trial ``seed`` would be
    (the same placement and noise streams as graspsim.trial.run_trial), and the cells' first
    reading; None when the placement or the closing failed."""
    placement_rng, noise_rng = np.random.default_rng(seed).spawn(2)
    robot = TrialRobot(config, noise_rng)
    preparation = prepare(robot, placement_rng)
    if preparation.start_failure or preparation.stop is not None:
        return None
    return robot, robot.sensor.read(robot.data)


def hold_tick(robot: TrialRobot, sensed: SensedContacts) -> SensedContacts:
    """One control tick with the law off (every tangential velocity zero): the normal
    admittance alone, then the physics; the cells' next reading."""
    robot.track(sensed, np.zeros((len(FINGERS), 3)))
    robot.step()
    return robot.sensor.read(robot.data)


def pad_contacts(robot: TrialRobot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per finger, MuJoCo's deepest pad-object contact now: ``(normals (3, 3) from the object to
    the pad, positions (3, 3), dist (3,))``; NaN for a finger without one (ground truth)."""
    scene, data = robot.scene, robot.data
    normals = np.full((len(FINGERS), 3), np.nan)
    positions = np.full((len(FINGERS), 3), np.nan)
    dist = np.full(len(FINGERS), np.nan)
    finger_of = scene.robot.finger_of_geom
    for c in range(data.ncon):
        contact = data.contact[c]
        g0, g1 = int(contact.geom[0]), int(contact.geom[1])
        if scene.object_geom_mask[g0] and finger_of[g1] >= 0:
            finger, sign = int(finger_of[g1]), 1.0
        elif scene.object_geom_mask[g1] and finger_of[g0] >= 0:
            finger, sign = int(finger_of[g0]), -1.0
        else:
            continue
        if np.isnan(dist[finger]) or contact.dist < dist[finger]:
            dist[finger] = contact.dist
            normals[finger] = sign * contact.frame[:3]
            positions[finger] = contact.pos
    return normals, positions, dist


@dataclass
class _Window:
    """Means over the last ticks of a hold (see :func:`_hold_window`)."""

    force: np.ndarray
    active: np.ndarray
    q: np.ndarray
    ctrl: np.ndarray
    normals: np.ndarray
    positions: np.ndarray
    dist: np.ndarray
    object_pos: np.ndarray
    object_rot: np.ndarray


def _hold_window(
    robot: TrialRobot, sensed: SensedContacts, ticks: int, average: int
) -> tuple[_Window | None, SensedContacts]:
    """Hold ``ticks`` ticks; the means of the last ``average`` of them (fingers active on
    every one of those ticks, and with a pad contact, count as active); None if a stop check
    fired."""
    rows: list[tuple] = []
    body = robot.scene.object_body
    for tick in range(ticks):
        sensed = hold_tick(robot, sensed)
        if check_stop(robot.scene) is not None:
            return None, sensed
        if tick >= ticks - average:
            normals, positions, dist = pad_contacts(robot)
            rows.append(
                (
                    np.where(sensed.active, sensed.normal_force, 0.0),
                    sensed.active & np.isfinite(dist),
                    robot.data.qpos[robot.robot.robot_qpos].copy(),
                    robot.data.ctrl.copy(),
                    normals,
                    positions,
                    dist,
                    robot.data.xpos[body].copy(),
                    robot.data.xmat[body].reshape(3, 3).copy(),
                )
            )
    columns = list(zip(*rows, strict=True))
    active = np.all(columns[1], axis=0)
    means = [np.mean(np.array(c), axis=0) for c in columns]
    means[1] = active
    return _Window(*means), sensed


def _deflections(robot: TrialRobot, window: _Window, finger: int, normal: np.ndarray) -> dict:
    """The normal deflection (m, outward from where the commanded joints would put the pad) of
    each servo element at ``window``, through the tip Jacobian at its mean encoder reading, and
    the pad's penetration ``−dist``."""
    index, kin = robot.robot, robot.kin
    kin.update(window.q)
    along = normal @ kin.jacobian(robot.tip_frames[finger])[:3]  # (15,) along the normal
    actuated = index.actuated_joints
    error = window.q[actuated] - window.ctrl  # encoder minus setpoint, per actuator
    coupled = along @ index.coupling  # per actuated variable
    arm = np.zeros(len(error), dtype=bool)
    arm[robot.arm_vars] = True
    follower = window.q - index.coupling @ window.q[actuated]  # equality deviations (15,)
    follower[ARM_SLICE] = 0.0
    return {
        "hand servos": float(coupled[~arm] @ error[~arm]),
        "finger coupling": float(along @ follower),
        "arm servos": float(coupled[arm] @ error[arm]),
        "pad contact": float(-window.dist[finger]),
    }


@dataclass(frozen=True)
class ContactStiffness:
    """One contact's chain between two setpoints: the sensed force's change ``force_change``
    (N) about ``force`` (N, the mean of the two), and each element's change of normal
    deflection (m, :data:`ELEMENTS`)."""

    seed: int
    finger: str
    force: float
    force_change: float
    deflections: dict[str, float]
    #: The commanded pad centre's motion into the object along the normal (m, exact forward
    #: kinematics of the servo setpoints): what the elements' deflections add up to.
    commanded: float = float("nan")

    @property
    def total(self) -> float:
        """The chain's change of deflection (m): the elements' sum."""
        return float(sum(self.deflections.values()))

    def stiffness(self, element: str | None = None) -> float:
        """``ΔN / Δdeflection`` (N/m) of ``element``, or of the chain in series (None)."""
        change = self.total if element is None else self.deflections[element]
        return self.force_change / change if change != 0 else float("inf")


def measure_stiffness(
    seed: int,
    setpoints: tuple[float, float] = (0.7, 1.3),
    config: TrialConfig | None = None,
) -> list[ContactStiffness]:
    """The chain of each contact of trial ``seed`` held at ``setpoints`` in turn
    (:data:`HOLD_TICKS` each, the last :data:`AVERAGE_TICKS` averaged): a
    :class:`ContactStiffness` per contact active on both; empty when the trial did not start
    or stopped. ``config``: default a held towel roll, two contacts, TrialConfig's defaults."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled")
    started = held_robot(fixed_setpoint_config(config, setpoints[0]), seed)
    if started is None:
        return []
    robot, sensed = started
    windows = []
    for setpoint in setpoints:
        set_setpoint(robot, setpoint)
        window, sensed = _hold_window(robot, sensed, HOLD_TICKS, AVERAGE_TICKS)
        if window is None:
            return []
        windows.append(window)
    low, high = windows
    results = []
    for i in np.flatnonzero(low.active & high.active):
        normal = low.normals[i] + high.normals[i]
        normal /= np.linalg.norm(normal)
        before, after = (_deflections(robot, w, i, normal) for w in windows)
        change = {name: after[name] - before[name] for name in before}
        # The object's give: the material point at the low setpoint's contact, moved to the
        # high setpoint's object pose, along −n (away from the pad: more room to press into).
        local = low.object_rot.T @ (low.positions[i] - low.object_pos)
        moved = high.object_rot @ local + high.object_pos - low.positions[i]
        change["object weld"] = float(-normal @ moved)
        commanded = [_commanded_tip(robot, w, i) for w in windows]
        results.append(
            ContactStiffness(
                seed,
                FINGERS[i],
                float(0.5 * (low.force[i] + high.force[i])),
                float(high.force[i] - low.force[i]),
                {name: change[name] for name in ELEMENTS},
                float(-normal @ (commanded[1] - commanded[0])),
            )
        )
    return results


def _commanded_tip(robot: TrialRobot, window: _Window, finger: int) -> np.ndarray:
    """Where the servo setpoints of ``window`` would put the pad centre of ``finger`` (world),
    the followers coupled to them as the MJCF's equalities say."""
    robot.kin.update(robot.robot.coupling @ window.ctrl)
    return robot.kin.placement(robot.tip_frames[finger]).translation.copy()


# -- the loop's response ------------------------------------------------------------------------


@dataclass(frozen=True)
class StepResponse:
    """One contact's sensed force after a setpoint step ``low → setpoint``: ``forces[0]`` is the
    reading the first tick at the new setpoint acted on, ``forces[k]`` the reading after k
    such ticks; ``constrained`` the share of those ticks on which a QP bound or row held."""

    seed: int
    finger: str
    setpoint: float
    forces: np.ndarray
    constrained: float

    def fit(self, delays: Sequence[int] = (0, 1)) -> StepFit:
        """The exponential fitted to :attr:`forces` (:func:`fit_step`)."""
        return fit_step(self.forces, delays)


def step_response(
    seed: int,
    low: float = 0.5,
    high: float = 1.0,
    config: TrialConfig | None = None,
) -> list[StepResponse]:
    """The isolated loop's step response on trial ``seed``'s held contacts (law off): held at
    ``low`` for :data:`PRE_STEP_TICKS`, then at ``high`` for :data:`STEP_TICKS`; one
    :class:`StepResponse` per contact active throughout. ``config``: default a held towel roll
    without servo lead (``servo_lead="none"``), two contacts, TrialConfig's other defaults."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled", servo_lead="none")
    started = held_robot(fixed_setpoint_config(config, low), seed)
    if started is None:
        return []
    robot, sensed = started
    for _ in range(PRE_STEP_TICKS):
        sensed = hold_tick(robot, sensed)
    set_setpoint(robot, high)
    forces = [np.where(sensed.active, sensed.normal_force, 0.0)]
    active = sensed.active.copy()
    constrained = 0
    for _ in range(STEP_TICKS):
        sensed = hold_tick(robot, sensed)
        if check_stop(robot.scene) is not None:
            return []
        constrained += robot.qp_path != "unconstrained"
        active &= sensed.active
        forces.append(np.where(sensed.active, sensed.normal_force, 0.0))
    series = np.array(forces)
    share = constrained / STEP_TICKS
    return [
        StepResponse(seed, FINGERS[i], high, series[:, i], share) for i in np.flatnonzero(active)
    ]


@dataclass(frozen=True)
class Period2Run:
    """A held contact's force at a fixed setpoint over :data:`WINDOW_TICKS` after
    :data:`SETTLE_TICKS`: the largest :func:`period2_amplitude` and standard deviation (N) over
    the contacts active at the window's start, and the share of their (contact, tick) pairs
    without sensed contact; ``stopped`` if a stop check fired (then the figures are NaN)."""

    seed: int
    servo_lead: str
    gain: float
    amplitude: float
    jitter: float
    lost: float
    stopped: bool = False


def period2_run(
    seed: int,
    servo_lead: str,
    gain: float,
    setpoint: float = 1.0,
    config: TrialConfig | None = None,
) -> Period2Run | None:
    """Hold trial ``seed``'s contacts at ``setpoint`` with ``servo_lead`` and admittance gain
    ``gain`` (m/s/N), law off (:class:`Period2Run`); None when the trial did not start.
    ``config``: default a held towel roll, two contacts, TrialConfig's other defaults."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled")
    config = replace(
        fixed_setpoint_config(config, setpoint), servo_lead=servo_lead, admittance_gain=gain
    )
    started = held_robot(config, seed)
    if started is None:
        return None
    robot, sensed = started
    nan = float("nan")
    forces, present = [], []
    watched = None
    for tick in range(SETTLE_TICKS + WINDOW_TICKS):
        sensed = hold_tick(robot, sensed)
        if check_stop(robot.scene) is not None:
            return Period2Run(seed, servo_lead, gain, nan, nan, nan, stopped=True)
        if tick == SETTLE_TICKS - 1:
            watched = np.flatnonzero(sensed.active)
        elif watched is not None:
            forces.append(np.where(sensed.active, sensed.normal_force, 0.0)[watched])
            present.append(sensed.active[watched])
    if watched is None or len(watched) == 0:
        return Period2Run(seed, servo_lead, gain, nan, nan, 1.0)
    series = np.array(forces)
    amplitude = max(period2_amplitude(series[:, j]) for j in range(series.shape[1]))
    jitter = float(np.max(np.std(series, axis=0)))
    return Period2Run(seed, servo_lead, gain, amplitude, jitter, float(1.0 - np.mean(present)))


# -- the free object's tipping moment -----------------------------------------------------------


@dataclass(frozen=True)
class TippingParts:
    """The tipping moment of the sensed contact forces about the object's base centre as
    placed, averaged over a free-object trial's first ``ticks`` control ticks (N·m): of the
    whole forces, of their normal parts and of their tangential (friction) parts; and the
    object's ``m g R`` (N·m, from the model: the moment its weight resists with)."""

    seed: int
    ticks: int
    total: float
    normal: float
    tangential: float
    weight_moment: float
    outcome: str


def tipping_parts(
    seed: int, ticks: int = TIPPING_TICKS, config: TrialConfig | None = None
) -> TippingParts:
    """The tipping moment's parts (:class:`TippingParts`, :func:`moment_parts` per tick) over
    the first ``ticks`` ticks of trial ``seed`` with the object standing free (the real
    synthesis, graspsim.trial.run_trial; ``config`` default TrialConfig's with
    ``hold_object=False``, no validation, ``max_ticks=ticks``)."""
    config = config or TrialConfig(hold_object=False)
    config = replace(config, hold_object=False, validate=False, max_ticks=ticks)
    record = run_trial(config, seed)
    scene = scene_for(config.object).config
    obj = object_spec(config.object)
    base = np.array([*scene.object_xy, scene.table_pos[2]])
    parts = np.array(
        [
            moment_parts(
                frame["sensed_positions"],
                frame["sensed_normals"],
                frame["sensed_forces"],
                frame["sensed_active"],
                base,
            )
            for frame in record.trace[:ticks]
        ]
    ).reshape(-1, 3)
    model = scene_for(config.object).model
    body = model.body(obj.name).id
    weight = float(model.body_mass[body] * np.linalg.norm(model.opt.gravity) * obj.radius)
    means = parts.mean(axis=0) if len(parts) else np.full(3, np.nan)
    return TippingParts(seed, len(parts), *map(float, means), weight, str(record.outcome))


# -- the study: several seeds, summarised -------------------------------------------------------


@dataclass(frozen=True)
class LoopComparison:
    """One seed's isolated loop: the model's loop gain ``g`` (the mean over its contacts of
    ``k_a dt K_series``) and time constant, against the exponential fitted to the mean force of
    the same contacts after the step (``forces``); ``model_rms`` the RMS (N) of
    :func:`model_response` at ``g`` (and the loop's ``integral`` ratio) against ``forces``, per
    delay (0 and 1 tick); the overshoot (:func:`overshoot`) measured and of the model."""

    seed: int
    gain: float
    integral: float
    tau_model: float
    fit: StepFit
    forces: np.ndarray
    setpoint: float
    model_rms: dict[int, float]
    overshoot: float
    model_overshoot: float
    constrained: float

    @property
    def ratio(self) -> float:
        """Measured over model time constant."""
        return self.fit.tau / self.tau_model

    @property
    def isolated(self) -> bool:
        """Whether the admittance alone shaped the loop: a QP bound or row (a collision row, a
        joint limit) held on at most :data:`ISOLATED_SHARE` of the step's ticks."""
        return self.constrained <= ISOLATED_SHARE

    def model(self, delay: int = 0) -> np.ndarray:
        """The model's response from this step's first force."""
        return model_response(
            self.forces[0], self.setpoint, self.gain, len(self.forces), delay, self.integral
        )


def compare_loop(
    stiffness: Sequence[ContactStiffness],
    steps: Sequence[StepResponse],
    gain: float,
    dt: float,
    integral: float = 0.0,
) -> LoopComparison | None:
    """The :class:`LoopComparison` of one seed's stiffness measurement and step response (the
    contacts present in both; None if there is none); ``gain`` is ``k_a`` (m/s/N),
    ``integral`` the loop's ``dt / T_i`` (0: proportional)."""
    stiff = {c.finger: c for c in stiffness}
    common = [r for r in steps if r.finger in stiff and stiff[r.finger].stiffness() > 0]
    if not common:
        return None
    loop_gain = float(np.mean([gain * dt * stiff[r.finger].stiffness() for r in common]))
    forces = np.mean([r.forces for r in common], axis=0)
    setpoint = common[0].setpoint
    model = [
        model_response(forces[0], setpoint, loop_gain, len(forces), d, integral) for d in (0, 1)
    ]
    return LoopComparison(
        seed=common[0].seed,
        gain=loop_gain,
        integral=integral,
        tau_model=time_constant(loop_gain),
        fit=fit_step(forces),
        forces=forces,
        setpoint=setpoint,
        model_rms={d: float(np.sqrt(np.mean((model[d] - forces) ** 2))) for d in (0, 1)},
        overshoot=overshoot(forces, setpoint),
        model_overshoot=overshoot(model[0], setpoint),
        constrained=common[0].constrained,
    )


def loop_comparison(
    seed: int, config: TrialConfig | None = None, stiffness: Sequence[ContactStiffness] = ()
) -> LoopComparison | None:
    """Trial ``seed``'s chain (:func:`measure_stiffness`, unless ``stiffness`` gives it) and
    its isolated step response without servo lead (:func:`step_response`), compared
    (:func:`compare_loop`); ``config`` default a held towel roll, TrialConfig's defaults (pass
    :func:`proportional` of it for the paper's first-order loop)."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled")
    stiffness = stiffness or measure_stiffness(seed, config=config)
    steps = step_response(seed, config=replace(config, servo_lead="none"))
    dt = 1.0 / config.control_hz
    return compare_loop(stiffness, steps, config.admittance_gain, dt)


@dataclass(frozen=True)
class ElementSummary:
    """An element's ``K = ΔN / Δdeflection`` (N/m) over contacts: median and quartiles, and
    the median share of the chain's deflection it takes."""

    median: float
    low: float
    high: float
    share: float


def summarise_stiffness(contacts: Sequence[ContactStiffness]) -> dict[str, ElementSummary]:
    """Per element of :data:`ELEMENTS`, and "series" for the whole chain, the
    :class:`ElementSummary` over ``contacts``."""
    summary = {}
    for name in (*ELEMENTS, "series"):
        element = None if name == "series" else name
        values = np.array([c.stiffness(element) for c in contacts])
        shares = np.array(
            [1.0 if element is None else c.deflections[element] / c.total for c in contacts]
        )
        low, median, high = np.percentile(values, [25, 50, 75])
        summary[name] = ElementSummary(
            float(median), float(low), float(high), float(np.median(shares))
        )
    return summary


def lead_groups(model: mujoco.MjModel, dt: float) -> list[tuple[str, float, float]]:
    """``(actuators, ℓ (s), 1 + 2ℓ/dt)`` for each run of consecutive actuators of ``model``
    with the same servo lead (e.g. "wam_a1-wam_a2")."""
    leads = servo_leads(model)
    groups: list[list[int]] = []
    for a, lead in enumerate(leads):
        if groups and np.isclose(leads[groups[-1][0]], lead):
            groups[-1].append(a)
        else:
            groups.append([a])
    names = [model.actuator(a).name for a in range(model.nu)]
    return [
        (
            names[g[0]] if len(g) == 1 else f"{names[g[0]]}-{names[g[-1]]}",
            float(leads[g[0]]),
            float(lead_factor(leads[g[0]], dt)),
        )
        for g in groups
    ]


#: A period-2 amplitude above this (N) is a limit cycle (measured: a stable held contact shows
#: 2-6 mN, a limit cycle 0.2-4 N).
LIMIT_CYCLE = 0.1


@dataclass(frozen=True)
class LoopSummary:
    """Step responses summarised over the isolated ones (:attr:`LoopComparison.isolated`):
    their count, the median and quartiles of the τ ratio (fit over model), the median model
    RMS (N) per delay and the delay that fits better."""

    isolated: int
    ratio: float
    ratio_low: float
    ratio_high: float
    model_rms: dict[int, float]
    delay: int


def summarise_loops(loops: Sequence[LoopComparison]) -> LoopSummary:
    """The :class:`LoopSummary` of ``loops`` (NaN figures when none is isolated)."""
    kept = [loop for loop in loops if loop.isolated]
    if not kept:
        nan = float("nan")
        return LoopSummary(0, nan, nan, nan, {0: nan, 1: nan}, 0)
    low, median, high = np.percentile([loop.ratio for loop in kept], [25, 50, 75])
    rms = {d: float(np.median([loop.model_rms[d] for loop in kept])) for d in (0, 1)}
    return LoopSummary(
        len(kept), float(median), float(low), float(high), rms, min(rms, key=rms.get)
    )


@dataclass(frozen=True)
class Period2Cell:
    """The period-2 runs of one servo lead and gain factor: the median amplitude (N) and share
    of ticks without contact, and how many of the ``runs`` were limit cycles."""

    servo_lead: str
    factor: float
    amplitude: float
    lost: float
    cycles: int
    runs: int


def period2_table(runs: Sequence[Period2Run], base_gain: float) -> list[Period2Cell]:
    """A :class:`Period2Cell` per servo lead and gain factor (``gain / base_gain``) of ``runs``
    (those a stop check ended are left out), in the order they appear."""
    cells = []
    keys = dict.fromkeys((r.servo_lead, round(r.gain / base_gain, 9)) for r in runs)
    for lead, factor in keys:
        kept = [
            r
            for r in runs
            if r.servo_lead == lead and np.isclose(r.gain / base_gain, factor) and not r.stopped
        ]
        amplitudes = [r.amplitude for r in kept]
        cells.append(
            Period2Cell(
                lead,
                factor,
                float(np.median(amplitudes)) if kept else float("nan"),
                float(np.median([r.lost for r in kept])) if kept else float("nan"),
                sum(a > LIMIT_CYCLE for a in amplitudes),
                len(kept),
            )
        )
    return cells


@dataclass
class PlantStudy:
    """The figures of experiments/force_loop.py over ``seeds`` (see the module docstring)."""

    seeds: list[int]
    config: TrialConfig
    stiffness: list[ContactStiffness]
    #: The step responses of the proportional loop.
    loops: list[LoopComparison]
    period2: list[Period2Run]
    tipping: list[TippingParts]
    leads: list[tuple[str, float, float]]


def plant_study(
    seeds: Sequence[int],
    gain_factors: Sequence[float] = (1.0, 2.0, 4.0, 8.0),
    servo_leads_tried: Sequence[str] = ("none", "arm", "all"),
    config: TrialConfig | None = None,
) -> PlantStudy:
    """Every measurement of this module on each of ``seeds``: the chain and the isolated step
    response (:func:`measure_stiffness`, :func:`step_response`, :func:`compare_loop`), the
    period-2 runs at each servo lead and ``k_a`` times each of ``gain_factors``
    (:func:`period2_run`), and the free object's tipping moment (:func:`tipping_parts`)."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled")
    dt = 1.0 / config.control_hz
    stiffness, loops, period2, tipping = [], [], [], []
    for seed in seeds:
        chain = measure_stiffness(seed, config=config)
        stiffness.extend(chain)
        loop = loop_comparison(seed, config, chain) if chain else None
        loops.extend([loop] if loop else [])
        for lead in servo_leads_tried:
            for factor in gain_factors:
                run = period2_run(seed, lead, factor * config.admittance_gain, config=config)
                if run is not None:
                    period2.append(run)
        tipping.append(tipping_parts(seed, config=replace(config, hold_object=False)))
    model = scene_for(config.object).model
    return PlantStudy(
        list(seeds),
        config,
        stiffness,
        loops,
        period2,
        tipping,
        lead_groups(model, dt),
    )
