"""The compiled kernels of the per-tick path against readable numpy references (hypothesis).

Each kernel of :mod:`graspsim.compiled` is a loop over floats; the maths it computes is stated
here once more in numpy, as the code was before it was compiled, and both the compiled function
and its Python source (``kernel.py_func``, the same loops run by the interpreter) are checked
against that reference on random inputs. The profile is derandomized so that CI sees the same
examples every run.

Tolerances: the kernels sum in the order written, numpy (BLAS, einsum) in its own, so results
agree to rounding (measured <= 2e-15 relative on these inputs, up to ~1e-12 for the sensing of a
force nearly tangent to the pad, the cancellation its docstring describes); 1e-9 sits far above
that and far below any real error (a dropped term or a swapped index changes results by O(1)).
"""

from __future__ import annotations

import os
from ctypes import c_int

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import Contacts, virtual_contacts
from graspsim.contact_memory import (
    CURVATURE_FORGETTING,
    CURVATURE_MAX,
    CURVATURE_MIN_STEP,
    _curvature_along,
    _remember,
)
from graspsim.contact_sensing import _A_EPS, _FORCE_EPS, _MOMENT2_EPS, _sense
from graspsim.grasp_contacts import FINGER_GROUPS, _group, _layout
from graspsim.load_cells import _compensate, _gather
from graspsim.qp.solver import INFINITY, ROW_TOLERANCE, _clip_to_box, _fill_bounds
from graspsim.qp.tasks.contact_tracking import _tracking_rows
from graspsim.qp.tasks.normal_admittance import normal_rows
from graspsim.qp.tasks.pad_rolling import PAD_FRONT, _rates

PROPERTY = settings(max_examples=60, deadline=None, derandomize=True, database=None)
TOL = 1e-9

