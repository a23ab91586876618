"""The friction-aware end of the grasp (beyond the paper; docs/design.md section 10).

The paper's laws stop only at a zero of the frictionless residuals of eqs. (1)-(2),
f = Σ n_i = 0 and m = Σ (r_i − c) × n_i = 0. On a tapered wall (a cone frustum: a paper cup, a
flower pot) no two side normals are opposite, so f ≠ 0 everywhere on the side and eq. (25)
slides on until something else stops it. A person holds such a cup at once: two pads at the
same height on opposite sides, each force inside its friction cone.

:func:`required_friction` is the smallest pad friction coefficient μ for which the contacts admit
zero net wrench, Σ f_i = 0 and Σ r_i × f_i = 0, with every force in its Coulomb cone
|f_t,i| <= μ f_n,i (f_n,i along −n_i) and a positive squeeze Σ f_n,i = 1. For two contacts it
has a closed form (the forces lie on the line between the contacts); for k >= 3 it is a
bisection over a linear program with linearised (inscribed polygonal) cones. The frictionless
fixed points of the paper (f = 0, m = 0 on a convex object: the normals balance with no
friction at all) have μ = 0.

:func:`friction_end_law` runs eq. (25) and returns zero velocities once the contacts admit that
equilibrium under the ASSUMED pad friction ``pad_friction``; :func:`friction_law` does the same
for any law's :class:`~controllers.law_spec.LawSpec`. The assumed μ is a controller parameter,
an assumption about the robot's own rubber pads, not knowledge of the object's friction.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np
from scipy.optimize import linprog

from controllers._linalg import Array, cross, rowdot
from controllers.approx_null_space_law import DAMPING, RCOND, approx_null_space_law
from controllers.approx_null_space_law import SPEC as APPROX_NULL_SPACE
from controllers.contacts import Contacts
from controllers.force_closure import contact_wrenches
from controllers.law_spec import Law, LawSpec
from controllers.opposition import PARALLEL_TOL, is_parallel_opposition

#: The assumed pad friction: tan 16.7°. Dry rubber on paper, cardboard, glazed ceramic, glass or
#: the common plastics measures about 0.5-1.0; 0.3 leaves that margin for dust, a film of water
#: or oil, a polished or waxed surface, and the pads' wear, so a grasp accepted under it still
#: holds on the slippery end of everyday objects (and the MJCF pads' μ = 1.0 is far above it).
PAD_FRICTION = 0.3
#: Edges of the inscribed polygonal cones for k >= 3 (relative error 1 − cos(π/64) = 0.12 %).
EDGES = 64
#: Bisection tolerance on the cone's half-angle arctan μ (radians), k >= 3.
ANGLE_TOL = 1e-9
#: The largest half-angle tried, π/2 − 1e-7 (μ = 1e7): no equilibrium there means +inf.
MAX_ANGLE = 0.5 * math.pi - 1e-7
#: The phase a closed loop records while the law holds (zero velocities).
HOLDING = "friction end: holding"


def _pair_friction(r: Array, n: Array) -> Array:
    """Closed form for two contacts, batched: r, n (..., 2, 3) -> μ (...,).

    Σ f = 0 gives f_2 = −f_1, then Σ r × f = (r_1 − r_2) × f_1 = 0, so f_1 = a u with
    u = (r_2 − r_1)/|r_2 − r_1|. With a > 0 the pads squeeze (f_1 along u, f_2 along −u), with
    a < 0 they spread. Contact i's cone holds its force iff the angle θ_i between −n_i and the
    force's direction has tan θ_i <= μ (θ_i < 90°), so μ = min over the sign of max_i tan θ_i,
    +inf when for both signs some θ_i >= 90°. tan θ_i = |n_i × u| / cos θ_i keeps the
    antipodal end (θ → 0) exact. Coincident points: f_1 = −f_2 along any w, the best w bisects
    −n_1 and n_2, μ = tan(½ ∠(−n_1, n_2)) = |n_1 × n_2| / (1 − n_1 · n_2).
    """
    d = r[..., 1, :] - r[..., 0, :]
    dist = np.linalg.norm(d, axis=-1)
    scale = 1.0 + np.abs(r).max(axis=(-2, -1))
    apart = dist > 1e-12 * scale
    u = d / np.where(apart, dist, 1.0)[..., None]
    n1, n2 = n[..., 0, :], n[..., 1, :]
    s1 = np.linalg.norm(cross(n1, u), axis=-1)
    s2 = np.linalg.norm(cross(n2, u), axis=-1)
    c1, c2 = -rowdot(n1, u), rowdot(n2, u)  # cos θ_i when squeezing (a > 0)
    with np.errstate(divide="ignore", invalid="ignore"):

        def tan(s: Array, c: Array) -> Array:
            return np.where(c > 0.0, s / np.where(c > 0.0, c, 1.0), np.inf)

        squeeze = np.maximum(tan(s1, c1), tan(s2, c2))
        spread = np.maximum(tan(s1, -c1), tan(s2, -c2))
        den = 1.0 - rowdot(n1, n2)
        sin12 = np.linalg.norm(cross(n1, n2), axis=-1)
        touching = np.where(den > 0.0, sin12 / np.where(den > 0.0, den, 1.0), np.inf)
    return np.where(apart, np.minimum(squeeze, spread), touching)


def _one_pair_friction(r: Array, n: Array) -> float:
    """:func:`_pair_friction` for one pair (2, 3) in plain floats (a control tick's cost)."""
    (x1, y1, z1), (x2, y2, z2) = r.tolist()
    (a1, b1, c1), (a2, b2, c2) = n.tolist()
    dx, dy, dz = x2 - x1, y2 - y1, z2 - z1
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist <= 1e-12 * (1.0 + max(abs(v) for v in (x1, y1, z1, x2, y2, z2))):
        den = 1.0 - (a1 * a2 + b1 * b2 + c1 * c2)
        sx, sy, sz = b1 * c2 - c1 * b2, c1 * a2 - a1 * c2, a1 * b2 - b1 * a2
        return math.sqrt(sx * sx + sy * sy + sz * sz) / den if den > 0.0 else math.inf
    ux, uy, uz = dx / dist, dy / dist, dz / dist

    def sine(a: float, b: float, c: float) -> float:
        sx, sy, sz = b * uz - c * uy, c * ux - a * uz, a * uy - b * ux
        return math.sqrt(sx * sx + sy * sy + sz * sz)

    s1, s2 = sine(a1, b1, c1), sine(a2, b2, c2)
    k1, k2 = -(a1 * ux + b1 * uy + c1 * uz), a2 * ux + b2 * uy + c2 * uz
    squeeze = max(s1 / k1, s2 / k2) if k1 > 0.0 and k2 > 0.0 else math.inf
    spread = max(s1 / -k1, s2 / -k2) if k1 < 0.0 and k2 < 0.0 else math.inf
    return min(squeeze, spread)


def _separated(n: Array, angle: float) -> bool:
    """A quick proof of infeasibility: with w = f/|f| (f = Σ n_i, eq. 1), every force in the
    cone of half-angle α at contact i has w · f_i <= λ_i (−cos α n_i·w + sin α |P_i w|); when
    that bound is negative at every contact, Σ f_i has a negative w-component and cannot
    vanish. (The inscribed cones lie inside, so this holds for them too.)"""
    f = n.sum(axis=0)
    norm = math.sqrt(float(f @ f))
    if norm < 1e-9:
        return False
    c = n @ (f / norm)
    bound = -math.cos(angle) * c + math.sin(angle) * np.sqrt(np.maximum(1.0 - c * c, 0.0))
    return bool(bound.max() < -1e-12)


_LAST: list = [None, False]


def _feasible(r: Array, n: Array, angle: float, edges: int) -> bool:
    """Whether one contact set (k, 3) admits Σ f = 0, Σ r × f = 0, Σ f_n = cos α Σ λ > 0 with
    every force in the inscribed ``edges``-gon of the cone of half-angle α = ``angle`` (an LP
    over the primitive wrenches of :func:`controllers.force_closure.contact_wrenches`, after the
    quick rejection :func:`_separated`; the last answer is kept, as a closed loop asks the
    law and then its phase about the same contacts)."""
    key = (r.tobytes(), n.tobytes(), angle, edges)
    if _LAST[0] == key:
        return _LAST[1]
    if _separated(n, angle):
        ok = False
    else:
        if angle <= 0.0:
            w = contact_wrenches(r, n, 0.0)
        else:
            w = contact_wrenches(r, n, math.tan(angle), edges=edges) * math.cos(angle)
        a_eq = np.vstack((w.T, np.ones(w.shape[0])))
        b_eq = np.zeros(7)
        b_eq[6] = 1.0
        res = linprog(
            np.zeros(w.shape[0]), A_eq=a_eq, b_eq=b_eq, bounds=(0.0, None), method="highs"
        )
        ok = res.status == 0
    _LAST[0], _LAST[1] = key, ok
    return ok


def _lp_friction(r: Array, n: Array, edges: int) -> float:
    """Bisection on α = arctan μ over :func:`_feasible` for one contact set; the feasible end."""
    if _feasible(r, n, 0.0, edges):
        return 0.0
    if not _feasible(r, n, MAX_ANGLE, edges):
        return math.inf
    lo, hi = 0.0, MAX_ANGLE
    while hi - lo > ANGLE_TOL:
        mid = 0.5 * (lo + hi)
        if _feasible(r, n, mid, edges):
            hi = mid
        else:
            lo = mid
    return math.tan(hi)


def required_friction(contacts: Contacts, *, edges: int = EDGES) -> float | Array:
    """The smallest pad friction μ for which the contacts admit zero net wrench in friction
    cones with a positive squeeze (beyond the paper; docs/design.md section 10).

    The frictionless equilibrium of eqs. (1)-(2) (f = Σ n_i = 0, m = 0) is the case μ = 0.
    Two contacts: the closed form tan(max_i ∠(−n_i, ±(r_j − r_i))), exact (see
    :func:`_pair_friction`); 0 for antipodal contacts, tan β for a pair at equal height on a
    frustum whose walls are β off vertical. k >= 3: bisection on arctan μ over an LP with
    inscribed ``edges``-gon cones, which is conservative: μ* <= result <= μ*/cos(π/edges) (+ the
    LP's feasibility tolerance 1e-7 and the bisection's 1e-9 rad), 0.12 % for 64 edges.
    +inf when no μ does (e.g. all forces would push the same way: contacts on one flat face).

    A single contact set gives a float; batched contacts (..., k, 3) an array (k >= 3 in a loop).
    """
    r, n = contacts.positions, contacts.normals
    if contacts.k == 2:
        if r.ndim == 2:
            return _one_pair_friction(r, n)
        return _pair_friction(r, n)
    if r.ndim == 2:
        return _lp_friction(r, n, edges)
    flat_r, flat_n = r.reshape(-1, *r.shape[-2:]), n.reshape(-1, *n.shape[-2:])
    out = np.array([_lp_friction(a, b, edges) for a, b in zip(flat_r, flat_n, strict=True)])
    return out.reshape(r.shape[:-2])


def admits_equilibrium(
    contacts: Contacts, pad_friction: float = PAD_FRICTION, *, edges: int = EDGES
) -> bool | Array:
    """Whether ``required_friction(contacts) <= pad_friction``: the two-contact closed form, or
    for k >= 3 one LP at μ = ``pad_friction`` (inscribed cones, so a True holds for the true
    cones). Boolean of the batch shape (a plain bool for one contact set)."""
    if pad_friction < 0:
        raise ValueError(f"pad_friction must be >= 0; got {pad_friction}")
    r, n = contacts.positions, contacts.normals
    if contacts.k == 2:
        if r.ndim == 2:
            return _one_pair_friction(r, n) <= pad_friction
        return _pair_friction(r, n) <= pad_friction
    angle = math.atan(pad_friction)
    if r.ndim == 2:
        return _feasible(r, n, angle, edges)
    flat_r, flat_n = r.reshape(-1, *r.shape[-2:]), n.reshape(-1, *n.shape[-2:])
    ok = np.array([_feasible(a, b, angle, edges) for a, b in zip(flat_r, flat_n, strict=True)])
    return ok.reshape(r.shape[:-2])


def _stopped(contacts: Contacts, pad_friction: float, escape: bool, parallel_tol: float) -> Array:
    """Where the law holds: the equilibrium is admitted and (with ``escape``) the contacts are
    not in parallel opposition (Definition 2's escape, eq. 5, keeps precedence, as in
    :meth:`LawSpec.mode`)."""
    hold = np.asarray(admits_equilibrium(contacts, pad_friction))
    if escape and np.any(hold):
        hold = hold & ~np.asarray(is_parallel_opposition(contacts, parallel_tol=parallel_tol))
    return hold


def _hold(velocities: Array, stopped: Array) -> Array:
    if not np.any(stopped):
        return velocities
    return np.where(stopped[..., None, None], 0.0, velocities)


def friction_end_law(
    contacts: Contacts,
    *,
    pad_friction: float = PAD_FRICTION,
    damping: float = DAMPING,
    rcond: float = RCOND,
    escape: bool = True,
    parallel_tol: float = PARALLEL_TOL,
) -> Array:
    """Eq. (25) with a friction-aware end (beyond the paper): zero velocities once
    ``required_friction(contacts) <= pad_friction``, else eq. (25)'s u̇_f + N(Ĵ_f) u̇_m.

    ``pad_friction``: the ASSUMED friction of the robot's own pads (:data:`PAD_FRICTION`), not
    the object's. The other parameters are eq. (25)'s (:func:`approx_null_space_law`), the eq. (5)
    escape included, which keeps precedence over the stop in parallel opposition. Returns
    (..., k, 3).
    """
    v = approx_null_space_law(
        contacts, damping=damping, rcond=rcond, escape=escape, parallel_tol=parallel_tol
    )
    return _hold(v, _stopped(contacts, pad_friction, escape, parallel_tol))


def _end_of(defaults: Mapping[str, float | bool]):
    """The spec's ``end``: the law holds (:func:`_stopped`, with the law's own ``escape`` and
    ``parallel_tol`` unless the caller's parameters give them)."""

    def end(contacts: Contacts, params: Mapping[str, float | bool]) -> bool:
        mu = float(params.get("pad_friction", defaults.get("pad_friction", PAD_FRICTION)))
        escape = bool(params.get("escape", defaults.get("escape", False)))
        tol = float(params.get("parallel_tol", defaults.get("parallel_tol", PARALLEL_TOL)))
        return bool(_stopped(contacts, mu, escape, tol))

    return end


def _phase_of(inner: LawSpec, end):
    """The spec's ``phase``: :data:`HOLDING` where its ``end`` holds, else the law's own."""

    def phase(contacts: Contacts, params: Mapping[str, float | bool]) -> str | None:
        if end(contacts, params):
            return HOLDING
        return inner.phase(contacts, params)

    return phase


def friction_law(
    spec: LawSpec = APPROX_NULL_SPACE,
    *,
    name: str | None = None,
    pad_friction: float = PAD_FRICTION,
) -> LawSpec:
    """A spec of ``spec``'s law with the friction-aware end (beyond the paper): its velocities
    until ``required_friction(contacts) <= pad_friction`` (the keyword the new law adds, default
    ``pad_friction``), zero velocities from there on; phase :data:`HOLDING` when stopped.

    The wrapped law takes ``spec.law``'s parameters plus ``pad_friction`` (its signature says
    so); with ``escape`` (when the law has it) Definition 2's escape keeps precedence. Name:
    ``name`` or ``friction_end_<spec.name>``; curvature and closed-loop parameters are the law's.
    """
    inner: Law = spec.law
    signature = inspect.signature(inner)
    if "pad_friction" in signature.parameters:
        raise ValueError(f"the {spec.name} law has a pad_friction parameter of its own")
    defaults = {
        p.name: p.default
        for p in signature.parameters.values()
        if p.default is not inspect.Parameter.empty
    }

    def law(contacts: Contacts, /, *, pad_friction: float = pad_friction, **params) -> Array:
        v = inner(contacts, **params)
        escape = bool(params.get("escape", defaults.get("escape", False)))
        tol = float(params.get("parallel_tol", defaults.get("parallel_tol", PARALLEL_TOL)))
        return _hold(v, _stopped(contacts, pad_friction, escape, tol))

    params = list(signature.parameters.values())
    extra = inspect.Parameter(
        "pad_friction", inspect.Parameter.KEYWORD_ONLY, default=pad_friction, annotation=float
    )
    at = next(
        (i for i, p in enumerate(params) if p.kind is inspect.Parameter.VAR_KEYWORD), len(params)
    )
    law.__signature__ = signature.replace(parameters=[*params[:at], extra, *params[at:]])
    label = name or f"friction_end_{spec.name}"
    end = _end_of({**defaults, "pad_friction": pad_friction})
    law.__name__ = law.__qualname__ = label
    law.__doc__ = f"{spec.name} ({spec.equation}) with the friction-aware end (beyond the paper)."
    return LawSpec(
        label,
        "beyond the paper",
        law,
        needs_curvature=spec.needs_curvature,
        closed_loop_params=MappingProxyType(dict(spec.closed_loop_params)),
        phase=_phase_of(spec, end),
        end=end,
    )


_END = _end_of({"pad_friction": PAD_FRICTION, "escape": True, "parallel_tol": PARALLEL_TOL})
SPEC = LawSpec(
    "friction_end",
    "beyond the paper",
    friction_end_law,
    phase=_phase_of(APPROX_NULL_SPACE, _END),
    end=_END,
)
