"""The friction-aware end of the grasp (controllers/friction_end.py, docs/design.md section 10).

Hand-computed expectations: the two-contact closed form μ = tan(max_i ∠(−n_i, ±(r_j − r_i)))
is exact (1e-12); the k >= 3 bisection over inscribed 64-gon cones is conservative,
μ* <= result <= μ*/cos(π/64) (0.12 %), plus the LP's feasibility tolerance (1e-6 here).
The simulator statistics are over several random starts, with margins stated at each assert.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import controllers.friction_end as friction_end_module
from controllers import (
    LAW_SPECS,
    LAWS,
    Contacts,
    Cylinder,
    Ellipsoid,
    Frustum,
    Sphere,
    admits_equilibrium,
    approx_null_space_law,
    friction_end_law,
    friction_law,
    random_starts,
    required_friction,
    simulate,
)
from controllers.force_law import SPEC as FORCE
from controllers.friction_end import EDGES, HOLDING, PAD_FRICTION, _lp_friction, _separated

#: The LP's bound: μ* <= result <= μ*/cos(π/EDGES), plus the feasibility tolerance.
LP_FACTOR = 1.0 / math.cos(math.pi / EDGES)
LP_TOL = 1e-6
CUP = Frustum()  # 6 cm across at the bottom, 9 cm at the top, 11 cm tall
EIGHT = Frustum(0.03, 0.03 + 0.11 * math.tan(math.radians(8.0)), 0.11)  # exactly 8° walls
CYLINDER = Cylinder(0.035, 0.11)
SPHERE = Sphere(0.04)


def _ring(theta: float, radius: float = 1.0, k: int = 3) -> Contacts:
    """k contacts on the sphere at polar angle θ, 360°/k apart (outward normals r/R)."""
    a = 2 * np.pi * np.arange(k) / k
    n = np.stack(
        (np.sin(theta) * np.cos(a), np.sin(theta) * np.sin(a), np.full(k, np.cos(theta))), 1
    )
    return Contacts(radius * n, n)


# -- required_friction --------------------------------------------------------------------------


def test_antipodal_pairs_need_no_friction():
    """The paper's converged grasp (f = 0, m = 0): μ = 0 on the sphere, the cylinder's side,
    an ellipsoid's axis ends."""
    p = np.array([0.3, -0.5, 0.8])
    p /= np.linalg.norm(p)
    assert required_friction(SPHERE.contacts(0.04 * np.array([p, -p]))) <= 1e-12
    pair = np.array([CYLINDER.side_point(0.01, 0.7), CYLINDER.side_point(0.01, 0.7 + np.pi)])
    assert required_friction(CYLINDER.contacts(pair)) <= 1e-12
    ell = Ellipsoid((0.6, 0.8, 1.0))
    assert required_friction(ell.contacts(np.array([[0, 0, 1.0], [0, 0, -1.0]]))) == 0.0


def test_a_pair_on_the_tapered_wall_needs_tan_beta():
    """Equal height, opposite sides: the chord is horizontal, each normal is β below it, so
    μ = tan β: the cup's (b − a)/H = 0.015/0.11 = 0.13636, the 8° frustum's tan 8° = 0.14054."""
    for surf, expected in ((CUP, 0.015 / 0.11), (EIGHT, math.tan(math.radians(8.0)))):
        for z, phi in ((0.0, 0.0), (-0.03, 1.1), (0.035, 4.0)):
            c = surf.contacts(np.array([surf.side_point(z, phi), surf.side_point(z, phi + np.pi)]))
            assert abs(required_friction(c) - expected) <= 1e-12
            # the frictionless residual is what eq. 25 cannot cancel there: f = −2 sin β e_z
            assert np.allclose(c.normals.sum(0), [0, 0, -2 * math.sin(surf.wall_angle)])
    assert abs(math.tan(EIGHT.wall_angle) - 0.1405408) < 1e-7


