"""Property-based tests (hypothesis) of the controllers on random convex surfaces and contact sets.

Each example draws a surface (ellipsoid, superellipsoid "rounded box", capsule or sphere with
random size), k = 2..4 contact points on it (from a drawn numpy seed) and, where needed, a rigid
motion or a friction coefficient. The profile is derandomized with a modest number of examples,
so the file runs in a few seconds and CI sees the same examples every run.

Tolerances: every identity checked here is exact in real arithmetic; the laws and residuals are
sums of a few products of O(1) numbers, whose rounding error is measured at <= 1e-15 (a few ulp),
so 1e-12 (relative to the size of the quantities) sits far above the noise and far below any
real error (a dropped term, a wrong sign, a swapped index changes results by O(0.01 .. 1)).
"""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from controllers import (
    LAW_SPECS,
    LAWS,
    Capsule,
    Contacts,
    Ellipsoid,
    Sphere,
    Superellipsoid,
    distribute_velocities,
    eps_f,
    eps_m,
    ferrari_canny,
    force_closure_margin,
    is_force_closure,
    is_parallel_opposition,
    residuals,
    virtual_contacts,
)

PROPERTY = settings(max_examples=40, deadline=None, derandomize=True, database=None)
NAMES = sorted(LAWS)
#: Rounding noise of the identities (measured <= 1e-15 on these O(1) inputs): see the docstring.
TOL = 1e-12

axes = st.tuples(*[st.floats(0.3, 1.5)] * 3)


@st.composite
def surfaces(draw):
    kind = draw(st.sampled_from(["ellipsoid", "box", "capsule", "sphere"]))
    if kind == "ellipsoid":
        return Ellipsoid(draw(axes))
    if kind == "box":
        return Superellipsoid(draw(axes), draw(st.floats(2.5, 8.0)))
    if kind == "capsule":
        return Capsule(draw(st.floats(0.2, 1.0)), draw(st.floats(0.0, 1.0)))
    return Sphere(draw(st.floats(0.3, 2.0)))


@st.composite
def contact_sets(draw, k=None):
    """(surface, contacts with shape operators) with k contacts (2..4 if not given)."""
    surf = draw(surfaces())
    k = draw(st.integers(2, 4)) if k is None else k
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return surf, surf.contacts(surf.sample(rng, (k,)))


@st.composite
def rigid_motions(draw):
    """A random rotation matrix (from a random unit quaternion) and translation."""
    q = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0)] * 4)))
    if np.linalg.norm(q) < 1e-3:
        q = np.array([0.0, 0.0, 0.0, 1.0])
    rot = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
    t = np.array(draw(st.tuples(*[st.floats(-5.0, 5.0)] * 3)))
    return rot, t


def moved(c: Contacts, rot: np.ndarray, t: np.ndarray) -> Contacts:
    """The contact set after the rigid motion x -> R x + t (normals and S rotate)."""
    s = None if c.shape_operators is None else rot @ c.shape_operators @ rot.T
    return Contacts(c.positions @ rot.T + t, c.normals @ rot.T, s)


def call(name: str, c: Contacts, **params):
    return LAWS[name](c, **params)


@PROPERTY
@given(contact_sets(), st.booleans())
def test_every_law_output_is_tangential(case, escape):
    """v_i · n_i = 0 for every law, with and without the eq. (5) escape."""
    _, c = case
    for name in NAMES:
        v = call(name, c, escape=escape)
        assert v.shape == c.positions.shape
        assert np.all(np.isfinite(v))
        scale = 1.0 + np.abs(v).max()
        assert np.abs(np.sum(v * c.normals, axis=-1)).max() <= TOL * scale, name


