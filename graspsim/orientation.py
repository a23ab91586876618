"""The paper's hand orientation (Figs. 4 and 6; definition in docs/design.md)."""

from __future__ import annotations

import numpy as np


def hand_orientation(positions: np.ndarray, axis: np.ndarray) -> float:
    """Angle in [0, π/2] between the object's major ``axis`` and, for 2 contacts, the line through
    them or, for 3 contacts, the normal of their plane (``positions`` is ``(k, 3)``)."""
    positions = np.asarray(positions, dtype=float)
    if len(positions) == 2:
        direction = positions[1] - positions[0]
    elif len(positions) == 3:
        direction = np.cross(positions[1] - positions[0], positions[2] - positions[0])
    else:
        raise ValueError(f"orientation needs 2 or 3 contacts, got {len(positions)}")
    norm = np.linalg.norm(direction)
    if norm < 1e-12:
        return float("nan")
    cosine = abs(float(direction @ axis)) / (norm * np.linalg.norm(axis))
    return float(np.arccos(np.clip(cosine, 0.0, 1.0)))
