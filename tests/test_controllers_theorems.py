"""The paper's statements checked numerically on analytic surfaces (fixed seeds).

Convergence means ε_f < 1e-6 and ε_m < 1e-6 with m divided by the characteristic length
(1 for every surface here). Steps use the simulator default dt = 1 / (k · κ_max).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from controllers import (
    LAWS,
    Capsule,
    Contacts,
    Ellipsoid,
    Sphere,
    Superellipsoid,
    common_tangent_frames,
    ferrari_canny,
    is_force_closure,
    is_parallel_opposition,
    random_starts,
    simulate,
)
from controllers.paper_form import jacobians

ELLIPSOID = Ellipsoid((0.6, 0.8, 1.0))
BOX = Superellipsoid((0.6, 0.8, 1.0), 4.0)  # the "rounded box"
CAPSULE = Capsule(0.5, 0.5)
N_STARTS = 60


def run(surf, k, law, seed, steps=1000, **params):
    starts = random_starts(surf, k, N_STARTS, seed)
    return simulate(surf, starts, law, steps=steps, params=params)


# --- Theorem 1 --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "surf", [Sphere(1.0), ELLIPSOID, BOX, CAPSULE], ids=["sphere", "ellipsoid", "box", "capsule"]
)
@pytest.mark.parametrize("k", [2, 3])
def test_theorem1_force_law_lyapunov(surf, k):
    """V = ½|f|² never increases under eq. (3) with small steps; it reaches f = 0 or parallel
    opposition. (On the rounded box the curvature vanishes at the face centres, so f decays
    only algebraically there: within the budget |f| < 1e-2 is asserted, not f = 0.)"""
    starts = random_starts(surf, k, 40, seed=10 + k)
    dt = 0.25 / (k * surf.max_curvature)
    tr = simulate(surf, starts, "force", steps=1500, dt=dt, tol=0.0, stop_when_converged=False)
    assert np.diff(tr.eps_f, axis=0).max() <= 1e-12
    fnorm = np.sqrt(2 * tr.eps_f[-1])
    po = is_parallel_opposition(tr.final_contacts())
    if surf is BOX:
        assert np.all((fnorm < 1e-2) | po)
    else:
        assert np.all((fnorm < 1e-6) | po)


def test_theorem1_escape_leaves_parallel_opposition():
    """Two contacts on one straight line of the capsule's cylinder: eq. (3) alone is stuck
    (gradient 0, f ≠ 0); with eq. (5) the contacts separate, reach the caps and f → 0."""
    start = np.array([[[0.5, 0.0, 0.1], [0.5, 0.0, -0.05]]])
    stuck = simulate(CAPSULE, start, "force", steps=200, dt=0.1, params={"escape": False})
    assert np.allclose(stuck.positions[-1], stuck.positions[0])
    assert stuck.eps_f[-1, 0] == pytest.approx(2.0)
    assert is_parallel_opposition(Contacts(start[0], CAPSULE.normal(start[0])))
    free = simulate(CAPSULE, start, "force", steps=1000, dt=0.1, stop_when_converged=False)
    po = is_parallel_opposition(Contacts(free.positions[:, 0], free.normals[:, 0]))
    left = int(np.argmin(po))
    assert 0 < left < 200 and not po[left:].any()  # leaves, and never returns
    assert free.eps_f[-1, 0] < 1e-12
    assert np.diff(free.eps_f[:, 0]).max() <= 1e-12


# --- Theorems 2 and 3 ---------------------------------------------------------------------


@pytest.mark.parametrize("k", [2, 3])
def test_theorems2_3_null_space_converges_to_force_closure_on_ellipsoid(k):
    """Eq. (7) has no step count in the paper; 3 contacts need up to ~2000 steps here (within
    1000 steps 93-100 % of starts, depending on the seed, the rest still converging)."""
    tr = run(ELLIPSOID, k, "null_space", seed=20 + k, steps=2000)
    assert tr.success.mean() >= 0.95
    final = tr.final_contacts()
    ok = np.flatnonzero(tr.success)
    for b in ok:
        r, n = final.positions[b], final.normals[b]
        assert is_force_closure(r, n, 0.5, torsional_mu=0.01)
        assert ferrari_canny(r, n, 0.5, torsional_mu=0.01) > 0
        if k == 2:  # Lemma 2: without torsional friction an antipodal pair is not FC
            assert not is_force_closure(r, n, 0.5)
        else:  # Lemma 1: three contacts need only μ > 0
            assert is_force_closure(r, n, 0.2)


def test_theorem2_w_decreases_at_force_equilibrium():
    """Two contacts on an ellipsoid: once f ≈ 0, W = ½|r_1 − r_2|² never increases (eq. 9)."""
    tr = run(ELLIPSOID, 2, "null_space", seed=24, steps=400)
    d = tr.positions[:, :, 0] - tr.positions[:, :, 1]
    w = 0.5 * np.sum(d * d, axis=-1)
    at_eq = tr.eps_f[:-1] < 1e-10
    dw = np.diff(w, axis=0)
    assert at_eq.sum() > 100
    assert dw[at_eq].max() <= 1e-9


# --- Theorem 4 ---------------------------------------------------------------------------


@pytest.mark.parametrize("k", [2, 3])
def test_theorem4_switching_residual_shrinks_with_beta(k):
    """Final residual max(|f|, |m|) (median over starts, last 300 of 1500 steps) falls as
    β → 0 on the rounded box, where the switching law chatters at |f| ≈ β."""
    starts = random_starts(BOX, k, 40, seed=30 + k)
    medians = []
    for beta in (0.1, 0.03, 0.01, 0.003):
        tr = simulate(
            BOX,
            starts,
            "switching",
            steps=1500,
            params={"beta": beta},
            tol=0.0,
            stop_when_converged=False,
        )
        res = np.sqrt(2 * np.maximum(tr.eps_f[-300:], tr.eps_m[-300:])).max(axis=0)
        medians.append(np.median(res))
    assert all(a > b for a, b in itertools.pairwise(medians)), medians
    assert medians[-1] < 0.1 * medians[0]


# --- eq. (25) and eq. (7): convergence rates ----------------------------------------------


@pytest.mark.parametrize("k", [2, 3])
def test_approx_null_space_converges_on_ellipsoids(k):
    """Eq. (25) with the damped projector: >= 95 % of random starts within 1000 steps."""
    tr = run(ELLIPSOID, k, "approx_null_space", seed=40 + k)
    assert tr.success.mean() >= 0.95
    assert np.percentile(tr.converged_step[tr.success], 90) < 1000


@pytest.mark.parametrize("surf", [ELLIPSOID, BOX], ids=["ellipsoid", "box"])
@pytest.mark.parametrize("k", [2, 3])
def test_exact_null_space_converges(surf, k):
    tr = run(surf, k, "null_space", seed=50 + k, steps=2000)
    assert tr.success.mean() >= 0.95


def test_projector_choice_decides_two_contact_convergence_on_box():
    """The design choice, tested as the README states it: on the rounded box (p = 4) with two
    contacts the damped projector converges from every start (100 %), the strict pseudo-inverse
    from about 5 %. Measured on these 60 starts: 60/60 and 3/60 (seeds 61, 62: 60/60 and 3/60,
    5/60). The strict bound 10 % (6/60) leaves two starts of room over the worst measured seed
    and sits 90 points below the damped projector's rate, the effect the test is about."""
    damped = run(BOX, 2, "approx_null_space", seed=60)
    strict = run(BOX, 2, "approx_null_space", seed=60, damping=0.0)
    assert damped.success.all()
    assert strict.success.mean() <= 0.10


