"""Force closure over linearised friction cones: an exact LP test and the Ferrari–Canny ε.

Contact model. Contact i (position r_i, unit OUTWARD object normal n_i) pushes on the object
with a force of unit normal component along −n_i. Its friction cone |f_t| <= μ f_n is
linearised by ``edges`` generators f_ij = −n_i + μ (cos φ_j t_u + sin φ_j t_v),
φ_j = 2πj/edges (an inscribed polygonal cone). With soft-finger torsional friction
(``torsional_mu`` μ_t > 0, a LENGTH in metres, as MuJoCo's condim-4 torsional coefficient:
|τ_n| <= μ_t f_n) two more generators carry the pure normal force with a torque ±μ_t about
the normal. All generators lie on MuJoCo's elliptic soft-contact cone
(f_t²/μ² + τ_n²/μ_t² <= f_n²), so their hull is an inner approximation of it.

Wrench scaling. A primitive wrench is w = (f, τ / L) with τ = (r_i − o) × f (+ torsion),
o the reference point (``center``, default the contact centroid) and L the characteristic
length (``char_length``, default max_i |r_i − o|): forces in units of the normal force,
torques divided by L, so that force and torque components are commensurate. Force closure
does not depend on o or L; ε does.

Exact test (LP). The generators G (6×N) positively span R⁶, i.e. the grasp is force closure
for this cone model, iff rank G = 6 and some λ > 0 has G λ = 0. :func:`force_closure_margin`
solves max t s.t. G λ = 0, Σλ = 1, λ_i >= t (scipy ``linprog``); force closure iff the
rank is 6 and t* > 0.

Ferrari–Canny ε (L1 / "sum of normal forces <= 1" metric): the radius of the largest ball
about the origin inside the convex hull of all primitive wrenches (scipy
``spatial.ConvexHull``); 0 when the origin is not interior (not force closure).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

from controllers._linalg import Array, cross
from controllers.contacts import Contacts
from controllers.frames import tangent_basis

#: Relative singular value below which the wrench generators are rank deficient.
RANK_TOL = 1e-9
#: LP margin above which the grasp counts as force closure.
MARGIN_TOL = 1e-9


def contact_wrenches(
    positions: Array,
    normals: Array,
    mu: float,
    *,
    edges: int = 8,
    torsional_mu: float = 0.0,
    center: Array | None = None,
    char_length: float | None = None,
) -> Array:
    """Primitive contact wrenches (N, 6) = (force, torque / L); see the module docstring."""
    c = Contacts(positions, normals)
    r, n = c.positions, c.normals
    if r.ndim != 2:
        raise ValueError(f"positions must be (k, 3); got {r.shape}")
    if mu < 0 or torsional_mu < 0:
        raise ValueError(f"friction coefficients must be >= 0; got mu={mu}, mu_t={torsional_mu}")
    if edges < 3:
        raise ValueError(f"need at least 3 friction-cone edges; got {edges}")
    o = r.mean(axis=0) if center is None else np.asarray(center, dtype=np.float64)
    rel = r - o
    if char_length is None:
        char_length = float(np.linalg.norm(rel, axis=1).max()) or 1.0
    if char_length <= 0:
        raise ValueError(f"char_length must be positive; got {char_length}")
    basis = tangent_basis(n)  # (k, 2, 3)
    if mu > 0:
        phi = 2.0 * np.pi * np.arange(edges) / edges
        dirs = (
            np.cos(phi)[:, None] * basis[:, None, 0, :]
            + np.sin(phi)[:, None] * basis[:, None, 1, :]
        )
        forces = -n[:, None, :] + mu * dirs  # (k, edges, 3)
    else:
        forces = -n[:, None, :]
    torques = cross(rel[:, None, :], forces)
    w = [np.concatenate((forces, torques / char_length), axis=-1).reshape(-1, 6)]
    if torsional_mu > 0:
        for sign in (1.0, -1.0):
            tq = cross(rel, -n) + sign * torsional_mu * n
            w.append(np.concatenate((-n, tq / char_length), axis=-1))
    return np.concatenate(w, axis=0)


def _full_rank(g: Array) -> bool:
    s = np.linalg.svd(g, compute_uv=False)
    return len(s) == 6 and s[-1] > RANK_TOL * s[0]


def force_closure_margin(
    positions: Array,
    normals: Array,
    mu: float,
    *,
    edges: int = 8,
    torsional_mu: float = 0.0,
    center: Array | None = None,
    char_length: float | None = None,
) -> float:
    """LP margin t* = max min_i λ_i over G λ = 0, Σ λ = 1, λ >= 0 (0 if rank G < 6 or infeasible).

    Positive exactly when the grasp is force closure for the linearised cones.
    """
    w = contact_wrenches(
        positions,
        normals,
        mu,
        edges=edges,
        torsional_mu=torsional_mu,
        center=center,
        char_length=char_length,
    )
    g = w.T  # (6, N)
    if not _full_rank(g):
        return 0.0
    nvar = g.shape[1]
    a_eq = np.zeros((7, nvar + 1))
    a_eq[:6, :nvar] = g
    a_eq[6, :nvar] = 1.0
    b_eq = np.zeros(7)
    b_eq[6] = 1.0
    a_ub = np.hstack((-np.eye(nvar), np.ones((nvar, 1))))  # t − λ_i <= 0
    cost = np.zeros(nvar + 1)
    cost[-1] = -1.0
    bounds = [(0.0, None)] * nvar + [(None, 1.0)]
    res = linprog(
        cost, A_ub=a_ub, b_ub=np.zeros(nvar), A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs"
    )
    if res.status != 0:
        return 0.0
    return max(0.0, float(-res.fun))


def is_force_closure(
    positions: Array,
    normals: Array,
    mu: float,
    *,
    torsional_mu: float = 0.0,
    edges: int = 8,
    center: Array | None = None,
    char_length: float | None = None,
) -> bool:
    """Exact force-closure test (LP) for point contacts with linearised friction cones."""
    t = force_closure_margin(
        positions,
        normals,
        mu,
        edges=edges,
        torsional_mu=torsional_mu,
        center=center,
        char_length=char_length,
    )
    return t > MARGIN_TOL


def ferrari_canny(
    positions: Array,
    normals: Array,
    mu: float,
    *,
    torsional_mu: float = 0.0,
    edges: int = 8,
    center: Array | None = None,
    char_length: float | None = None,
) -> float:
    """Ferrari–Canny ε (L1 metric): the largest origin-centred ball in the hull of the primitive
    wrenches (forces per unit normal force, torques / L). 0 if not force closure."""
    w = contact_wrenches(
        positions,
        normals,
        mu,
        edges=edges,
        torsional_mu=torsional_mu,
        center=center,
        char_length=char_length,
    )
    if not _full_rank(w.T):
        return 0.0
    try:
        hull = ConvexHull(w)
    except QhullError:
        return 0.0
    # facets: a·x + b <= 0 inside, |a| = 1; the origin's distance to facet j is −b_j
    return max(0.0, float(np.min(-hull.equations[:, -1])))
