"""Placement: a collision-free, reachable pre-grasp pose with the hand open, then preshape and
tare (the paper's "randomly selected configuration relative to the object")."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.ground_truth import collisions, true_contacts
from graspsim.model_files import object_spec
from graspsim.posing import OpenHandModel, arm_configuration_for_palm
from graspsim.pregrasp import PRESHAPE_SPREAD, PreGrasp, draw_line_angle, sample_pregrasp
from graspsim.robot_index import ARM_SLICE, HAND_SLICE
from graspsim.trial.robot import TrialRobot

PREGRASP_DRAWS = 200
#: Two contacts: pre-grasp draws that share one drawn contact-line angle.
LINE_ANGLE_DRAWS = 50
#: Geom groups the aiming ray sees: 0 (objects) and 3 (a mesh object's collision pieces, not
#: drawn; its whole visual mesh is group 1); the robot's geoms are group 2 and static geoms
#: (table, floor) are excluded by the ray call.
OBJECT_GEOM_GROUPS = np.array([1, 0, 0, 1, 0, 0], dtype=np.uint8)
#: Pre-grasp arm poses keep this far from every joint limit (rad).
PREGRASP_LIMIT_ROOM = 0.1
#: Settling time with the hand open before the load cells are tared (s).
TARE_SETTLE_S = 0.2


@dataclass(frozen=True)
class Placement:
    """A placement's result: the pre-grasp the hand was put at, or why none was found."""

    pregrasp: PreGrasp | None
    reason: str = ""

    @property
    def placed(self) -> bool:
        return self.pregrasp is not None


def place(robot: TrialRobot, rng: np.random.Generator) -> Placement:
    """Draw pre-grasps until one is reachable by IK (away from the joint limits) and its open hand
    touches neither object nor table; put the arm there (the robot moved there before touching
    anything: a start, not a teleport during grasping), hold the object if the trial does,
    settle and tare the load cells."""
    cfg, scene, kin = robot.config, robot.scene, robot.kin
    obj = object_spec(cfg.object)
    centre = np.array([*scene.config.object_xy, scene.config.table_pos[2] + obj.half_height])
    data, index = robot.data, robot.robot
    hand_model = OpenHandModel(scene, PRESHAPE_SPREAD[cfg.contacts])
    ray_geom = np.zeros(1, dtype=np.int32)

    def surface_distance(start: np.ndarray, direction: np.ndarray) -> float | None:
        """Ray distance to the object's surface at its known (resting) pose, None on a miss."""
        scene.reset()
        hit = mujoco.mj_ray(
            robot.model, data, start, direction, OBJECT_GEOM_GROUPS, 0, -1, ray_geom
        )
        return hit if hit >= 0 and scene.object_geom_mask[ray_geom[0]] else None

    line_angle = None
    for draw in range(PREGRASP_DRAWS):
        # Two contacts: the start's contact-line angle is the experiment's variable (Fig. 4a).
        # It is kept over LINE_ANGLE_DRAWS draws, so that angles that are harder to place and
        # reach are not under-represented.
        if cfg.contacts == 2 and draw % LINE_ANGLE_DRAWS == 0:
            line_angle = draw_line_angle(rng)
        pre = sample_pregrasp(
            rng,
            obj,
            centre,
            cfg.contacts,
            np.asarray(scene.config.base_pos[:2]),
            surface_distance,
            hand_model,
            line_angle,
        )
        if pre is None:
            continue
        hand = index.coupling[HAND_SLICE, robot.spread_var] * pre.spread
        arm, error = arm_configuration_for_palm(kin, pre.palm, hand)
        room = np.minimum(arm - kin.lower[ARM_SLICE], kin.upper[ARM_SLICE] - arm)
        if error > 1e-3 or room.min() < PREGRASP_LIMIT_ROOM:
            continue
        scene.reset(arm)
        data.qpos[index.hand_qpos] = hand
        mujoco.mj_forward(robot.model, data)
        hits = collisions(scene)
        touching = true_contacts(scene).touching.any()
        if not (hits.palm_object or hits.robot_table or touching):
            break
    else:
        reason = f"no reachable, collision-free pre-grasp pose in {PREGRASP_DRAWS} draws"
        return Placement(None, reason)
    scene.hold_object(cfg.hold_object)
    robot.hold(arm, pre.spread)
    robot.settle(TARE_SETTLE_S)
    robot.sensor.tare(data)
    return Placement(pre)