seeds = st.integers(0, 2**32 - 1)
#: ``vec(f ⊗ τ) @ LEVI_CIVITA = f × τ`` (row-major vec of the outer product).
LEVI_CIVITA = np.zeros((9, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    LEVI_CIVITA[3 * _i + _j, _k] = 1.0
    LEVI_CIVITA[3 * _j + _i, _k] = -1.0
#: numpy's matmul of 2 × 3 by 3 × 3 matrices sums as the kernels' fma chains on OpenBLAS's
#: Haswell kernels (graspsim.blas_kernels pins them): there the compiled sensing equals its
#: reference bit for bit, which keeps the records' bits.
PINNED = os.environ.get("OPENBLAS_CORETYPE") == "Haswell"
compiled_and_python = pytest.mark.parametrize("python", [False, True], ids=["compiled", "python"])


def run(function, python: bool, *args):
    return (function.py_func if python else function)(*args)


def random_rotations(rng: np.random.Generator, k: int) -> np.ndarray:
    q = np.linalg.qr(rng.normal(size=(k, 3, 3)))[0]
    return q * np.sign(np.linalg.det(q))[:, None, None]


# -- sensing ---------------------------------------------------------------------------------


def sense_reference(wrench_site, site_pos, site_rot, r, threshold):
    """The intrinsic sensing of graspsim.contact_sensing's docstring, vectorised numpy (the code
    before it was compiled): positions, normals, normal force, world force, torsion, active."""
    wrench = np.asarray(wrench_site, dtype=float).reshape(-1, 2, 3)
    ft = np.matmul(wrench, site_rot.transpose(0, 2, 1))  # rows (f, τ), world frame
    f = ft[:, 0]
    gram = np.matmul(ft, ft.transpose(0, 2, 1))  # [[f·f, f·τ], [τ·f, τ·τ]]
    f2, tf, t2 = gram[:, 0, 0], gram[:, 0, 1], gram[:, 1, 1]
    force = np.sqrt(f2)
    active = force > threshold
    inv_force = 1.0 / (force + _FORCE_EPS)
    tf_u = tf * inv_force
    big_a = r * r * f2 + _MOMENT2_EPS
    big_b = t2 - big_a
    x = (np.hypot(big_b, (2.0 * r) * tf) - big_b) / (2.0 * big_a)
    a = -np.sqrt(x)
    tau_n = tf_u / (a - _A_EPS)
    den = 1.0 / (tau_n * tau_n + big_a)
    # s = a u + g (τ − (τ·u) u) + h f × τ, g = τ_n / (τ_n² + R²F²), h = R / (τ_n² + R²F²)
    g = tau_n * den
    coef = np.array([(a - g * tf_u) * inv_force, g, r * den]).T[:, None, :]
    cross = (f[:, :, None] * ft[:, 1, None, :]).reshape(-1, 1, 9) @ LEVI_CIVITA
    s = np.matmul(coef, np.concatenate([ft, cross], axis=1))[:, 0]
    fallback = -f * inv_force[:, None]
    no_force = f2 == 0.0
    fallback[no_force] = site_rot[no_force, :, 2]
    s = np.where(active[:, None], s, fallback)
    tau_n = np.where(active, tau_n, 0.0)
    normal_force = np.where(active, -a * force, force)
    return site_pos + r * s, -s, normal_force, f, tau_n, active


@st.composite
def cell_wrenches(draw):
    """Three fingers' site-frame wrenches of every kind the cells see: soft contacts (a force in
    a cone about the pad normal, a small torsion), arbitrary wrenches, below-threshold and zero
    forces; with random site rotations and positions."""
    rng = np.random.default_rng(draw(seeds))
    r = draw(st.floats(0.005, 0.02))
    k = 3
    s = rng.normal(size=(k, 3))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    tangent = np.cross(s, rng.normal(size=(k, 3)))
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    angle = rng.uniform(0.0, np.radians(60.0), size=(k, 1))
    magnitude = rng.uniform(0.01, 20.0, size=(k, 1))
    force = magnitude * (-np.cos(angle) * s + np.sin(angle) * tangent)
    torsion = rng.uniform(-0.005, 0.005, size=(k, 1)) * magnitude
    moment = r * np.cross(s, force) + torsion * s
    kinds = draw(st.lists(st.sampled_from(["soft", "any", "zero"]), min_size=k, max_size=k))
    for i, kind in enumerate(kinds):
        if kind == "any":
            force[i] = rng.normal(size=3)
            moment[i] = rng.normal(size=3) * r
        elif kind == "zero":
            force[i] = 0.0
            moment[i] = 0.0
    rotations = random_rotations(rng, k)
    wrench_site = np.concatenate(
        [np.einsum("kji,kj->ki", rotations, force), np.einsum("kji,kj->ki", rotations, moment)],
        axis=1,
    )
    return wrench_site, rng.normal(size=(k, 3)), rotations, r


@compiled_and_python
@PROPERTY
@given(case=cell_wrenches())
def test_sensing_kernel_matches_numpy_reference(python, case):
    wrench, centres, rotations, r = case
    # The kernel reads MuJoCo's arrays as they are: every site of the model, row-major 3 × 3.
    sites = np.array([4, 1, 2])
    site_xpos = np.zeros((6, 3))
    site_xmat = np.zeros((6, 9))
    site_xpos[sites] = centres
    site_xmat[sites] = rotations.reshape(3, 9)
    got = run(_sense, python, wrench, site_xpos, site_xmat, sites, r, 0.1)
    want = sense_reference(wrench, centres, rotations, r, 0.1)
    np.testing.assert_array_equal(got[5], want[5])
    for value, reference in zip(got[:5], want[:5], strict=True):
        np.testing.assert_allclose(value, reference, rtol=TOL, atol=TOL * 20.0)
        if PINNED:
            np.testing.assert_array_equal(value, reference)


# -- load cells ------------------------------------------------------------------------------


@compiled_and_python
@PROPERTY
@given(seed=seeds)
def test_load_cell_kernels_match_numpy_reference(python, seed):
    """The raw readings' gather and the tare and weight compensation:
    ``bias − raw − [Rᵀ w, 0]`` (graspsim.load_cells' docstring)."""
    rng = np.random.default_rng(seed)
    sensordata = rng.normal(size=40)
    force_adr = rng.permutation(40)[:9].reshape(3, 3)
    torque_adr = rng.permutation(40)[:9].reshape(3, 3)
    raw = run(_gather, python, sensordata, force_adr, torque_adr)
    np.testing.assert_array_equal(
        raw, np.concatenate([sensordata[force_adr], sensordata[torque_adr]], axis=1)
    )
    sites = np.array([3, 0, 5])
    rotations = random_rotations(rng, 3)
    site_xmat = rng.normal(size=(7, 9))
    site_xmat[sites] = rotations.reshape(3, 9)
    bias, weight = rng.normal(size=(3, 6)), rng.normal(size=(3, 3))
    weight_site = np.concatenate(
        [np.einsum("kji,kj->ki", rotations, weight), np.zeros((3, 3))], axis=1
    )
    np.testing.assert_allclose(
        run(_compensate, python, bias, raw, weight, site_xmat, sites),
        bias - raw - weight_site,
        rtol=TOL,
        atol=TOL,
    )


# -- contact memory --------------------------------------------------------------------------


def remember_reference(positions, normals, age, step_moments, turn_moments, sensed, active):
    """ContactMemory.update's moments, points and ages in numpy (the code before it was
    compiled); updates the arrays in place and returns the new ages."""
    moved = active & (age == 0)
    step = (sensed[0] - positions)[moved]
    turn = (sensed[1] - normals)[moved]
    step_moments[moved] = CURVATURE_FORGETTING * step_moments[moved] + (
        step[:, :, None] * step[:, None, :]
    )
    turn_moments[moved] = CURVATURE_FORGETTING * turn_moments[moved] + (
        turn[:, :, None] * step[:, None, :]
    )
    positions[active] = sensed[0][active]
    normals[active] = sensed[1][active]
    return np.where(active, 0, age + 1)


def curvature_reference(step_moments, turn_moments, fingers, directions):
    d = directions / np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-12)
    spanned = np.einsum("ki,kij,kj->k", d, step_moments[fingers], d)
    turned = np.einsum("ki,kij,kj->k", d, turn_moments[fingers], d)
    kappa = np.where(spanned > CURVATURE_MIN_STEP**2, turned / np.maximum(spanned, 1e-18), 0)
    return np.clip(kappa, 0.0, CURVATURE_MAX)


@compiled_and_python
@PROPERTY
@given(seed=seeds, ticks=st.integers(1, 12))
def test_contact_memory_kernels_match_numpy_reference(python, seed, ticks):
    """A few ticks of sensed contacts that come and go (steps of 0.01-1 mm, normals turning
    with a random curvature), then the curvature along random directions, including ones the
    steps do not span and a zero direction."""
    rng = np.random.default_rng(seed)
    state = [np.zeros((3, 3)), np.zeros((3, 3)), np.full(3, 4), np.zeros((3, 3, 3))]
    state.append(np.zeros((3, 3, 3)))
    reference = [array.copy() for array in state]
    point, normal = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    shape = rng.normal(size=(3, 3, 3)) * 30.0
    for _ in range(ticks):
        step = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-5, -3, size=(3, 1))
        point = point + step
        normal = normal + np.einsum("kij,kj->ki", shape, step)
        active = rng.random(3) < 0.8
        state[2] = run(_remember, python, *state, point, normal, active)
        reference[2] = remember_reference(*reference, (point, normal), active)
        for value, expected in zip(state, reference, strict=True):
            np.testing.assert_array_equal(value, expected)  # elementwise: the same bits
    fingers = rng.integers(0, 3, size=rng.integers(1, 4))
    directions = rng.normal(size=(len(fingers), 3))
    directions[0] *= rng.choice([0.0, 1.0, 1e-4])
    # Bit for bit: the kernel sums in numpy's einsum order.
    np.testing.assert_array_equal(
        run(_curvature_along, python, state[3], state[4], fingers, directions),
        curvature_reference(reference[3], reference[4], fingers, directions),
    )