def test_a_tilted_pair_needs_the_tangent_of_its_tilt():
    """Cylinder, opposite azimuths, heights Δz apart: horizontal normals, chord tilted by
    γ = atan(Δz / 2R), μ = tan γ = Δz / 2R. Sphere, central angle ψ: μ = tan((π − ψ)/2)."""
    r = CYLINDER.top_radius
    for dz in (0.002, 0.01, 0.03):
        pair = np.array(
            [CYLINDER.side_point(-dz / 2, 0.3), CYLINDER.side_point(dz / 2, 0.3 + np.pi)]
        )
        assert abs(required_friction(CYLINDER.contacts(pair)) - dz / (2 * r)) <= 1e-12
    for psi in np.radians([170.0, 150.0, 120.0, 60.0]):
        n = np.array([[1.0, 0, 0], [math.cos(psi), math.sin(psi), 0]])
        mu = required_friction(SPHERE.contacts(0.04 * n))
        assert abs(mu - math.tan((np.pi - psi) / 2)) <= 1e-12


def test_pairs_that_cannot_squeeze_need_infinite_friction():
    """Two contacts on one flat face (the chord in the tangent plane, 90° from −n): +inf;
    coincident points with equal normals: +inf; coincident and opposite: 0."""
    n = np.array([[0, 0, 1.0], [0, 0, 1.0]])
    assert required_friction(Contacts([[0, 0, 0], [1.0, 0, 0]], n)) == math.inf
    assert required_friction(Contacts([[0, 0, 0], [0, 0, 0]], n)) == math.inf
    assert required_friction(Contacts([[0, 0, 0], [0, 0, 0]], [[0, 0, 1.0], [0, 0, -1.0]])) == 0


def test_three_contacts_on_a_ring():
    """Three contacts 120° apart at polar angle θ on a sphere: by the symmetry, the forces are
    horizontal and radial, 90° − θ from −n_i, so μ = tan(90° − θ) = cot θ: 0 on the equator,
    1 at 45°, √3 at 30° (all on one half: more than any rubber pad), within the LP bound."""
    assert required_friction(_ring(np.pi / 2)) == 0.0
    for theta in np.radians([70.0, 45.0, 30.0]):
        mu, exact = required_friction(_ring(theta, 0.05)), 1.0 / math.tan(theta)
        assert exact - LP_TOL <= mu <= exact * LP_FACTOR + LP_TOL
    assert required_friction(_ring(math.radians(30.0))) > 1.7
    flat = Contacts([[0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]], [[0, 0, 1.0]] * 3)
    assert required_friction(flat) == math.inf


def test_the_lp_agrees_with_the_closed_form():
    """For pairs (10 random on an ellipsoid) the k >= 3 method on the same pair is within its
    bound of the exact closed form; batched and single evaluations agree."""
    ell = Ellipsoid((0.6, 0.8, 1.0))
    pts = ell.sample(np.random.default_rng(5), (10, 2))
    batched = required_friction(ell.contacts(pts))  # the array form equals the per-pair floats
    assert np.allclose(batched, [required_friction(ell.contacts(p)) for p in pts], rtol=1e-12)
    for p in pts:
        c = ell.contacts(p)
        exact, lp = required_friction(c), _lp_friction(c.positions, c.normals, EDGES)
        if math.isinf(exact):
            assert math.isinf(lp) or lp > 1e6
        else:
            assert exact * (1 - 1e-6) - LP_TOL <= lp <= exact * LP_FACTOR + LP_TOL


def test_admitted_equilibrium_is_monotone_in_the_cone():
    """A grasp admitted at μ is admitted at every larger μ (the cones only grow), and the
    boundary is required_friction: 8 random 3-contact sets on a capsule-like ellipsoid."""
    ell = Ellipsoid((0.5, 0.5, 1.0))
    grid = [0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.2, 2.0, 5.0]
    for p in ell.sample(np.random.default_rng(11), (8, 3)):
        c = ell.contacts(p)
        ok = [admits_equilibrium(c, mu) for mu in grid]
        assert ok == sorted(ok)  # False ... False True ... True
        mu = required_friction(c)
        if 1e-3 < mu < 10:
            assert admits_equilibrium(c, mu * 1.01) and not admits_equilibrium(c, mu * 0.99)
    # the quick rejection (all cones on one side of f) agrees with the LP: contacts near the
    # top of a sphere, where f points up and every cone of μ = 0.3 points down along it
    cap = _ring(math.radians(20.0))
    assert _separated(cap.normals, math.atan(0.3)) and not admits_equilibrium(cap, 0.3)
    assert not _separated(cap.normals, math.atan(5.0)) and admits_equilibrium(cap, 5.0)


