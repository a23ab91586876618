"""Grasp control laws of Platt, Grupen & Fagg, "Grasp Control: Theory and Experiments".

Pure numpy/scipy. Conventions in docs/design.md: outward normals, shape operators dn = S dr,
residuals about the contact centroid, Cartesian tangential velocities (k, 3), v_i · n_i = 0.

    from controllers import Contacts, LAWS, residuals
    v = LAWS["approx_null_space"](Contacts(r, n))       # eq. (25)

``LAWS`` and ``LAW_SPECS`` also hold installed laws (entry points ``graspsim.laws``) and resolve
laws of one's own, ``LAWS["path/to/file.py:NAME"]`` (controllers/registry.py).
"""

from controllers._linalg import cross
from controllers.approx_null_space_law import approx_null_space_law
from controllers.contacts import Contacts
from controllers.force_closure import (
    contact_wrenches,
    ferrari_canny,
    force_closure_margin,
    is_force_closure,
)
from controllers.force_law import force_law
from controllers.frames import common_tangent_frames, rotate_basis, tangent_basis
from controllers.friction_end import (
    admits_equilibrium,
    friction_end_law,
    friction_law,
    required_friction,
)
from controllers.law_spec import LawSpec
from controllers.laws import LAW_SPECS, LAWS, Law
from controllers.moment_law import moment_law
from controllers.null_space_law import null_space_law
from controllers.opposition import escape_velocities, is_parallel_opposition, with_escape
from controllers.residuals import eps_f, eps_m, force_residual, moment_residual, residuals
from controllers.simulate import Trajectory, random_starts, simulate
from controllers.surfaces import (
    Capsule,
    Cylinder,
    Ellipsoid,
    Frustum,
    Sphere,
    Superellipsoid,
    Surface,
)
from controllers.switching_law import switching_law
from controllers.virtual_fingers import distribute_velocities, virtual_contacts

__all__ = [
    "LAWS",
    "LAW_SPECS",
    "Capsule",
    "Contacts",
    "Cylinder",
    "Ellipsoid",
    "Frustum",
    "Law",
    "LawSpec",
    "Sphere",
    "Superellipsoid",
    "Surface",
    "Trajectory",
    "admits_equilibrium",
    "approx_null_space_law",
    "common_tangent_frames",
    "contact_wrenches",
    "cross",
    "distribute_velocities",
    "eps_f",
    "eps_m",
    "escape_velocities",
    "ferrari_canny",
    "force_closure_margin",
    "force_law",
    "force_residual",
    "friction_end_law",
    "friction_law",
    "is_force_closure",
    "is_parallel_opposition",
    "moment_law",
    "moment_residual",
    "null_space_law",
    "random_starts",
    "required_friction",
    "residuals",
    "rotate_basis",
    "simulate",
    "switching_law",
    "tangent_basis",
    "virtual_contacts",
    "with_escape",
]