# -- task rows -------------------------------------------------------------------------------


def tracking_reference(jacobians, normals, velocities, curvature, radius):
    """ContactTrackingTask's rows P_i J_i and targets P_i (1 + R κ_i) v_i in numpy."""
    linear = jacobians[:, :3]
    along = np.einsum("mk,mkn->mn", normals, linear)
    projected = linear - normals[:, :, None] * along[:, None, :]
    scaled = (1.0 + radius * curvature)[:, None] * velocities
    target = scaled - normals * np.sum(normals * scaled, axis=1, keepdims=True)
    return projected.reshape(-1, jacobians.shape[2]), target.reshape(-1)


def rates_reference(origins, fronts, points, gain, dead_band):
    """PadRollingTask's rates in numpy: ω = k (θ − θ_0) (s* × s)/|s* × s| beyond the band."""
    offset = points - origins
    axis = np.cross(fronts, offset)
    sine = np.linalg.norm(axis, axis=1)
    stray = np.arctan2(sine, np.sum(fronts * offset, axis=1)) - dead_band
    length = np.linalg.norm(offset, axis=1)
    turning = (stray > 0) & (sine > 1e-9 * np.maximum(length, 1e-9))
    scale = np.where(turning, gain * stray / np.where(turning, sine, 1.0), 0.0)
    return scale[:, None] * axis