@PROPERTY
@given(contact_sets())
def test_force_law_never_raises_v(case):
    """Theorem 1: under eq. (3), dV/dt = f · Σ S_i v_i <= 0 (V = ε_f, dn = S dr), exactly, and a
    small projected Euler step does not raise V either."""
    surf, c = case
    v = call("force", c)
    f = c.normals.sum(axis=0)
    dvdt = f @ np.einsum("kij,kj->i", c.shape_operators, v)
    # the derivative is a negative semi-definite quadratic form in P_i f: >= 0 only by rounding
    assert dvdt <= TOL * (1.0 + f @ f)
    # a small step (|dr| <= 1e-4 of the object's size): the first-order decrease dominates,
    # the second-order term is O(h²) and bounded by h² |v|² κ_max² ~ 1e-8 relative
    h = 1e-4 * surf.characteristic_length / max(1.0, np.abs(v).max())
    after = surf.contacts(surf.project(c.positions + h * v))
    before_v, after_v = float(eps_f(c)), float(eps_f(after))
    assert after_v <= before_v + 1e-7 * (1.0 + before_v)


@PROPERTY
@given(contact_sets(), rigid_motions())
def test_residuals_and_laws_are_invariant_under_rigid_motion(case, motion):
    """f' = R f, m' = R m (m about the centroid, so translations drop out), hence ε_f, ε_m and
    Definition 2 are invariant; every law is equivariant: v' = R v."""
    _, c = case
    rot, t = motion
    c2 = moved(c, rot, t)
    f, m = residuals(c)
    f2, m2 = residuals(c2)
    assert np.allclose(f2, rot @ f, atol=TOL * 10)
    # positions up to |t| + 1.5 ~ 10: rounding of r − c is ~1e-15·10
    assert np.allclose(m2, rot @ m, atol=TOL * 100)
    assert abs(float(eps_f(c2)) - float(eps_f(c))) <= TOL * 100
    assert abs(float(eps_m(c2)) - float(eps_m(c))) <= TOL * 1000
    assert bool(is_parallel_opposition(c2)) == bool(is_parallel_opposition(c))
    for name in NAMES:
        v, v2 = call(name, c), call(name, c2)
        assert np.allclose(v2, v @ rot.T, atol=1e-9), name
        assert LAW_SPECS[name].mode(c2, {}) == LAW_SPECS[name].mode(c, {})


@st.composite
def groupings(draw, k: int):
    """A random partition of range(k) into >= 2 non-empty groups (random order)."""
    perm = draw(st.permutations(list(range(k))))
    cuts = sorted(draw(st.sets(st.integers(1, k - 1), min_size=1, max_size=k - 1)))
    bounds = [0, *cuts, k]
    return [list(perm[a:b]) for a, b in itertools.pairwise(bounds)]


@PROPERTY
@given(contact_sets(k=2), st.data())
def test_virtual_fingers_round_trip(case, data):
    """Duplicating each contact into a virtual finger of identical members and combining them
    gives the original contacts back; distributing group velocities and averaging each group's
    members gives the group velocities back; with ``project=True`` each member gets the
    tangential part of its group's velocity at its own normal."""
    _, c = case
    sizes = data.draw(st.tuples(st.integers(1, 3), st.integers(1, 3)))
    k = sum(sizes)
    order = data.draw(st.permutations(list(range(k))))
    owner = np.repeat([0, 1], sizes)[np.argsort(order)]
    groups = [list(np.flatnonzero(owner == g)) for g in (0, 1)]
    phys = Contacts(c.positions[owner], c.normals[owner], c.shape_operators[owner])
    vc = virtual_contacts(phys, groups)
    assert np.allclose(vc.positions, c.positions, atol=TOL)
    assert np.allclose(vc.normals, c.normals, atol=TOL)
    # the combined shape operator is the member mean projected on n_G's tangent plane
    p = np.eye(3) - c.normals[:, :, None] * c.normals[:, None, :]
    assert np.allclose(vc.shape_operators, p @ c.shape_operators @ p, atol=1e-10)

    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    kk = data.draw(st.integers(3, 6))
    part = data.draw(groupings(kk))
    v = rng.standard_normal((len(part), 3))
    out = distribute_velocities(v, part)
    for g, members in enumerate(part):
        assert np.array_equal(out[members], np.repeat(v[g][None], len(members), axis=0))
    surf_pts = c.normals[np.arange(kk) % 2]  # any unit normals for the members
    members_c = Contacts(np.zeros((kk, 3)) + np.arange(kk)[:, None], surf_pts)
    proj = distribute_velocities(v, part, members_c, project=True)
    assert np.abs(np.sum(proj * members_c.normals, axis=1)).max() <= TOL
    # the removed part is along the member's own normal
    assert np.allclose(np.cross(out - proj, members_c.normals), 0.0, atol=TOL)


