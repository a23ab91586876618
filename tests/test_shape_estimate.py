"""The shape operator estimated from touch (controllers/shape_estimate.py, eq. 7's K) against
the analytic one, on a sphere, a cylinder (the capsule's side) and an ellipsoid, with contacts
moved by the kinematic simulator of controllers/ and along small loops on the surface."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import Capsule, Ellipsoid, Sphere, random_starts, simulate
from controllers.frames import tangent_basis
from controllers.shape_estimate import (
    MIN_SAMPLES,
    MIN_SPREAD,
    estimate_shape_operator,
    unit_curvature,
)

#: Object-sized surfaces (m): the towel roll's radius, the squirt bottle's, a bottle-like
#: ellipsoid.
SURFACES = {
    "sphere": Sphere(radius=0.05),
    "cylinder": Capsule(radius=0.035, half_length=0.1),
    "ellipsoid": Ellipsoid((0.04, 0.06, 0.1)),
}
#: Points on each surface to probe (the cylinder's on its straight side).
POINTS = {
    "sphere": [(0.05, 0.0, 0.0), (0.0, 0.03, 0.04)],
    "cylinder": [(0.035, 0.0, 0.0), (0.0, -0.035, 0.05)],
    "ellipsoid": [(0.04, 0.0, 0.0), (0.0, 0.06, 0.0), (0.02, 0.03, 0.07)],
}


def _loop(surface, point, radius: float, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Contacts on a small loop around ``point`` (a circle of ``radius`` in its tangent plane,
    projected onto the surface): a window that explores both tangent directions."""
    centre = surface.project(np.asarray(point, dtype=float))
    basis = tangent_basis(surface.normal(centre))
    angles = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    ring = centre + radius * (
        np.cos(angles)[:, None] * basis[0] + np.sin(angles)[:, None] * basis[1]
    )
    positions = surface.project(ring)
    return positions, surface.normal(positions)


def _relative_error(estimate: np.ndarray, truth: np.ndarray) -> float:
    return float(np.linalg.norm(estimate - truth) / np.linalg.norm(truth))


@pytest.mark.parametrize("name", list(SURFACES))
def test_a_loop_recovers_the_whole_operator(name):
    """Noise-free samples on a 4 mm loop: the full 2x2 operator at the loop's centre within
    5 % (the prior, a sphere of a wrong radius, is overruled; the ridge shrinks by about 3 %),
    symmetric and on the tangent plane."""
    surface = SURFACES[name]
    for point in POINTS[name]:
        positions, normals = _loop(surface, point, 4e-3, 12)
        centre = surface.project(np.asarray(point, dtype=float))
        tangent = np.eye(3) - np.outer(normals[-1], normals[-1])
        truth = tangent @ surface.shape_operator(centre) @ tangent  # the loop's centre
        prior = unit_curvature(normals[-1], 5.0)
        estimate = estimate_shape_operator(positions, normals, prior)
        assert _relative_error(estimate, truth) < 0.05, (name, point)
        np.testing.assert_allclose(estimate, estimate.T, atol=1e-12)
        np.testing.assert_allclose(estimate @ normals[-1], 0.0, atol=1e-9)


@pytest.mark.parametrize("name", list(SURFACES))
def test_sensing_noise_costs_little_on_a_loop(name):
    """With the load cells' noise level on the samples (normals 0.3°, points 0.1 mm per axis),
    a 4 mm loop still gives the operator within 20 % (median over 40 draws)."""
    surface = SURFACES[name]
    rng = np.random.default_rng(7)
    errors = []
    for point in POINTS[name]:
        clean, normals = _loop(surface, point, 4e-3, 12)
        truth = surface.shape_operator(surface.project(np.asarray(point, dtype=float)))
        for _ in range(40):
            positions = clean + rng.normal(0.0, 1e-4, clean.shape)
            noisy = normals + rng.normal(0.0, np.radians(0.3), normals.shape)
            noisy /= np.linalg.norm(noisy, axis=1, keepdims=True)
            prior = unit_curvature(noisy[-1], 5.0)
            errors.append(_relative_error(estimate_shape_operator(positions, noisy, prior), truth))
    assert np.median(errors) < 0.2


def _spaced(path: np.ndarray, spacing: float) -> np.ndarray:
    """Indices of a path's samples at least ``spacing`` apart (as the contact memory bins them)."""
    keep = [0]
    for index in range(1, len(path)):
        if np.linalg.norm(path[index] - path[keep[-1]]) >= spacing:
            keep.append(index)
    return np.array(keep)


