"""The contact memory (last contacts, ages, the curvature estimate, the shape windows) and the
grouping of sensed contacts into the (virtual) fingers a law acts on."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import eps_f, eps_m
from controllers.shape_estimate import bounded, fit_shape_operator, unit_curvature
from graspsim.contact_memory import CURVATURE_MAX, ContactMemory
from graspsim.contact_sensing import SensedContacts
from graspsim.grasp_contacts import grasp_contacts


def _sensed(positions, normals, active) -> SensedContacts:
    positions, normals = np.asarray(positions, float), np.asarray(normals, float)
    return SensedContacts(
        positions=positions,
        normals=normals,
        normal_force=np.ones(3),
        force_world=-normals,
        torsion=np.zeros(3),
        active=np.asarray(active, bool),
    )


def _on_sphere(angle: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    normal = np.array([np.cos(angle), np.sin(angle), 0.0])
    return radius * normal, normal


def test_memory_keeps_a_lost_contact_and_ages_it():
    memory = ContactMemory(3, lost_ticks=8)
    assert (memory.age > 8).all()  # nothing known yet
    p, n = _on_sphere(0.0, 0.05)
    memory.update(_sensed([p, p, p], [n, n, n], [True, True, False]))
    assert list(memory.age[:2]) == [0, 0] and memory.age[2] > 8
    memory.update(_sensed(np.zeros((3, 3)), np.tile([0, 0, 1.0], (3, 1)), [True, False, False]))
    assert list(memory.age[:2]) == [0, 1]
    np.testing.assert_allclose(memory.positions[1], p)  # the lost contact's last point ...
    np.testing.assert_allclose(memory.normals[1], n)  # ... and normal are kept
    np.testing.assert_allclose(memory.positions[0], 0.0)  # the active one follows


@pytest.mark.parametrize("radius", [0.02, 0.05, 0.1])
def test_curvature_estimate_along_the_motion_on_a_sphere(radius):
    """Sliding along a great circle of a sphere of radius R: κ = 1/R along the motion (within
    5 %; a sign or axis error gives 0 or a negative, clipped, value), 0 across it (unexplored)."""
    memory = ContactMemory(3, lost_ticks=8)
    for k in range(30):
        p, n = _on_sphere(0.002 / radius * k, radius)  # 2 mm per tick
        memory.update(_sensed([p] * 3, [n] * 3, [True, False, False]))
    along = np.array([[-np.sin(0.058 / radius), np.cos(0.058 / radius), 0.0]])
    across = np.array([[0.0, 0.0, 1.0]])
    assert memory.curvature_along(np.array([0]), along)[0] == pytest.approx(1 / radius, rel=0.05)
    assert memory.curvature_along(np.array([0]), across)[0] == 0.0
    assert memory.curvature_along(np.array([1]), along)[0] == 0.0  # finger 1 never moved


def test_curvature_estimate_is_clipped():
    memory = ContactMemory(3, lost_ticks=8)
    for k in range(10):  # a 1 mm sphere: κ = 1000 /m, beyond what is believed
        p, n = _on_sphere(0.5 * k, 0.001)
        memory.update(_sensed([p] * 3, [n] * 3, [True, False, False]))
    direction = np.array([[0.0, 1.0, 0.0]])
    assert memory.curvature_along(np.array([0]), direction)[0] <= CURVATURE_MAX


def test_two_contact_grouping_makes_one_virtual_finger_of_f1_and_f2():
    # F1 and F2 side by side at x = +0.05, F3 opposite: an antipodal grasp of a 5 cm sphere.
    p1, p2, p3 = [0.05, 0.01, 0.0], [0.05, -0.01, 0.0], [-0.05, 0.0, 0.0]
    n1, n2, n3 = [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]
    grasp = grasp_contacts(np.array([p1, p2, p3]), np.array([n1, n2, n3]), [1, 1, 1], 2, 0.1)
    assert grasp.fingers == [0, 1, 2] and grasp.groups == [[0, 1], [2]]
    np.testing.assert_allclose(grasp.physical.positions, np.array([p1, p2, p3]) / 0.1)
    assert grasp.virtual.positions.shape == (2, 3)
    assert grasp.residuals() == pytest.approx((0.0, 0.0), abs=1e-12)
    assert grasp.residuals() == pytest.approx(
        (float(eps_f(grasp.virtual)), float(eps_m(grasp.virtual))), abs=1e-15
    )
    # F2 off the object: F1 alone is the virtual finger.
    alone = grasp_contacts(np.array([p1, p2, p3]), np.array([n1, n2, n3]), [1, 0, 1], 2, 0.1)
    assert alone.fingers == [0, 2] and alone.groups == [[0], [1]]
    # F3 off the object: no grasp.
    assert grasp_contacts(np.array([p1, p2, p3]), np.array([n1, n2, n3]), [1, 1, 0], 2, 0.1) is None


def test_residuals_of_three_contacts_by_hand():
    """r = (0,0,0), (1,0,0), (0,2,0) with n = z, y, x: f = (1,1,1), ε_f = 3/2; about the centroid
    c = (1/3, 2/3, 0) the moments are (−2/3, 1/3, 0), (0, 0, 2/3), (0, 0, −4/3), so m =
    (−2/3, 1/3, −2/3), |m| = 1 and ε_m = 1/2; the float path agrees with controllers' eqs. 1-2."""
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    grasp = grasp_contacts(positions, normals, [1, 1, 1], 3, 1.0)
    assert grasp.residuals() == pytest.approx((1.5, 0.5), abs=1e-15)
    assert grasp.residuals() == pytest.approx(
        (float(eps_f(grasp.virtual)), float(eps_m(grasp.virtual))), abs=1e-15
    )


