"""Approximate null-space grasp controller, eq. (25): u̇_j = u̇_f + N(Ĵ_f) u̇_m."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from controllers._linalg import Array, tangential
from controllers._terms import force_term, moment_term
from controllers.contacts import Contacts
from controllers.law_spec import LawSpec
from controllers.opposition import PARALLEL_TOL, with_escape
from controllers.top_face import top_face_mask, with_top_face_escape

#: Default damping λ of the projector (see :func:`approx_null_space_law`).
DAMPING = 0.1
#: Relative singular-value cut-off of the strict pseudo-inverse (``damping=0``).
RCOND = 1e-10
_EYE3 = np.eye(3)


def _solve3(a: Array, b: Array) -> Array:
    """Solve the 3×3 system a z = b by Cramer's rule (faster than LAPACK at this size)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a.tolist()
    b0, b1, b2 = b.tolist()
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    z0 = b0 * c00 + b1 * (a02 * a21 - a01 * a22) + b2 * (a01 * a12 - a02 * a11)
    z1 = b0 * c01 + b1 * (a00 * a22 - a02 * a20) + b2 * (a02 * a10 - a00 * a12)
    z2 = b0 * c02 + b1 * (a01 * a20 - a00 * a21) + b2 * (a00 * a11 - a01 * a10)
    return np.array((z0 / det, z1 / det, z2 / det))


def ns_projector_apply(normals: Array, y: Array, damping: float = DAMPING, rcond: float = RCOND):
    """Apply N(Ĵ_f) (damped, see below) to stacked tangential velocities y (..., k, 3).

    Cartesian form: Ĵ_f maps stacked tangential velocities to Σ_i y_i, Ĵ_f Ĵ_fᵀ = A = Σ_i P_i
    (3×3) and Ĵ_fᵀ z = (P_1 z, …, P_k z), hence
    N_λ y = y − Ĵ_fᵀ (A + λ² I)⁻¹ Ĵ_f y  ⇒  (N_λ y)_i = y_i − P_i (A + λ² I)⁻¹ Σ_j y_j.
    With λ = 0 the strict pseudo-inverse A⁺ (singular values of Ĵ_f below ``rcond``·σ_max
    dropped) gives the exact orthogonal projector I − Ĵ_f⁺ Ĵ_f.
    """
    n = normals
    k = n.shape[-2]
    ysum = y.sum(axis=-2)
    if damping > 0.0 and n.ndim == 2:  # fast path: closed-form 3×3 solve
        a = (k + damping * damping) * _EYE3 - n.T @ n
        z = _solve3(a, ysum)
        return y - (z - (n @ z)[:, None] * n)
    if damping > 0.0:
        a = (k + damping * damping) * _EYE3 - np.einsum("...ki,...kj->...ij", n, n)
        z = np.linalg.solve(a, ysum[..., None])[..., 0]
    else:
        a = k * _EYE3 - np.einsum("...ki,...kj->...ij", n, n)
        w, u = np.linalg.eigh(a)
        keep = w > (rcond * rcond) * w[..., -1:]
        winv = np.where(keep, 1.0 / np.where(keep, w, 1.0), 0.0)
        z = np.einsum("...ij,...j,...kj,...k->...i", u, winv, u, ysum)
    return y - tangential(np.broadcast_to(z[..., None, :], y.shape), n)


#: The fewest contacts eq. (5') acts on by default of the function (the closed loop's is the
#: SPEC's ``top_escape_contacts``).
TOP_ESCAPE_CONTACTS = 2


