"""Virtual fingers (Section VII-A): several physical contacts acting as one contact.

A *group* is a sequence of physical contact indices; ``groups`` partitions range(k_phys),
e.g. ``[[0, 1], [2]]`` makes BarrettHand fingers F1 and F2 one virtual finger opposing F3.

Combination rule (per group G):
  position  r_G = (1/|G|) Σ_{i∈G} r_i                (mean of the member positions),
  normal    n_G = Σ_{i∈G} n_i / |Σ_{i∈G} n_i|        (normalised mean of the member normals),
  shape op. S_G = P_G ((1/|G|) Σ_{i∈G} S_i) P_G      (mean, projected on n_G's tangent plane),
where P_G = I − n_G n_Gᵀ. A group whose normals cancel (|Σ n_i| < 1e-9 |G|) has no normal and
raises ``ValueError``.

Velocity distribution: every member receives its virtual finger's velocity, unchanged (the
virtual finger translates rigidly), or with ``project=True`` that velocity's tangential part
at the member's own normal (so that v_i · n_i = 0 holds for every physical contact).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from controllers._linalg import Array, tangential
from controllers.contacts import Contacts


def _membership(groups: Sequence[Sequence[int]], k: int) -> tuple[Array, Array]:
    """(W, owner): W (g, k) averaging weights, owner (k,) the group of each contact.

    Cached by group layout: a control loop asks for the same few layouts every tick."""
    return _membership_cached(tuple(tuple(int(i) for i in g) for g in groups), k)


@functools.lru_cache(maxsize=256)
def _membership_cached(groups: tuple[tuple[int, ...], ...], k: int) -> tuple[Array, Array]:
    owner = np.full(k, -1, dtype=np.intp)
    for gi, members in enumerate(groups):
        if len(members) == 0:
            raise ValueError(f"virtual finger {gi} has no member contacts")
        for i in members:
            if not 0 <= int(i) < k:
                raise ValueError(f"contact index {i} in group {gi} is outside 0..{k - 1}")
            if owner[int(i)] != -1:
                raise ValueError(f"contact {i} belongs to more than one virtual finger")
            owner[int(i)] = gi
    if (owner < 0).any():
        missing = [int(i) for i in np.flatnonzero(owner < 0)]
        raise ValueError(f"contacts {missing} belong to no virtual finger")
    w = np.zeros((len(groups), k))
    w[owner, np.arange(k)] = 1.0
    w /= w.sum(axis=1, keepdims=True)
    w.setflags(write=False)
    owner.setflags(write=False)
    return w, owner


def virtual_contacts(contacts: Contacts, groups: Sequence[Sequence[int]]) -> Contacts:
    """Combine physical contacts into one contact per group (rule in the module docstring)."""
    w, _ = _membership(groups, contacts.k)
    if w.shape[0] < 2:
        raise ValueError("virtual fingers must form at least 2 contacts")
    r = w @ contacts.positions
    nsum = w @ contacts.normals
    norm = np.sqrt(np.sum(nsum * nsum, axis=-1, keepdims=True))
    if (norm < 1e-9).any():
        raise ValueError("the normals of a virtual finger's members cancel: no combined normal")
    n = nsum / norm
    s = None
    if contacts.shape_operators is not None:
        s_mean = np.einsum("gk,...kij->...gij", w, contacts.shape_operators)
        p = np.eye(3) - n[..., :, None] * n[..., None, :]
        s = p @ s_mean @ p
        s = 0.5 * (s + np.swapaxes(s, -1, -2))
    return Contacts._trusted(r, n, s)


def distribute_velocities(
    velocities: Array,
    groups: Sequence[Sequence[int]],
    contacts: Contacts | None = None,
    *,
    project: bool = False,
) -> Array:
    """Hand each physical contact its virtual finger's velocity: (..., g, 3) -> (..., k, 3).

    ``contacts`` are the physical contacts (needed for k and, with ``project=True``, for the
    member normals onto whose tangent planes the velocity is projected).
    """
    v = np.asarray(velocities, dtype=np.float64)
    k = contacts.k if contacts is not None else sum(len(g) for g in groups)
    _, owner = _membership(groups, k)
    if v.shape[-2] != len(groups):
        raise ValueError(f"expected {len(groups)} virtual-finger velocities; got {v.shape}")
    out = v[..., owner, :]
    if project:
        if contacts is None:
            raise ValueError("project=True needs the physical contacts")
        out = tangential(out, contacts.normals)
    return out
