"""The grasp force scheduled on the grasp's balance: press lightly until the contacts balance.

An object standing free on a table resists the hand's net horizontal force by friction on its
base and the hand's tipping moment by its weight over its footprint (a towel roll of 0.2 kg and
5 cm radius tips at ``m g R ≈ 0.1 N·m``: 0.5 N pushing sideways 0.2 m above the table). The
law's starts are out of equilibrium, so contacts each pressing at the paper's ``N*`` push the
object with about ``N* |f|`` (eq. 1's force residual ``f = Σ n_i``, scaled by the force) plus
the sliding pads' friction (``μ N`` each), and the moment residual (eq. 2) levers it. At a
balanced grasp (``f ≈ 0``, ``m ≈ 0``) the same force only squeezes.

So the setpoint follows the SENSED residuals (eqs. 1-2, positions in units of the grasp size
``L``) through the balance ``b = max(|f|, |m|)``::

    N*_target(b) = N_lo                                    b >= b_hi
                 = N_lo + (N* − N_lo) (b_hi − b) / (b_hi − b_lo)   b_lo < b < b_hi
                 = N*                                      b <= b_lo

and the effective setpoint moves towards the target at once when it falls and by at most a
factor ``RISE`` a tick when it rises (a balanced grasp that comes apart unloads at once; the grip
builds up over about 30 ticks). ``|m|`` belongs in ``b``: with ``|f|`` alone the roll is levered
over once the top pad crosses the rim (the study of issue 28). Nothing here knows the object's
mass or friction: ``N_lo`` and the band are properties of the controller, chosen so that the
lightest object's support holds (docs/design.md, "The force loop").
"""

from __future__ import annotations

import math

import numpy as np

from graspsim.contact_sensing import SensedContacts

#: Largest growth of the effective setpoint per control tick (a factor): from 0.15 N to 1 N in
#: 39 ticks (0.8 s at 50 Hz).
RISE = 1.05


class ForceSchedule:
    """The effective normal-force setpoint of one attempt's synthesis (module docstring).

    ``low >= setpoint`` switches the schedule off: the setpoint is ``setpoint`` throughout."""

    def __init__(
        self, setpoint: float, low: float, balance_high: float, balance_low: float
    ) -> None:
        self.setpoint = float(setpoint)
        self.low = min(float(low), self.setpoint)
        self.balance_high = float(balance_high)
        self.balance_low = float(balance_low)
        self.effective = self.low
        #: The last balance ``max(|f|, |m|)`` (inf before the first grasp).
        self.balance = math.inf

    @property
    def enabled(self) -> bool:
        return self.low < self.setpoint

    def target(self, balance: float) -> float:
        """``N*_target(b)`` (module docstring); a tick without a grasp (NaN) counts as
        unbalanced."""
        if not balance <= self.balance_high:  # NaN too
            return self.low
        if balance <= self.balance_low:
            return self.setpoint
        share = (self.balance_high - balance) / (self.balance_high - self.balance_low)
        return self.low + (self.setpoint - self.low) * share

    def update(self, eps_f: float, eps_m: float) -> float:
        """This tick's effective setpoint from the sensed residuals ``ε_f = ½|f|²``,
        ``ε_m = ½|m|²`` (eqs. 1-2; NaN without a grasp)."""
        if not self.enabled:
            self.effective = self.setpoint
            return self.effective
        balance = max(math.sqrt(2.0 * eps_f), math.sqrt(2.0 * eps_m))
        self.balance = balance if math.isfinite(balance) else math.inf
        target = self.target(self.balance)
        self.effective = min(target, self.effective * RISE)
        return self.effective


def tipping_moment(sensed: SensedContacts, base: np.ndarray) -> float:
    """``|Σ_i (r_i − b) × F_i,h|`` over the active contacts: the horizontal moment about the
    base centre ``b`` of the horizontal sensed contact forces (N·m). A figure for the record and
    the plant study (experiments/force_loop.py); no controller reads it."""
    active = sensed.active
    if not active.any():
        return 0.0
    arms = sensed.positions[active] - base
    forces = sensed.force_world[active].copy()
    forces[:, 2] = 0.0
    moment = np.cross(arms, forces).sum(axis=0)
    return float(np.hypot(moment[0], moment[1]))
