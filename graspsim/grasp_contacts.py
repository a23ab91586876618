"""The contacts a control law acts on: active fingertips grouped into (virtual) fingers."""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from controllers import Contacts, virtual_contacts
from graspsim.compiled import kernel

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
def _layout(
    members: tuple[tuple[int, ...], ...],
) -> tuple[list[int], list[list[int]], np.ndarray, np.ndarray]:
    """The active fingers in group order, their groups as indices into that order, and the
    same as arrays for :func:`_group` (the fingers, the groups' bounds in that order)."""
    fingers = [i for group in members for i in group]
    bounds = np.cumsum([0, *map(len, members)])
    groups = [list(range(lo, hi)) for lo, hi in itertools.pairwise(bounds)]
    return fingers, groups, np.array(fingers, dtype=np.int64), bounds.astype(np.int64)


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
    (dn = S dr) are multiplied by it.

    Without shape operators the contacts are built by the compiled :func:`_group` (the same
    arithmetic as :func:`controllers.virtual_contacts`, whose result it equals bit for bit for
    groups of one or two members; a test checks it); with them, by the controllers' numpy."""
    touching = np.asarray(active).tolist()
    members = [[i for i in group if touching[i]] for group in FINGER_GROUPS[contacts]]
    if any(not group for group in members):
        return None
    fingers, groups, finger_array, bounds = _layout(tuple(map(tuple, members)))
    if shape_operators is None:
        unit, scaled, virtual_positions, virtual_normals, cancelled = _group(
            np.ascontiguousarray(positions, dtype=float),
            np.ascontiguousarray(normals, dtype=float),
            finger_array,
            bounds,
            float(scale),
        )
        if cancelled:
            return None
        physical = Contacts._trusted(scaled, unit)
        virtual = Contacts._trusted(virtual_positions, virtual_normals)
        return GraspContacts(physical, virtual, groups, fingers)
    operators = shape_operators[fingers] * scale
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


@kernel
def _group(
    positions: np.ndarray,
    normals: np.ndarray,
    fingers: np.ndarray,
    bounds: np.ndarray,
    scale: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """The physical contacts of ``fingers`` (unit normals, positions divided by ``scale``) and
    their virtual fingers, group ``g`` being ``fingers[bounds[g]:bounds[g + 1]]``: the mean of
    the members' positions and the normalised mean of their normals
    (:mod:`controllers.virtual_fingers`' rule, summed in member order as its averaging product
    does). The last value is true if a group's normals cancel (a mean below 1e-9)."""
    k, g = len(fingers), len(bounds) - 1
    unit = np.empty((k, 3))
    scaled = np.empty((k, 3))
    for j in range(k):
        i = fingers[j]
        x, y, z = normals[i, 0], normals[i, 1], normals[i, 2]
        length = math.sqrt(x * x + y * y + z * z)
        unit[j, 0], unit[j, 1], unit[j, 2] = x / length, y / length, z / length
        for a in range(3):
            scaled[j, a] = positions[i, a] / scale
    virtual_positions = np.empty((g, 3))
    virtual_normals = np.empty((g, 3))
    cancelled = False
    for group in range(g):
        lo, hi = bounds[group], bounds[group + 1]
        weight = 1.0 / (hi - lo)
        for a in range(3):
            position = 0.0
            normal = 0.0
            for j in range(lo, hi):
                position += weight * scaled[j, a]
                normal += weight * unit[j, a]
            virtual_positions[group, a] = position
            virtual_normals[group, a] = normal
        x, y, z = virtual_normals[group, 0], virtual_normals[group, 1], virtual_normals[group, 2]
        length = math.sqrt(x * x + y * y + z * z)
        if length < 1e-9:
            cancelled = True
            continue
        for a in range(3):
            virtual_normals[group, a] /= length
    return unit, scaled, virtual_positions, virtual_normals, cancelled
