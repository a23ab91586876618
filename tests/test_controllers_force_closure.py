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
