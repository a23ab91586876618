"""Sphere: closed-form projection, normal (r − c)/R and shape operator (I − n nᵀ)/R."""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array, tangent_projectors
from controllers.surfaces.base import Surface


class Sphere(Surface):
    """Sphere of ``radius`` about ``center``."""

    name = "sphere"

    def __init__(self, radius: float = 1.0, center: Array | None = None) -> None:
        if radius <= 0:
            raise ValueError(f"radius must be positive; got {radius}")
        self.radius = float(radius)
        self.center = np.zeros(3) if center is None else np.asarray(center, dtype=np.float64)

    @property
    def characteristic_length(self) -> float:
        return self.radius

    @property
    def max_curvature(self) -> float:
        return 1.0 / self.radius

    def _unit(self, points: Array) -> Array:
        d = np.asarray(points, dtype=np.float64) - self.center
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(self, points: Array) -> Array:
        return self.center + self.radius * self._unit(points)

    def normal(self, points: Array) -> Array:
        return self._unit(points)

    def shape_operator(self, points: Array) -> Array:
        return tangent_projectors(self._unit(points)) / self.radius

    def radial(self, directions: Array) -> Array:
        return self.project(self.center + np.asarray(directions, dtype=np.float64))
