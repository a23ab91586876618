"""The contacts a control law acts on: active fingertips grouped into (virtual) fingers."""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np

from controllers import Contacts, virtual_contacts

#: Virtual fingers: for 2 contacts F1 and F2 act together against F3 (paper, Experiment 1).
FINGER_GROUPS = {2: ((0, 1), (2,)), 3: ((0,), (1,), (2,))}


@dataclass(frozen=True)
class GraspContacts:
    """The contacts a law acts on this tick: the active physical fingers (positions in units of
    the grasp size), their virtual fingers (controllers.virtual_contacts), and the bookkeeping
    that maps virtual-finger velocities back to the physical fingers."""

    physical: Contacts
    virtual: Contacts
    groups: list[list[int]]
    fingers: list[int]

    def residuals(self) -> tuple[float, float]:
        """ε_f, ε_m of the virtual contacts (eqs. 1-2), moments about their centroid: the
        residuals of :func:`controllers.eps_f` and :func:`controllers.eps_m`, in floats (two
        or three contacts: numpy's per-call cost exceeds the arithmetic; a test checks that
        they agree)."""
        positions = self.virtual.positions.tolist()
        normals = self.virtual.normals.tolist()
        k = len(positions)
        cx = sum(p[0] for p in positions) / k
        cy = sum(p[1] for p in positions) / k
        cz = sum(p[2] for p in positions) / k
        fx = fy = fz = mx = my = mz = 0.0
        for (px, py, pz), (nx, ny, nz) in zip(positions, normals, strict=True):
            fx, fy, fz = fx + nx, fy + ny, fz + nz
            rx, ry, rz = px - cx, py - cy, pz - cz
            mx, my, mz = mx + ry * nz - rz * ny, my + rz * nx - rx * nz, mz + rx * ny - ry * nx
        return 0.5 * (fx * fx + fy * fy + fz * fz), 0.5 * (mx * mx + my * my + mz * mz)


@functools.lru_cache(maxsize=64)
def _layout(members: tuple[tuple[int, ...], ...]) -> tuple[list[int], list[list[int]]]:
    """The active fingers in group order and their groups as indices into that order."""
    fingers = [i for group in members for i in group]
    bounds = np.cumsum([0, *map(len, members)])
    return fingers, [list(range(lo, hi)) for lo, hi in itertools.pairwise(bounds)]


def grasp_contacts(
    positions: np.ndarray,
    normals: np.ndarray,
    active: np.ndarray,
    contacts: int,
    scale: float,
    shape_operators: np.ndarray | None = None,
) -> GraspContacts | None:
    """Group the active fingers into the virtual fingers of ``contacts``; None if one is empty
    or its members' normals cancel. Positions are divided by ``scale``, so shape operators
    (dn = S dr) are multiplied by it."""
    touching = np.asarray(active).tolist()
    members = [[i for i in group if touching[i]] for group in FINGER_GROUPS[contacts]]
    if any(not group for group in members):
        return None
    fingers, groups = _layout(tuple(map(tuple, members)))
    operators = None if shape_operators is None else shape_operators[fingers] * scale
    selected = normals[fingers]
    # The normals renormalised exactly (Contacts' invariant), without its checks, which the
    # per-tick path cannot afford and these inputs (unit normals from the sensing or the
    # truth) do not need; a NaN state is the stop check's (check_unstable) to end.
    unit = selected / np.sqrt(np.sum(selected * selected, axis=1, keepdims=True))
    physical = Contacts._trusted(positions[fingers] / scale, unit, operators)
    try:
        virtual = virtual_contacts(physical, groups)
    except ValueError:
        return None
    return GraspContacts(physical, virtual, groups, fingers)
