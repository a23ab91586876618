"""Superellipsoid |x/a|^p + |y/b|^p + |z/c|^p = 1 ("rounded box" for p > 2) and ellipsoid (p = 2).

Implicit surface F(x) = 0 with F = Σ |x_i/a_i|^p − 1: outward normal n = ∇F/|∇F|, shape
operator S = P H P / |∇F| (H the Hessian of F, P = I − n nᵀ), because for tangent dr
dn = (I − n nᵀ) H dr / |∇F|. For p > 2 the curvature vanishes at the face centres and grows
near edges and corners; p >= 2 keeps the surface twice differentiable.
Closest-point projection: Newton's method on the Lagrange conditions
x − q + λ ∇F(x) = 0, F(x) = 0 (H is diagonal, so each step is closed form), started from
the radial projection of q.
"""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array
from controllers.surfaces.base import Surface


class Superellipsoid(Surface):
    """Superellipsoid with ``semi_axes`` (a, b, c) and ``exponent`` p >= 2, centred at 0."""

    name = "superellipsoid"

    def __init__(self, semi_axes: Array = (1.0, 1.0, 1.0), exponent: float = 4.0) -> None:
        ax = np.asarray(semi_axes, dtype=np.float64)
        if ax.shape != (3,) or (ax <= 0).any():
            raise ValueError(f"semi_axes must be 3 positive numbers; got {semi_axes}")
        if exponent < 2:
            raise ValueError(f"exponent must be >= 2 (twice differentiable); got {exponent}")
        self.semi_axes = ax
        self.exponent = float(exponent)

    @property
    def characteristic_length(self) -> float:
        return float(self.semi_axes.max())

    def _grad_hess(self, x: Array) -> tuple[Array, Array, Array]:
        """(F, ∇F, diag H) at x."""
        p, a = self.exponent, self.semi_axes
        y = np.abs(x) / a
        yp2 = y ** (p - 2.0)
        fval = np.sum(yp2 * y * y, axis=-1) - 1.0
        grad = p * np.sign(x) * yp2 * y / a
        hess = p * (p - 1.0) * yp2 / (a * a)
        return fval, grad, hess

    def radial(self, directions: Array) -> Array:
        d = np.asarray(directions, dtype=np.float64)
        s = np.sum((np.abs(d) / self.semi_axes) ** self.exponent, axis=-1, keepdims=True)
        return d * s ** (-1.0 / self.exponent)

    def project(self, points: Array, iters: int = 50, tol: float = 1e-15) -> Array:
        q = np.asarray(points, dtype=np.float64)
        x = self.radial(q)
        _, g, _ = self._grad_hess(x)
        lam = np.sum((q - x) * g, axis=-1, keepdims=True) / np.sum(g * g, axis=-1, keepdims=True)
        scale = self.characteristic_length
        for _ in range(iters):
            fval, g, h = self._grad_hess(x)
            r1 = x - q + lam * g
            d = 1.0 + lam * h
            dinv_r1 = r1 / d
            dinv_g = g / d
            dlam = (fval[..., None] - np.sum(g * dinv_r1, axis=-1, keepdims=True)) / np.sum(
                g * dinv_g, axis=-1, keepdims=True
            )
            dx = -(dinv_r1 + dinv_g * dlam)
            x = x + dx
            lam = lam + dlam
            if np.abs(dx).max() <= tol * scale:
                break
        return self.radial(x)  # polish: exactly on F = 0 along the ray (a 1e-16 correction)

    def normal(self, points: Array) -> Array:
        _, g, _ = self._grad_hess(np.asarray(points, dtype=np.float64))
        return g / np.linalg.norm(g, axis=-1, keepdims=True)

    def shape_operator(self, points: Array) -> Array:
        _, g, h = self._grad_hess(np.asarray(points, dtype=np.float64))
        gn = np.linalg.norm(g, axis=-1, keepdims=True)
        n = g / gn
        p = np.eye(3) - n[..., :, None] * n[..., None, :]
        hp = (h / gn)[..., :, None] * p  # H P / |∇F|  (H diagonal)
        s = p @ hp
        return 0.5 * (s + np.swapaxes(s, -1, -2))


class Ellipsoid(Superellipsoid):
    """Ellipsoid (x/a)² + (y/b)² + (z/c)² = 1: the superellipsoid with p = 2."""

    name = "ellipsoid"

    def __init__(self, semi_axes: Array = (0.6, 0.8, 1.0)) -> None:
        super().__init__(semi_axes, 2.0)

    @property
    def max_curvature(self) -> float:
        """max a_i / a_j² (i ≠ j): the normal curvature at the tip of axis i along axis j."""
        a = self.semi_axes
        ratio = a[:, None] / (a[None, :] ** 2)
        return float(ratio[~np.eye(3, dtype=bool)].max())
