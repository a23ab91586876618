"""The top-face trap and its escape (beyond the paper; docs/design.md section 11).

The paper's three-contact failures (Fig. 6b, "while a lengthwise grasp is theoretically
possible, aperture constraints prevent this grasp from working in practice") start with one
contact on the top face of an upright cylinder or prism and the others on its side. Then the
contact's normal n_i is the face's, and every other normal is perpendicular to it, n_j · n_i = 0,
for as long as each contact stays on its face (a plane keeps its normal; the side of an upright
cylinder or prism has normals perpendicular to its axis everywhere). So

    f · n_i = 1 + Σ_{j≠i} n_j · n_i = 1

on the whole set of such configurations: ε_f = ½|f|² >= ½ however the contacts move within
their faces. Eq. (3) cannot see this (it assumes unit curvature everywhere): at the side
contacts −P_j f has the component −(f · n_i) n_i = −n_i along the side's rulings, which drives
them towards the far end without turning any normal (the lengthwise grasp, until a link meets
the roll); at contact i, −P_i f is the in-plane part of the others' normals, which the side
contacts' own motion around the side cancels, so contact i comes to rest on the face. The only
motion that lowers f · n_i is contact i leaving its face across an edge.

**Definition 2' (top-face configuration).** Contact i is *on a top face* when its sensed normal
is within acos(``TOP_COS``) of the world's vertical (z, up: the scene's convention; an object
stands on the table with its rulings vertical) and ``|n_j · n_i| <= PERPENDICULAR`` for every
other contact j. At most one contact can be: two on the top face would be parallel.

**Eq. (5') (the escape).** In the spirit of eq. (5), which moves each contact of a same-face set
away from the set's centroid, the contact on the top face moves away from the centroid of the
others, and the others hold:

    v_i = (I − n_i n_iᵀ)(r_i − c_¬i),   c_¬i = Σ_{j≠i} r_j / (k − 1),   v_j = 0 (j ≠ i).

Away from the others is across the far edge of the face, where its normal turns to oppose theirs
(over the rim the normal is horizontal and points away from the others), and it is the direction
the hand can follow: the finger extends while the palm comes over the top, the top grasp of
Fig. 6b's peak. Holding the others keeps the side contacts near the top instead of walking them
down the rulings. Once the contact is over the edge its normal is no longer vertical, the
configuration lapses and the law resumes.

Only sensed normals and positions and the world's vertical are used; nothing about the object.
"""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array, tangential
from controllers.contacts import Contacts

#: A sensed normal with a z component of at least this (cos 25.8°) is on a top face.
TOP_COS = 0.9
#: ... if every other contact's normal is within acos(0.25) = 75.5° of perpendicular to it.
PERPENDICULAR = 0.25


def top_face_mask(
    contacts: Contacts, top_cos: float = TOP_COS, perpendicular: float = PERPENDICULAR
) -> Array:
    """Definition 2': which contact is on a top face, a boolean (..., k) with at most one True per
    contact set (the contact's normal near the vertical, every other normal perpendicular to it
    within ``perpendicular``)."""
    n = contacts.normals
    k = n.shape[-2]
    gram = np.abs(np.einsum("...id,...jd->...ij", n, n))
    across = (gram <= perpendicular) | np.eye(k, dtype=bool)
    return (n[..., 2] >= top_cos) & across.all(axis=-1)


def top_face_escape_velocities(contacts: Contacts, mask: Array) -> Array:
    """Eq. (5'): ``(I − n_i n_iᵀ)(r_i − c_¬i)`` for the contact of ``mask`` (from
    :func:`top_face_mask`), zero for the others; (..., k, 3)."""
    r, n = contacts.positions, contacts.normals
    k = r.shape[-2]
    others = (r.sum(axis=-2, keepdims=True) - r) / (k - 1)
    return np.where(mask[..., None], tangential(r - others, n), 0.0)


def with_top_face_escape(
    contacts: Contacts,
    velocities: Array,
    top_cos: float = TOP_COS,
    perpendicular: float = PERPENDICULAR,
) -> Array:
    """Eq. (5') replaces the law's output of every contact set in the top-face configuration
    (Definition 2'); the other sets keep ``velocities``."""
    mask = top_face_mask(contacts, top_cos, perpendicular)
    trapped = mask.any(axis=-1)
    if not np.any(trapped):
        return velocities
    escape = top_face_escape_velocities(contacts, mask)
    return np.where(trapped[..., None, None], escape, velocities)
