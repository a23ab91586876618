"""Exact null-space composition, eq. (7), using the true surface curvature (K)."""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array, tangential
from controllers._terms import force_term, moment_term
from controllers.contacts import Contacts
from controllers.law_spec import LawSpec
from controllers.opposition import PARALLEL_TOL, with_escape

#: Below this |fᵀĴ_f K| the projector is the identity, as N(0) = I in the paper.
GRAD_TOL = 1e-12


def null_space_law(
    contacts: Contacts,
    *,
    escape: bool = True,
    parallel_tol: float = PARALLEL_TOL,
    grad_tol: float = GRAD_TOL,
) -> Array:
    """Eq. (7): u̇* = −Ĵ_fᵀ f − N(fᵀĴ_f K) Ĵ_mᵀ m.

    fᵀĴ_f K is the exact gradient of ε_f in surface coordinates; in Cartesian form its block
    for contact i is g_i = P_i S_i P_i f (P_i = I − n_i n_iᵀ, S_i the shape operator, dn = S dr).
    N(g) = I − g gᵀ/|g|² removes from the moment velocities (m × n_i) the one stacked direction
    that changes ε_f to first order, so ε_f still never increases (Section V-A); N(0) = I
    (taken when |g| <= ``grad_tol``). Needs ``contacts.shape_operators`` (oracle curvature);
    raises ``ValueError`` without them. ``escape`` applies eq. (5). Returns (..., k, 3).
    ``parallel_tol``: the sine below which normals count as parallel (Definition 2).
    """
    s = contacts.shape_operators
    if s is None:
        raise ValueError(
            "the null_space law (eq. 7) needs surface curvature: pass shape_operators (k, 3, 3) "
            "to Contacts (world frame, dn = S dr), e.g. from an analytic surface (oracle "
            "curvature), or use 'approx_null_space' (eq. 25) which needs none"
        )
    n = contacts.normals
    _, v_f = force_term(contacts)
    _, y = moment_term(contacts)
    g = tangential(np.einsum("...ij,...j->...i", s, v_f), n)  # −P_i S_i P_i f (sign is moot)
    gg = np.einsum("...ki,...ki->...", g, g)[..., None, None]
    gy = np.einsum("...ki,...ki->...", g, y)[..., None, None]
    active = gg > grad_tol * grad_tol
    coef = np.where(active, gy / np.where(active, gg, 1.0), 0.0)
    v = v_f + (y - coef * g)
    return with_escape(contacts, v, escape, parallel_tol=parallel_tol)


SPEC = LawSpec("null_space", "eq. 7", null_space_law, needs_curvature=True)