def test_approx_null_space_measured_on_capsule_and_box():
    """Measurements where the paper is silent (see experiments/compare_laws.py): eq. (25)
    converges on the capsule for 2 and 3 contacts, and on the rounded box for 2; with 3
    contacts on the rounded box it does NOT converge — the contacts keep moving (no stall)."""
    for k in (2, 3):
        assert run(CAPSULE, k, "approx_null_space", seed=70 + k).success.mean() >= 0.95
    assert run(BOX, 2, "approx_null_space", seed=72).success.mean() >= 0.95
    box3 = run(BOX, 3, "approx_null_space", seed=73)
    assert box3.success.mean() < 0.5
    assert np.median(box3.speed[-100:].max(axis=0)) > 1e-2  # cycling, not stalled


# --- Appendix lemmas ----------------------------------------------------------------------


def shared_v_frames(rng, n):
    """Random pairs of right-handed frames (u_i, v, n_i) sharing v, as the project builds them
    for Section V-B (:func:`controllers.common_tangent_frames`, batched): random unit normals,
    v ∥ n1 × n2, u_i = v × n_i. The lemmas are then checked on the project's frames."""
    n1 = rng.standard_normal((n, 3))
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = rng.standard_normal((n, 3))
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    u1, u2, v = common_tangent_frames(n1, n2)
    return u1, n1, u2, n2, v