@compiled_and_python
@PROPERTY
@given(seed=seeds, m=st.integers(0, 3))
def test_task_row_kernels_match_numpy_reference(python, seed, m):
    rng = np.random.default_rng(seed)
    jacobians = rng.normal(size=(m, 6, 11))
    normals = rng.normal(size=(m, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    velocities, curvature = rng.normal(size=(m, 3)) * 0.01, rng.uniform(0, 100, size=m)
    rows, target = run(_tracking_rows, python, jacobians, normals, velocities, curvature, 0.012)
    want_rows, want_target = tracking_reference(jacobians, normals, velocities, curvature, 0.012)
    np.testing.assert_allclose(rows, want_rows, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(target, want_target, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(
        run(normal_rows, python, jacobians, normals),
        np.einsum("mk,mkn->mn", normals, jacobians[:, :3]),
        rtol=TOL,
        atol=TOL,
    )
    origins, rotations = rng.normal(size=(m, 3)), random_rotations(rng, m)
    # Contacts anywhere on the pad, some at its front (inside the dead band) and one at its
    # centre (no direction).
    points = origins + 0.012 * rng.normal(size=(m, 3))
    if m:
        points[0] = origins[0] + 0.012 * rng.choice([0.0, 1.0]) * (rotations[0] @ PAD_FRONT)
    gain, dead_band = rng.uniform(0.5, 5.0), rng.uniform(0.0, 0.5)
    fronts = rotations @ PAD_FRONT
    np.testing.assert_allclose(
        run(_rates, python, origins, rotations, points, gain, dead_band),
        rates_reference(origins, fronts, points, gain, dead_band),
        rtol=TOL,
        atol=TOL,
    )


# -- grouping --------------------------------------------------------------------------------


@compiled_and_python
@PROPERTY
@given(seed=seeds, contacts=st.sampled_from([2, 3]), scale=st.floats(0.01, 10.0))
def test_grouping_kernel_equals_virtual_contacts(python, seed, contacts, scale):
    """The compiled grouping against the controllers' numpy (the physical contacts' unit normals
    and scaled positions, controllers.virtual_contacts' means): bit for bit, the groups having
    one or two members (their means are sums of halves, exact in any order); a group whose
    normals cancel gives the flag where virtual_contacts raises."""
    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(3, 3))
    normals = rng.normal(size=(3, 3)) * rng.uniform(0.5, 2.0)
    active = rng.random(3) < 0.85
    if rng.random() < 0.2:
        normals[1] = -normals[0]  # F1 and F2 cancel (one virtual finger for two contacts)
    members = [[i for i in group if active[i]] for group in FINGER_GROUPS[contacts]]
    if any(not group for group in members):
        return
    fingers, groups, finger_array, bounds = _layout(tuple(map(tuple, members)))
    unit, scaled, virtual_positions, virtual_normals, cancelled = run(
        _group, python, positions, normals, finger_array, bounds, scale
    )
    selected = normals[fingers]
    want_unit = selected / np.sqrt(np.sum(selected * selected, axis=1, keepdims=True))
    np.testing.assert_array_equal(unit, want_unit)
    np.testing.assert_array_equal(scaled, positions[fingers] / scale)
    physical = Contacts._trusted(positions[fingers] / scale, want_unit)
    try:
        virtual = virtual_contacts(physical, groups)
    except ValueError:
        assert cancelled
        return
    assert not cancelled
    np.testing.assert_array_equal(virtual_positions, virtual.positions)
    np.testing.assert_array_equal(virtual_normals, virtual.normals)


# -- the solver's bounds ---------------------------------------------------------------------


@compiled_and_python
@PROPERTY
@given(seed=seeds, rows=st.integers(0, 4))
def test_solver_bound_kernels_match_numpy_reference(python, seed, rows):
    """DAQP's bound buffers and the clip of its solution against the numpy they replaced
    (elementwise, so equal bit for bit): infinite, fixed and ordinary bounds, a NaN solution."""
    rng = np.random.default_rng(seed)
    n = 11
    low = rng.choice([-np.inf, -1.0, 0.0], size=n) * rng.uniform(0.5, 2.0, size=n)
    high = rng.choice([np.inf, 1.0], size=n) * rng.uniform(0.5, 2.0, size=n)
    fixed_at = rng.random(n) < 0.2
    low[fixed_at] = high[fixed_at] = 0.0
    bound = rng.normal(size=rows)
    upper, lower = np.full(n + rows, 7.0), np.full(n + rows, 7.0)
    sense = np.full(n + rows, 3, dtype=c_int)
    fixed = run(_fill_bounds, python, low, high, bound, upper, lower, sense)
    np.testing.assert_array_equal(upper, np.concatenate([np.minimum(high, INFINITY), bound]))
    np.testing.assert_array_equal(
        lower, np.concatenate([np.maximum(low, -INFINITY), np.full(rows, -INFINITY)])
    )
    np.testing.assert_array_equal(sense, np.concatenate([(low == high) * 5, np.zeros(rows)]))
    assert fixed == np.count_nonzero(low == high)
    x = rng.normal(size=n) * 2.0
    x[rng.random(n) < 0.1] = np.nan
    clipped = np.minimum(np.maximum(x, low), high)
    at_bound = (clipped <= low + ROW_TOLERANCE) | (clipped >= high - ROW_TOLERANCE)
    assert run(_clip_to_box, python, x, low, high) == np.count_nonzero(at_bound)
    np.testing.assert_array_equal(x, clipped)
