"""Every law hands its own ``parallel_tol`` to Definition 2's test: a pair of normals 0.05 apart
(the sine of their angle) is parallel opposition under ``parallel_tol = 0.1`` and every law then
returns eq. (5)'s escape velocities, worked out by hand below; under the default 0.01 it is not,
and the force and moment laws return their own velocities, also by hand.

The pair: r_1 = (−0.1, 0, 0), r_2 = (0.1, 0, 0), n_1 = ẑ, n_2 = (s, 0, c) with s = 0.05,
c = √(1 − s²). Both normals face the same way (n_1 · n_2 = c > 0), so the same-face set is the
pair, its centroid the origin, and eq. (5) gives v_i = (I − n_i n_iᵀ) r_i:
v_1 = (−0.1, 0, 0), v_2 = (0.1, 0, 0) − 0.1 s n_2 = (0.1 c², 0, −0.1 s c).
Eq. (3) with f = (s, 0, 1 + c): v_1 = −(s, 0, 0). Eq. (6) with m = (0, 0.1 (1 − c), 0):
v_1 = m × ẑ = (0.1 (1 − c), 0, 0).

Compared to 1e-12 (rounding 1e-16 on values of 0.1); the escape's v_1 differs from the force
law's by 0.05 and from the moment law's by 0.1. Last, Definition 2's reference normal (the
first) on a set where the choice matters.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import LAW_SPECS, LAWS, Contacts, force_law, moment_law
from controllers.opposition import escape_velocities, is_parallel_opposition, with_escape

S = 0.05
C = math.sqrt(1.0 - S * S)
PAIR = Contacts([[-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]], [[0.0, 0.0, 1.0], [S, 0.0, C]])
ESCAPE = np.array([[-0.1, 0.0, 0.0], [0.1 * C * C, 0.0, -0.1 * S * C]])
TOL = 1e-12
#: The built-in laws (every one has ``escape`` and ``parallel_tol``).
NAMES = ("force", "moment", "null_space", "switching", "approx_null_space", "friction_end")


def _call(name: str, **params):
    """The law on the pair (with flat shape operators for a law that needs curvature)."""
    contacts = PAIR
    if LAW_SPECS[name].needs_curvature:
        contacts = PAIR.with_shape_operators(np.zeros((2, 3, 3)))
    return LAWS[name](contacts, **params)


@pytest.mark.parametrize("name", NAMES)
def test_every_law_escapes_under_its_own_parallel_tolerance(name):
    np.testing.assert_allclose(_call(name, parallel_tol=0.1), ESCAPE, atol=TOL)
    assert np.abs(_call(name) - ESCAPE).max() > 0.04


def test_the_force_and_moment_laws_outside_the_tolerance_by_hand():
    np.testing.assert_allclose(force_law(PAIR)[0], [-S, 0.0, 0.0], atol=TOL)
    np.testing.assert_allclose(moment_law(PAIR)[0], [0.1 * (1.0 - C), 0.0, 0.0], atol=TOL)
    np.testing.assert_allclose(force_law(PAIR, parallel_tol=0.1), ESCAPE, atol=TOL)
    np.testing.assert_allclose(moment_law(PAIR, parallel_tol=0.1), ESCAPE, atol=TOL)


def test_definition_2_compares_every_normal_with_the_first():
    """Normals 0, +0.009 and −0.009 rad from ẑ on one face: each within 0.01 (the default
    tolerance, as a sine) of the first normal, though the last two are 0.018 apart, so this is
    parallel opposition (f ≈ 3 ẑ) for the single set (the control tick's path) and in a batch
    alike; ``with_escape`` then applies eq. (5) by default."""
    a = 0.009
    normals = [[0.0, 0.0, 1.0], [math.sin(a), 0.0, math.cos(a)], [-math.sin(a), 0.0, math.cos(a)]]
    positions = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]
    single = Contacts(positions, normals)
    assert bool(is_parallel_opposition(single))
    batch = Contacts(np.stack([positions] * 2), np.stack([normals, normals[::-1]]))
    # the batch's second set starts with the −0.009 normal: 0.018 from the +0.009 one
    assert list(is_parallel_opposition(batch)) == [True, False]
    np.testing.assert_array_equal(with_escape(single, np.zeros((3, 3))), escape_velocities(single))


def test_definition_2_over_two_batch_dimensions():
    """Contacts of shape (2, 2, 3, 3) (the interface allows any leading batch dimensions): the
    answer has the batch's shape (2, 2) and equals the single sets' answers."""
    a = 0.009
    normals = [[0.0, 0.0, 1.0], [math.sin(a), 0.0, math.cos(a)], [-math.sin(a), 0.0, math.cos(a)]]
    positions = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]
    sets = [normals, normals[::-1], [normals[0], normals[1], [0.0, 0.0, -1.0]], np.eye(3)]
    batch = Contacts(np.broadcast_to(positions, (2, 2, 3, 3)), np.reshape(sets, (2, 2, 3, 3)))
    expected = [bool(is_parallel_opposition(Contacts(positions, n))) for n in sets]
    assert expected == [True, False, True, False]
    np.testing.assert_array_equal(is_parallel_opposition(batch), np.reshape(expected, (2, 2)))