def test_the_quick_rejection_holds_when_the_normals_nearly_cancel():
    """Three contacts 120° apart at polar angle θ = acos 0.3: f = Σ n_i = 0.9 ẑ, shorter than a
    normal, and each normal has c = n_i · f/|f| = 0.3, so the quick rejection's bound
    (−c + μ √(1 − c²)) / √(1 + μ²) is −0.01324 at μ = 0.3 (infeasible without an LP) and
    +0.00501 at μ = 0.32 (no proof). The exact need is cot θ = 0.3 / √0.91 = 0.31449: not
    admitted at 0.3, admitted at 0.32 (above the LP's bound 0.31486)."""
    ring = _ring(math.acos(0.3), 0.05)
    assert _separated(ring.normals, math.atan(0.3)) and not admits_equilibrium(ring, 0.3)
    assert not _separated(ring.normals, math.atan(0.32)) and admits_equilibrium(ring, 0.32)
    exact = 0.3 / math.sqrt(0.91)
    assert exact - LP_TOL <= required_friction(ring) <= exact * LP_FACTOR + LP_TOL


def test_a_contact_that_carries_no_load_leaves_the_need_at_zero():
    """An antipodal pair across x (r = ±0.05 x̂, n = ±x̂) and a third contact on the same
    sphere at n_3 = (0, 0.6, 0.8): forces 1/2 along ∓x̂ at the pair and none at the third
    balance without friction, so μ = 0 exactly. f = n_3 is square to the pair's normals: the
    quick rejection's bound at μ = 0 is 0 there, which proves nothing."""
    n = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.6, 0.8]])
    c = Contacts(0.05 * n, n)
    assert not _separated(c.normals, 0.0)
    assert required_friction(c) == 0.0 and admits_equilibrium(c, 0.0)


def test_the_law_and_its_end_about_the_same_contacts_solve_one_lp(monkeypatch):
    """A closed loop asks the law, then its end and its phase, about the same contacts: one LP
    for the three (the last answer is kept); another pad friction is a new question. Three
    contacts at polar angle 80° (μ = cot 80° = 0.176, no quick rejection at 0.3 or 1)."""
    ring = _ring(math.radians(80.0), 0.07)
    admits_equilibrium(ring, 0.5)  # whatever was asked before
    solve, calls = friction_end_module.linprog, []

    def counting(*args, **kwargs):
        calls.append(args)
        return solve(*args, **kwargs)

    monkeypatch.setattr(friction_end_module, "linprog", counting)
    assert np.array_equal(friction_end_law(ring), np.zeros((3, 3)))
    spec = LAW_SPECS["friction_end"]
    assert spec.ended(ring, {}) and spec.mode(ring, {}) == HOLDING
    assert len(calls) == 1
    assert admits_equilibrium(ring, 1.0)
    assert len(calls) == 2


