"""Force closure: LP test and Ferrari–Canny ε, known cases and a cross-check."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import (
    Ellipsoid,
    contact_wrenches,
    ferrari_canny,
    force_closure_margin,
    is_force_closure,
)

ANTI = np.array([[0, 0, 1.0], [0, 0, -1.0]])
TH = 2 * np.pi * np.arange(3) / 3
RING = np.stack([np.cos(TH), np.sin(TH), np.zeros(3)], 1)


def test_antipodal_pair_needs_torsional_friction():
    """Lemma 2: two antipodal contacts on a sphere are FC only with torsional friction."""
    assert not is_force_closure(ANTI, ANTI, 0.5)
    assert ferrari_canny(ANTI, ANTI, 0.5) == 0.0
    assert is_force_closure(ANTI, ANTI, 0.5, torsional_mu=0.01)
    assert ferrari_canny(ANTI, ANTI, 0.5, torsional_mu=0.01) > 0
    assert not is_force_closure(ANTI, ANTI, 0.0, torsional_mu=0.01)  # no tangential friction


def test_three_contacts_at_120_degrees():
    """Lemma 1: three contacts at 120° on a circle are FC for any μ > 0."""
    for mu in (0.05, 0.3, 1.0):
        assert is_force_closure(RING, RING, mu)
        assert ferrari_canny(RING, RING, mu) > 0
    assert not is_force_closure(RING, RING, 0.0)
    assert ferrari_canny(RING, RING, 0.3) > ferrari_canny(RING, RING, 0.05)


def test_parallel_opposition_pair_is_not_force_closure():
    r = np.array([[0.1, 0, 1.0], [-0.1, 0, 1.0]])
    n = np.array([[0, 0, 1.0], [0, 0, 1.0]])
    assert not is_force_closure(r, n, 0.8, torsional_mu=0.05)
    assert ferrari_canny(r, n, 0.8, torsional_mu=0.05) == 0.0


def test_wrench_scaling_and_invariance():
    w = contact_wrenches(RING, RING, 0.5, edges=6, char_length=2.0)
    assert w.shape == (18, 6)
    assert np.allclose(w[:, :3] @ np.zeros(3), 0)
    # unit normal component of every force generator
    normals = np.repeat(RING, 6, axis=0)
    assert np.allclose(np.sum(w[:, :3] * -normals, 1), 1.0)
    # torques are divided by the characteristic length
    w1 = contact_wrenches(RING, RING, 0.5, edges=6, char_length=1.0)
    assert np.allclose(w1[:, 3:], 2 * w[:, 3:])
    # force closure does not depend on reference point or length; ε does
    for center, length in ((None, None), ([0.3, -0.2, 0.1], 3.0)):
        assert is_force_closure(RING, RING, 0.4, center=center, char_length=length)
    assert ferrari_canny(RING, RING, 0.4, char_length=3.0) != ferrari_canny(RING, RING, 0.4)


def test_lp_and_hull_agree_on_random_grasps():
    rng = np.random.default_rng(0)
    surf = Ellipsoid((0.6, 0.8, 1.0))
    agree = fc_count = 0
    trials = 150
    for _ in range(trials):
        k = int(rng.integers(2, 5))
        x = surf.sample(rng, (k,))
        n = surf.normal(x)
        mu = float(rng.uniform(0.1, 1.0))
        mt = float(rng.choice([0.0, 0.02]))
        lp = is_force_closure(x, n, mu, torsional_mu=mt)
        eps = ferrari_canny(x, n, mu, torsional_mu=mt)
        fc_count += lp
        if eps > 1e-9:
            agree += lp
        else:
            agree += (not lp) or force_closure_margin(x, n, mu, torsional_mu=mt) < 1e-6
    assert agree == trials
    assert 10 < fc_count < trials - 10  # both outcomes exercised


def test_bad_inputs():
    with pytest.raises(ValueError, match="unit"):
        is_force_closure(ANTI, 2 * ANTI, 0.5)
    with pytest.raises(ValueError, match="friction"):
        ferrari_canny(ANTI, ANTI, -0.1)
    with pytest.raises(ValueError, match="edges"):
        contact_wrenches(ANTI, ANTI, 0.5, edges=2)


def test_wrench_generators_are_the_documented_ones():
    """The generators, entry by entry, as the module docstring defines them: per contact the
    edges f_ij = −n_i + μ (cos φ_j t_u + sin φ_j t_v), φ_j = 2πj/edges, in that order, then the
    two torsional generators (−n_i, ((r_i − o) × (−n_i) ± μ_t n_i) / L); torques about the
    centroid over the largest contact distance unless given. Exact up to rounding (1e-15)."""
    from controllers import tangent_basis

    r = np.array([[0.3, 0.1, 0.9], [-0.2, 0.0, -1.1]])
    n = np.array([[0.0, 0.6, 0.8], [0.0, 0.0, -1.0]])
    mu, mt = 0.4, 0.02
    w = contact_wrenches(r, n, mu, edges=3, torsional_mu=mt)
    o = r.mean(axis=0)
    length = np.linalg.norm(r - o, axis=1).max()
    basis = tangent_basis(n)
    expected = []
    for i in range(2):
        for j in range(3):
            phi = 2 * np.pi * j / 3
            f = -n[i] + mu * (np.cos(phi) * basis[i, 0] + np.sin(phi) * basis[i, 1])
            expected.append(np.concatenate([f, np.cross(r[i] - o, f) / length]))
    for sign in (1.0, -1.0):
        for i in range(2):
            tq = np.cross(r[i] - o, -n[i]) + sign * mt * n[i]
            expected.append(np.concatenate([-n[i], tq / length]))
    np.testing.assert_allclose(w, np.array(expected), atol=1e-15)
    # defaults: 8 edges; frictionless contacts have one generator each, the pure −n_i
    assert contact_wrenches(r, n, mu).shape == (16, 6)
    frictionless = contact_wrenches(r, n, 0.0)
    np.testing.assert_allclose(frictionless[:, :3], -n, atol=0)
    # an explicit centre and length are used as given
    c = np.array([1.0, -2.0, 0.5])
    wc = contact_wrenches(r, n, 0.0, center=c, char_length=2.0)
    np.testing.assert_allclose(wc[:, 3:], np.cross(r - c, -n) / 2.0, atol=1e-15)
    # the default length is the largest contact distance from the centroid: scale-free
    np.testing.assert_allclose(contact_wrenches(3.0 * r, n, mu), contact_wrenches(r, n, mu))
    np.testing.assert_allclose(
        contact_wrenches(r, n, mu), contact_wrenches(r, n, mu, char_length=length)
    )
    # contacts at one point: L falls back to 1 (only the torsion has a torque then)
    same = contact_wrenches(np.zeros((2, 3)), n, 0.0, torsional_mu=mt)
    np.testing.assert_allclose(same[2:, 3:], np.vstack([mt * n, -mt * n]), atol=1e-15)
    # three edges are enough, fewer are refused; a zero length is refused
    assert contact_wrenches(r, n, mu, edges=3).shape == (6, 6)
    with pytest.raises(ValueError, match="char_length"):
        contact_wrenches(r, n, mu, char_length=0.0)
    with pytest.raises(ValueError, match="positions"):
        contact_wrenches(np.zeros((2, 2, 3)), np.tile(n, (2, 1, 1)), mu)


def test_lp_margin_and_epsilon_known_values():
    """Three contacts at 120° on the unit circle: the primitive wrenches sum to zero (the edges
    of each cone sum to −8 n_i, the normals cancel, r_i ∥ n_i), so the uniform λ = 1/N is
    feasible and the LP optimum max min λ_i is exactly 1/N: 1/24 with 8 edges, 1/30 with the
    six torsional generators. The margin does not depend on the reference point or the length
    (Gλ = 0 with Σλ f = 0 is the same constraint set); ε does, and with the defaults it equals
    the value for an explicit centroid and largest distance, and for 8 explicit edges."""
    assert force_closure_margin(RING, RING, 0.5) == pytest.approx(1 / 24, abs=1e-9)
    assert force_closure_margin(RING, RING, 0.5, torsional_mu=0.01) == pytest.approx(
        1 / 30, abs=1e-9
    )
    assert force_closure_margin(RING, RING, 0.5, edges=6) == pytest.approx(1 / 18, abs=1e-9)
    shifted = force_closure_margin(RING, RING, 0.5, center=[0.5, 0.2, -0.1], char_length=3.0)
    assert shifted == pytest.approx(1 / 24, abs=1e-9)
    assert force_closure_margin(ANTI, ANTI, 0.5) == 0.0  # rank 5: no torque about the axis
    eps = ferrari_canny(RING, RING, 0.5)
    assert eps == pytest.approx(
        ferrari_canny(RING, RING, 0.5, edges=8, center=np.zeros(3), char_length=1.0), abs=1e-12
    )
    assert abs(eps - ferrari_canny(RING, RING, 0.5, edges=9)) > 1e-6
    assert abs(eps - ferrari_canny(RING, RING, 0.5, center=[0.3, 0.0, 0.0])) > 1e-6
    assert ferrari_canny(ANTI, ANTI, 0.5) == 0.0
    assert not is_force_closure(ANTI, ANTI, 0.5, torsional_mu=0.0)
    # the default torsion is none: the antipodal pair is then not in force closure
    assert force_closure_margin(ANTI, ANTI, 0.5) == 0.0
    assert force_closure_margin(ANTI, ANTI, 0.5, torsional_mu=0.01) > 0.0
