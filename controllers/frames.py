"""Per-contact right-handed tangent frames (∇u r, ∇v r, n) (Section IV-A, Section V-B).

The laws themselves are written in Cartesian form and need no frame; frames are used by the
paper-form reference implementation (:mod:`controllers.paper_form`), the tests and the
Appendix lemmas.
"""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array, cross


def tangent_basis(normals: Array) -> Array:
    """A right-handed orthonormal tangent basis per normal, shape (..., 2, 3).

    Returns ``(t_u, t_v)`` with ``t_u × t_v = n`` (so (∇u r, ∇v r, n) is right-handed as the
    paper requires in Section IV-A). The helper axis is the coordinate axis least aligned
    with n, so the basis is well defined for every unit n.
    """
    n = np.asarray(normals, dtype=np.float64)
    helper = np.zeros_like(n)
    idx = np.argmin(np.abs(n), axis=-1)
    np.put_along_axis(helper, idx[..., None], 1.0, axis=-1)
    tu = cross(helper, n)
    tu /= np.linalg.norm(tu, axis=-1, keepdims=True)
    tv = cross(n, tu)
    return np.stack((tu, tv), axis=-2)


def rotate_basis(basis: Array, angles: Array) -> Array:
    """Rotate each tangent basis (..., 2, 3) about its normal by ``angles`` (...,) radians."""
    c = np.cos(angles)[..., None]
    s = np.sin(angles)[..., None]
    tu, tv = basis[..., 0, :], basis[..., 1, :]
    return np.stack((c * tu + s * tv, -s * tu + c * tv), axis=-2)


def common_tangent_frames(n1: Array, n2: Array) -> tuple[Array, Array, Array]:
    """The Section V-B parameterisation for two contacts: a common tangent v.

    ``v`` is orthogonal to the plane P containing n1 and n2 (``v ∥ n1 × n2``; any unit vector
    orthogonal to n1 when the normals are parallel) and ``u_i = v × n_i``, so that
    (u_i, v, n_i) is right-handed at both contacts. Returns ``(u1, u2, v)``.
    """
    n1 = np.asarray(n1, dtype=np.float64)
    n2 = np.asarray(n2, dtype=np.float64)
    v = cross(n1, n2)
    nv = np.linalg.norm(v, axis=-1, keepdims=True)
    fallback = tangent_basis(n1)[..., 0, :]
    v = np.where(nv > 1e-12, v / np.where(nv > 1e-12, nv, 1.0), fallback)
    return cross(v, n1), cross(v, n2), v
