"""The friction-aware end's parameters, for its own law and for any law ``friction_law`` wraps
(controllers/friction_end.py): the eq. (5) escape keeps precedence over the stop, each law's own
``escape`` and ``parallel_tol`` (given or defaulted) decide Definition 2, and the wrapper keeps
the wrapped spec's metadata and phase.

Two contact sets, both in frictionless equilibrium (so every law here would stop at any pad
friction) and both on two opposite faces (so Definition 2 may call them parallel opposition):

* ``FLAT``: r = (0.1, 0, 1) and (−0.2, 0, 1) on the top face (n = ẑ), (0, 0, −1) on the
  bottom (n = −ẑ). Forces λ (2, 1, 3)/6 along −n_i balance: Σ f = 0 and the top moments
  0.1 · 2 = 0.2 · 1 cancel. Parallel opposition at any tolerance (f = ẑ). Eq. (5): the top pair
  moves apart from its centroid (−0.05, 0, 1), v = (±0.15, 0, 0); the bottom contact is alone
  on its face, v = 0. Without the escape the moment law does not stop there: the unit normals'
  moment about the centroid is m = (0, 1/15, 0), so v_i = m × n_i = (1/15, 0, 0) on the top
  face and its opposite on the bottom.
* ``TILTED``: r = (±0.1, 0, 1), (0, 0, −1) and the top normals tilted to (±s, 0, c), s = 0.03,
  c = √(1 − s²): a frictionless balance (λ_1 = λ_2, λ_3 = 2 c λ_1; the moments cancel
  pairwise), but the top normals are sin 2a = 2 s c = 0.06 apart: parallel opposition under
  ``parallel_tol = 0.1``, not under the default 0.01. Eq. (5):
v = (I − n_i n_iᵀ)(±0.1, 0, 0) = (±0.1 c², 0, −0.1 s c), 0.

Velocities are compared to 1e-12 (rounding 1e-16 on values of 0.1; the escape's are 0.1-0.15).
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from controllers import LAW_SPECS, Contacts, LawSpec, approx_null_space_law
from controllers.friction_end import HOLDING, friction_end_law, friction_law

TOL = 1e-12
S = 0.03
C = math.sqrt(1.0 - S * S)
FLAT = Contacts(
    [[0.1, 0.0, 1.0], [-0.2, 0.0, 1.0], [0.0, 0.0, -1.0]],
    [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]],
)
FLAT_ESCAPE = np.array([[0.15, 0.0, 0.0], [-0.15, 0.0, 0.0], [0.0, 0.0, 0.0]])
R = [[0.1, 0.0, 1.0], [-0.1, 0.0, 1.0], [0.0, 0.0, -1.0]]
TILTED = Contacts(R, [[S, 0.0, C], [-S, 0.0, C], [0.0, 0.0, -1.0]])
TILTED_ESCAPE = np.array(
    [[0.1 * C * C, 0.0, -0.1 * S * C], [-0.1 * C * C, 0.0, -0.1 * S * C], [0, 0, 0]]
)
ZERO = np.zeros((3, 3))
#: The built-in laws that take no curvature (their ``escape`` defaults to True).
NAMES = ("force", "moment", "switching", "approx_null_space")


def _wrapped(name: str) -> LawSpec:
    """The law wrapped by ``friction_law`` (built in the test that uses it: mutation testing
    runs a test against the wrapper's code only when the test calls ``friction_law``)."""
    return friction_law(LAW_SPECS[name])


def _slide_along_x(contacts: Contacts) -> np.ndarray:
    """A user law with neither ``escape`` nor ``parallel_tol``: every contact at 1 m/s along x
    (tangential on both faces of ``FLAT``)."""
    return np.tile([1.0, 0.0, 0.0], (contacts.k, 1))


def _tolerant(contacts: Contacts, *, escape: bool = True, parallel_tol: float = 0.1):
    """Eq. (25) with a looser default Definition 2 (0.1 instead of 0.01)."""
    return approx_null_space_law(contacts, escape=escape, parallel_tol=parallel_tol)


def test_the_escape_keeps_precedence_over_the_friction_end():
    """On ``FLAT`` (equilibrium, parallel opposition) the friction end's law and every wrapped
    law run eq. (5) by default and hold (zero velocities) with ``escape=False``; their end says
    the same (not ended while escaping)."""
    np.testing.assert_allclose(friction_end_law(FLAT), FLAT_ESCAPE, atol=TOL)
    np.testing.assert_array_equal(friction_end_law(FLAT, escape=False), ZERO)
    # Where the wrapper holds, the moment law alone would not: m × n_i = ±(1/15, 0, 0).
    moment = LAW_SPECS["moment"].law(FLAT, escape=False)
    np.testing.assert_allclose(moment, [[1 / 15, 0, 0], [1 / 15, 0, 0], [-1 / 15, 0, 0]], atol=TOL)
    spec = LAW_SPECS["friction_end"]
    assert not spec.ended(FLAT, {}) and spec.ended(FLAT, {"escape": False})
    assert spec.mode(FLAT, {"escape": False}) == HOLDING
    for name in NAMES:
        wrapped = _wrapped(name)
        np.testing.assert_allclose(wrapped.law(FLAT), FLAT_ESCAPE, atol=TOL, err_msg=name)
        np.testing.assert_array_equal(wrapped.law(FLAT, escape=False), ZERO, err_msg=name)
        assert not wrapped.ended(FLAT, {}), name
        assert wrapped.ended(FLAT, {"escape": False}), name


def test_the_friction_end_takes_the_laws_parallel_tolerance():
    """On ``TILTED`` the default tolerance sees no parallel opposition, so the laws hold; under
    ``parallel_tol = 0.1`` they escape (eq. 5), and their end is not reached."""
    np.testing.assert_array_equal(friction_end_law(TILTED), ZERO)
    np.testing.assert_allclose(friction_end_law(TILTED, parallel_tol=0.1), TILTED_ESCAPE, atol=TOL)
    spec = LAW_SPECS["friction_end"]
    assert spec.ended(TILTED, {}) and not spec.ended(TILTED, {"parallel_tol": 0.1})
    wrapped = _wrapped("approx_null_space")
    np.testing.assert_array_equal(wrapped.law(TILTED), ZERO)
    np.testing.assert_allclose(wrapped.law(TILTED, parallel_tol=0.1), TILTED_ESCAPE, atol=TOL)
    assert wrapped.ended(TILTED, {}) and not wrapped.ended(TILTED, {"parallel_tol": 0.1})


def test_a_wrapped_law_without_an_escape_holds_in_parallel_opposition():
    """A law with no ``escape`` has none to give precedence to: on ``FLAT`` the wrapper holds
    (zero velocities, ended) where the law alone would slide at 1 m/s; no ``parallel_tol``
    either, so Definition 2's default is used where asked (here it is not)."""
    wrapped = friction_law(LawSpec("slide", "a test law", _slide_along_x))
    np.testing.assert_array_equal(_slide_along_x(FLAT), np.tile([1.0, 0, 0], (3, 1)))
    np.testing.assert_array_equal(wrapped.law(FLAT), ZERO)
    assert wrapped.ended(FLAT, {}) and wrapped.mode(FLAT, {"escape": False}) == HOLDING


def test_a_wrapped_law_keeps_its_own_default_tolerance():
    """A law whose ``parallel_tol`` defaults to 0.1: wrapped, it escapes on ``TILTED`` without
    being told (its velocities, its end not reached), and holds when given the tighter 0.01."""
    wrapped = friction_law(LawSpec("tolerant", "a test law", _tolerant))
    np.testing.assert_allclose(wrapped.law(TILTED), TILTED_ESCAPE, atol=TOL)
    assert not wrapped.ended(TILTED, {})
    np.testing.assert_array_equal(wrapped.law(TILTED, parallel_tol=0.01), ZERO)
    assert wrapped.ended(TILTED, {"parallel_tol": 0.01})


def test_friction_law_refuses_a_law_with_a_pad_friction_of_its_own():
    with pytest.raises(ValueError, match=r"^the friction_end law has a pad_friction parameter"):
        friction_law(LAW_SPECS["friction_end"])


def test_friction_law_keeps_the_specs_metadata_and_says_what_it_adds():
    """Curvature need and closed-loop parameters are the wrapped law's (the null-space law needs
    shape operators; the switching law runs with β = 0.05 in a closed loop); the added keyword
    is a keyword-only float defaulting to the wrapper's threshold; the doc names the law."""
    assert friction_law(LAW_SPECS["null_space"]).needs_curvature
    assert not friction_law(LAW_SPECS["force"]).needs_curvature
    switching = friction_law(LAW_SPECS["switching"], pad_friction=0.25)
    assert dict(switching.closed_loop_params) == {"beta": 0.05}
    added = inspect.signature(switching.law).parameters["pad_friction"]
    assert (added.kind, added.default, added.annotation) == (
        inspect.Parameter.KEYWORD_ONLY,
        0.25,
        float,
    )
    assert switching.law.__doc__.startswith("switching (eq. 18) with the friction-aware end")


def test_a_wrapped_phase_is_the_laws_own_where_it_does_not_hold():
    """Two contacts on one face, normals 0.05 apart (no squeeze, so no equilibrium; not
    parallel opposition under the default 0.01): the wrapped switching law is in its own phase,
    which reads the contacts (|f| ≈ 2) and the parameters (β): force alone for β = 1e-3,
    force + moment for β = 3 > |f|."""
    s = 0.05
    pair = Contacts([[-0.1, 0, 0], [0.1, 0, 0]], [[0, 0, 1.0], [s, 0, math.sqrt(1 - s * s)]])
    wrapped = _wrapped("switching")
    assert not wrapped.ended(pair, {})
    assert wrapped.phase(pair, {"beta": 1e-3}) == "switching: force"
    assert wrapped.phase(pair, {"beta": 3.0}) == "switching: force + moment"
