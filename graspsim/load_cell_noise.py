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
"""

from __future__ import annotations

import numpy as np

#: Force noise σ per axis (N): the Nano17's force resolution.
NANO17_FORCE_SIGMA = 3e-3
#: Torque noise σ per axis (N·m): the Nano17's torque resolution, 0.015 N·mm.
NANO17_TORQUE_SIGMA = 1.5e-5
#: Per-trial zero-offset σ per axis, force (N) and torque (N·m).
NANO17_FORCE_BIAS_SIGMA = 3e-2
NANO17_TORQUE_BIAS_SIGMA = 3e-4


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