def test_batched_sets_of_three_give_each_set_its_own_answer():
    """Rings of three at polar angles 90°, 45°, 30° (μ = cot θ: 0, 1, √3) and three contacts on
    one flat face (+inf), as one batch of three and as a (2, 2) batch: each set's own need
    (within the LP's bound) and, at μ = 0.3 and 1.01, its own verdict; a single set gives a
    plain float and a plain bool."""
    exact = {90.0: 0.0, 45.0: 1.0, 30.0: math.sqrt(3.0)}
    sets = [_ring(math.radians(theta), 0.05) for theta in exact]
    flat = Contacts([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], [[0, 0, 1.0]] * 3)
    row = Contacts(np.stack([c.positions for c in sets]), np.stack([c.normals for c in sets]))
    mu = required_friction(row)
    assert mu.shape == (3,)
    for value, need in zip(mu, exact.values(), strict=True):
        assert need - LP_TOL <= value <= need * LP_FACTOR + LP_TOL
    grid = [[sets[0], sets[1]], [sets[2], flat]]
    square = Contacts(
        np.array([[c.positions for c in r] for r in grid]),
        np.array([[c.normals for c in r] for r in grid]),
    )
    mu = required_friction(square)
    assert mu.shape == (2, 2) and mu[0, 0] == 0.0 and mu[1, 1] == math.inf
    assert 1.0 - LP_TOL <= mu[0, 1] <= LP_FACTOR + LP_TOL
    assert math.sqrt(3.0) - LP_TOL <= mu[1, 0] <= math.sqrt(3.0) * LP_FACTOR + LP_TOL
    np.testing.assert_array_equal(admits_equilibrium(square, 0.3), [[True, False], [False, False]])
    np.testing.assert_array_equal(admits_equilibrium(square, 1.01), [[True, True], [False, False]])
    np.testing.assert_array_equal(admits_equilibrium(row, 1.01), [True, True, False])
    assert type(required_friction(sets[1])) is float
    assert type(admits_equilibrium(sets[1], 1.01)) is bool


def test_frictionless_pads_admit_the_frictionless_grasps():
    """An antipodal pair across x (r = ±0.04 x̂, n = ±x̂) needs μ = 0 exactly, and pads of
    μ = 0 admit it, alone and in a batch (the boundary is admitted); a negative pad friction is
    refused, with its value in the message."""
    n = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    pair = Contacts(0.04 * n, n)
    assert required_friction(pair) == 0.0 and admits_equilibrium(pair, 0.0) is True
    both = Contacts(np.stack([0.04 * n, 0.06 * n]), np.stack([n, n]))
    np.testing.assert_array_equal(admits_equilibrium(both, 0.0), [True, True])
    with pytest.raises(ValueError, match=r"^pad_friction must be >= 0; got -0.1$"):
        admits_equilibrium(pair, -0.1)


# -- the law -------------------------------------------------------------------------------------


def test_the_law_stops_below_the_threshold_and_is_eq25_above():
    """Zero velocities once required_friction <= pad_friction, eq. 25's velocities (exactly)
    otherwise; batched sets mix both; the registry knows it."""
    pair = np.array([CUP.side_point(0.0, 0.0), CUP.side_point(0.0, np.pi)])
    held = CUP.contacts(pair, curvature=False)  # μ = 0.136
    assert np.array_equal(friction_end_law(held), np.zeros((2, 3)))
    assert np.array_equal(friction_end_law(held, pad_friction=0.13), approx_null_space_law(held))
    assert np.abs(approx_null_space_law(held)).max() > 0.1  # eq. 25 would slide on
    off = CUP.contacts(np.array([CUP.side_point(0.0, 0.0), CUP.side_point(0.0, 2.0)]), False)
    assert required_friction(off) > PAD_FRICTION
    assert np.array_equal(friction_end_law(off), approx_null_space_law(off))
    both = Contacts(
        np.stack((held.positions, off.positions)), np.stack((held.normals, off.normals))
    )
    v = LAWS["friction_end"](both)
    assert np.array_equal(v[0], np.zeros((2, 3))) and np.array_equal(
        v[1], approx_null_space_law(off)
    )
    spec = LAW_SPECS["friction_end"]
    assert (spec.equation, spec.needs_curvature) == ("beyond the paper", False)
    assert spec.mode(held, {}) == HOLDING and spec.mode(off, {}) == "friction_end"
    assert spec.mode(held, {"pad_friction": 0.1}) == "friction_end"
    LAW_SPECS.check_params("friction_end", {"pad_friction": 0.5, "damping": 0.1})
    # Its own end of the grasp (LawSpec.ended, what a closed loop counts as converged) is
    # exactly where it holds: below the threshold, not in parallel opposition.
    assert spec.ended(held, {}) and not spec.ended(off, {})
    assert not spec.ended(held, {"pad_friction": 0.13})
    assert not LAW_SPECS["approx_null_space"].ended(held, {})
    # three contacts: the LP at μ = pad_friction
    ring = _ring(math.radians(80.0))  # μ = cot 80° = 0.176
    assert np.array_equal(friction_end_law(ring), np.zeros((3, 3)))
    assert np.array_equal(friction_end_law(ring, pad_friction=0.15), approx_null_space_law(ring))


