"""Physical validation of a synthesised grasp, beyond what the paper could show (ground truth).

- :func:`grasp_epsilon`: the Ferrari-Canny ε of the TRUE final fingertip contacts, with the
  model's own fingertip friction (Coulomb μ and condim-4 torsional friction, the paper's soft
  contact), torques about the object's centre of mass divided by the object's characteristic
  length (see ``characteristic_length``).
- The lift test lives in :mod:`graspsim.trial` (it drives the robot); :func:`relative_motion`
  measures its result: how far the object moved relative to the palm.
"""

from __future__ import annotations

import numpy as np

from controllers import ferrari_canny
from graspsim.ground_truth import true_contacts
from graspsim.model_files import object_spec
from graspsim.scene import Scene

#: Cone edges of the linearised friction cones.
CONE_EDGES = 8


def characteristic_length(scene: Scene) -> float:
    """Torque scale of ε: the half-diagonal of the object's bounding cylinder (m)."""
    obj = object_spec(scene.config.object)
    return float(np.hypot(obj.radius, obj.half_height))


def grasp_epsilon(scene: Scene) -> float | None:
    """Ferrari-Canny ε of the fingertip contacts touching the object now; None if fewer than two."""
    truth = true_contacts(scene)
    touching = np.flatnonzero(truth.touching)
    if len(touching) < 2:
        return None
    friction = scene.model.geom_friction[scene.robot.tip_geoms[0]]
    centre = scene.data.xipos[scene.object_body]
    return ferrari_canny(
        truth.positions[touching],
        truth.normals[touching],
        float(friction[0]),
        torsional_mu=float(friction[1]),
        edges=CONE_EDGES,
        center=centre,
        char_length=characteristic_length(scene),
    )


def pose_in_palm(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Object position and rotation in the palm frame (ground truth)."""
    data = scene.data
    palm = scene.robot.palm_base_body
    rotation = data.xmat[palm].reshape(3, 3)
    position = rotation.T @ (data.xpos[scene.object_body] - data.xpos[palm])
    orientation = rotation.T @ data.xmat[scene.object_body].reshape(3, 3)
    return position, orientation


def relative_motion(
    before: tuple[np.ndarray, np.ndarray], after: tuple[np.ndarray, np.ndarray]
) -> tuple[float, float]:
    """(distance in m, angle in rad) between two object poses in the palm frame."""
    shift = float(np.linalg.norm(after[0] - before[0]))
    turn = after[1] @ before[1].T
    angle = float(np.arccos(np.clip((np.trace(turn) - 1.0) / 2.0, -1.0, 1.0)))
    return shift, angle
