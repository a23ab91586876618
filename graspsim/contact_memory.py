"""What the controller remembers of each fingertip contact between ticks.

The last sensed contact point and normal (so that a contact lost for a few ticks can still be
tracked along its last normal), ticks since each finger last sensed contact, and an estimate of
the object's curvature from successive sensed contacts.
"""

from __future__ import annotations

import numpy as np

from graspsim.contact_sensing import SensedContacts

#: Curvature estimate: the motion (m, RMS over the memory) below which a direction counts as
#: unexplored, the largest curvature believed (1/m), and the per-tick forgetting factor.
CURVATURE_MIN_STEP = 3e-4
CURVATURE_MAX = 100.0
CURVATURE_FORGETTING = 0.95


class ContactMemory:
    """Each finger's last sensed contact point and normal, ticks since it was sensed, and an
    estimate of the object's shape operator there from successive sensed contacts: the
    exponentially weighted least-squares S with Δn ≈ S Δr (docs/design.md's dn = S dr; the paper's
    "sensing multiple contact normals")."""

    def __init__(self, fingers: int, lost_ticks: int) -> None:
        self.positions = np.zeros((fingers, 3))
        self.normals = np.zeros((fingers, 3))
        self.age = np.full(fingers, lost_ticks + 1)
        self._step_moments = np.zeros((fingers, 3, 3))  # Σ w Δr Δrᵀ
        self._turn_moments = np.zeros((fingers, 3, 3))  # Σ w Δn Δrᵀ

    def update(self, sensed: SensedContacts) -> None:
        active = sensed.active
        moved = active & (self.age == 0)
        if moved.any():
            step = (sensed.positions - self.positions)[moved]
            turn = (sensed.normals - self.normals)[moved]
            self._step_moments[moved] = CURVATURE_FORGETTING * self._step_moments[moved] + (
                step[:, :, None] * step[:, None, :]
            )
            self._turn_moments[moved] = CURVATURE_FORGETTING * self._turn_moments[moved] + (
                turn[:, :, None] * step[:, None, :]
            )
        self.positions[active] = sensed.positions[active]
        self.normals[active] = sensed.normals[active]
        self.age = np.where(active, 0, self.age + 1)

    def curvature_along(self, fingers: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Normal curvature κ = d̂ᵀ S d̂ ≥ 0 of the object along each direction (1/m); 0 where
        the recent steps do not span that direction."""
        d = directions / np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-12)
        spanned = np.einsum("ki,kij,kj->k", d, self._step_moments[fingers], d)
        turned = np.einsum("ki,kij,kj->k", d, self._turn_moments[fingers], d)
        # For a step along d, Δn·d = κ |Δr|: the ratio of the two moments along d.
        kappa = np.where(spanned > CURVATURE_MIN_STEP**2, turned / np.maximum(spanned, 1e-18), 0)
        return np.clip(kappa, 0.0, CURVATURE_MAX)