def test_the_law_passes_damping_and_rcond_to_eq25():
    """Where it does not hold (pad friction 0; two contacts across x at heights ±0.01, normals
    x̂ and 0.1 rad from −x̂, μ = 0.27), the law is eq. (25) with the damping and cut-off it is
    given: A's smallest eigenvalue 1 − cos 0.1 = 0.005 is 0.25 % of its largest (2), so a
    cut-off of 0.1 (1 %) drops it and 1e-10 keeps it; the three settings give velocities at
    least 1.3e-3 apart."""
    c = Contacts(
        [[0.04, 0.0, 0.01], [-0.04, 0.0, -0.01]],
        [[1.0, 0.0, 0.0], [-math.cos(0.1), math.sin(0.1), 0.0]],
    )
    runs = []
    for params in ({"damping": 0.05}, {"damping": 0.0}, {"damping": 0.0, "rcond": 0.1}):
        v = friction_end_law(c, pad_friction=0.0, **params)
        np.testing.assert_array_equal(v, approx_null_space_law(c, **params))
        runs.append(v)
    for a, b in ((0, 1), (0, 2), (1, 2)):
        assert np.abs(runs[a] - runs[b]).max() > 1e-3


def _tilted_pair(mu: float) -> Contacts:
    """Two contacts on the cylinder's side, opposite, whose chord needs friction ``mu``
    (heights 2 R μ apart: see the tilted pair above)."""
    dz = 2 * CYLINDER.top_radius * mu
    pair = np.array([CYLINDER.side_point(-dz / 2, 0.3), CYLINDER.side_point(dz / 2, 0.3 + np.pi)])
    return CYLINDER.contacts(pair)


def test_friction_law_wraps_any_spec():
    """friction_law(spec): the law's parameters plus pad_friction, its velocities or zero."""
    spec = friction_law(FORCE, pad_friction=0.2)
    assert spec.name == "friction_end_force" and spec.equation == "beyond the paper"
    params = inspect.signature(spec.law).parameters
    assert params["pad_friction"].default == 0.2 and "escape" in params
    held = CUP.contacts(np.array([CUP.side_point(0.0, 0.0), CUP.side_point(0.0, np.pi)]), False)
    assert np.array_equal(spec.law(held), np.zeros((2, 3)))
    assert np.array_equal(spec.law(held, pad_friction=0.1), FORCE.law(held))
    assert spec.mode(held, {}) == HOLDING
    assert spec.ended(held, {}) and not spec.ended(held, {"pad_friction": 0.1})
    # Its own threshold (0.2) is its phase's and end's default: a pair needing 0.25 slides on.
    assert spec.mode(_tilted_pair(0.25), {}) != HOLDING
    assert not spec.ended(_tilted_pair(0.25), {})
    with pytest.raises(ValueError, match="pad_friction"):
        friction_law(spec)


# -- the kinematic simulator ---------------------------------------------------------------------


