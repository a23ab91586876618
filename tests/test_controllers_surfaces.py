"""Analytic surfaces (projection, normal, shape operator) and the kinematic simulator."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import Capsule, Ellipsoid, Sphere, Superellipsoid, simulate, tangent_basis

SURFACES = [
    Sphere(0.7),
    Ellipsoid((0.6, 0.8, 1.0)),
    Superellipsoid((0.6, 0.8, 1.0), 4.0),
    Superellipsoid((0.5, 0.7, 1.0), 8.0),
    Capsule(0.5, 0.5),
]
IDS = ["sphere", "ellipsoid", "box4", "box8", "capsule"]


@pytest.mark.parametrize("surf", SURFACES, ids=IDS)
def test_closest_point_projection(surf):
    rng = np.random.default_rng(0)
    x = surf.sample(rng, (300,))
    assert np.allclose(surf.project(x), x, atol=1e-12)  # surface points are fixed points
    n = surf.normal(x)
    off = rng.uniform(-0.05, 0.05, (300, 1))
    tang = tangent_basis(n)[:, 0] * rng.uniform(-0.02, 0.02, (300, 1))
    q = x + off * n + tang
    p = surf.project(q)
    assert np.allclose(surf.project(p), p, atol=1e-12)
    # optimality: q − p is along the normal at p, and p beats random nearby surface points
    d = q - p
    np_ = surf.normal(p)
    assert np.abs(d - np.sum(d * np_, 1, keepdims=True) * np_).max() < 1e-9
    others = surf.project(p + 0.01 * rng.standard_normal((300, 3)))
    assert np.all(np.linalg.norm(q - p, axis=1) <= np.linalg.norm(q - others, axis=1) + 1e-12)


@pytest.mark.parametrize("surf", SURFACES, ids=IDS)
def test_normals_outward_and_shape_operator(surf):
    rng = np.random.default_rng(1)
    x = surf.sample(rng, (200,))
    if isinstance(surf, Capsule):  # stay off the C² seams z = ±h
        x = x[np.abs(np.abs(x[:, 2]) - surf.half_length) > 0.01]
    n = surf.normal(x)
    assert np.allclose(np.linalg.norm(n, axis=1), 1)
    assert np.all(np.sum(n * x, axis=1) > 0)  # outward (star-shaped about 0)
    s = surf.shape_operator(x)
    assert np.allclose(s, np.swapaxes(s, 1, 2), atol=1e-12)
    assert np.abs(np.einsum("kij,kj->ki", s, n)).max() < 1e-10
    assert np.linalg.eigvalsh(s).min() > -1e-10  # convex: PSD
    b = tangent_basis(n)
    h = 1e-6
    for a in range(2):
        xp = surf.project(x + h * b[:, a])
        xm = surf.project(x - h * b[:, a])
        dn = (surf.normal(xp) - surf.normal(xm)) / (2 * h)
        assert np.allclose(dn, np.einsum("kij,kj->ki", s, b[:, a]), atol=2e-5 * surf.max_curvature)


def test_max_curvature():
    assert Sphere(2.0).max_curvature == 0.5
    assert np.isclose(Ellipsoid((0.6, 0.8, 1.0)).max_curvature, 1 / 0.36)
    assert Capsule(0.25, 1.0).max_curvature == 4.0
    box = Superellipsoid((0.6, 0.8, 1.0), 4.0)
    assert 3.5 < box.max_curvature < 4.5


def test_simulator_records_and_converges():
    surf = Sphere(1.0)
    start = np.array([[[1.0, 0.2, 0.3], [0.2, 1.0, -0.1]]])
    tr = simulate(surf, start, "approx_null_space", steps=400, dt=0.2)
    assert tr.positions.shape[1:] == (1, 2, 3) and tr.eps_f.shape == tr.eps_m.shape
    assert tr.positions.shape[0] == tr.eps_f.shape[0] == tr.speed.shape[0] + 1
    assert np.allclose(np.linalg.norm(tr.positions, axis=-1), 1.0)  # stays on the surface
    assert tr.success.all() and tr.eps_f[-1, 0] < 1e-6 and tr.eps_m[-1, 0] < 1e-6
    assert tr.steps < 400  # stopped early once converged
    c = tr.final_contacts()
    assert c.positions.shape == (1, 2, 3)


def test_surface_parameters_defaults_and_validation():
    """Constructors keep what they are given, have the documented defaults and refuse sizes that
    do not make a closed convex surface (a capsule of half-length 0 is a sphere: allowed)."""
    assert (Capsule().radius, Capsule().half_length) == (0.5, 0.5)
    assert Sphere().radius == 1.0 and np.array_equal(Sphere().center, np.zeros(3))
    assert np.array_equal(Ellipsoid().semi_axes, [0.6, 0.8, 1.0]) and Ellipsoid().exponent == 2
    box = Superellipsoid()
    assert np.array_equal(box.semi_axes, [1.0, 1.0, 1.0]) and box.exponent == 4.0
    assert Capsule(0.3, 0.0).characteristic_length == 0.3
    assert Capsule(0.3, 0.4).characteristic_length == pytest.approx(0.7)
    for bad in [(0.0, 0.5), (-0.1, 0.5), (0.5, -0.1), (0.0, -0.1)]:
        with pytest.raises(ValueError, match="radius"):
            Capsule(*bad)
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match="radius"):
            Sphere(bad)
    for axes in [(0.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0)]:
        with pytest.raises(ValueError, match="semi_axes"):
            Superellipsoid(axes)
    with pytest.raises(ValueError, match="exponent"):
        Superellipsoid((1.0, 1.0, 1.0), 1.9)
    assert Superellipsoid((1.0, 1.0, 1.0), 2.0).exponent == 2.0  # p = 2 is allowed


def test_off_centre_sphere_and_capsule_special_directions():
    """A sphere about a given centre; the capsule's rays straight up the axis (no cylinder hit)
    and straight out of it, and its normal on the axis itself (the documented fallback +x)."""
    s = Sphere(0.5, center=[1.0, -2.0, 0.5])
    np.testing.assert_allclose(s.project([[1.0, -2.0, 3.0]]), [[1.0, -2.0, 1.0]])
    np.testing.assert_allclose(s.normal([[1.5, -2.0, 0.5]]), [[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(s.radial([[0.0, 2.0, 0.0]]), [[1.0, -1.5, 0.5]])
    np.testing.assert_allclose(
        s.shape_operator([[1.5, -2.0, 0.5]])[0], np.diag([0.0, 2.0, 2.0]), atol=1e-15
    )
    c = Capsule(0.5, 0.4)
    axial = c.radial([[0.0, 0.0, 2.0], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(axial, [[0, 0, 0.9], [0, 0, -0.9]])
    np.testing.assert_allclose(c.radial([[3.0, 4.0, 0.0]]), [[0.3, 0.4, 0.0]])
    # at 45° the ray passes the cylinder's end (t d_z = 0.5 > h) and hits the cap: |p − h e_z| = ρ
    cap = c.radial([[1.0, 0.0, 1.0]])[0]
    assert cap[2] > 0.4 and np.linalg.norm(cap - [0.0, 0.0, 0.4]) == pytest.approx(0.5)
    np.testing.assert_allclose(c.normal([[0.0, 0.0, 0.1]]), [[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(c.normal([[0.0, 0.0, 0.7]]), [[0.0, 0.0, 1.0]])
    # the cylinder has no curvature along the axis, the caps are spheres of radius ρ
    np.testing.assert_allclose(
        c.shape_operator([[0.5, 0.0, 0.2]])[0], np.diag([0.0, 2.0, 0.0]), atol=1e-15
    )
    np.testing.assert_allclose(
        c.shape_operator([[0.0, 0.0, 0.9]])[0], np.diag([2.0, 2.0, 0.0]), atol=1e-15
    )
