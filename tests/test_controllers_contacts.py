"""Contacts validation, residuals (eqs. 1, 2) and virtual fingers."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import (
    LAWS,
    Contacts,
    distribute_velocities,
    eps_f,
    eps_m,
    residuals,
    virtual_contacts,
)

R = np.array([[0.0, 0.0, 1.0], [0.0, 0.1, -1.0]])
N = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])


@pytest.mark.parametrize(
    ("pos", "nor", "shape", "match"),
    [
        (np.zeros((2, 2)), N, None, r"^positions must have shape \(k, 3\)"),
        (R, N[:, :2], None, r"^normals must have the same shape as positions \(2, 3\)"),
        (R[:1], N[:1], None, r"^at least 2 contacts are required; got k = 1$"),
        (R, 2 * N, None, r"unit vectors .* normal \(0,\) has length 2$"),
        (R, N * [[1.0], [1.5]], None, r"normal \(1,\) has length 1.5$"),
        (np.where(R == 0.1, np.nan, R), N, None, r"^positions contain NaN or inf$"),
        (R, np.where(N == 1.0, np.nan, N), None, r"^normals contain NaN or inf$"),
        (R, N, np.zeros((2, 3)), r"^shape_operators must have shape \(2, 3, 3\) "),
        (
            R,
            N,
            np.array([np.eye(3), [[0, 1, 0], [0, 0, 0], [0, 0, 0]]]),
            "^shape_operators must be symmetric",
        ),
        (R, N, np.full((2, 3, 3), np.inf), r"^shape_operators contain NaN or inf$"),
        ("abc", N, None, r"^positions must be a numeric array"),
        (R, "abc", None, r"^normals must be a numeric array"),
        (R, N, "abc", r"^shape_operators must be a numeric array"),
    ],
)
def test_contacts_validation(pos, nor, shape, match):
    with pytest.raises(ValueError, match=match):
        Contacts(pos, nor, shape)


def test_contacts_renormalise_and_batch():
    c = Contacts(R, N * (1 + 5e-7))  # within UNIT_TOL = 1e-6: accepted, renormalised exactly
    assert np.abs(np.linalg.norm(c.normals, axis=-1) - 1.0).max() <= 2e-16
    assert np.abs(Contacts(R, N * (1 - 5e-7)).normals - N).max() <= 2e-16
    b = Contacts(np.stack([R, R + 1]), np.stack([N, N]))
    assert b.batch_shape == (2,) and b.k == 2


def test_residuals_values_and_centroid():
    th = 2 * np.pi * np.arange(3) / 3
    r = np.stack([np.cos(th), np.sin(th), np.zeros(3)], 1)
    c = Contacts(r, r)
    f, m = residuals(c)
    assert np.allclose(f, 0, atol=1e-15) and np.allclose(m, 0, atol=1e-15)
    # moment about the centroid: translating all contacts does not change m
    rng = np.random.default_rng(0)
    n = rng.standard_normal((3, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    p = rng.standard_normal((3, 3))
    f1, m1 = residuals(Contacts(p, n))
    _, m2 = residuals(Contacts(p + np.array([5.0, -2.0, 3.0]), n))
    assert np.allclose(m1, m2, atol=1e-12) and np.allclose(f1, n.sum(0))
    expected = np.cross(p - p.mean(0), n).sum(0)
    assert np.allclose(m1, expected, atol=1e-14)
    assert np.isclose(eps_f(Contacts(p, n)), 0.5 * f1 @ f1)
    assert np.isclose(eps_m(Contacts(p, n), 2.0), 0.5 * (m1 / 2) @ (m1 / 2))


def test_virtual_fingers_combine_and_distribute():
    r = np.array([[0.1, 0.0, 1.0], [-0.1, 0.0, 1.0], [0.0, 0.0, -1.0]])
    n = np.array([[0.6, 0.0, 0.8], [-0.6, 0.0, 0.8], [0.0, 0.0, -1.0]])
    s = np.stack([np.eye(3) - np.outer(x, x) for x in n])
    phys = Contacts(r, n, s)
    groups = [[0, 1], [2]]
    vc = virtual_contacts(phys, groups)
    assert vc.k == 2
    assert np.allclose(vc.positions[0], [0, 0, 1]) and np.allclose(vc.normals[0], [0, 0, 1])
    assert np.allclose(vc.shape_operators[0] @ vc.normals[0], 0, atol=1e-15)
    v = LAWS["approx_null_space"](vc)
    vp = distribute_velocities(v, groups, phys)
    assert vp.shape == (3, 3)
    assert np.allclose(vp[0], v[0]) and np.allclose(vp[1], v[0]) and np.allclose(vp[2], v[1])
    vproj = distribute_velocities(v, groups, phys, project=True)
    assert np.abs(np.sum(vproj * n, axis=1)).max() < 1e-12


@pytest.mark.parametrize(
    ("groups", "match"),
    [
        ([[0, 1, 2]], "at least 2"),
        ([[0, 1], [1, 2]], "more than one"),
        ([[0], [1]], "no virtual finger"),
        ([[0, 5], [1, 2]], "outside"),
        ([[], [0, 1, 2]], "no member"),
    ],
)
def test_virtual_fingers_bad_groups(groups, match):
    c = Contacts(np.eye(3), np.eye(3))
    with pytest.raises(ValueError, match=match):
        virtual_contacts(c, groups)


def test_virtual_finger_cancelling_normals():
    c = Contacts([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]], [[0, 0, 1.0], [0, 0, -1.0], [1, 0, 0]])
    with pytest.raises(ValueError, match="cancel"):
        virtual_contacts(c, [[0, 1], [2]])
