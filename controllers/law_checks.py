"""The checks a law passes before a trial runs it (controllers/registry.py): its parameters
against its signature, and, for a law of one's own, its velocities on a few test contact sets
(finite, ``(k, 3)``, tangent to the contacts).

Pure Python and numpy: nothing of graspsim or MuJoCo.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping

import numpy as np

from controllers.contacts import Contacts
from controllers.law_errors import LawError, _describe
from controllers.law_spec import LawSpec
from controllers.surfaces import Ellipsoid

#: A law's velocities count as tangent when every |v_i · n_i| is at most this times the largest
#: |v_i| (plus 1e-12): the paper's laws are tangent to 1e-12.
TANGENT_TOL = 1e-6


def _parameters(law: Callable) -> tuple[dict[str, object], bool]:
    """The law's parameters (name -> default, ``inspect.Parameter.empty`` when required) and
    whether it takes any keyword (``**params``)."""
    params = list(inspect.signature(law).parameters.values())
    accepted: dict[str, object] = {}
    any_keyword = False
    first = True
    for p in params:
        if p.kind is inspect.Parameter.VAR_KEYWORD:
            any_keyword = True
        elif p.kind is inspect.Parameter.KEYWORD_ONLY:
            accepted[p.name] = p.default
        elif p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD:
            if first:  # the contacts
                first = False
            else:
                accepted[p.name] = p.default
        elif p.kind is inspect.Parameter.POSITIONAL_ONLY:
            first = False
    return accepted, any_keyword


def check_contacts(needs_curvature: bool = False, batch: bool = False) -> list[Contacts]:
    """The small contact sets a law of one's own is checked on: 2 and 3 contacts at fixed
    random points of an ellipsoid (semi-axes 0.6, 0.8, 1; positions of the size a trial's law
    sees, divided by the grasp size), with its shape operators when the law needs curvature.
    ``batch``: the same sets stacked (2, k, 3), as the kinematic simulator calls a law."""
    surface = Ellipsoid((0.6, 0.8, 1.0))
    sets = []
    for k in (2, 3):
        points = surface.sample(np.random.default_rng(k), (2, k))
        contacts = surface.contacts(points, needs_curvature)
        if batch:
            sets.append(contacts)
            continue
        for b in range(points.shape[0]):
            s = None if contacts.shape_operators is None else contacts.shape_operators[b]
            sets.append(Contacts._trusted(contacts.positions[b], contacts.normals[b], s))
    return sets


def velocity_problem(velocities: object, contacts: Contacts) -> str | None:
    """What is wrong with a law's output for ``contacts`` (wrong shape, non-finite, not
    tangent), or None."""
    shape = contacts.positions.shape
    try:
        v = np.asarray(velocities, dtype=np.float64)
    except (TypeError, ValueError):
        return f"returns a {type(velocities).__name__}, not an array of {shape} velocities"
    if v.shape != shape:
        return f"returns shape {v.shape} for {contacts.k} contacts, not {shape} (k, 3)"
    if not np.isfinite(v).all():
        return f"returns non-finite velocities ({v[~np.isfinite(v)][0]}) for {contacts.k} contacts"
    normal = np.abs(np.sum(v * contacts.normals, axis=-1))
    scale = float(np.max(np.linalg.norm(v, axis=-1), initial=0.0))
    if float(normal.max()) > TANGENT_TOL * scale + 1e-12:
        return (
            f"returns velocities not tangent to the contacts (|v_i · n_i| up to "
            f"{float(normal.max()):.3g} for speeds up to {scale:.3g}, {contacts.k} contacts): a "
            "law slides the contacts along the surface, v_i · n_i = 0"
        )
    return None


def check_law_params(spec: LawSpec, shown: str, params: Mapping[str, object]) -> None:
    """LawError unless ``params`` are parameters of ``spec``'s function, each of the type of
    its default, and every parameter without a default is given (by ``params`` or the spec's
    ``closed_loop_params``); ``shown``: the law as the errors name it."""
    accepted, any_keyword = _parameters(spec.law)
    merged = {**spec.closed_loop_params, **params}
    for name, value in merged.items():
        if name not in accepted:
            if any_keyword:
                continue
            raise LawError(
                f"law_params: the {shown} law takes "
                f"{', '.join(accepted) or 'no parameters'}, not {name!r}"
            )
        default = accepted[name]
        if isinstance(default, bool):
            fits = isinstance(value, bool)
        elif isinstance(default, int | float):
            fits = isinstance(value, int | float) and not isinstance(value, bool)
            fits = fits and math.isfinite(value)
        else:
            fits = True
        if not fits:
            raise LawError(
                f"law_params: {name} of the {shown} law must be like its default "
                f"{default!r}, got {value!r}"
            )
    required = [n for n, d in accepted.items() if d is inspect.Parameter.empty]
    missing = [n for n in required if n not in merged]
    if missing:
        raise LawError(
            f"law_params: the {shown} law needs {', '.join(missing)} (no default): give "
            f"them, e.g. --set law_params='{{\"{missing[0]}\": ...}}'"
        )


def check_on_test_contacts(
    spec: LawSpec, shown: str, params: Mapping[str, object], batch: bool
) -> None:
    """LawError unless ``spec``'s law run with ``params`` (``closed_loop_params`` first) returns
    finite ``(k, 3)`` velocities tangent to the contacts on every :func:`check_contacts` set
    (``batch``: on stacked sets, as the kinematic simulator runs it), and its phase runs on the
    unstacked ones; ``shown``: the law as the errors name it."""
    merged = {**spec.closed_loop_params, **params}
    for contacts in check_contacts(spec.needs_curvature, batch):
        where = f"{contacts.k} contacts" + (", batched (2, k, 3)" if batch else "")
        try:
            velocities = spec.law(contacts, **merged)
        except Exception as error:
            raise LawError(
                f"{shown} raises {_describe(error)} on the test contacts ({where})"
            ) from None
        problem = velocity_problem(velocities, contacts)
        if problem is not None:
            raise LawError(f"{shown} {problem}" + (" (batched)" if batch else ""))
        if batch:
            continue
        try:
            spec.phase(contacts, merged)
        except Exception as error:
            raise LawError(
                f"{shown}: its phase raises {_describe(error)} on the test contacts"
            ) from None
