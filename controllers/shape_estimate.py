"""The shape operator from touch: each contact's curvature estimated from its sensed normals and
its sensed motion, for the exact null-space law (eq. 7) without oracle curvature.

Eq. 7, ``u̇* = −Ĵ_fᵀ f − N(fᵀĴ_f K) Ĵ_mᵀ m``, needs the block-diagonal curvature matrix ``K``:
per contact the 2×2 symmetric positive semi-definite ``K_i`` with ``∂n_i/∂u_i = (∇u r_i,
∇v r_i) K_i`` (Section IV-A, the force residual Jacobian ``J_f = Ĵ_f K``). In world form
(docs/design.md) that is the shape operator ``S_i = T_i K_i T_iᵀ`` with ``dn = S dr`` and
``T_i = (∇u r_i, ∇v r_i)``. A load cell measures a normal, not its derivative; the paper
proposes "to estimate curvature by sensing multiple contact normals in a neighborhood"
(Section V-A, after Theorem 3). A contact that slides under control visits such a neighbourhood.

**Estimate.** Over a window of the last ``W`` sensed samples ``(r_j, n_j)`` of one contact,
in the tangent basis ``T`` of the newest normal, with displacements from the window's means
(``x_j = Tᵀ(r_j − r̄)``, ``y_j = Tᵀ(n_j − n̄)``; centring on the mean, rather than differencing
successive samples, averages the sensing noise of the reference point):

    K̂ = argmin_{K = Kᵀ}  Σ_j |y_j − K x_j|²  +  W λ |K − K₀|²_F,        λ = RIDGE_SPREAD²,

linear least squares in the three entries ``(a, b, c)`` of ``K = [[a, b], [b, c]]`` (each
sample gives two equations: ``y_u = a x_u + b x_v``, ``y_v = b x_u + c x_v``), solved through its
3×3 normal equations. The ridge term pulls towards the prior ``K₀`` (below) with the weight of
a window whose RMS displacement is ``RIDGE_SPREAD`` in every direction: along a direction the
window explored well (RMS ≫ ``RIDGE_SPREAD``) the data decide; along one it did not explore
(the contact slid in a straight line) the prior keeps that direction's curvature. The eigenvalues
are then clipped to ``[0, max_curvature]`` (a convex object: ``K`` is positive semi-definite,
Section IV-A) and ``Ŝ = T K̂ Tᵀ``.

**Fallback** (stated): while the window holds fewer than ``MIN_SAMPLES`` samples, or its RMS
displacement along its most explored direction is below ``MIN_SPREAD`` (the contact has not
moved enough for the normals' noise to be small against their change), the estimate is the
prior itself, ``Ŝ = T K₀ Tᵀ``. The prior is the caller's: the trial passes the contact's
previous estimate (so an explored direction keeps its curvature after the motion turns), and
before any estimate the unit curvature of eq. 3 (``K₀ = I`` in units of the grasp size: "each
contact normal will change as if the contact were moving on a sphere tangent to the object",
Fig. 1), under which eq. 7's projector is ``N(fᵀĴ_f)``.
"""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array
from controllers.frames import tangent_basis

#: Fewest samples in a window before it is used.
MIN_SAMPLES = 5
#: RMS displacement (m) the window's most explored direction needs before it is fitted at all.
#: 1.5 mm: a sensed normal's tick-to-tick noise (≈ 0.3°, 5 mrad) is then ≈ 3 1/m of curvature
#: on one sample, less over a window.
MIN_SPREAD = 1.5e-3
#: The ridge's scale (m, λ = RIDGE_SPREAD²): a direction explored with an RMS displacement of
#: RIDGE_SPREAD weighs as much as the prior. 0.5 mm: the fit is shrunk towards the prior by
#: 10 % along a direction explored at MIN_SPREAD, by 3 % at 2.8 mm, and a direction explored
#: less than 0.2 mm keeps more than 85 % of the prior.
RIDGE_SPREAD = 5e-4


