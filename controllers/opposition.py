"""Parallel opposition (Definition 2) and its escape law, eq. (5).

Definition 2: contacts are in *parallel opposition* when all normals are parallel (here: up to
sign, n_i = ±n_1) but f = Σ n_i ≠ 0. There the force law's gradient −Ĵ_fᵀ f vanishes although
ε_f > 0. Eq. (5) moves every contact of a same-face set S away from the set's centroid:
u̇_i = (∇u r_i, ∇v r_i)ᵀ (r_i − Σ_{j∈S} r_j / |S|), i.e. in Cartesian form
v_i = (I − n_i n_iᵀ)(r_i − c_S). Same-face sets are the contacts sharing a normal
(n_i · n_1 > 0 and n_i · n_1 < 0).

Note: on a strictly convex surface two contacts with equal normals coincide, so r_i − c_S = 0
and eq. (5) gives zero velocity; eq. (5) only acts where distinct contacts share a normal
(flat faces, the straight lines of a capsule's cylinder).
"""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array, rowdot, tangential
from controllers.contacts import Contacts

#: Normals count as parallel when |n_i × n_1| <= PARALLEL_TOL (sine of the angle).
PARALLEL_TOL = 1e-2
#: ... and the configuration is parallel opposition only if |f| > FORCE_TOL. With all normals
#: parallel up to sign, f = (k₊ − k₋) n is 0 or has length >= 1, so any threshold in (0, 1)
#: separates the two; 0.5 keeps nearly antipodal pairs (|f| ≈ sine of the misalignment) out.
FORCE_TOL = 0.5


def is_parallel_opposition(
    contacts: Contacts, parallel_tol: float = PARALLEL_TOL, force_tol: float = FORCE_TOL
) -> Array:
    """Definition 2: all normals parallel (up to sign) and f ≠ 0. Boolean of batch shape.

    Parallel means |n_i × n_1| <= ``parallel_tol`` for all i (tested as 1 − (n_i·n_1)² <=
    tol²). The default 1e-2 also catches the near-parallel opposition of nearly flat faces,
    where the force-law gradient |(I − n nᵀ) f| is below 1 % of |f| and eq. (3) crawls.
    """
    n = contacts.normals
    tol2 = parallel_tol * parallel_tol
    if n.ndim == 2:  # fast path for a single contact set (the control tick)
        c = n @ n[0]
        if (1.0 - c * c).max() > tol2:
            return np.False_
        f = n.sum(axis=0)
        return np.bool_(f @ f > force_tol * force_tol)
    c = rowdot(n, n[..., :1, :])
    parallel = np.all(1.0 - c * c <= tol2, axis=-1)
    if not np.any(parallel):
        return parallel
    f = n.sum(axis=-2)
    return parallel & (rowdot(f, f) > force_tol * force_tol)


def escape_velocities(contacts: Contacts) -> Array:
    """Eq. (5): v_i = (I − n_i n_iᵀ)(r_i − c_S), S the same-face set of contact i. (..., k, 3)."""
    r, n = contacts.positions, contacts.normals
    same = (rowdot(n, n[..., :1, :]) > 0.0)[..., None]  # (..., k, 1)
    w_pos = same.astype(np.float64)
    w_neg = 1.0 - w_pos
    c_pos = (w_pos * r).sum(axis=-2, keepdims=True) / np.maximum(
        w_pos.sum(axis=-2, keepdims=True), 1
    )
    c_neg = (w_neg * r).sum(axis=-2, keepdims=True) / np.maximum(
        w_neg.sum(axis=-2, keepdims=True), 1
    )
    c_s = np.where(same, c_pos, c_neg)
    return tangential(r - c_s, n)


def with_escape(contacts: Contacts, velocities: Array, escape: bool = True, **tols: float) -> Array:
    """The pre-processing step of Sections V-A and VI-C: eq. (5) replaces the law's output
    wherever the contacts are in parallel opposition (Definition 2)."""
    if not escape:
        return velocities
    po = is_parallel_opposition(contacts, **tols)
    if not np.any(po):
        return velocities
    return np.where(po[..., None, None], escape_velocities(contacts), velocities)
