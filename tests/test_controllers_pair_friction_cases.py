"""The two-contact closed form of the required friction (controllers/friction_end.py) in the cases
the surfaces' tests do not reach: pads that spread (inside a tube), a normal square to the chord,
one pad pushing while the other pulls, coincident or nearly coincident points, and the
coincidence test's scale, pair by pair, each worked out by hand, through the single-pair path
and the batched one (over two batch dimensions too).

With u the unit chord from contact 1 to 2, k_1 = −n_1 · u and k_2 = n_2 · u are the cosines of
the angles between the squeeze force and −n_i: squeezing (both k_i > 0) needs
max_i |n_i × u| / k_i, spreading (both k_i < 0) max_i |n_i × u| / (−k_i), anything else cannot
balance (+inf). Coincident points: the forces ±w, best along the bisector of −n_1 and n_2, need
tan(½ ∠(−n_1, n_2)). Compared to 1e-12 (rounding 1e-16 on values 0.1-1.5).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import Contacts, required_friction

TOL = 1e-12
CHORD = [[-0.05, 0.0, 0.0], [0.05, 0.0, 0.0]]


def _both_paths(positions, normals) -> tuple[float, float]:
    """The single pair's answer and the same pair's in a batch of two (with a copy moved)."""
    single = required_friction(Contacts(positions, normals))
    r = np.asarray(positions, dtype=float)
    batch = Contacts(np.stack([r, r + 0.5]), np.stack([normals, normals]))
    batched = required_friction(batch)
    assert batched[0] == batched[1] or (math.isinf(batched[0]) and math.isinf(batched[1]))
    return single, float(batched[0])


@pytest.mark.parametrize(
    "normals",
    [
        # contact 1's normal 0.2 rad off the chord, contact 2's 0.1 rad: the larger, tan 0.2
        [[math.cos(0.2), math.sin(0.2), 0.0], [-math.cos(0.1), 0.0, math.sin(0.1)]],
        # the other way round: contact 2's 0.2 rad decides
        [[math.cos(0.1), 0.0, math.sin(0.1)], [-math.cos(0.2), -math.sin(0.2), 0.0]],
    ],
)
def test_pads_spreading_inside_a_tube_need_the_larger_tangent(normals):
    """Inside a tube the walls' outward normals point across the hollow (n_1 · u > 0,
    n_2 · u < 0): the pads push outward, k_1 = −cos 0.2 or −cos 0.1 < 0 and likewise k_2, so
    μ = max(tan 0.2, tan 0.1) = tan 0.2 (squeezing cannot balance: +inf)."""
    for mu in _both_paths(CHORD, normals):
        assert mu == pytest.approx(math.tan(0.2), abs=TOL)


@pytest.mark.parametrize(
    "normals",
    [
        [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],  # square to the chord, the other squeezing
        [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],  # squeezing, the other square to the chord
        [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],  # spreading, the other square to the chord
        [[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],  # one pushes, the other pulls
        [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],  # the same, mirrored
    ],
)
def test_a_pair_that_can_neither_squeeze_nor_spread_needs_infinite_friction(normals):
    """A normal square to the chord (k_i = 0: the force along the chord is 90° from −n_i) or
    normals that make one pad push and the other pull (k_1, k_2 of opposite signs): no finite μ,
    and no division by the zero cosine either."""
    assert _both_paths(CHORD, normals) == (math.inf, math.inf)


N1 = [0.36, 0.48, 0.8]
N2 = [-0.48, 0.6, -0.64]  # n_1 · n_2 = −0.3968
N2_FLIPPED = [0.48, -0.6, 0.64]  # n_1 · n_2 = +0.3968
POINT = [1.5, 2.0, 0.3]  # far enough from the origin that the coincidence test must scale


@pytest.mark.parametrize(
    ("second", "normal", "expected"),
    [
        (POINT, N2, math.tan(0.5 * math.acos(0.3968))),  # ∠(−n_1, n_2) = acos(−n_1 · n_2)
        (POINT, N2_FLIPPED, math.tan(0.5 * math.acos(-0.3968))),
        # 1e-12 m apart at 2.5 m from the origin: coincident to the test's 1e-12 · (1 + 2)
        ([1.5 + 1e-12, 2.0, 0.3], N2, math.tan(0.5 * math.acos(0.3968))),
    ],
)
def test_coincident_points_need_the_half_angle_between_the_normals(second, normal, expected):
    """Two pads at one point of a crease: μ = |n_1 × n_2| / (1 − n_1 · n_2) = tan(½ ∠(−n_1, n_2)),
    0.657 for normals 113° apart, 1.522 for normals 67° apart (1 − n_1 · n_2 < 1)."""
    for mu in _both_paths([POINT, second], [N1, normal]):
        assert mu == pytest.approx(expected, abs=TOL)


def _squeeze(a: float, b: float) -> list[list[float]]:
    """Normals of a pair on ``CHORD`` (u = x̂) that squeeze: contact 1's a rad off −u (in the
    xy-plane), contact 2's b rad off +u (in the xz-plane), so μ = max(tan a, tan b)."""
    return [[-math.cos(a), math.sin(a), 0.0], [math.cos(b), 0.0, math.sin(b)]]