def approx_null_space_law(
    contacts: Contacts,
    *,
    damping: float = DAMPING,
    rcond: float = RCOND,
    escape: bool = True,
    parallel_tol: float = PARALLEL_TOL,
    top_escape: bool = False,
    top_escape_contacts: int = TOP_ESCAPE_CONTACTS,
) -> Array:
    """Eq. (25): u̇_j = u̇_f + N(Ĵ_f) u̇_m, the law of the paper's experiments (no curvature).

    u̇_f is eq. (3), u̇_m is eq. (6) and N(Ĵ_f) projects onto stacked tangential velocities with
    Σ_i v_i = 0, i.e. those that leave f unchanged under the unit-curvature assumption.

    Design choice, the projector's treatment of the nearly singular direction. For two
    contacts the singular values of Ĵ_f (3×4) are √2 (along n_1 × n_2), √(1 − cos θ) and
    √(1 + cos θ) = |f|/√2, θ the angle between the normals: as f → 0 one direction becomes
    singular (both tangent planes nearly coincide). A strict pseudo-inverse keeps that direction
    in the row space until f is exactly 0 and so removes the in-plane (∇u) part of the moment
    term for every f ≠ 0; only the component along n_1 × n_2 survives, and the moment
    residual converges slowly or not at all. This implementation uses the *damped*
    (Tikhonov) projector N_λ = I − Ĵ_fᵀ (Ĵ_f Ĵ_fᵀ + λ² I)⁻¹ Ĵ_f: a row-space direction of
    singular value σ passes with weight λ²/(σ² + λ²). Directions with σ ≫ λ are removed as
    in the strict projector (leakage ≈ λ²/σ², e.g. 0.5 % for σ² = 2, λ = 0.1), the
    direction with σ = |f|/√2 ≪ λ is let through, and N_λ is continuous in the contacts.
    At f = 0 (two antipodal contacts) the moment velocities (m × n, −m × n) lie in the null
    space of Ĵ_f and pass unchanged, as with the exact projector. For k = 3 Ĵ_f keeps full
    rank at f = 0 and N_λ differs from the exact projector only by the O(λ²) leakage.
    ``damping=0`` selects the strict pseudo-inverse (cut-off ``rcond``).

    ``escape`` applies eq. (5) in parallel opposition. Returns (..., k, 3).
    ``parallel_tol``: the sine below which normals count as parallel (Definition 2).
    ``top_escape`` (beyond the paper, off by default): eq. (5') replaces the output where one
    contact is on a top face across the others (Definition 2', controllers/top_face.py), for
    contact sets of at least ``top_escape_contacts`` contacts.
    """
    _, v_f = force_term(contacts)
    _, y = moment_term(contacts)
    v = v_f + ns_projector_apply(contacts.normals, y, damping, rcond)
    v = with_escape(contacts, v, escape, parallel_tol=parallel_tol)
    return (
        with_top_face_escape(contacts, v)
        if _escapes(contacts, top_escape, top_escape_contacts)
        else v
    )


def _escapes(contacts: Contacts, top_escape: bool, top_escape_contacts: int) -> bool:
    """Whether eq. (5') may act on ``contacts``: asked for, and enough contacts."""
    return bool(top_escape) and contacts.normals.shape[-2] >= top_escape_contacts


#: The name of what eq. (25) does where eq. (5') acts (:meth:`LawSpec.mode`, the record's mode).
TOP_FACE_PHASE = "top-face escape (eq. 5')"


def _phase(contacts: Contacts, params: Mapping[str, float | bool]) -> str | None:
    """Eq. (25)'s phase: the top-face escape where it acts, else None (the law's name)."""
    wanted = params.get("top_escape", False)
    smallest = params.get("top_escape_contacts", TOP_ESCAPE_CONTACTS)
    if _escapes(contacts, wanted, smallest) and top_face_mask(contacts).any():
        return TOP_FACE_PHASE
    return None


#: In the closed loop eq. (25) runs with the top-face escape on three contacts (design.md
#: section 11; docs/results.md, "The top-face escape"): the three-contact towel roll converges
#: far more often, held and free. On two contacts it helps the held objects but tips more free
#: rolls and costs an egg grasp, so there the default stays the paper's law
#: (``--set law_params='{"top_escape_contacts": 2}'`` extends it; ``{"top_escape": false}`` is
#: the paper's law throughout).
SPEC = LawSpec(
    "approx_null_space",
    "eq. 25",
    approx_null_space_law,
    closed_loop_params=MappingProxyType({"top_escape": True, "top_escape_contacts": 3}),
    phase=_phase,
)