def test_three_contact_grouping_and_shape_operators_in_grasp_units():
    angles = np.array([0.0, 2.0, 4.0])
    positions = 0.05 * np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], axis=1)
    normals = positions / 0.05
    operators = np.stack([np.eye(3) / 0.05] * 3)  # dn = S dr on a 5 cm sphere
    grasp = grasp_contacts(positions, normals, [1, 1, 1], 3, 0.1, operators)
    assert grasp.groups == [[0], [1], [2]]
    # positions divided by the grasp size, so dn = S dr needs S times it
    np.testing.assert_allclose(grasp.physical.shape_operators, operators * 0.1)
    assert grasp_contacts(positions, normals, [1, 0, 1], 3, 0.1) is None


def _slide(memory, centre, radius, angles, active=(True, False, False), inward=False):
    """Slide finger 0 along a great circle of a sphere about ``centre``."""
    for angle in angles:
        p, n = _on_sphere(angle, radius)
        n = -n if inward else n
        memory.update(_sensed([centre + p] * 3, [n] * 3, list(active)))


def test_curvature_estimate_counts_only_steps_of_a_tracked_contact():
    """Only a contact sensed on this tick and the last one contributes a step: the first touch
    (from nothing), a re-touch after a loss (a jump, not a slide) and a lost finger's stale
    reading must not enter the estimate. The sphere is off the origin, so a jump from the
    initial zeros would not look like a step on it (about the origin it would: Δn ∥ Δr)."""
    centre = np.array([0.3, -0.2, 0.1])
    radius = 0.05
    memory = ContactMemory(3, lost_ticks=8)
    _slide(memory, centre, radius, 0.04 * np.arange(30))  # 2 mm per tick
    along = np.array([[-np.sin(1.16), np.cos(1.16), 0.0]])
    kappa = memory.curvature_along(np.array([0]), along)[0]
    assert kappa == pytest.approx(1 / radius, rel=0.05)
    # a lost tick: the cell reports zeros for the lost finger; its memory is unchanged
    memory.update(_sensed(np.zeros((3, 3)), np.tile([0, 0, 1.0], (3, 1)), [False] * 3))
    assert memory.curvature_along(np.array([0]), along)[0] == kappa
    # re-touch 5 cm away on a flat face (normal unchanged): a jump, not counted
    memory.update(_sensed([centre + np.array([0.0, 0.2, 0.0])] * 3, [[0, 1.0, 0]] * 3, [True] * 3))
    assert memory.curvature_along(np.array([0]), along)[0] == kappa
    assert memory.curvature_along(np.array([1]), along)[0] == 0.0  # first touch of finger 1


def test_curvature_estimate_direction_scale_threshold_and_sign():
    """κ along a direction does not depend on its length (rows normalised one by one); steps
    below CURVATURE_MIN_STEP (RMS) leave a direction unexplored; a surface that turns against
    the motion (concave, seen from outside) gives 0, not a negative curvature."""
    centre = np.array([0.3, -0.2, 0.1])
    memory = ContactMemory(3, lost_ticks=8)
    # fingers 0 and 1 slide on spheres of 5 and 10 cm
    for k in range(30):
        p0, n0 = _on_sphere(0.04 * k, 0.05)
        p1, n1 = _on_sphere(0.02 * k, 0.10)
        memory.update(_sensed([centre + p0, centre + p1, p1], [n0, n1, n1], [True, True, False]))
    along = np.array([[-np.sin(1.16), np.cos(1.16), 0.0], [-np.sin(0.58), np.cos(0.58), 0.0]])
    unit = memory.curvature_along(np.array([0, 1]), along)
    np.testing.assert_allclose(unit, [20.0, 10.0], rtol=0.05)
    scaled = memory.curvature_along(np.array([0, 1]), along * np.array([[0.01], [7.0]]))
    np.testing.assert_allclose(scaled, unit, rtol=1e-12)
    # 30 µm per tick (RMS of the forgetting-weighted steps ~1.3e-4 m < 3e-4 m): unexplored
    tiny = ContactMemory(3, lost_ticks=8)
    _slide(tiny, centre, 0.05, 6e-4 * np.arange(30))
    direction = np.array([[-np.sin(0.017), np.cos(0.017), 0.0]])
    assert tiny.curvature_along(np.array([0]), direction)[0] == 0.0
    # the inside of a sphere: the normal turns against the step; κ is clipped at 0
    concave = ContactMemory(3, lost_ticks=8)
    _slide(concave, centre, 0.05, 0.04 * np.arange(30), inward=True)
    assert concave.curvature_along(np.array([0]), along[:1])[0] == 0.0