def test_a_batch_over_two_dimensions_gives_each_pair_its_own_closed_form():
    """Six pairs in a (2, 3) batch, each moved elsewhere, each with its value by hand: squeezing
    pairs need the larger tangent (tan 0.3, tan 0.25), the tube's spreading pair tan 0.2, a
    normal square to the chord +inf, coincident points the half angle (0.657 as above) and
    coincident points with equal normals +inf (1 − n_1 · n_2 = 0: no force pair balances)."""
    chord = np.asarray(CHORD)
    cases = [
        [
            (chord, _squeeze(0.1, 0.3), math.tan(0.3)),
            # spreading: n_1 0.2 rad off +u, n_2 = −u (its tangent 0)
            (
                np.add(chord, (0, 0.3, 0)),
                [[math.cos(0.2), math.sin(0.2), 0], [-1, 0, 0]],
                math.tan(0.2),
            ),
            (np.add(chord, (0.0, 0.0, -0.2)), [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], math.inf),
        ],
        [
            ([POINT, POINT], [N1, N2], math.tan(0.5 * math.acos(0.3968))),
            (np.add(chord, (0.4, -0.1, 0.2)), _squeeze(0.25, 0.05), math.tan(0.25)),
            ([POINT, POINT], [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]], math.inf),
        ],
    ]
    r = np.array([[case[0] for case in row] for row in cases], dtype=float)
    n = np.array([[case[1] for case in row] for row in cases], dtype=float)
    expected = np.array([[case[2] for case in row] for row in cases])
    mu = required_friction(Contacts(r, n))
    assert mu.shape == (2, 3)
    np.testing.assert_allclose(mu, expected, rtol=0.0, atol=TOL)
    for i, j in np.ndindex(2, 3):  # the single-pair path agrees on each
        assert required_friction(Contacts(r[i, j], n[i, j])) == pytest.approx(mu[i, j], abs=TOL)


#: Normals that give different answers as a chord and as one point: squeezing along u = x̂,
#: μ = max(tan 0.2, tan 0.1) = tan 0.2; at one point, n_1 and n_2 are π − 0.3 apart, so
#: μ = sin 0.3 / (1 + cos 0.3) = tan 0.15.
CROSSING = [[-math.cos(0.2), math.sin(0.2), 0.0], [math.cos(0.1), math.sin(0.1), 0.0]]


def test_the_coincidence_test_is_relative_to_each_pairs_own_coordinates():
    """Points are one when closer than 1e-12 (1 + the pair's largest |coordinate|): at the
    origin 1.5e-12 apart they are a chord (tan 0.2), 0.8e-12 apart one point (tan 0.15); the
    first pair moved to 2 m from the origin is one point (threshold 3e-12). In a batch each
    pair keeps its own threshold, however far the others are."""
    near = [[0.0, 0.0, 0.0], [1.5e-12, 0.0, 0.0]]
    nearer = [[0.0, 0.0, 0.0], [0.8e-12, 0.0, 0.0]]
    far = np.add(near, (1.5, 2.0, 0.3)).tolist()
    for positions, expected in ((near, 0.2), (nearer, 0.15), (far, 0.15)):
        single = required_friction(Contacts(positions, CROSSING))
        batched = required_friction(Contacts([positions], [CROSSING]))
        assert single == pytest.approx(math.tan(expected), abs=TOL)
        assert batched.shape == (1,) and batched[0] == pytest.approx(math.tan(expected), abs=TOL)
    mixed = required_friction(Contacts(np.stack([near, far]), np.stack([CROSSING, CROSSING])))
    np.testing.assert_allclose(mixed, [math.tan(0.2), math.tan(0.15)], rtol=0.0, atol=TOL)
