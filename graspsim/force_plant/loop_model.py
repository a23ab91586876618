"""The pure functions of the force loop's model (graspsim.force_plant): the first-order discrete
loop's time constant and response, the exponential fit of a measured step, the period-2
amplitude, the servo lead's factor on the loop gain and the tipping moment's parts."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.optimize import minimize_scalar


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