@pytest.mark.parametrize("name", list(SURFACES))
def test_along_law_trajectories_the_explored_direction_is_right(name):
    """Contacts moved by eq. 25 in the kinematic simulator mostly slide in one direction d: the
    window then determines S d (both of its components): median error 5 % of |S| at the
    window's middle, at most 15 % (the windows span 11 mm of a path whose curvature changes).
    S d is the part eq. 7 needs when the contacts follow the force term (its projector's row
    g_i = P_i S_i P_i f); the unexplored curvature stays near the prior."""
    surface = SURFACES[name]
    starts = random_starts(surface, 2, 6, seed=3)
    trajectory = simulate(surface, starts, "approx_null_space", steps=300, max_step=0.01)
    errors = []
    for start in range(starts.shape[0]):
        for contact in range(2):
            path = trajectory.positions[:, start, contact]
            normals = trajectory.normals[:, start, contact]
            index = _spaced(path, 1e-3)
            for end in range(12, len(index)):
                window = index[end - 12 : end]
                positions, window_normals = path[window], normals[window]
                if name == "cylinder" and np.abs(positions[:, 2]).max() > surface.half_length:
                    continue  # the capsule's caps: only its cylindrical side is the cylinder
                offsets = positions - positions.mean(axis=0)
                values, vectors = np.linalg.eigh(offsets.T @ offsets / len(offsets))
                if np.sqrt(values[-1]) < 2 * MIN_SPREAD:
                    continue
                d = vectors[:, -1]
                middle = positions[len(positions) // 2]  # the fit describes the window
                tangent = np.eye(3) - np.outer(window_normals[-1], window_normals[-1])
                truth = tangent @ surface.shape_operator(middle) @ tangent
                prior = unit_curvature(window_normals[-1], 5.0)
                estimate = estimate_shape_operator(positions, window_normals, prior)
                errors.append(np.linalg.norm((estimate - truth) @ d) / np.linalg.norm(truth))
    errors = np.array(errors)
    assert len(errors) >= 10, f"too few windows with enough motion on the {name}"
    assert np.median(errors) < 0.05 and errors.max() < 0.15, (np.median(errors), errors.max())


def test_fallback_too_few_samples_or_too_little_motion():
    """The stated fallback: with fewer than MIN_SAMPLES samples, or an RMS displacement below
    MIN_SPREAD, the estimate is the prior (projected on the newest tangent plane)."""
    sphere = SURFACES["sphere"]
    positions, normals = _loop(sphere, (0.05, 0.0, 0.0), 4e-3, 12)
    newest = normals[MIN_SAMPLES - 2]
    short = estimate_shape_operator(
        positions[: MIN_SAMPLES - 1], normals[: MIN_SAMPLES - 1], unit_curvature(newest, 7.0)
    )
    np.testing.assert_allclose(short, unit_curvature(newest, 7.0), atol=1e-9)
    tiny, tiny_normals = _loop(sphere, (0.05, 0.0, 0.0), 0.5 * MIN_SPREAD, 12)
    still = estimate_shape_operator(tiny, tiny_normals, unit_curvature(tiny_normals[-1], 7.0))
    np.testing.assert_allclose(still, unit_curvature(tiny_normals[-1], 7.0), atol=1e-6)


def test_a_straight_slide_keeps_the_prior_across_it():
    """On the cylinder, sliding along the axis explores only the flat direction: its
    curvature comes out 0, the curvature around the axis is the prior's."""
    cylinder = SURFACES["cylinder"]
    path = cylinder.project(np.array([[0.035, 0.0, z] for z in np.linspace(0.0, 0.012, 12)]))
    normals = cylinder.normal(path)
    prior = unit_curvature(normals[-1], 20.0)
    estimate = estimate_shape_operator(path, normals, prior)
    axis, around = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    assert abs(axis @ estimate @ axis) < 0.5
    assert around @ estimate @ around == pytest.approx(20.0, rel=0.02)


def test_eigenvalues_are_clipped_to_a_convex_object():
    """Normals that turn against the motion (a concave reading, from noise) give K = 0, not a
    negative curvature; max_curvature caps the rest."""
    sphere = SURFACES["sphere"]
    positions, normals = _loop(sphere, (0.05, 0.0, 0.0), 4e-3, 12)
    mirrored = 2 * normals[-1] * (normals @ normals[-1])[:, None] - normals  # n turns the other way
    prior = np.zeros((3, 3))
    assert np.linalg.eigvalsh(estimate_shape_operator(positions, mirrored, prior)).min() > -1e-9
    capped = estimate_shape_operator(positions, normals, prior, max_curvature=5.0)
    assert np.linalg.eigvalsh(capped).max() <= 5.0 + 1e-9
