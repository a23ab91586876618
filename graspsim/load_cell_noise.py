"""Noise and bias of a six-axis fingertip load cell (ATI Nano17 class).

The Nano17's resolution is about 3 mN in force and 0.015 N·mm (1.5e-5 N·m) in torque (ATI
Industrial Automation, Nano17 F/T sensor data sheet; the figures the paper's Dexter load cells
had, docs/design.md). A real cell also carries a zero offset of a few tens of mN that drifts with
temperature and mounting preload: constant over a trial, removed by the tare. :class:`LoadCellNoise`
models both:

    raw_corrupted = raw + bias + noise,   noise ~ N(0, diag(σ_f² I₃, σ_τ² I₃)) per tick,

with the bias drawn once per trial. It acts on the RAW readings
(:func:`graspsim.load_cells.raw_readings`), before the tare and the tip-weight compensation of
:class:`graspsim.load_cells.FingertipLoadCells`, so the tare sees (and removes) the bias exactly as
it would on the robot. Every draw comes from the ``numpy.random.Generator`` handed in: the same
seed gives the same bias and the same noise sequence.

:class:`PerturbedLoadCellNoise` (the robustness sweep, ``TrialConfig`` ``noise_scale``,
``bias_drift``, ``dropout``) wraps a trial's :class:`LoadCellNoise` and keeps its bias draw and its
noise stream, so a perturbed trial sees the same random numbers as the unperturbed one:

- noise scale ``k``: ``raw + k·bias + k·noise`` (the same draws; ``k = 0`` is an ideal cell);
- bias drift ``ḃ`` (N/s): the offset moves linearly with the simulation clock ``t`` (the scene's
  ``data.time``, reset with each placement, so the tare 0.2 s later removes what has accrued by
  then): ``bias + ḃ·t·d``, with a unit force direction ``d_f`` and a unit torque direction
  ``d_τ`` times 0.01 m per cell, drawn once per trial (the torque drift is to the force drift as
  the Nano17's offset σ are, 3e-4 N·m to 3e-2 N);
- dropout ``p``: on each read, each cell independently loses its reading with probability ``p``
  and reports its last delivered reading again (a stale sample, as a controller that holds the
  last packet of a sensor bus); its first reading is always delivered.

Drift directions and dropouts come from a generator of their own (spawned from the noise
stream), so they do not shift the noise draws.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: Force noise σ per axis (N): the Nano17's force resolution.
NANO17_FORCE_SIGMA = 3e-3
#: Torque noise σ per axis (N·m): the Nano17's torque resolution, 0.015 N·mm.
NANO17_TORQUE_SIGMA = 1.5e-5
#: Per-trial zero-offset σ per axis, force (N) and torque (N·m).
NANO17_FORCE_BIAS_SIGMA = 3e-2
NANO17_TORQUE_BIAS_SIGMA = 3e-4
#: Torque drift per unit force drift (m): the ratio of the offset σ.
DRIFT_TORQUE_ARM = NANO17_TORQUE_BIAS_SIGMA / NANO17_FORCE_BIAS_SIGMA


class LoadCellNoise:
    """Gaussian per-tick noise plus a constant per-trial bias on the three fingertip cells.

    Args:
        rng: source of every draw (bias at construction and :meth:`redraw_bias`, noise per
            :meth:`corrupt`).
        force_sigma, torque_sigma: per-axis σ of the per-tick noise (N, N·m).
        bias_sigma, bias_torque_sigma: per-axis σ of the constant bias (N, N·m).
        enabled: when False, :meth:`corrupt` returns its input unchanged and draws nothing.
        n_cells: number of cells (rows of a reading).
    """

    def __init__(
        self,
        rng: np.random.Generator,
        force_sigma: float = NANO17_FORCE_SIGMA,
        torque_sigma: float = NANO17_TORQUE_SIGMA,
        bias_sigma: float = NANO17_FORCE_BIAS_SIGMA,
        bias_torque_sigma: float = NANO17_TORQUE_BIAS_SIGMA,
        enabled: bool = True,
        n_cells: int = 3,
    ) -> None:
        self.rng = rng
        self.enabled = enabled
        self.n_cells = n_cells
        self.sigma = np.array([force_sigma] * 3 + [torque_sigma] * 3)
        self.bias_sigma = np.array([bias_sigma] * 3 + [bias_torque_sigma] * 3)
        self.bias = np.zeros((n_cells, 6))
        self.redraw_bias()

    def redraw_bias(self) -> None:
        """Draw a new constant offset (a new trial); nothing is drawn when disabled."""
        if self.enabled:
            self.bias = self.rng.standard_normal((self.n_cells, 6)) * self.bias_sigma
        else:
            self.bias = np.zeros((self.n_cells, 6))

    def corrupt(self, raw: np.ndarray) -> np.ndarray:
        """``(n_cells, 6)`` raw [force, torque] readings as the cells would report them."""
        if not self.enabled:
            return raw
        return raw + self.bias + self.rng.standard_normal((self.n_cells, 6)) * self.sigma


class PerturbedLoadCellNoise(LoadCellNoise):
    """A trial's :class:`LoadCellNoise` with its noise scaled, a drifting offset and dropped
    readings (module docstring).

    Args:
        base: the trial's cells (their generator, σ, enabled flag and the bias already drawn).
        noise_scale: factor on the per-tick σ and on the bias (>= 0).
        bias_drift: drift rate of each cell's force offset (N/s, >= 0).
        dropout: probability that a cell loses a reading, in [0, 1).
        clock: the simulation time (s), read on each :meth:`corrupt` when ``bias_drift > 0``.
        fault_rng: the generator of the drift directions and the dropouts.
    """

    def __init__(
        self,
        base: LoadCellNoise,
        noise_scale: float = 1.0,
        bias_drift: float = 0.0,
        dropout: float = 0.0,
        clock: Callable[[], float] | None = None,
        fault_rng: np.random.Generator | None = None,
    ) -> None:
        if bias_drift > 0 and clock is None:
            raise ValueError("a drifting bias needs a clock")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout!r}")
        self.rng = base.rng
        self.enabled = base.enabled
        self.n_cells = base.n_cells
        self.sigma = base.sigma * noise_scale
        self.bias_sigma = base.bias_sigma * noise_scale
        self.bias = base.bias * noise_scale
        self.bias_drift = float(bias_drift)
        self.dropout = float(dropout)
        self.clock = clock
        self.fault_rng = fault_rng if fault_rng is not None else np.random.default_rng()
        self.drift_direction = np.zeros((self.n_cells, 6))
        if self.bias_drift > 0:
            for part, arm in ((slice(0, 3), 1.0), (slice(3, 6), DRIFT_TORQUE_ARM)):
                direction = self.fault_rng.standard_normal((self.n_cells, 3))
                direction /= np.linalg.norm(direction, axis=1, keepdims=True)
                self.drift_direction[:, part] = arm * direction
        self.last: np.ndarray | None = None
        self.reads = 0
        self.dropped = 0

    def offset(self) -> np.ndarray:
        """``(n_cells, 6)`` the cells' offset now (the bias plus the drift so far)."""
        if self.bias_drift > 0:
            return self.bias + self.bias_drift * float(self.clock()) * self.drift_direction
        return self.bias

    def corrupt(self, raw: np.ndarray) -> np.ndarray:
        """``(n_cells, 6)`` raw readings as the perturbed cells report them."""
        reading = raw
        if self.enabled:
            reading = raw + self.offset() + self.rng.standard_normal((self.n_cells, 6)) * self.sigma
        elif self.bias_drift > 0:
            reading = raw + self.offset()
        if self.dropout > 0:
            self.reads += self.n_cells
            lost = self.fault_rng.random(self.n_cells) < self.dropout
            if self.last is not None and lost.any():
                reading = np.where(lost[:, None], self.last, reading)
                self.dropped += int(lost.sum())
            self.last = reading.copy()
        return reading
