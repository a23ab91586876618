"""The two Cartesian building blocks shared by the laws.

With the right-handed frame (t_u, t_v, n) at each contact, the paper's Jacobians have blocks
Ĵ_f,i = (t_u, t_v) and Ĵ_m,i = (−t_v, t_u) (Section IV). Mapped back to Cartesian tangential
velocities v_i = t_u u̇_i + t_v v̇_i, the two descent directions are basis free:

* eq. (3), u̇_f = −Ĵ_fᵀ f   ⇒  v_i = −(t_u t_uᵀ + t_v t_vᵀ) f = −(I − n_i n_iᵀ) f;
* eq. (6), u̇_m = −Ĵ_mᵀ m   ⇒  v_i = (t_v·m) t_u − (t_u·m) t_v = m × n_i
  (because n × m = −(t_v·m) t_u + (t_u·m) t_v in a right-handed frame).

Both are tangential by construction (to rounding, ~1e-16 |v|), so the laws need no final
projection. Descent: on a surface with shape operator S_i, dε_f = Σ (P_i f)ᵀ S_i dr_i, so the
force term gives dε_f/dt = −Σ (P_i f)ᵀ S_i (P_i f) <= 0 (Theorem 1). With normals frozen
(planar assumption) dm = Σ dr_i × n_i, and (m × n_i) × n_i = −P_i m, so the moment term
gives dε_m/dt = −Σ |P_i m|² <= 0.
"""

from __future__ import annotations

from controllers._linalg import Array, cross_rows, cross_sum, rowdot
from controllers.contacts import Contacts


def force_term(contacts: Contacts) -> tuple[Array, Array]:
    """(f, v_f): force residual and the eq. (3) velocities −(I − n_i n_iᵀ) f, (..., k, 3)."""
    n = contacts.normals
    f = n.sum(axis=-2)
    return f, rowdot(n, f[..., None, :])[..., None] * n - f[..., None, :]


def moment_term(contacts: Contacts) -> tuple[Array, Array]:
    """(m, v_m): moment residual about the centroid and the eq. (6) velocities m × n_i."""
    r, n = contacts.positions, contacts.normals
    rel = r - r.sum(axis=-2, keepdims=True) / r.shape[-2]
    m = cross_sum(rel, n)
    return m, cross_rows(m, n)
