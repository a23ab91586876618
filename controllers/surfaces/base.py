"""The interface every analytic test surface provides (used by the kinematic simulator)."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from controllers._linalg import Array
from controllers.contacts import Contacts


class Surface(ABC):
    """A closed convex analytic surface in its own frame (z along the major axis).

    Points are arrays (..., 3). ``normal`` and ``shape_operator`` expect points ON the
    surface (use :meth:`project` first). Shape operators follow docs/design.md: world-frame 3×3,
    symmetric, zero on the normal, dn = S dr for tangent dr.
    """

    name: str = "surface"

    @property
    @abstractmethod
    def characteristic_length(self) -> float:
        """Half the longest extent of the object (its largest semi-axis)."""

    @property
    def max_curvature(self) -> float:
        """Largest principal curvature over the surface (sampled at 20 000 fixed points unless
        a subclass knows it in closed form); sets the simulator's default step."""
        cached = getattr(self, "_max_curvature", None)
        if cached is None:
            pts = self.sample(np.random.default_rng(12345), (20000,))
            cached = float(np.linalg.eigvalsh(self.shape_operator(pts)).max())
            self._max_curvature = cached
        return cached

    @abstractmethod
    def project(self, points: Array) -> Array:
        """Closest points on the surface."""

    @abstractmethod
    def normal(self, points: Array) -> Array:
        """Unit outward normals at surface points."""

    @abstractmethod
    def shape_operator(self, points: Array) -> Array:
        """Shape operators (..., 3, 3) at surface points."""

    @abstractmethod
    def radial(self, directions: Array) -> Array:
        """The surface point on the ray from the centre along each direction."""

    def sample(self, rng: np.random.Generator, shape: tuple[int, ...]) -> Array:
        """Random surface points (*shape, 3): isotropic directions mapped radially."""
        d = rng.standard_normal((*shape, 3))
        return self.radial(d / np.linalg.norm(d, axis=-1, keepdims=True))

    def contacts(self, points: Array, curvature: bool = True) -> Contacts:
        """Contacts at surface points, with shape operators if ``curvature``."""
        n = self.normal(points)
        s = self.shape_operator(points) if curvature else None
        return Contacts._trusted(np.asarray(points, dtype=np.float64), n, s)
