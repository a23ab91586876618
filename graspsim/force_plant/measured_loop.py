"""The measured loop against its model (graspsim.force_plant): one seed's chain stiffness and
isolated step response compared with the first-order discrete loop, and the comparisons
summarised over seeds."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from graspsim.force_plant.loop_model import (
    StepFit,
    fit_step,
    model_response,
    overshoot,
    time_constant,
)
from graspsim.force_plant.loop_response import StepResponse, step_response
from graspsim.force_plant.stiffness import ContactStiffness, measure_stiffness
from graspsim.trial.config import TrialConfig

#: A step response on which a QP bound or row held on more than this share of the ticks is not
#: the isolated loop (:attr:`LoopComparison.isolated`).
ISOLATED_SHARE = 0.1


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
