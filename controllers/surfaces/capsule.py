"""Capsule: the points at distance ``radius`` from the segment z ∈ [−h, h] on the z axis.

C¹ but not C²: the curvature jumps at the seams z = ±h between the cylinder
(S = (I − e_z e_zᵀ − n nᵀ)/ρ, zero curvature along the axis) and the hemispherical caps
(S = (I − n nᵀ)/ρ). The paper's theorems assume second-order continuity, which the capsule
violates; it is used to measure the laws where the theory is silent. Its cylinder also holds
exact parallel-opposition configurations (two contacts on one straight generator).
"""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array, tangent_projectors
from controllers.surfaces.base import Surface


class Capsule(Surface):
    """Capsule of ``radius`` ρ around the segment from (0, 0, −h) to (0, 0, h)."""

    name = "capsule"

    def __init__(self, radius: float = 0.5, half_length: float = 0.5) -> None:
        if radius <= 0 or half_length < 0:
            raise ValueError(f"need radius > 0, half_length >= 0; got {radius}, {half_length}")
        self.radius = float(radius)
        self.half_length = float(half_length)

    @property
    def characteristic_length(self) -> float:
        return self.radius + self.half_length

    @property
    def max_curvature(self) -> float:
        return 1.0 / self.radius

    def _axis_point(self, points: Array) -> Array:
        q = np.zeros_like(points)
        q[..., 2] = np.clip(points[..., 2], -self.half_length, self.half_length)
        return q

    def _unit(self, points: Array) -> Array:
        p = np.asarray(points, dtype=np.float64)
        d = p - self._axis_point(p)
        nd = np.linalg.norm(d, axis=-1, keepdims=True)
        return np.where(nd > 0, d / np.where(nd > 0, nd, 1.0), np.array([1.0, 0.0, 0.0]))

    def project(self, points: Array) -> Array:
        p = np.asarray(points, dtype=np.float64)
        return self._axis_point(p) + self.radius * self._unit(p)

    def normal(self, points: Array) -> Array:
        return self._unit(points)

    def shape_operator(self, points: Array) -> Array:
        p = np.asarray(points, dtype=np.float64)
        n = self._unit(p)
        s = tangent_projectors(n)
        on_cyl = (np.abs(p[..., 2]) <= self.half_length)[..., None, None]
        ez = np.zeros(3)
        ez[2] = 1.0
        s = np.where(on_cyl, s - np.outer(ez, ez), s)
        return s / self.radius

    def radial(self, directions: Array) -> Array:
        d = np.asarray(directions, dtype=np.float64)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        rho, h = self.radius, self.half_length
        # Ray t·d hits the cylinder at t = ρ/|d_xy| if there |t d_z| <= h, else the cap.
        dxy = np.linalg.norm(d[..., :2], axis=-1)
        t_cyl = np.where(dxy > 0, rho / np.where(dxy > 0, dxy, 1.0), np.inf)
        dz = np.abs(d[..., 2])
        # cap: |t d − (0,0,h)| = ρ  →  t² − 2 t h dz + h² − ρ² = 0
        t_cap = h * dz + np.sqrt(np.maximum(h * h * dz * dz - h * h + rho * rho, 0.0))
        t = np.where(t_cyl * dz <= h, t_cyl, t_cap)
        return t[..., None] * d
