"""Analytic convex surfaces for kinematic tests: sphere, ellipsoid, superellipsoid, capsule,
cone frustum and cylinder (rounded rims)."""

from controllers.surfaces.base import Surface
from controllers.surfaces.capsule import Capsule
from controllers.surfaces.frustum import Cylinder, Frustum
from controllers.surfaces.sphere import Sphere
from controllers.surfaces.superellipsoid import Ellipsoid, Superellipsoid

__all__ = ["Capsule", "Cylinder", "Ellipsoid", "Frustum", "Sphere", "Superellipsoid", "Surface"]