def _signed_permutation(draw) -> np.ndarray:
    perm = draw(st.permutations([0, 1, 2]))
    signs = np.array(draw(st.tuples(*[st.sampled_from([-1.0, 1.0])] * 3)))
    rot = np.eye(3)[list(perm)] * signs[:, None]
    if np.linalg.det(rot) < 0:
        rot[0] *= -1.0
    return rot


@PROPERTY
@given(contact_sets(), st.data(), st.floats(0.05, 1.5))
def test_force_closure_is_invariant_under_rigid_motions(case, data, mu):
    """Force closure and Ferrari-Canny ε do not depend on where the grasp is or how it is turned.

    Translations: exact. Rotations: the linearised cones' edges are placed by
    ``tangent_basis`` from the coordinate axis least aligned with n, so a general rotation turns
    the polygonal cones about their normals and changes ε by up to the linearisation error; the
    rotations drawn here are the 24 proper signed axis permutations, which carry every cone onto
    the rotated cone exactly (8 edges: a turn by π maps the edge set onto itself), so the test
    can ask for exact invariance."""
    _, c = case
    rot = _signed_permutation(data.draw)
    t = np.array(data.draw(st.tuples(*[st.floats(-3.0, 3.0)] * 3)))
    r2, n2 = c.positions @ rot.T + t, c.normals @ rot.T
    for torsion in (0.0, 0.05):
        e1 = ferrari_canny(c.positions, c.normals, mu, torsional_mu=torsion)
        e2 = ferrari_canny(r2, n2, mu, torsional_mu=torsion)
        # ε is O(0.01 .. 1) when positive; qhull's facet offsets carry ~1e-15 of rounding
        assert abs(e1 - e2) <= 1e-9
        fc1 = is_force_closure(c.positions, c.normals, mu, torsional_mu=torsion)
        fc2 = is_force_closure(r2, n2, mu, torsional_mu=torsion)
        m1 = force_closure_margin(c.positions, c.normals, mu, torsional_mu=torsion)
        # far from the LP's decision threshold (1e-9) the verdicts must agree
        if m1 > 1e-6 or m1 == 0.0:
            assert fc1 == fc2


@PROPERTY
@given(contact_sets(), st.floats(0.0, 1.0), st.floats(0.01, 1.0))
def test_force_closure_is_monotone_in_mu(case, mu, extra):
    """More friction never breaks force closure: each old cone generator −n + μ d is a convex
    combination of −n + μ' d and −n (the mean of the μ' edges), so the hull only grows, and
    Ferrari-Canny ε never decreases."""
    _, c = case
    mu2 = mu + extra
    e1 = ferrari_canny(c.positions, c.normals, mu, torsional_mu=0.01)
    e2 = ferrari_canny(c.positions, c.normals, mu2, torsional_mu=0.01)
    assert e2 >= e1 - 1e-9
    if is_force_closure(c.positions, c.normals, mu, torsional_mu=0.01):
        assert is_force_closure(c.positions, c.normals, mu2, torsional_mu=0.01)
    # at μ = 0 and no torsion, no finite set of frictionless point contacts on a smooth convex
    # body with k <= 4 < 7 contacts is force closure (6 wrench dimensions need >= 7 contacts)
    assert not is_force_closure(c.positions, c.normals, 0.0)
