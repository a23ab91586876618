"""What a failed attempt sensed, by face of the object's model: the last sensed contact of each
fingertip (:func:`sensed_faces`) on an end face or the side (:func:`face_of`; step 1 of
:mod:`graspsim.trial.regrasp`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from graspsim.robot_index import FINGERS

#: A contact normal within this angle of the major axis lies on an end face.
END_FACE_ANGLE = np.radians(45.0)
#: Fingertip contacts are read from the last this many ticks of the failed attempt's trace.
SENSED_WINDOW = 50


def sensed_faces(trace: Sequence[dict], axis: np.ndarray) -> list[str]:
    """The faces ("top", "bottom", "side") of the object on which the fingertips last sensed
    contact over the last :data:`SENSED_WINDOW` ticks of ``trace`` (sensed normals from the
    load cells, the major ``axis`` from vision), one entry per finger that sensed one."""
    faces = []
    window = list(trace)[-SENSED_WINDOW:]
    for finger in range(len(FINGERS)):
        normal = None
        for entry in reversed(window):
            if entry["sensed_active"][finger]:
                normal = np.asarray(entry["sensed_normals"][finger], dtype=float)
                break
        if normal is not None:
            faces.append(face_of(normal, axis))
    return faces


def face_of(normal: np.ndarray, axis: np.ndarray) -> str:
    """The face of an outward ``normal``: "top" or "bottom" within :data:`END_FACE_ANGLE` of
    ±``axis``, else "side"."""
    along = float(np.dot(normal, axis) / max(np.linalg.norm(normal), 1e-12))
    if along >= np.cos(END_FACE_ANGLE):
        return "top"
    if along <= -np.cos(END_FACE_ANGLE):
        return "bottom"
    return "side"
