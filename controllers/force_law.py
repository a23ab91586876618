"""Force residual law, eq. (3): u̇_f = −Ĵ_fᵀ f (unit-curvature assumption)."""

from __future__ import annotations

from controllers._linalg import Array
from controllers._terms import force_term
from controllers.contacts import Contacts
from controllers.law_spec import LawSpec
from controllers.opposition import PARALLEL_TOL, with_escape


def force_law(
    contacts: Contacts, *, escape: bool = True, parallel_tol: float = PARALLEL_TOL
) -> Array:
    """Eq. (3), u̇_f = −Ĵ_fᵀ f, in Cartesian form v_i = −(I − n_i n_iᵀ) f.

    Ĵ_f = (∇u r_1, ∇v r_1, …) is the unit-curvature force residual Jacobian: the law descends
    ε_f = ½|f|² exactly on the unit sphere (K = I) and is a descent direction on every convex
    surface (K positive semi-definite, Theorem 1). ``escape`` applies eq. (5) in parallel
    opposition (Definition 2). Returns (..., k, 3) tangential velocities.
    ``parallel_tol``: the sine below which normals count as parallel (Definition 2).
    """
    _, v = force_term(contacts)
    return with_escape(contacts, v, escape, parallel_tol=parallel_tol)


SPEC = LawSpec("force", "eq. 3", force_law)