def _equal_height_starts(surf: Frustum, n: int, seed: int) -> np.ndarray:
    """n pairs on the side at one height each (as a hand closing level), random azimuths."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-0.04, 0.04, n)
    phi = rng.uniform(0.0, 2 * np.pi, (n, 2))
    return np.array([[surf.side_point(z[i], phi[i, j]) for j in range(2)] for i in range(n)])


def test_on_the_cup_eq25_leaves_the_side_and_the_friction_end_holds_there():
    """12 level starts on the cup's side (eq. 25: 1000 steps, the friction end 300). Eq. 1: both
    side normals have n_z = −sin β, so while both contacts are on the side
    ε_f >= 2 sin² β (= 0.0365): eq. 25 cannot end there
    and no run does (it climbs to the top rim, where a normal turns opposite to the other).
    The friction end stops every run on the side (speed 0) with μ <= 0.3, within 130 steps
    (measured <= 129 on 24 starts)."""
    starts = _equal_height_starts(CUP, 12, seed=3)
    floor = 2 * math.sin(CUP.wall_angle) ** 2
    eq25 = simulate(CUP, starts, "approx_null_space", steps=1000)
    sides = CUP.on_side(eq25.positions).all(axis=-1)  # (T + 1, B)
    assert sides[0].all() and not sides[-1].any()
    assert (eq25.eps_f[sides] >= floor - 1e-12).all()
    held = simulate(CUP, starts, "friction_end", steps=300)
    final = held.final_contacts()
    assert (held.speed[-1] == 0).all() and (held.speed[130:] == 0).all()
    assert CUP.on_side(final.positions).all()
    assert (required_friction(final) <= PAD_FRICTION).all()
    assert (held.eps_f[-1] >= floor - 1e-12).all()  # held where the frictionless law cannot be


@pytest.mark.parametrize(
    ("surf", "steps", "eq25_deg"),
    [(SPHERE, 20, 0.1), (CYLINDER, 1500, 5.0)],
    ids=["sphere", "cylinder"],
)
def test_where_both_can_both_end_antipodal(surf, steps, eq25_deg):
    """Sphere (random starts) and cylinder (side starts), 12 each: eq. 25 ends antipodal within
    ``eq25_deg`` (measured 0.02° on the sphere after 20 steps, 2.9° on the cylinder after
    1500, its slow height alignment), the friction end stopped at an antipodal grasp within
    arctan 0.3 = 16.7°, the cone it assumed; on the cylinder both stay on the side."""
    if isinstance(surf, Frustum):
        starts = surf.sample_side(np.random.default_rng(4), (12, 2))
    else:
        starts = random_starts(surf, 2, 12, seed=4)
    eq25 = simulate(surf, starts, "approx_null_space", steps=steps).final_contacts()
    held_run = simulate(surf, starts, "friction_end", steps=steps)
    held = held_run.final_contacts()
    assert np.degrees(np.arctan(required_friction(eq25))).max() <= eq25_deg
    assert (held_run.speed[-1] == 0).all()
    assert np.degrees(np.arctan(required_friction(held))).max() <= math.degrees(
        math.atan(PAD_FRICTION)
    )
    if isinstance(surf, Frustum):
        assert surf.on_side(eq25.positions).all() and surf.on_side(held.positions).all()


# -- the surface -----------------------------------------------------------------------------------


def test_frustum_surface_is_consistent():
    """Projection is idempotent, normals are the distance gradient, S matches dn along random
    tangents (central differences, 1e-4 away from the C¹ seams), on 500 points of the cup."""
    rng = np.random.default_rng(0)
    x = CUP.sample(rng, (500,))
    assert np.abs(CUP.project(x) - x).max() < 1e-12
    off = CUP.project(x * rng.uniform(0.5, 1.5, (500, 1)))
    assert np.abs(CUP.project(off) - off).max() < 1e-12
    n, s = CUP.normal(x), CUP.shape_operator(x)
    assert np.allclose(np.einsum("kij,kj->ki", s, n), 0.0, atol=1e-12)
    assert np.allclose(s, np.swapaxes(s, -1, -2))
    t = np.cross(n, rng.standard_normal(x.shape))
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    h = 1e-7
    dn = (CUP.normal(CUP.project(x + h * t)) - CUP.normal(CUP.project(x - h * t))) / (2 * h)
    err = np.linalg.norm(dn - np.einsum("kij,kj->ki", s, t), axis=-1)
    assert np.median(err) < 1e-6 and np.mean(err < 1e-4) > 0.97
    side = CUP.sample_side(rng, (200,))
    assert CUP.on_side(side).all()
    assert np.allclose(CUP.normal(side)[:, 2], -math.sin(CUP.wall_angle))