def _window_readings() -> tuple[np.ndarray, np.ndarray]:
    """30 readings of one contact sliding 0.45 mm per tick along a great circle of a 40 mm
    sphere (off the origin), with fixed pseudo-random sensing errors: 20 µm on the point, 3 mrad
    on the normal (renormalised)."""
    radius, centre = 0.04, np.array([0.3, -0.2, 0.1])
    angles = 4.5e-4 / radius * np.arange(30)
    true_normals = np.stack([np.cos(angles), np.sin(angles), np.zeros(30)], axis=1)
    errors = np.random.default_rng(7)
    positions = centre + radius * true_normals + errors.normal(0.0, 2e-5, (30, 3))
    normals = true_normals + errors.normal(0.0, 3e-3, (30, 3))
    return positions, normals / np.linalg.norm(normals, axis=1, keepdims=True)


def test_shape_windows_sample_every_millimetre_average_the_bins_and_keep_twelve():
    """The windows of ``shapes=True`` predicted by hand for a known motion, checked through the
    shape estimate they feed.

    Binning (SHAPE_SPACING 1 mm): a reading closes the current bin into a sample, the mean point
    and the renormalised mean normal of the bin's readings, once it is 1 mm or more from the
    last sample. At 0.45 mm per tick: reading 0 is sample 0 (the first reading of a window);
    readings 1, 2 are 0.45 and 0.9 mm from it, reading 3 is 1.35 mm: sample 1 = mean of 1-3
    (at 0.9 mm); after it reading 4 is 0.9 mm away, reading 5 1.35 mm: sample 2 = mean of 4-5
    (at 2.025 mm); from then on every pair: the next readings are 0.675 and 1.125 mm from the
    last sample's mean, so sample j = mean of readings 2j, 2j + 1 (2 ≤ j ≤ 14), 0.9 mm apart
    (the sensing errors, 20 µm, move no reading across the 1 mm line: the margins are 125 and
    325 µm). 30 readings give 15 samples; the window (SHAPE_WINDOW 12) keeps samples 3-14.

    ``shape_operators`` fits that window towards the unit-curvature prior of its first call
    (unit 10 1/m at the newest reading's normal), so it must equal ``fit_shape_operator`` on the
    hand-predicted window to rounding; a window of 11 or 13 samples, samples of the bins' last
    or first readings, or the last 12 readings differ from it by 0.08-1 1/m (computed below),
    10⁸ times the tolerance.

    And the estimate it gives, by hand: along the motion 12 samples 0.9 mm apart spread
    3.11 mm RMS (0.9 · √(143/12)), so the ridge (weight 12 · (0.5 mm)²) keeps 1 − 3e-6 /
    1.19e-4 = 97.5 % of the data's 25 1/m against the prior's 10: 24.6 1/m; across it the window
    spread 20 µm, so the prior's 10 1/m stays. Bounds ±0.5 and ±0.1 1/m: the sensing errors
    move the slope by about 0.2 1/m (σ_n / (√12 · 3.1 mm) with σ_n 2 mrad per sample)."""
    positions, normals = _window_readings()
    memory = ContactMemory(3, lost_ticks=8, shapes=True)
    still = np.array([0.0, 0.5, 0.2])  # finger 1 touches and never moves; finger 2 never touches
    for r, n in zip(positions, normals, strict=True):
        memory.update(
            _sensed([r, still, still], [n, [0, 0, 1.0], [0, 0, 1.0]], [True, True, False])
        )
    bins = _bins(30)
    assert bins[:3] == [[0], [1, 2, 3], [4, 5]] and bins[-1] == [28, 29] and len(bins) == 15
    samples, sample_normals = _bin_means(positions, normals, bins)
    # the samples as predicted: 0.9 mm apart (1.125 mm between samples 1 and 2), ± the errors
    spacing = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    np.testing.assert_allclose(spacing, [0.9e-3, 1.125e-3] + [0.9e-3] * 12, atol=6e-5)
    prior = unit_curvature(normals[-1], 10.0)

    def estimate(window_positions, window_normals):
        return bounded(fit_shape_operator(window_positions, window_normals, prior), CURVATURE_MAX)

    operators = memory.shape_operators(10.0)
    expected = estimate(samples[3:], sample_normals[3:])
    np.testing.assert_allclose(operators[0], expected, atol=1e-9)
    wrong_windows = {
        "11 samples": (samples[4:], sample_normals[4:]),
        "13 samples": (samples[2:], sample_normals[2:]),
        "bins' last readings": (
            positions[[b[-1] for b in bins[3:]]],
            normals[[b[-1] for b in bins[3:]]],
        ),
        "bins' first readings": (
            positions[[b[0] for b in bins[3:]]],
            normals[[b[0] for b in bins[3:]]],
        ),
        "last 12 readings": (positions[-12:], normals[-12:]),
    }
    for name, window in wrong_windows.items():
        assert np.abs(estimate(*window) - expected).max() > 0.05, name
    # the estimate itself: 24.6 1/m along the motion, the prior's 10 across it
    along = np.array([-np.sin(29 * 4.5e-4 / 0.04), np.cos(29 * 4.5e-4 / 0.04), 0.0])
    across = np.array([0.0, 0.0, 1.0])
    assert along @ operators[0] @ along == pytest.approx(24.6, abs=0.5)
    assert across @ operators[0] @ across == pytest.approx(10.0, abs=0.1)
    # finger 1: one sample (it never moved), too few to fit: the prior at its normal; finger 2
    # never touched: zero
    np.testing.assert_allclose(operators[1], unit_curvature([0, 0, 1.0], 10.0), atol=1e-15)
    assert not operators[2].any()