def unit_curvature(normal: Array, curvature: float) -> Array:
    """The isotropic shape operator ``κ (I − n nᵀ)`` (a sphere of radius 1/κ tangent at n)."""
    n = np.asarray(normal, dtype=np.float64)
    return curvature * (np.eye(3) - np.outer(n, n))


def estimate_shape_operator(
    positions: Array,
    normals: Array,
    prior: Array,
    *,
    min_samples: int = MIN_SAMPLES,
    min_spread: float = MIN_SPREAD,
    ridge_spread: float = RIDGE_SPREAD,
    max_curvature: float = np.inf,
) -> Array:
    """The ridge least-squares shape operator ``Ŝ`` (3, 3) of one contact from a window of its
    sensed ``positions`` and unit outward ``normals`` (W, 3), oldest first, towards ``prior``
    (3, 3, world, ``dn = S dr``); see the module docstring (eq. 7's ``K``, Section IV-A).

    Returns a symmetric operator on the tangent plane of the newest normal, with eigenvalues
    in ``[0, max_curvature]``. With fewer than ``min_samples`` samples or an RMS displacement
    below ``min_spread`` along the most explored direction, returns the prior (projected).
    """
    fit = fit_shape_operator(
        positions,
        normals,
        prior,
        min_samples=min_samples,
        min_spread=min_spread,
        ridge_spread=ridge_spread,
    )
    return bounded(fit, max_curvature)


def fit_shape_operator(
    positions: Array,
    normals: Array,
    prior: Array,
    *,
    min_samples: int = MIN_SAMPLES,
    min_spread: float = MIN_SPREAD,
    ridge_spread: float = RIDGE_SPREAD,
) -> Array:
    """The ridge least-squares fit of :func:`estimate_shape_operator` before its eigenvalues
    are clipped (symmetric, on the newest tangent plane): the state to carry as the next
    window's prior, since clipping a prior over and over would ratchet it towards 0."""
    r = np.asarray(positions, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    basis = tangent_basis(n[-1])  # (2, 3): rows t_u, t_v
    k0 = basis @ np.asarray(prior, dtype=np.float64) @ basis.T
    k0 = 0.5 * (k0 + k0.T)
    count = len(r)
    if count >= min_samples:
        x = (r - r.mean(axis=0)) @ basis.T  # (W, 2)
        y = (n - n.mean(axis=0)) @ basis.T
        scatter = x.T @ x
        if np.linalg.eigvalsh(scatter)[-1] >= count * min_spread**2:
            k0 = _ridge_fit(x, y, scatter, k0, count * ridge_spread**2)
    return basis.T @ k0 @ basis


def bounded(operator: Array, max_curvature: float = np.inf) -> Array:
    """``operator`` with its eigenvalues clipped to ``[0, max_curvature]`` (a convex object's
    ``K`` is positive semi-definite, Section IV-A); the normal's zero eigenvalue stays 0."""
    values, vectors = np.linalg.eigh(0.5 * (operator + np.swapaxes(operator, -1, -2)))
    return (vectors * np.clip(values, 0.0, max_curvature)) @ vectors.T


def _ridge_fit(x: Array, y: Array, scatter: Array, prior: Array, weight: float) -> Array:
    """Symmetric ``K`` minimising Σ|y_j − K x_j|² + weight |K − prior|²_F."""
    suu, suv, svv = scatter[0, 0], scatter[0, 1], scatter[1, 1]
    hessian = np.array(
        [
            [suu + weight, suv, 0.0],
            [suv, suu + svv + 2.0 * weight, suv],
            [0.0, suv, svv + weight],
        ]
    )
    cross_moments = x.T @ y  # [[Σ x_u y_u, Σ x_u y_v], [Σ x_v y_u, Σ x_v y_v]]
    gradient = np.array(
        [
            cross_moments[0, 0] + weight * prior[0, 0],
            cross_moments[1, 0] + cross_moments[0, 1] + 2.0 * weight * prior[0, 1],
            cross_moments[1, 1] + weight * prior[1, 1],
        ]
    )
    a, b, c = np.linalg.solve(hessian, gradient)
    return np.array([[a, b], [b, c]])
