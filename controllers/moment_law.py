"""Moment residual law, eq. (6): u̇_m = −Ĵ_mᵀ m (planar assumption)."""

from __future__ import annotations

from controllers._linalg import Array
from controllers._terms import moment_term
from controllers.contacts import Contacts
from controllers.law_spec import LawSpec
from controllers.opposition import PARALLEL_TOL, with_escape


def moment_law(
    contacts: Contacts, *, escape: bool = True, parallel_tol: float = PARALLEL_TOL
) -> Array:
    """Eq. (6), u̇_m = −Ĵ_mᵀ m with Ĵ_m = (−∇v r_1, ∇u r_1, …); Cartesian v_i = m × n_i.

    m is the moment residual about the contact centroid (eq. 2). Under the planar assumption
    (normals frozen) the law descends ε_m = ½|m|²: dε_m/dt = −Σ |(I − n_i n_iᵀ) m|².
    ``escape`` applies eq. (5) in parallel opposition. Returns (..., k, 3).
    ``parallel_tol``: the sine below which normals count as parallel (Definition 2).
    """
    _, v = moment_term(contacts)
    return with_escape(contacts, v, escape, parallel_tol=parallel_tol)


SPEC = LawSpec("moment", "eq. 6", moment_law)
