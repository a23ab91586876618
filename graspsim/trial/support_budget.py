"""The grip's budget: press only as hard as the object's support can take while the grasp is out
of equilibrium, from sensing alone.

An object standing free on a table resists the hand's net horizontal force by friction on its
base and the hand's tipping moment by its weight over its footprint (a towel roll of 0.2 kg and
5 cm radius tips at ``m g R ≈ 0.1 N·m``: about 0.5 N pushing sideways 0.2 m above the table).
The law's contacts start out of equilibrium (a pad on the top face, the other on the side), so
every contact pressing at the paper's setpoint ``N*`` (and dragging ``μ N`` of friction as it
slides) pushes the object with a net force of the order of ``N* |f|`` (eq. 1's force residual
``f = Σ n_i`` scaled by the force), enough to tip it. At a converged grasp ``f ≈ 0`` and the
same setpoint only squeezes.

The budget measures what the hand does to the object from the fingertip load cells: the sensed
contact forces ``F_i`` (the object's force on each tip, minus the hand's on the object) at the
sensed contact points ``r_i``, and their tipping moment about the base centre ``b`` of the object
as placed (known from vision, as the placement knows it)::

    M = | Σ_i (r_i − b) × F_i,h |      (F_i,h: the horizontal part of F_i)

It then scales the common normal-force setpoint so that this moment stays within
``moment_budget`` (N·m), never below ``min_setpoint`` (the contact must stay sensed) nor above
``N*``: each tick the effective setpoint is multiplied by ``budget / M`` when over (at most a
halving a tick) and grows back by at most ``RISE`` a tick when under. Sliding contacts thus press
lightly and drag lightly (friction is bounded by the same force), and the grip rises to ``N*`` as
the grasp nears equilibrium, where the net force vanishes. The object's mass and friction are
not used: ``moment_budget`` is a property of the controller, set below the lightest object's
capacity.
"""

from __future__ import annotations

import numpy as np

from graspsim.contact_sensing import SensedContacts

#: Largest growth of the effective setpoint per control tick (a factor): from 0.25 N to 1 N in
#: about 30 ticks (0.6 s at 50 Hz).
RISE = 1.05
#: Largest fall per control tick (a factor).
FALL = 0.5


def tipping_moment(sensed: SensedContacts, base: np.ndarray) -> float:
    """``|Σ_i (r_i − b) × F_i,h|`` over the active contacts: the horizontal moment about the
    base centre ``b`` of the horizontal sensed contact forces (N·m)."""
    active = sensed.active
    if not active.any():
        return 0.0
    arms = sensed.positions[active] - base
    forces = sensed.force_world[active].copy()
    forces[:, 2] = 0.0
    moment = np.cross(arms, forces).sum(axis=0)
    return float(np.hypot(moment[0], moment[1]))


class SupportBudget:
    """The effective normal-force setpoint of one trial's synthesis (see the module docstring).

    ``budget`` <= 0 switches it off (the setpoint is ``setpoint`` throughout)."""

    def __init__(
        self, setpoint: float, min_setpoint: float, budget: float, base: np.ndarray
    ) -> None:
        self.setpoint = float(setpoint)
        self.min_setpoint = min(float(min_setpoint), self.setpoint)
        self.budget = float(budget)
        self.base = np.asarray(base, dtype=float)
        self.effective = self.min_setpoint if self.budget > 0 else self.setpoint
        self.moment = 0.0

    def update(self, sensed: SensedContacts) -> float:
        """This tick's effective setpoint, from the tipping moment the cells sense now."""
        if self.budget <= 0:
            return self.setpoint
        self.moment = tipping_moment(sensed, self.base)
        ratio = self.budget / self.moment if self.moment > 0 else np.inf
        factor = float(np.clip(ratio, FALL, RISE))
        self.effective = float(np.clip(self.effective * factor, self.min_setpoint, self.setpoint))
        return self.effective
