"""Switching grasp controller, eq. (18): u̇_a = u̇_f + N_a u̇_m."""

from __future__ import annotations

from types import MappingProxyType

from controllers._linalg import Array, rowdot
from controllers._terms import force_term, moment_term
from controllers.contacts import Contacts
from controllers.law_spec import LawSpec
from controllers.opposition import PARALLEL_TOL, with_escape

#: Default switching threshold on |f| (dimensionless: f is a sum of unit normals).
BETA = 1e-3


def switching_law(
    contacts: Contacts,
    *,
    beta: float = BETA,
    escape: bool = True,
    parallel_tol: float = PARALLEL_TOL,
) -> Array:
    """Eq. (18): u̇_a = u̇_f + N_a u̇_m with N_a = 1 if |f| <= β, else 0.

    u̇_f is eq. (3) and u̇_m is eq. (6). The paper's displayed definition of N_a has the two
    cases swapped (it reads "1 if |f| > β"); its text and the proof of Theorem 4 use
    N_a = 0 for |f| > β and N_a = 1 for |f| <= β, which is what is implemented: the moment law
    runs only near force equilibrium. ``escape`` applies eq. (5). Returns (..., k, 3).
    ``parallel_tol``: the sine below which normals count as parallel (Definition 2).
    """
    f, v_f = force_term(contacts)
    _, v_m = moment_term(contacts)
    if f.ndim == 1:  # a single contact set
        v = v_f + v_m if float(f @ f) <= beta * beta else v_f
    else:
        on = rowdot(f, f) <= beta * beta
        v = v_f + on[..., None, None] * v_m
    return with_escape(contacts, v, escape, parallel_tol=parallel_tol)


#: On sensed contacts |f| rarely falls below the kinematic default of 1e-3 (the normals carry
#: sensing noise of about a degree), so the moment term would never switch on; a closed loop
#: runs eq. (18) with β = 0.05, the trial's convergence tolerance on |f|.
CLOSED_LOOP_BETA = 0.05


def _phase(contacts: Contacts, params) -> str:
    f, _ = force_term(contacts)
    beta = float(params.get("beta", BETA))
    return "switching: force + moment" if float(f @ f) <= beta * beta else "switching: force"


SPEC = LawSpec(
    "switching",
    "eq. 18",
    switching_law,
    closed_loop_params=MappingProxyType({"beta": CLOSED_LOOP_BETA}),
    phase=_phase,
)