def test_a_lost_contact_starts_a_new_window():
    """A finger lost for more than ``lost_ticks`` starts a new window when it touches again:
    the old samples leave it. Slide the 30 readings of the test above (window: samples 3-14),
    lose the contact for 9 ticks (lost_ticks 8), then slide the first 12 readings again 5 cm
    away: by the same binning they make samples of readings [0], [1-3], [4-5], [6-7], [8-9],
    [10-11], so the new window holds those 6 samples (6.1 mm of motion, 1.63 mm RMS, enough to
    fit) and the second call fits them towards the first call's fit (the prior each call
    carries forward). Had the old samples stayed, the window would hold 12 samples from two
    places 5 cm apart."""
    positions, normals = _window_readings()
    memory = ContactMemory(3, lost_ticks=8, shapes=True)
    idle = np.tile([0.0, 0.0, 1.0], (3, 1))

    def slide(points, directions):
        for r, n in zip(points, directions, strict=True):
            memory.update(_sensed([r] * 3, [n] * 3, [True, False, False]))

    slide(positions, normals)
    memory.shape_operators(10.0)
    first_fit = fit_shape_operator(
        *_bin_means(positions, normals, _bins(30)[3:]), unit_curvature(normals[-1], 10.0)
    )
    for _ in range(9):
        memory.update(_sensed(np.zeros((3, 3)), idle, [False] * 3))
    moved = positions[:12] + np.array([0.0, 0.0, 0.05])
    slide(moved, normals[:12])
    window = _bin_means(moved, normals[:12], _bins(12))
    expected = bounded(fit_shape_operator(*window, first_fit), CURVATURE_MAX)
    np.testing.assert_allclose(memory.shape_operators(10.0)[0], expected, atol=1e-9)
    stale = _bin_means(positions, normals, _bins(30)[9:])  # what a window kept across the loss
    mixed = [np.concatenate([a, b]) for a, b in zip(stale, window, strict=True)]
    assert np.abs(bounded(fit_shape_operator(*mixed, first_fit)) - expected).max() > 0.05


def _bins(count: int) -> list[list[int]]:
    """The readings of each sample of :func:`_window_readings`' first ``count`` (even) readings,
    oldest first (test_shape_windows_sample_every_millimetre_average_the_bins_and_keep_twelve)."""
    return [[0], [1, 2, 3], *([2 * j, 2 * j + 1] for j in range(2, count // 2))]


def _bin_means(positions, normals, bins) -> tuple[np.ndarray, np.ndarray]:
    """The samples of ``bins``: mean points and renormalised mean normals."""
    points = np.array([positions[b].mean(axis=0) for b in bins])
    directions = np.array([normals[b].mean(axis=0) for b in bins])
    return points, directions / np.linalg.norm(directions, axis=1, keepdims=True)
