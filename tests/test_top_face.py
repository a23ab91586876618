"""The top-face trap and its escape, eq. (5') (controllers/top_face.py, docs/design.md section 11).

Hand-computed expectations on an upright cylinder of radius R = 0.04 m: two side contacts at
(±R, 0, 0) with normals (±1, 0, 0) and one on the top face at (0, 0.01, 0.05) with normal
(0, 0, 1). Then f = (0, 0, 1), eq. (3) gives the side contacts −(I − n_j n_jᵀ) f = (0, 0, −1)
(down the rulings) and the top contact −(I − n_3 n_3ᵀ) f = 0; eq. (5') gives the top contact
(I − n_3 n_3ᵀ)(r_3 − c_¬3) = (0, 0.01, 0) (c_¬3 = 0) and the side contacts 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import LAW_SPECS, Contacts, Cylinder, approx_null_space_law, force_law, simulate
from controllers.approx_null_space_law import TOP_FACE_PHASE
from controllers.top_face import (
    PERPENDICULAR,
    TOP_COS,
    top_face_escape_velocities,
    top_face_mask,
    with_top_face_escape,
)

R = 0.04
SIDE = np.array([[R, 0.0, 0.0], [-R, 0.0, 0.0]])
SIDE_N = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
TOP = np.array([0.0, 0.01, 0.05])
UP = np.array([0.0, 0.0, 1.0])


def trapped() -> Contacts:
    return Contacts(np.vstack([SIDE, TOP]), np.vstack([SIDE_N, UP]))


def test_the_paper_law_walks_the_side_contacts_down_and_leaves_the_top_one():
    v = force_law(trapped())
    np.testing.assert_allclose(v, [[0, 0, -1], [0, 0, -1], [0, 0, 0]], atol=1e-15)
    # eq. (25) adds the projected moment term, which has no component along the rulings here
    v = approx_null_space_law(trapped())
    np.testing.assert_allclose(v[:2, 2], [-1.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(v[2], 0.0, atol=5e-3)


def test_the_escape_moves_the_top_contact_away_from_the_others_and_holds_them():
    contacts = trapped()
    np.testing.assert_array_equal(top_face_mask(contacts), [False, False, True])
    expected = [[0, 0, 0], [0, 0, 0], [0, 0.01, 0]]
    np.testing.assert_allclose(
        approx_null_space_law(contacts, top_escape=True), expected, atol=1e-15
    )
    # the side contacts at (0.04, 0, 0.02) and (−0.08, 0, 0): c_¬3 = (−0.02, 0, 0.01),
    # r_3 − c_¬3 = (0.02, 0.01, 0.04), its tangential part (0.02, 0.01, 0)
    side = np.add(SIDE, [[0.0, 0.0, 0.02], [-0.04, 0.0, 0.0]])
    moved = Contacts(np.vstack([side, TOP]), np.vstack([SIDE_N, UP]))
    escape = top_face_escape_velocities(moved, top_face_mask(moved))
    np.testing.assert_allclose(escape, [[0, 0, 0], [0, 0, 0], [0.02, 0.01, 0]], atol=1e-15)


def test_the_escape_is_tangential_and_the_others_zero_with_a_tilted_top_face():
    tilt = 0.3  # rad: the top face's normal, cos 0.955 >= TOP_COS
    n3 = np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    side_n = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    contacts = Contacts(np.vstack([[[0, R, 0], [0, -R, 0]], TOP]), np.vstack([side_n, n3]))
    v = with_top_face_escape(contacts, np.ones((3, 3)))
    r_rel = TOP - 0.0  # the others' centroid is the origin
    np.testing.assert_allclose(v[2], r_rel - (r_rel @ n3) * n3, atol=1e-15)
    assert abs(v[2] @ n3) < 1e-15
    np.testing.assert_array_equal(v[:2], 0.0)


@pytest.mark.parametrize(
    "normals, why",
    [
        # three side contacts 90° apart: the middle one is perpendicular to both others, but
        # horizontal (a round side: the others can turn towards it, eq. 3 works)
        ([[1, 0, 0], [0, 1, 0], [-1, 0, 0]], "no normal near the vertical"),
        # the top contact's normal at 30° from the vertical: cos 0.866 < TOP_COS
        ([[1, 0, 0], [-1, 0, 0], [0.5, 0, 0.8660254037844386]], "not a top face"),
        # one side normal 20° off horizontal towards the top: |n_j·n_3| = 0.342 > PERPENDICULAR
        ([[1, 0, 0], [-0.9396926207859084, 0, 0.3420201433256687], [0, 0, 1]], "not across"),
    ],
)
def test_no_escape_outside_the_top_face_configuration(normals, why):
    n = np.array(normals, dtype=float)
    contacts = Contacts(np.vstack([SIDE, TOP]), n)
    assert not top_face_mask(contacts).any(), why
    np.testing.assert_array_equal(
        approx_null_space_law(contacts, top_escape=True), approx_null_space_law(contacts)
    )
    assert LAW_SPECS["approx_null_space"].mode(contacts, {"top_escape": True}) != TOP_FACE_PHASE


def test_thresholds_are_the_documented_angles():
    assert np.degrees(np.arccos(TOP_COS)) == pytest.approx(25.84, abs=0.01)
    assert np.degrees(np.arccos(PERPENDICULAR)) == pytest.approx(75.52, abs=0.01)


def test_batched_sets_are_escaped_one_by_one():
    free = Contacts(np.vstack([SIDE, TOP]), np.array([[1.0, 0, 0], [0, 1, 0], [-1, 0, 0]]))
    batch = Contacts(
        np.stack([trapped().positions, free.positions]),
        np.stack([trapped().normals, free.normals]),
    )
    v = approx_null_space_law(batch, top_escape=True)
    np.testing.assert_allclose(v[0], approx_null_space_law(trapped(), top_escape=True))
    np.testing.assert_allclose(v[1], approx_null_space_law(free))


def test_the_mode_names_the_escape_only_when_it_is_on():
    spec = LAW_SPECS["approx_null_space"]
    assert spec.mode(trapped(), {"top_escape": True}) == TOP_FACE_PHASE
    assert spec.mode(trapped(), {}) == "approx_null_space"
    # two contacts, one on the top face and one on the side: the rim-straddling start
    pair = Contacts(np.vstack([SIDE[:1], TOP]), np.vstack([SIDE_N[:1], UP]))
    assert spec.mode(pair, {"top_escape": True}) == TOP_FACE_PHASE
    np.testing.assert_allclose(
        approx_null_space_law(pair, top_escape=True), [[0, 0, 0], [-R, 0.01, 0]], atol=1e-15
    )


def test_the_closed_loop_escapes_three_contacts_and_leaves_two_to_the_paper():
    """The spec's closed-loop parameters (top_escape, top_escape_contacts = 3): the trapped
    tripod gets eq. (5') and its mode; the rim-straddling pair gets eq. (25) as published,
    unless ``top_escape_contacts`` = 2 is asked for."""
    spec = LAW_SPECS["approx_null_space"]
    params = dict(spec.closed_loop_params)
    assert params == {"top_escape": True, "top_escape_contacts": 3}
    np.testing.assert_allclose(
        spec.law(trapped(), **params), [[0, 0, 0], [0, 0, 0], [0, 0.01, 0]], atol=1e-15
    )
    assert spec.mode(trapped(), params) == TOP_FACE_PHASE
    pair = Contacts(np.vstack([SIDE[:1], TOP]), np.vstack([SIDE_N[:1], UP]))
    np.testing.assert_array_equal(spec.law(pair, **params), approx_null_space_law(pair))
    assert spec.mode(pair, params) == "approx_null_space"
    both = {**params, "top_escape_contacts": 2}
    np.testing.assert_allclose(spec.law(pair, **both), [[0, 0, 0], [-R, 0.01, 0]], atol=1e-15)
    assert spec.mode(pair, both) == TOP_FACE_PHASE


def _top_cap_starts(seed: int, n: int, cylinder: Cylinder) -> np.ndarray:
    """One contact on the top cap within 0.6 R of the axis, two on the upper half of the side,
    0.6π-π apart (the towel roll's trapped starts, design.md section 11)."""
    rng = np.random.default_rng(seed)
    starts = np.zeros((n, 3, 3))
    top = cylinder.height / 2
    for b in range(n):
        phi, gap = rng.uniform(0, 2 * np.pi), rng.uniform(0.6, 1.0) * np.pi
        for j, azimuth in enumerate((phi, phi + gap)):
            starts[b, j] = cylinder.side_point(rng.uniform(0.0, 0.8 * top), azimuth)
        rho, azimuth = rng.uniform(0, 0.6 * cylinder.top_radius), rng.uniform(0, 2 * np.pi)
        starts[b, 2] = [rho * np.cos(azimuth), rho * np.sin(azimuth), top]
    return starts


def _plane_angle(positions: np.ndarray) -> np.ndarray:
    """The angle of the contact plane's normal to the axis (the paper's orientation)."""
    normal = np.cross(positions[:, 1] - positions[:, 0], positions[:, 2] - positions[:, 0])
    return np.arccos(np.abs(normal[:, 2]) / np.linalg.norm(normal, axis=-1))


def test_on_a_cylinder_the_escape_ends_at_the_top_grasp_and_eq25_lengthwise():
    """12 starts on a seed not in design.md's table, where of 24 starts per seed eq. 5' reached the
    top grasp in 88-92 % (8000 steps) and eq. 25 the lengthwise grasp, small residuals, in
    96-100 % (3000 steps). The margins: at p = 0.88 the chance of 7 or fewer top grasps in 12 is
    0.9 %, at p = 0.96 that of 8 or fewer lengthwise ones 0.1 %."""
    cylinder = Cylinder(0.035, 0.11)
    starts = _top_cap_starts(3, 12, cylinder)
    for params, want_top, steps in (({"top_escape": True}, True, 8000), ({}, False, 3000)):
        run = simulate(cylinder, starts, approx_null_space_law, steps=steps, params=params)
        final = run.final_contacts().positions
        small = (run.eps_f[-1] < 1e-3) & (run.eps_m[-1] < 1e-3)
        angle = _plane_angle(final)
        top_grasp = small & cylinder.on_side(final).all(axis=-1) & (angle < 0.3)
        lengthwise = small & (angle > np.pi / 2 - 0.1)
        if want_top:
            assert top_grasp.sum() >= 8, (top_grasp.sum(), angle.round(2), small)
        else:
            assert top_grasp.sum() == 0 and lengthwise.sum() >= 9, (angle.round(2), small)
