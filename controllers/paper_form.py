"""The laws written literally in the paper's surface coordinates (a reference, not fast).

Every contact i carries a right-handed frame (∇u r_i, ∇v r_i, n_i); u̇ is the 2k vector of
parameter velocities and the Cartesian velocity is v_i = ∇u r_i u̇_i + ∇v r_i v̇_i. This
module builds Ĵ_f (Section IV-A), Ĵ_m (eq. 6) and K (Section IV-A, K_i = B_iᵀ S_i B_i)
as matrices and evaluates eqs. (3), (5), (6), (7), (18) and (25) exactly as printed (and
the friction-aware end of eq. 25, beyond the paper, as its zero where the contacts hold). It
serves to check the Cartesian implementations (:data:`controllers.LAWS`) and their
independence of the tangent bases. Single contact sets (k, 3) only.
"""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array
from controllers.approx_null_space_law import DAMPING, RCOND
from controllers.contacts import Contacts
from controllers.frames import tangent_basis
from controllers.friction_end import PAD_FRICTION, admits_equilibrium
from controllers.opposition import is_parallel_opposition
from controllers.residuals import residuals
from controllers.switching_law import BETA


def jacobians(contacts: Contacts, bases: Array | None = None) -> tuple[Array, Array, Array | None]:
    """(Ĵ_f, Ĵ_m, K): Ĵ_f = (∇u r_1, ∇v r_1, …) 3×2k, Ĵ_m = (−∇v r_1, ∇u r_1, …) 3×2k,
    K = blockdiag(B_iᵀ S_i B_i) 2k×2k (None without shape operators)."""
    b = tangent_basis(contacts.normals) if bases is None else np.asarray(bases)
    tu, tv = b[:, 0, :], b[:, 1, :]
    k = contacts.k
    jf = np.empty((3, 2 * k))
    jm = np.empty((3, 2 * k))
    jf[:, 0::2], jf[:, 1::2] = tu.T, tv.T
    jm[:, 0::2], jm[:, 1::2] = -tv.T, tu.T
    kmat = None
    if contacts.shape_operators is not None:
        kmat = np.zeros((2 * k, 2 * k))
        for i in range(k):
            kmat[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = b[i] @ contacts.shape_operators[i] @ b[i].T
    return jf, jm, kmat


def null_projector(a: Array, damping: float = 0.0, rcond: float = RCOND) -> Array:
    """N(A) = I − A⁺A; with ``damping`` λ > 0, I − Aᵀ(AAᵀ + λ²I)⁻¹A."""
    a = np.atleast_2d(a)
    if damping > 0.0:
        return np.eye(a.shape[1]) - a.T @ np.linalg.solve(a @ a.T + damping**2 * np.eye(len(a)), a)
    if not np.any(a):
        return np.eye(a.shape[1])
    return np.eye(a.shape[1]) - np.linalg.pinv(a, rcond=rcond) @ a


def paper_velocities(
    name: str,
    contacts: Contacts,
    bases: Array | None = None,
    *,
    beta: float = BETA,
    damping: float = DAMPING,
    escape: bool = True,
    pad_friction: float = PAD_FRICTION,
) -> Array:
    """Cartesian velocities (k, 3) of law ``name`` computed in surface coordinates
    (``friction_end``: eq. (25), zero where the contacts hold in cones of ``pad_friction``)."""
    b = tangent_basis(contacts.normals) if bases is None else np.asarray(bases)
    jf, jm, kmat = jacobians(contacts, b)
    f, m = residuals(contacts)
    ud_f = -jf.T @ f  # eq. (3)
    ud_m = -jm.T @ m  # eq. (6)
    if name == "force":
        ud = ud_f
    elif name == "moment":
        ud = ud_m
    elif name == "null_space":  # eq. (7)
        if kmat is None:
            raise ValueError("null_space needs shape operators")
        g = f @ jf @ kmat
        nproj = np.eye(len(g)) if g @ g <= 1e-24 else null_projector(g)
        ud = ud_f + nproj @ ud_m
    elif name == "switching":  # eq. (18)
        ud = ud_f + (1.0 if np.linalg.norm(f) <= beta else 0.0) * ud_m
    elif name == "approx_null_space":  # eq. (25)
        ud = ud_f + null_projector(jf, damping) @ ud_m
    elif name == "friction_end":  # eq. (25) with the friction-aware end (beyond the paper)
        ud = ud_f + null_projector(jf, damping) @ ud_m
        if admits_equilibrium(contacts, pad_friction):
            ud = np.zeros_like(ud)
    else:
        raise KeyError(name)
    if escape and is_parallel_opposition(contacts):  # eq. (5)
        r, n = contacts.positions, contacts.normals
        same = n @ n[0] > 0
        ud = np.empty(2 * contacts.k)
        for i in range(contacts.k):
            group = same == same[i]
            ud[2 * i : 2 * i + 2] = b[i] @ (r[i] - r[group].mean(axis=0))
    return np.einsum("kaj,ka->kj", b, ud.reshape(-1, 2))
