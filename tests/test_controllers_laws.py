"""The laws: tangency, batch = single, paper form = Cartesian form, basis independence,
descent checked by finite differences, the projector design choice, parallel opposition."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import (
    LAWS,
    Contacts,
    Ellipsoid,
    Sphere,
    eps_f,
    eps_m,
    escape_velocities,
    is_parallel_opposition,
    rotate_basis,
    tangent_basis,
)
from controllers.approx_null_space_law import ns_projector_apply
from controllers.paper_form import jacobians, null_projector, paper_velocities

NAMES = sorted(LAWS)


def random_contacts(rng: np.random.Generator, k: int) -> Contacts:
    surf = Ellipsoid(rng.uniform(0.4, 1.0, 3))
    return surf.contacts(surf.sample(rng, (k,)))


def cases(n: int = 40, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [random_contacts(rng, k) for k in (2, 3, 4) for _ in range(n // 3 + 1)]


@pytest.mark.parametrize("name", NAMES)
def test_tangential_and_batched(name):
    cs = cases()
    for c in cs:
        v = LAWS[name](c)
        assert v.shape == c.positions.shape
        assert np.abs(np.sum(v * c.normals, axis=-1)).max() < 1e-12
    # batched evaluation equals one-by-one evaluation
    same_k = [c for c in cs if c.k == 3]
    batch = Contacts(
        np.stack([c.positions for c in same_k]),
        np.stack([c.normals for c in same_k]),
        np.stack([c.shape_operators for c in same_k]),
    )
    vb = LAWS[name](batch)
    for i, c in enumerate(same_k):
        assert np.allclose(vb[i], LAWS[name](c), atol=1e-14)


@pytest.mark.parametrize("name", NAMES)
def test_paper_form_matches_and_basis_independence(name):
    rng = np.random.default_rng(1)
    for c in cases(30, seed=2):
        v = LAWS[name](c)
        base = tangent_basis(c.normals)
        for _ in range(3):
            b = rotate_basis(base, rng.uniform(0, 2 * np.pi, c.k))
            assert np.allclose(np.cross(b[:, 0], b[:, 1]), c.normals, atol=1e-12)
            vp = paper_velocities(name, c, b)
            assert np.allclose(vp, v, atol=1e-10), (name, c.k)


def test_force_law_is_exact_gradient_on_unit_sphere():
    """Eq. (3) = −∂ε_f/∂u on the unit sphere (K = I), by central differences."""
    rng = np.random.default_rng(3)
    s = Sphere(1.0)
    for k in (2, 3):
        x = s.sample(rng, (k,))
        c = s.contacts(x)
        v = LAWS["force"](c)
        b = tangent_basis(c.normals)
        h = 1e-6
        grad = np.zeros((k, 3))
        for i in range(k):
            for a in range(2):
                xp, xm = x.copy(), x.copy()
                xp[i] = np.cos(h) * x[i] + np.sin(h) * b[i, a]  # geodesic step
                xm[i] = np.cos(h) * x[i] - np.sin(h) * b[i, a]
                d = (eps_f(s.contacts(xp)) - eps_f(s.contacts(xm))) / (2 * h)
                grad[i] += d * b[i, a]
        assert np.allclose(v, -grad, atol=1e-8)


def test_force_law_descends_on_convex_surfaces():
    rng = np.random.default_rng(4)
    surf = Ellipsoid((0.5, 0.7, 1.0))
    for _ in range(30):
        x = surf.sample(rng, (int(rng.integers(2, 4)),))
        c = surf.contacts(x)
        v = LAWS["force"](c)
        h = 1e-6
        d = (eps_f(surf.contacts(surf.project(x + h * v))) - eps_f(c)) / h
        f = c.normals.sum(0)
        pf = f - np.sum(f * c.normals, 1, keepdims=True) * c.normals
        predicted = -np.einsum("ki,kij,kj->", pf, c.shape_operators, pf)
        assert d <= 1e-6 and np.isclose(d, predicted, rtol=1e-3, atol=1e-7)


def test_moment_law_is_exact_gradient_under_planar_assumption():
    """With frozen normals (contacts on planes) and f = 0, eq. (6) = −∂ε_m/∂u."""
    rng = np.random.default_rng(5)
    for k in (2, 3):
        if k == 2:
            n0 = rng.standard_normal(3)
            n = np.stack([n0, -n0]) / np.linalg.norm(n0)
        else:
            axis = rng.standard_normal(3)
            b = tangent_basis(axis / np.linalg.norm(axis))
            th = 2 * np.pi * np.arange(3) / 3 + rng.uniform(0, 1)
            n = np.cos(th)[:, None] * b[0] + np.sin(th)[:, None] * b[1]
        x = rng.standard_normal((k, 3))
        c = Contacts(x, n)
        v = LAWS["moment"](c)
        bases = tangent_basis(n)
        h = 1e-6
        grad = np.zeros((k, 3))
        for i in range(k):
            for a in range(2):
                xp, xm = x.copy(), x.copy()
                xp[i] += h * bases[i, a]
                xm[i] -= h * bases[i, a]
                d = (eps_m(Contacts(xp, n)) - eps_m(Contacts(xm, n))) / (2 * h)
                grad[i] += d * bases[i, a]
        assert np.allclose(v, -grad, atol=1e-7)


def test_null_space_law_keeps_first_order_force_descent():
    """Eq. (7): the moment term is invisible to ε_f to first order (true curvature)."""
    rng = np.random.default_rng(6)
    surf = Ellipsoid((0.6, 0.8, 1.0))
    for _ in range(20):
        x = surf.sample(rng, (int(rng.integers(2, 4)),))
        c = surf.contacts(x)
        h = 1e-6

        def rate(v, x=x, c=c, h=h):
            return (eps_f(surf.contacts(surf.project(x + h * v))) - eps_f(c)) / h

        d_ns, d_f = rate(LAWS["null_space"](c)), rate(LAWS["force"](c))
        assert np.isclose(d_ns, d_f, rtol=1e-3, atol=1e-6)
        moment_only = LAWS["null_space"](c) - LAWS["force"](c)
        assert abs(rate(moment_only)) < 1e-5 * (1 + np.abs(moment_only).max())


def test_null_space_law_needs_shape_operators():
    c = Contacts([[0, 0, 1.0], [0.1, 0, -1.0]], [[0, 0, 1.0], [0, 0, -1.0]])
    with pytest.raises(ValueError, match="shape_operators"):
        LAWS["null_space"](c)


def test_switching_law_switches_at_beta():
    c = Contacts(
        [[0.2, 0, 1.0], [0, 0, -1.0]],
        [[0.01, 0, 1.0], [0, 0, -1.0]] / np.array([[np.hypot(0.01, 1)], [1.0]]),
    )
    fnorm = np.linalg.norm(c.normals.sum(0))
    force, moment = LAWS["force"](c), LAWS["moment"](c)
    assert np.allclose(LAWS["switching"](c, beta=fnorm * 0.99), force)
    assert np.allclose(LAWS["switching"](c, beta=fnorm * 1.01), force + moment)


def near_antipodal(f_size: float) -> Contacts:
    """Two contacts with normals ±z tilted so |f| = f_size, offset so that m ≠ 0."""
    t = np.arcsin(f_size / 2)
    n1 = np.array([np.sin(t), 0, np.cos(t)])
    n2 = np.array([np.sin(t), 0, -np.cos(t)])
    return Contacts([[0.3, 0.2, 1.0], [-0.3, -0.2, -1.0]], np.stack([n1, n2]))


def test_approx_projector_strict_is_exact_orthogonal_projector():
    rng = np.random.default_rng(7)
    for c in cases(20, seed=8):
        jf, _, _ = jacobians(c)
        n_exact = null_projector(jf)
        assert np.allclose(n_exact @ n_exact, n_exact, atol=1e-10)
        y = rng.standard_normal((c.k, 3))
        y -= np.sum(y * c.normals, 1, keepdims=True) * c.normals
        py = ns_projector_apply(c.normals, y, damping=0.0)
        assert np.allclose(py.sum(0), 0, atol=1e-10)  # Ĵ_f N y = 0
        assert np.allclose(ns_projector_apply(c.normals, py, damping=0.0), py, atol=1e-10)


def test_approx_projector_design_choice_near_singular():
    """The damped projector lets the moment term through as f → 0; the strict one cuts its
    in-plane part for every f ≠ 0 (the reason for the choice, see approx_null_space_law)."""
    for fs in (1e-2, 1e-4, 1e-6):
        c = near_antipodal(fs)
        moment = LAWS["moment"](c)
        damped = LAWS["approx_null_space"](c) - LAWS["force"](c)
        strict = LAWS["approx_null_space"](c, damping=0.0) - LAWS["force"](c)
        kept_damped = np.linalg.norm(damped) / np.linalg.norm(moment)
        kept_strict = np.linalg.norm(strict) / np.linalg.norm(moment)
        assert kept_damped > 0.99
        assert kept_strict < 0.75
    # far from the singularity the damped projector is the strict one up to O(λ²) leakage
    c = Contacts([[1.0, 0, 0], [0, 1.0, 0]], [[1.0, 0, 0], [0, 1.0, 0]])
    y = LAWS["moment"](c)
    d = ns_projector_apply(c.normals, y, 0.1) - ns_projector_apply(c.normals, y, 0.0)
    assert np.linalg.norm(d) <= 0.01 * np.linalg.norm(y) + 1e-15


def test_parallel_opposition_detection_and_escape():
    # two contacts on the flat face z = 1: normals equal, f = 2 e_z
    c = Contacts([[0.2, 0.1, 1.0], [-0.1, 0.0, 1.0]], [[0, 0, 1.0], [0, 0, 1.0]])
    assert is_parallel_opposition(c)
    esc = escape_velocities(c)
    assert np.allclose(esc, [[0.15, 0.05, 0], [-0.15, -0.05, 0]])  # eq. (5): away from c_S
    for name in NAMES:
        cc = c.with_shape_operators(np.zeros((2, 3, 3))) if name == "null_space" else c
        assert np.allclose(LAWS[name](cc), esc)  # escape on by default for every law
    # without eq. (5) the force-residual gradient vanishes: the force law is stuck
    assert np.abs(LAWS["force"](c, escape=False)).max() < 1e-15
    assert np.abs(LAWS["switching"](c, escape=False)).max() < 1e-15
    # 2 + 1 contacts on opposite faces: |f| = 1, parallel opposition; singleton stays
    c3 = Contacts(
        [[0.2, 0, 1.0], [-0.2, 0, 1.0], [0.0, 0.1, -1.0]], [[0, 0, 1.0], [0, 0, 1.0], [0, 0, -1.0]]
    )
    assert is_parallel_opposition(c3)
    assert np.allclose(escape_velocities(c3), [[0.2, 0, 0], [-0.2, 0, 0], [0, 0, 0]])
    # antipodal pair (f = 0) and nearly antipodal pairs are NOT parallel opposition
    assert not is_parallel_opposition(near_antipodal(1e-7))
    assert not is_parallel_opposition(
        Contacts([[0, 0, 1.0], [0, 0, -1.0]], [[0, 0, 1.0], [0, 0, -1]])
    )


def test_laws_describe_themselves():
    from controllers import LAW_SPECS

    assert sorted(LAW_SPECS) == NAMES
    assert [n for n in NAMES if LAW_SPECS[n].needs_curvature] == ["null_space"]
    assert LAW_SPECS["switching"].closed_loop_params == {"beta": 0.05}
    flat = Contacts([[0.2, 0.1, 1.0], [-0.1, 0.0, 1.0]], [[0, 0, 1.0], [0, 0, 1.0]])
    for name in NAMES:
        assert LAW_SPECS[name].mode(flat, {}) == "escape (eq. 5)"
        assert LAW_SPECS[name].mode(flat, {"escape": False}) != "escape (eq. 5)"
    # |f| = 0.1: the switching law's moment term is on only for β >= 0.1 (eq. 18).
    tilt = np.array([np.sin(0.1), 0.0, np.cos(0.1)])
    almost = Contacts([[0, 0, 1.0], [0, 0, -1.0]], [[0, 0, 1.0], -tilt])
    fnorm = np.linalg.norm(almost.normals.sum(axis=0))
    switching = LAW_SPECS["switching"]
    assert switching.mode(almost, {"beta": 1.01 * fnorm}) == "switching: force + moment"
    assert switching.mode(almost, {"beta": 0.99 * fnorm}) == "switching: force"
    assert LAW_SPECS["approx_null_space"].mode(almost, {}) == "approx_null_space"


def tilted_normal(angle: float, axis: int = 0) -> np.ndarray:
    """+z tilted by ``angle`` (rad) towards +x (axis 0) or +y (axis 1)."""
    n = np.array([0.0, 0.0, np.cos(angle)])
    n[axis] = np.sin(angle)
    return n


def test_near_parallel_opposition_triggers_the_escape():
    """Definition 2 up to PARALLEL_TOL = 1e-2 (sine of the angle between normals): normals 1e-3
    apart, a nearly flat face, are parallel opposition and every law runs eq. (5); 2e-2 apart
    they are not. The escape matters there: without it the force law crawls at about
    1e-3 |f| (the gradient's size is the angle), with it the contacts move apart at O(|r_i - c|).
    The thresholds probed (0.9 / 1.1 × the tolerance) sit 10 % either side of it, far above
    rounding (1e-16) and far below the factor 10-20 between the cases of the test."""
    pos = [[0.2, 0.1, 1.0], [-0.1, 0.0, 1.0]]
    c = Contacts(pos, [tilted_normal(0.0), tilted_normal(1e-3)])
    assert is_parallel_opposition(c)
    esc = escape_velocities(c)
    # eq. (5): each contact moves away from the pair's centroid, tangentially
    assert np.allclose(esc, [[0.15, 0.05, 0.0], [-0.15, -0.05, 0.0]], atol=1e-3)
    assert np.abs(np.sum(esc * c.normals, axis=1)).max() < 1e-15
    for name in NAMES:
        cc = c.with_shape_operators(np.zeros((2, 3, 3))) if name == "null_space" else c
        assert np.array_equal(LAWS[name](cc), esc), name
        assert not np.allclose(LAWS[name](cc, escape=False), esc), name
    # the stuck force law: |v| ~ sin(1e-3)·|f| with |f| ≈ 2, i.e. < 3e-3, against 0.16 escaping
    assert np.linalg.norm(LAWS["force"](c, escape=False), axis=1).max() < 3e-3
    assert np.linalg.norm(esc, axis=1).min() > 0.15
    # the tolerance, in both tilt directions and for 2 + 1 contacts on opposite faces
    for axis in (0, 1):
        inside = Contacts(pos, [tilted_normal(0.0), tilted_normal(np.arcsin(0.9e-2), axis)])
        outside = Contacts(pos, [tilted_normal(0.0), tilted_normal(np.arcsin(1.1e-2), axis)])
        assert is_parallel_opposition(inside)
        assert not is_parallel_opposition(outside)
        assert not np.array_equal(LAWS["force"](outside), escape_velocities(outside))
    three = Contacts(
        [[0.2, 0.0, 1.0], [-0.2, 0.0, 1.0], [0.0, 0.1, -1.0]],
        [tilted_normal(1e-3), tilted_normal(-1e-3, 1), -tilted_normal(5e-4)],
    )
    assert is_parallel_opposition(three)
    assert np.allclose(escape_velocities(three)[:2], [[0.2, 0, 0], [-0.2, 0, 0]], atol=1e-3)
    assert np.allclose(escape_velocities(three)[2], 0.0, atol=1e-12)  # alone on its face
    # batched sets take the batched path: near-parallel, outside the tolerance, near-antipodal
    batch_items = [c, outside, near_antipodal(1e-3), three]
    batch = Contacts(
        np.stack([b.positions for b in batch_items[:3]]),
        np.stack([b.normals for b in batch_items[:3]]),
    )
    assert list(is_parallel_opposition(batch)) == [True, False, False]
    for name in ("force", "moment", "switching", "approx_null_space"):
        vb = LAWS[name](batch)
        for i, item in enumerate(batch_items[:3]):
            assert np.allclose(vb[i], LAWS[name](item), atol=1e-15), (name, i)


def test_escape_centroids_of_both_faces_single_and_batched():
    """Eq. (5) with one contact alone on the first face and two on the opposite face: the
    singleton's centroid is itself (zero velocity), each of the pair moves away from the pair's
    centroid. Batched evaluation (two sets with different face counts) equals one by one."""
    one_two = Contacts(
        [[0.1, 0.0, 1.0], [0.3, 0.1, -1.0], [-0.1, -0.1, -1.0]],
        [[0, 0, 1.0], [0, 0, -1.0], [0, 0, -1.0]],
    )
    esc = escape_velocities(one_two)
    np.testing.assert_allclose(esc, [[0, 0, 0], [0.2, 0.1, 0], [-0.2, -0.1, 0]], atol=1e-15)
    two_one = Contacts(
        [[0.2, 0.0, 1.0], [-0.2, 0.0, 1.0], [0.0, 0.1, -1.0]],
        [[0, 0, 1.0], [0, 0, 1.0], [0, 0, -1.0]],
    )
    batch = Contacts(
        np.stack([one_two.positions, two_one.positions]),
        np.stack([one_two.normals, two_one.normals]),
    )
    vb = escape_velocities(batch)
    np.testing.assert_allclose(vb[0], esc, atol=1e-15)
    np.testing.assert_allclose(vb[1], escape_velocities(two_one), atol=1e-15)
    for name in ("force", "moment", "switching", "approx_null_space"):
        np.testing.assert_allclose(LAWS[name](batch), vb, atol=1e-15)


def test_strict_projector_at_exact_antipodal_opposition_and_its_cutoff():
    """At f = 0 (antipodal pair) Ĵ_f Ĵ_fᵀ is singular: the strict projector (damping 0) must
    drop the singular direction (the pseudo-inverse), not divide by zero, and the moment
    velocities (m × n, −m × n) pass unchanged (they already leave f alone). ``rcond`` is honoured:
    with rcond = 1 no singular value passes the cut and the projector is the identity."""
    c = Contacts([[0.3, 0.2, 1.0], [-0.3, -0.2, -1.0]], [[0, 0, 1.0], [0, 0, -1.0]])
    y = LAWS["moment"](c)
    assert np.linalg.norm(y) > 0.1
    strict = ns_projector_apply(c.normals, y, damping=0.0)
    assert np.all(np.isfinite(strict))
    np.testing.assert_allclose(strict, y, atol=1e-12)
    np.testing.assert_allclose(
        LAWS["approx_null_space"](c, damping=0.0), LAWS["force"](c) + y, atol=1e-12
    )
    for generic in [near_antipodal(0.3), *cases(6, seed=9)]:
        identity = LAWS["approx_null_space"](generic, damping=0.0, rcond=1.0)
        moment = LAWS["moment"](generic)
        np.testing.assert_allclose(identity, LAWS["force"](generic) + moment, atol=1e-15)
        strict = ns_projector_apply(generic.normals, moment, damping=0.0)
        assert not np.allclose(strict, moment), "the projector must act at the default cut"
        # rcond = 1/3 keeps exactly the singular values above a third of the largest
        a = generic.k * np.eye(3) - generic.normals.T @ generic.normals
        w, u = np.linalg.eigh(a)
        keep = w > w[-1] / 9.0
        z = u[:, keep] @ ((u[:, keep].T @ moment.sum(0)) / w[keep])
        expected = moment - (z - (generic.normals @ z)[:, None] * generic.normals)
        np.testing.assert_allclose(
            ns_projector_apply(generic.normals, moment, damping=0.0, rcond=1 / 3),
            expected,
            atol=1e-12,
        )


def test_common_tangent_frames_single_and_batched():
    """Section V-B frames: v ⟂ n1, n2, unit; u_i = v × n_i, so (u_i, v, n_i) is right-handed;
    for parallel normals any unit v ⟂ n1. Batched input gives the same frames as one by one."""
    from controllers import common_tangent_frames

    rng = np.random.default_rng(3)
    n1 = rng.standard_normal((5, 3))
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = rng.standard_normal((5, 3))
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    n2[0] = n1[0]  # parallel
    n2[1] = -n1[1]  # antiparallel
    u1, u2, v = common_tangent_frames(n1, n2)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(v * n1, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(v * n2, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(u1, v), n1, atol=1e-12)
    np.testing.assert_allclose(np.cross(u2, v), n2, atol=1e-12)
    for i in range(5):
        single = common_tangent_frames(n1[i], n2[i])
        for a, b in zip(single, (u1[i], u2[i], v[i]), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-15)
