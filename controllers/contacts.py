"""The contact set a grasp control law acts on (docs/design.md, conventions).

A :class:`Contacts` holds k >= 2 contact points ``r_i`` (world frame, metres), the unit
OUTWARD object normals ``n_i`` and, optionally, world-frame shape operators ``S_i`` with
``dn = S dr`` (the paper's K, eq. 7). Leading batch dimensions are allowed, e.g.
positions of shape ``(B, k, 3)`` describe B independent contact sets; the laws then return
``(B, k, 3)``. The MuJoCo side uses the plain ``(k, 3)`` form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers._linalg import Array

#: Normals whose length differs from 1 by more than this are rejected.
UNIT_TOL = 1e-6
#: Relative asymmetry tolerated in a shape operator, |S − Sᵀ| <= SYM_TOL·(1 + |S|).
SYM_TOL = 1e-8


def _as_float_array(name: str, value: object) -> Array:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array: {exc}") from None
    return arr


@dataclass(frozen=True, eq=False)
class Contacts:
    """Contact positions (..., k, 3), unit outward normals (..., k, 3), optional (..., k, 3, 3).

    Validation (``ValueError`` with the reason): shapes, k >= 2, finite values (no NaN/inf),
    normals of unit length within ``UNIT_TOL`` (accepted normals are renormalised exactly so
    that the laws can return ``v_i · n_i = 0`` to 1e-12), symmetric shape operators.
    """

    positions: Array
    normals: Array
    shape_operators: Array | None = None

    def __init__(
        self,
        positions: object,
        normals: object,
        shape_operators: object | None = None,
    ) -> None:
        r = _as_float_array("positions", positions)
        n = _as_float_array("normals", normals)
        if r.ndim < 2 or r.shape[-1] != 3:
            raise ValueError(f"positions must have shape (k, 3) (or (..., k, 3)); got {r.shape}")
        if n.shape != r.shape:
            raise ValueError(
                f"normals must have the same shape as positions {r.shape}; got {n.shape}"
            )
        if r.shape[-2] < 2:
            raise ValueError(f"at least 2 contacts are required; got k = {r.shape[-2]}")
        if not np.isfinite(r).all():
            raise ValueError("positions contain NaN or inf")
        if not np.isfinite(n).all():
            raise ValueError("normals contain NaN or inf")
        norms = np.sqrt(np.sum(n * n, axis=-1))
        bad = np.abs(norms - 1.0) > UNIT_TOL
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(
                f"normals must be unit vectors (tolerance {UNIT_TOL:g}); normal {idx} has "
                f"length {norms[idx]:.9g}"
            )
        n = n / norms[..., None]
        s = None
        if shape_operators is not None:
            s = _as_float_array("shape_operators", shape_operators)
            if s.shape != (*r.shape, 3):
                raise ValueError(
                    f"shape_operators must have shape {(*r.shape, 3)} (k, 3, 3); got {s.shape}"
                )
            if not np.isfinite(s).all():
                raise ValueError("shape_operators contain NaN or inf")
            asym = np.abs(s - np.swapaxes(s, -1, -2)).max()
            if asym > SYM_TOL * (1.0 + np.abs(s).max()):
                raise ValueError(
                    f"shape_operators must be symmetric (dn = S dr); max |S - S^T| = {asym:.3g}"
                )
        object.__setattr__(self, "positions", r)
        object.__setattr__(self, "normals", n)
        object.__setattr__(self, "shape_operators", s)

    @property
    def k(self) -> int:
        """Number of contacts."""
        return self.positions.shape[-2]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading batch dimensions (empty for a single contact set)."""
        return self.positions.shape[:-2]

    def centroid(self) -> Array:
        """Contact centroid c = (1/k) Σ r_i, shape (..., 3)."""
        return self.positions.mean(axis=-2)

    def with_shape_operators(self, shape_operators: object) -> Contacts:
        """A copy carrying the given shape operators."""
        return Contacts(self.positions, self.normals, shape_operators)

    @classmethod
    def _trusted(cls, r: Array, n: Array, s: Array | None = None) -> Contacts:
        """Build without validation (internal: inputs already satisfy the invariants)."""
        obj = object.__new__(cls)
        object.__setattr__(obj, "positions", r)
        object.__setattr__(obj, "normals", n)
        object.__setattr__(obj, "shape_operators", s)
        return obj
