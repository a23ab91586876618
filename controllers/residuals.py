"""Unit frictionless force and moment residuals, eqs. (1) and (2)."""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array, cross_sum
from controllers.contacts import Contacts


def force_residual(contacts: Contacts) -> Array:
    """f = Σ n_i, eq. (1). Shape (..., 3)."""
    return contacts.normals.sum(axis=-2)


def moment_residual(contacts: Contacts) -> Array:
    """m = Σ (r_i − c) × n_i about the contact centroid c, eq. (2). Shape (..., 3)."""
    r = contacts.positions
    rel = r - r.sum(axis=-2, keepdims=True) / r.shape[-2]
    return cross_sum(rel, contacts.normals)


def residuals(contacts: Contacts) -> tuple[Array, Array]:
    """(f, m): force residual f = Σ n_i (eq. 1), moment residual m = Σ (r_i − c) × n_i (eq. 2)."""
    return force_residual(contacts), moment_residual(contacts)


def eps_f(contacts: Contacts) -> Array:
    """Squared force residual ε_f = ½ fᵀf, eq. (1)."""
    f = force_residual(contacts)
    return 0.5 * np.sum(f * f, axis=-1)


def eps_m(contacts: Contacts, length_scale: float = 1.0) -> Array:
    """Squared moment residual ε_m = ½ mᵀm, eq. (2), with m divided by ``length_scale``.

    ``length_scale`` is the object's characteristic length (1 leaves m in metres).
    """
    m = moment_residual(contacts) / length_scale
    return 0.5 * np.sum(m * m, axis=-1)
