"""Virtual fingers (Section VII-A, controllers/virtual_fingers.py) and the contact centroid on a
set worked out by hand, single and batched, the messages of their argument checks, and the
tolerance of the shape operators' symmetry check.

The set: F1 and F2 at (±0.1, 0, 1) with normals (±0.6, 0, 0.8) form one virtual finger
opposing F3 at (0, 0, −1), normal −ẑ. The pair's position is the mean (0, 0, 1) and its normal
the normalised mean (0, 0, 0.8)/0.8 = ẑ. With the shape operators below, the pair's mean
operator is [[3, 0.5, 0.25], [0.5, 3, 0.15], [0.25, 0.15, 3]] and its projection on the tangent
plane of ẑ drops the third row and column: [[3, 0.5, 0], [0.5, 3, 0], [0, 0, 0]]; F3's own,
already tangent, stays. All values are exact decimal fractions: compared to 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import Contacts, distribute_velocities, virtual_contacts

TOL = 1e-12
R = np.array([[0.1, 0.0, 1.0], [-0.1, 0.0, 1.0], [0.0, 0.0, -1.0]])
N = np.array([[0.6, 0.0, 0.8], [-0.6, 0.0, 0.8], [0.0, 0.0, -1.0]])
S = np.array(
    [
        [[2.0, 1.0, 0.5], [1.0, 4.0, 0.0], [0.5, 0.0, 1.0]],
        [[4.0, 0.0, 0.0], [0.0, 2.0, 0.3], [0.0, 0.3, 5.0]],
        [[7.0, 0.0, 0.0], [0.0, 7.0, 0.0], [0.0, 0.0, 0.0]],
    ]
)
GROUPS = [[0, 1], [2]]
VIRTUAL_R = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
VIRTUAL_N = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
VIRTUAL_S = [[[3.0, 0.5, 0.0], [0.5, 3.0, 0.0], [0.0, 0.0, 0.0]], S[2]]


def test_virtual_contacts_by_hand():
    virtual = virtual_contacts(Contacts(R, N, S), GROUPS)
    np.testing.assert_allclose(virtual.positions, VIRTUAL_R, atol=TOL)
    np.testing.assert_allclose(virtual.normals, VIRTUAL_N, atol=TOL)
    np.testing.assert_allclose(virtual.shape_operators, VIRTUAL_S, atol=TOL)
    # Without shape operators the virtual contacts have none either.
    assert virtual_contacts(Contacts(R, N), GROUPS).shape_operators is None


def test_batched_virtual_contacts_combine_each_set():
    """A batch of the set and of its mirror image through the xy-plane (z and n_z negated, the
    operators conjugated by diag(1, 1, −1)): per set, the hand values and their mirror."""
    flip = np.diag([1.0, 1.0, -1.0])
    batch = Contacts(
        np.stack([R, R @ flip]), np.stack([N, N @ flip]), np.stack([S, flip @ S @ flip])
    )
    virtual = virtual_contacts(batch, GROUPS)
    np.testing.assert_allclose(virtual.positions, [VIRTUAL_R, np.array(VIRTUAL_R) @ flip], atol=TOL)
    np.testing.assert_allclose(virtual.normals, [VIRTUAL_N, np.array(VIRTUAL_N) @ flip], atol=TOL)
    mirrored = flip @ np.array(VIRTUAL_S) @ flip
    np.testing.assert_allclose(virtual.shape_operators, [VIRTUAL_S, mirrored], atol=TOL)


def test_distribute_velocities_without_the_physical_contacts():
    """Groups [[0, 2], [1]]: contacts 0 and 2 take the first virtual finger's velocity, contact 1
    the second's (k = 3 from the groups); integer input gives float rows."""
    out = distribute_velocities([[1, 2, 3], [4, 5, 6]], [[0, 2], [1]])
    np.testing.assert_array_equal(out, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [1.0, 2.0, 3.0]])
    assert out.dtype == np.float64


def test_distribute_velocities_checks_its_groups_against_the_physical_contacts():
    """Three physical contacts but groups covering two: contact 2 belongs to no virtual finger."""
    with pytest.raises(ValueError, match=r"^contacts \[2\] belong to no virtual finger$"):
        distribute_velocities(np.zeros((2, 3)), [[0], [1]], Contacts(R, N))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: virtual_contacts(Contacts(R, N), [[0, 1, 2]]),
            r"^virtual fingers must form at least 2 contacts$",
        ),
        (
            lambda: virtual_contacts(Contacts(R, [[0, 0, 1.0], [0, 0, -1.0], N[2]]), [[0, 1], [2]]),
            r"^the normals of a virtual finger's members cancel: no combined normal$",
        ),
        (
            lambda: distribute_velocities(np.zeros((3, 3)), GROUPS, Contacts(R, N)),
            r"^expected 2 virtual-finger velocities; got \(3, 3\)$",
        ),
        (
            lambda: distribute_velocities(np.zeros((2, 3)), GROUPS, project=True),
            r"^project=True needs the physical contacts$",
        ),
    ],
)
def test_the_argument_checks_say_what_is_wrong(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_the_centroid_by_hand_single_and_batched():
    """(1/3) Σ r_i = (0, 0, 1/3); the batch's second set is the first moved by (1, 2, 3)."""
    np.testing.assert_allclose(Contacts(R, N).centroid(), [0.0, 0.0, 1.0 / 3.0], atol=TOL)
    batch = Contacts(np.stack([R, R + np.array([1.0, 2.0, 3.0])]), np.stack([N, N]))
    np.testing.assert_allclose(
        batch.centroid(), [[0.0, 0.0, 1.0 / 3.0], [1.0, 2.0, 3.0 + 1.0 / 3.0]], atol=TOL
    )


def test_the_shape_operators_symmetry_tolerance_is_relative_to_their_size():
    """``SYM_TOL`` = 1e-8 relative to 1 + max |S|: a 25 mm sphere's operator, 40 1/m on the
    tangent plane, may be asymmetric by 2e-7 (rounding of a computed operator; the bound is
    1e-8 · 41 = 4.1e-7) but not by 1e-6 (a wrong operator)."""
    s = np.zeros((2, 3, 3))
    s[:, 0, 0] = s[:, 1, 1] = 40.0
    for asymmetry, accepted in ((2e-7, True), (1e-6, False)):
        skewed = s.copy()
        skewed[:, 0, 1] += asymmetry
        if accepted:
            kept = Contacts(R[:2], [[0, 0, 1.0], [0, 0, -1.0]], skewed).shape_operators
            np.testing.assert_array_equal(kept, skewed)
        else:
            with pytest.raises(ValueError, match=r"^shape_operators must be symmetric"):
                Contacts(R[:2], [[0, 0, 1.0], [0, 0, -1.0]], skewed)
