"""Small batched vector helpers (no Python loops over contacts).

All functions accept arrays with arbitrary leading batch dimensions and a trailing
dimension of 3. They are written with ``einsum`` over the Levi-Civita symbol because the
per-call overhead of ``np.cross`` (~20 µs) dominates a law evaluation for k = 2 or 3.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Levi-Civita symbol ε_ijk.
LEVI_CIVITA = np.zeros((3, 3, 3))
LEVI_CIVITA[0, 1, 2] = LEVI_CIVITA[1, 2, 0] = LEVI_CIVITA[2, 0, 1] = 1.0
LEVI_CIVITA[0, 2, 1] = LEVI_CIVITA[2, 1, 0] = LEVI_CIVITA[1, 0, 2] = -1.0


def cross(a: Array, b: Array) -> Array:
    """Cross product a × b over the last axis (same shapes, or broadcastable batch dims)."""
    a, b = np.broadcast_arrays(a, b)
    return np.einsum("ijk,...j,...k->...i", LEVI_CIVITA, a, b)


def cross_sum(a: Array, b: Array) -> Array:
    """Σ_i a_i × b_i over the contact axis (−2): (..., k, 3) × (..., k, 3) -> (..., 3)."""
    return np.einsum("ijk,...aj,...ak->...i", LEVI_CIVITA, a, b)


def cross_rows(m: Array, n: Array) -> Array:
    """m × n_i for one vector m (..., 3) and rows n (..., k, 3) -> (..., k, 3)."""
    return np.einsum("ijk,...j,...ak->...ai", LEVI_CIVITA, m, n)


def rowdot(v: Array, n: Array) -> Array:
    """v_i · n_i over the last axis (drops it)."""
    return np.einsum("...i,...i->...", v, n)


def tangential(v: Array, n: Array) -> Array:
    """Tangential part (I − n nᵀ) v of vectors v at unit normals n, row by row."""
    return v - rowdot(v, n)[..., None] * n


def tangent_projectors(n: Array) -> Array:
    """Projectors P_i = I − n_i n_iᵀ onto the tangent planes, shape (..., 3, 3)."""
    return np.eye(3) - n[..., :, None] * n[..., None, :]
