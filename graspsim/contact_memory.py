"""What the controller remembers of each fingertip contact between ticks.

The last sensed contact point and normal (so that a contact lost for a few ticks can still be
tracked along its last normal), ticks since each finger last sensed contact, and two estimates
of the object's curvature from the sensed contacts: the normal curvature along the commanded
motion (``curvature_along``, the ``1 + Rκ`` factor of contact tracking), and each contact's full
shape operator (``shape_operators``, :func:`controllers.shape_estimate.fit_shape_operator`
over a window of the last ``SHAPE_WINDOW`` samples: eq. 7's ``K`` from touch).
"""

from __future__ import annotations

import math

import numpy as np

from controllers.shape_estimate import bounded, fit_shape_operator, unit_curvature
from graspsim.compiled import kernel
from graspsim.contact_sensing import SensedContacts

#: Curvature estimate: the motion (m, RMS over the memory) below which a direction counts as
#: unexplored, the largest curvature believed (1/m), and the per-tick forgetting factor.
CURVATURE_MIN_STEP = 3e-4
CURVATURE_MAX = 100.0
CURVATURE_FORGETTING = 0.95
#: Shape-operator estimate: a contact's window holds its last SHAPE_WINDOW samples, one per
#: SHAPE_SPACING (m) of sensed motion, each the mean of the ticks' readings since the previous
#: one (a contact slides at 0.05-0.5 mm per tick, so a window of ticks would span too little
#: motion for the normals' noise; averaging the readings of a bin lowers that noise).
SHAPE_WINDOW = 12
SHAPE_SPACING = 1e-3