def test_lemma3():
    u1, n1, u2, n2, v = shared_v_frames(np.random.default_rng(80), 2000)
    assert np.allclose(np.cross(u1, v), n1) and np.allclose(np.cross(u2, v), n2)
    assert np.allclose(np.sum(v * n1, 1), 0) and np.allclose(np.sum(v * n2, 1), 0)
    assert np.allclose(np.sum(n1 * u2, 1), -np.sum(n2 * u1, 1), atol=1e-12)


def test_lemma4():
    u1, n1, _, n2, _ = shared_v_frames(np.random.default_rng(81), 4000)
    keep = np.sum(n1 * n2, 1) <= 0
    assert keep.sum() > 1000
    a = np.abs(np.sum(n2 * u1, 1))[keep]
    f = np.linalg.norm(n1 + n2, axis=1)[keep]
    assert np.all(a <= f + 1e-12) and np.all(f <= np.sqrt(2) * a + 1e-12)


def test_lemma5():
    rng = np.random.default_rng(82)
    u1, n1, u2, n2, v = shared_v_frames(rng, 4000)
    keep = np.sum(n1 * n2, 1) <= 0
    r = rng.standard_normal((4000, 3))
    s = np.sum(r * v, 1)
    a = np.sum(r * np.cross(n2, u1), 1)
    b = np.sum(r * np.cross(n1, u2), 1)
    assert np.all((s * a)[keep] <= 1e-12) and np.all((s * b)[keep] <= 1e-12)
    r0 = r - s[:, None] * v  # s = 0
    assert np.allclose(np.sum(r0 * np.cross(n2, u1), 1), 0, atol=1e-12)
    assert np.allclose(np.sum(r0 * np.cross(n1, u2), 1), 0, atol=1e-12)


def test_eq16_17_force_gradient_in_common_frame():
    """In the Section V-B frames, −Ĵ_fᵀ f = −(α, 0, −α, 0) with α = u_1·n_2 (eqs. 16, 17)."""
    rng = np.random.default_rng(83)
    for _ in range(50):
        n = rng.standard_normal((2, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        u1, u2, v = common_tangent_frames(n[0], n[1])
        c = Contacts(rng.standard_normal((2, 3)), n)
        jf, _, _ = jacobians(c, np.stack([np.stack([u1, v]), np.stack([u2, v])]))
        g = jf.T @ n.sum(0)
        alpha = u1 @ n[1]
        assert np.allclose(g, [alpha, 0, -alpha, 0], atol=1e-12)
        assert np.allclose(LAWS["force"](c), -np.stack([alpha * u1, -alpha * u2]), atol=1e-12)
