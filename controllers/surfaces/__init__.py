"""Analytic convex surfaces for kinematic tests: sphere, ellipsoid, superellipsoid, capsule."""

from controllers.surfaces.base import Surface
from controllers.surfaces.capsule import Capsule
from controllers.surfaces.sphere import Sphere
from controllers.surfaces.superellipsoid import Ellipsoid, Superellipsoid

__all__ = ["Capsule", "Ellipsoid", "Sphere", "Superellipsoid", "Surface"]