class ContactMemory:
    """Each finger's last sensed contact point and normal, ticks since it was sensed, and
    estimates of the object's curvature there from successive sensed contacts (Δn ≈ S Δr,
    docs/design.md's dn = S dr; the paper's "sensing multiple contact normals"): the
    exponentially weighted normal curvature along a direction (``curvature_along``) and, with
    ``shapes``, the windowed shape operators (``shape_operators``; the windows cost a little
    per tick, so only a trial that estimates curvature keeps them)."""

    def __init__(self, fingers: int, lost_ticks: int, shapes: bool = False) -> None:
        self.positions = np.zeros((fingers, 3))
        self.normals = np.zeros((fingers, 3))
        self.age = np.full(fingers, lost_ticks + 1)
        self._step_moments = np.zeros((fingers, 3, 3))  # Σ w Δr Δrᵀ
        self._turn_moments = np.zeros((fingers, 3, 3))  # Σ w Δn Δrᵀ
        self._lost_ticks = lost_ticks
        self._keeps_shapes = shapes
        # The shape estimate's windows (a ring per finger, ``_filled`` samples, newest at
        # ``_head - 1``) and each finger's last estimate (None before the first).
        self._window_positions = np.zeros((fingers, SHAPE_WINDOW, 3))
        self._window_normals = np.zeros((fingers, SHAPE_WINDOW, 3))
        self._filled = np.zeros(fingers, dtype=int)
        self._head = np.zeros(fingers, dtype=int)
        self._shapes: list[np.ndarray | None] = [None] * fingers
        self._bin_sums = np.zeros((fingers, 2, 3))  # Σ r, Σ n of the readings since the last
        self._bin_counts = np.zeros(fingers, dtype=int)

    def update(self, sensed: SensedContacts) -> None:
        active = sensed.active
        self.age = _remember(
            self.positions,
            self.normals,
            self.age,
            self._step_moments,
            self._turn_moments,
            sensed.positions,
            sensed.normals,
            active,
        )
        if not self._keeps_shapes:
            return
        # The windows: a finger no longer tracked starts a new one when it touches again.
        lost = self.age > self._lost_ticks
        self._filled[lost] = 0
        self._bin_counts[lost] = 0
        for i in np.flatnonzero(active):
            self._bin(i, sensed.positions[i], sensed.normals[i])

    def _bin(self, i: int, position: np.ndarray, normal: np.ndarray) -> None:
        """Add a reading of finger ``i`` to its current bin; close the bin into the window (its
        mean point and normal) once the finger has moved SHAPE_SPACING from the last sample."""
        sums = self._bin_sums[i]
        if self._bin_counts[i] == 0:
            sums[:] = 0.0
        sums[0] += position
        sums[1] += normal
        self._bin_counts[i] += 1
        last = (self._head[i] - 1) % SHAPE_WINDOW
        if self._filled[i] and (
            np.linalg.norm(position - self._window_positions[i, last]) < SHAPE_SPACING
        ):
            return
        head = self._head[i]
        self._window_positions[i, head] = sums[0] / self._bin_counts[i]
        mean_normal = sums[1] / self._bin_counts[i]
        self._window_normals[i, head] = mean_normal / np.linalg.norm(mean_normal)
        self._head[i] = (head + 1) % SHAPE_WINDOW
        self._filled[i] = min(self._filled[i] + 1, SHAPE_WINDOW)
        self._bin_counts[i] = 0

    def curvature_along(self, fingers: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Normal curvature κ = d̂ᵀ S d̂ ≥ 0 of the object along each direction (1/m); 0 where
        the recent steps do not span that direction."""
        return _curvature_along(
            self._step_moments,
            self._turn_moments,
            np.asarray(fingers, dtype=np.int64),
            np.ascontiguousarray(directions, dtype=float),
        )

    def shape_operators(self, unit: float) -> np.ndarray:
        """``(fingers, 3, 3)`` estimated world shape operators (dn = S dr) at the remembered
        contacts (a memory built with ``shapes``): each finger's window of sensed samples
        fitted towards its previous fit (:func:`controllers.shape_estimate.fit_shape_operator`,
        eigenvalues then clipped to [0, CURVATURE_MAX]), or towards the unit curvature ``unit``
        (1/m; the trial passes 1/L, eq. 3's unit curvature in units of the grasp size) before
        the first fit; that prior is also the fallback of a window that is too short or spans
        too little motion. Call once per tick: each call carries the fits forward."""
        if not self._keeps_shapes:
            raise ValueError("this ContactMemory keeps no shape windows (shapes=False)")
        operators = np.zeros((len(self.age), 3, 3))
        for i, filled in enumerate(self._filled):
            normal = self.normals[i]
            if not filled:
                operators[i] = unit_curvature(normal, unit) if np.any(normal) else 0.0
                continue
            order = (self._head[i] - filled + np.arange(filled)) % SHAPE_WINDOW
            prior = self._shapes[i]
            if prior is None:
                prior = unit_curvature(normal, unit)
            fit = fit_shape_operator(
                self._window_positions[i, order], self._window_normals[i, order], prior
            )
            self._shapes[i] = fit
            operators[i] = bounded(fit, CURVATURE_MAX)
        return operators


@kernel
def _remember(
    positions: np.ndarray,
    normals: np.ndarray,
    age: np.ndarray,
    step_moments: np.ndarray,
    turn_moments: np.ndarray,
    sensed_positions: np.ndarray,
    sensed_normals: np.ndarray,
    active: np.ndarray,
) -> np.ndarray:
    """:meth:`ContactMemory.update` without the shape windows, in place: a finger sensed now
    and on the previous tick adds its step ``Δr`` and turn ``Δn`` to the forgetting moments
    (``M ← λ M + Δr Δrᵀ``, ``T ← λ T + Δn Δrᵀ``); every sensed finger's point and normal are
    remembered; returns the new ages (0 where sensed, one more elsewhere)."""
    new_age = np.empty_like(age)
    for i in range(len(age)):
        if not active[i]:
            new_age[i] = age[i] + 1
            continue
        if age[i] == 0:
            for a in range(3):
                step_a = sensed_positions[i, a] - positions[i, a]
                turn_a = sensed_normals[i, a] - normals[i, a]
                for b in range(3):
                    step_b = sensed_positions[i, b] - positions[i, b]
                    step_moments[i, a, b] = CURVATURE_FORGETTING * step_moments[i, a, b] + (
                        step_a * step_b
                    )
                    turn_moments[i, a, b] = CURVATURE_FORGETTING * turn_moments[i, a, b] + (
                        turn_a * step_b
                    )
        for a in range(3):
            positions[i, a] = sensed_positions[i, a]
            normals[i, a] = sensed_normals[i, a]
        new_age[i] = 0
    return new_age


@kernel
def _curvature_along(
    step_moments: np.ndarray,
    turn_moments: np.ndarray,
    fingers: np.ndarray,
    directions: np.ndarray,
) -> np.ndarray:
    """:meth:`ContactMemory.curvature_along`: for a step along ``d̂``, ``Δn·d̂ = κ |Δr|``, so
    ``κ = d̂ᵀ T d̂ / d̂ᵀ M d̂`` where ``d̂ᵀ M d̂`` exceeds ``CURVATURE_MIN_STEP²``, else 0;
    clipped to ``[0, CURVATURE_MAX]``."""
    kappa = np.empty(len(fingers))
    for k in range(len(fingers)):
        i = fingers[k]
        x, y, z = directions[k, 0], directions[k, 1], directions[k, 2]
        length = max(math.sqrt(x * x + y * y + z * z), 1e-12)
        d = (x / length, y / length, z / length)
        spanned = 0.0
        turned = 0.0
        for a in range(3):  # in numpy's einsum order: Σ_ab (d_a M_ab) d_b, row by row
            for b in range(3):
                spanned += d[a] * step_moments[i, a, b] * d[b]
                turned += d[a] * turn_moments[i, a, b] * d[b]
        value = turned / max(spanned, 1e-18) if spanned > CURVATURE_MIN_STEP**2 else 0.0
        kappa[k] = min(max(value, 0.0), CURVATURE_MAX)
    return kappa
