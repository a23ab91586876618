"""The contact memory (last contacts, ages, the curvature estimate) and the grouping of sensed
contacts into the (virtual) fingers a law acts on."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import eps_f, eps_m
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
    assert grasp.residuals() == (float(eps_f(grasp.virtual)), float(eps_m(grasp.virtual)))
    # F2 off the object: F1 alone is the virtual finger.
    alone = grasp_contacts(np.array([p1, p2, p3]), np.array([n1, n2, n3]), [1, 0, 1], 2, 0.1)
    assert alone.fingers == [0, 2] and alone.groups == [[0], [1]]
    # F3 off the object: no grasp.
    assert grasp_contacts(np.array([p1, p2, p3]), np.array([n1, n2, n3]), [1, 1, 0], 2, 0.1) is None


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
