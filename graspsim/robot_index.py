"""Name maps of the WAM + BarrettHand model: fingers, joints, actuators, sensors, coupling.

Everything the per-tick path needs is resolved to integer addresses once, here, so that a control
tick indexes arrays instead of looking names up.

Index spaces (``docs/design.md``): the robot's joints in Pinocchio order (:data:`ARM_JOINTS` then
:data:`HAND_JOINTS`, 15), and the actuated joints (one per actuator, 11), which are also the
hybrid QP's variables. The hand's coupling (F2 spread = F1 spread, outer = inner / 3) is read
from the MJCF's joint equalities, its one definition: ``q̇_robot = coupling @ q̇_actuated``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

FINGERS: tuple[str, ...] = ("f1", "f2", "f3")
ARM_JOINTS: tuple[str, ...] = tuple(f"wam_j{i}" for i in range(1, 8))
HAND_JOINTS: tuple[str, ...] = (
    "f1_spread",
    "f1_inner",
    "f1_outer",
    "f2_spread",
    "f2_inner",
    "f2_outer",
    "f3_inner",
    "f3_outer",
)
#: The robot's joint vector (Pinocchio q and v, RobotIndex.robot_qpos) is the arm then the hand.
ARM_SLICE = slice(0, len(ARM_JOINTS))
HAND_SLICE = slice(len(ARM_JOINTS), len(ARM_JOINTS) + len(HAND_JOINTS))
ARM_ACTUATORS: tuple[str, ...] = tuple(f"wam_a{i}" for i in range(1, 8))
HAND_ACTUATORS: tuple[str, ...] = ("bhand_spread", "bhand_f1", "bhand_f2", "bhand_f3")
#: Robot geoms that are not fingertip pads: touching the object with one is a palm collision.
FINGERTIP_PAD_SUFFIX = "_tip_pad"


@dataclass(frozen=True)
class RobotIndex:
    """Integer addresses of the robot in one compiled MuJoCo model (scene or robot alone).

    Attributes:
        arm_qpos, arm_dof: qpos / dof addresses of the 7 arm joints.
        hand_qpos, hand_dof: qpos / dof addresses of the 8 hand joints (:data:`HAND_JOINTS`).
        robot_qpos, robot_dof: arm then hand (the order of the Pinocchio model's q and v).
        arm_actuators, hand_actuators: actuator ids.
        tip_sites: site ids of the fingertip load cells, in :data:`FINGERS` order.
        tip_bodies: body ids of the fingertips.
        tip_force_adr, tip_torque_adr: ``(3, 3)`` sensordata indices of each cell's force/torque.
        tip_geoms: ids of the fingertip pad geoms.
        robot_geoms: ids of every geom on the robot.
        robot_geom_mask, tip_geom_mask: ``(ngeom,)`` booleans of the same sets, for contact scans.
        finger_of_geom: ``(ngeom,)`` the finger (FINGERS order) whose pad a geom is, else -1.
        palm_base_body: body id of the palm.
        actuated_joints: ``(nu,)`` index, into the robot's 15 joints, of each actuator's joint.
        coupling: ``(15, nu)`` map from actuated to all robot joint velocities (the MJCF's
            joint equalities ``follower = ratio * leader``; a leader is an actuated joint).
    """

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    hand_qpos: np.ndarray
    hand_dof: np.ndarray
    robot_qpos: np.ndarray
    robot_dof: np.ndarray
    arm_actuators: np.ndarray
    hand_actuators: np.ndarray
    tip_sites: np.ndarray
    tip_bodies: np.ndarray
    tip_force_adr: np.ndarray
    tip_torque_adr: np.ndarray
    tip_geoms: np.ndarray
    robot_geoms: np.ndarray
    robot_geom_mask: np.ndarray
    tip_geom_mask: np.ndarray
    finger_of_geom: np.ndarray
    palm_base_body: int
    actuated_joints: np.ndarray
    coupling: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> RobotIndex:
        """Resolve every robot name of ``model`` (the scene's or the robot file's)."""

        def joint(names: tuple[str, ...], attr: str) -> np.ndarray:
            return np.array([getattr(model.joint(n), attr)[0] for n in names], dtype=int)

        def sensor_block(suffix: str) -> np.ndarray:
            return np.array(
                [model.sensor(f"{f}_tip_{suffix}").adr[0] + np.arange(3) for f in FINGERS]
            )

        arm_qpos, hand_qpos = joint(ARM_JOINTS, "qposadr"), joint(HAND_JOINTS, "qposadr")
        arm_dof, hand_dof = joint(ARM_JOINTS, "dofadr"), joint(HAND_JOINTS, "dofadr")
        robot_root = model.body("wam_base").id
        robot_bodies = {b for b in range(model.nbody) if _has_ancestor(model, b, robot_root)}
        robot_geoms = np.array(
            [g for g in range(model.ngeom) if model.geom_bodyid[g] in robot_bodies], dtype=int
        )
        tip_geoms = np.array([model.geom(f"{f}{FINGERTIP_PAD_SUFFIX}").id for f in FINGERS])
        robot_mask = np.zeros(model.ngeom, dtype=bool)
        robot_mask[robot_geoms] = True
        tip_mask = np.zeros(model.ngeom, dtype=bool)
        tip_mask[tip_geoms] = True
        finger_of_geom = np.full(model.ngeom, -1)
        finger_of_geom[tip_geoms] = np.arange(len(FINGERS))
        return cls(
            arm_qpos=arm_qpos,
            arm_dof=arm_dof,
            hand_qpos=hand_qpos,
            hand_dof=hand_dof,
            robot_qpos=np.concatenate([arm_qpos, hand_qpos]),
            robot_dof=np.concatenate([arm_dof, hand_dof]),
            arm_actuators=np.array([model.actuator(n).id for n in ARM_ACTUATORS]),
            hand_actuators=np.array([model.actuator(n).id for n in HAND_ACTUATORS]),
            tip_sites=np.array([model.site(f"{f}_tip_site").id for f in FINGERS]),
            tip_bodies=np.array([model.body(f"{f}_tip").id for f in FINGERS]),
            tip_force_adr=sensor_block("force"),
            tip_torque_adr=sensor_block("torque"),
            tip_geoms=tip_geoms,
            robot_geoms=robot_geoms,
            robot_geom_mask=robot_mask,
            tip_geom_mask=tip_mask,
            finger_of_geom=finger_of_geom,
            palm_base_body=model.body("bhand_palm").id,
            **_actuation(model, np.concatenate([arm_qpos, hand_qpos])),
        )

    @property
    def n_actuated(self) -> int:
        """Number of actuated joints (the QP's variables)."""
        return len(self.actuated_joints)

    def actuated(self, *joints: str) -> np.ndarray:
        """Indices, among the actuated joints, of the named joints."""
        names = [ROBOT_JOINTS[j] for j in self.actuated_joints]
        return np.array([names.index(j) for j in joints], dtype=int)


ROBOT_JOINTS: tuple[str, ...] = (*ARM_JOINTS, *HAND_JOINTS)


def _actuation(model: mujoco.MjModel, robot_qpos: np.ndarray) -> dict[str, np.ndarray]:
    """The actuators' joints and the coupling matrix of the model's linear joint equalities."""
    joint_of_qpos = {int(model.jnt_qposadr[j]): j for j in range(model.njnt)}
    robot_joint = {joint_of_qpos[int(a)]: i for i, a in enumerate(robot_qpos)}
    actuated = np.array([robot_joint[int(model.actuator_trnid[a, 0])] for a in range(model.nu)])
    coupling = np.zeros((len(robot_qpos), model.nu))
    coupling[actuated, np.arange(model.nu)] = 1.0
    for eq in range(model.neq):
        if model.eq_type[eq] != mujoco.mjtEq.mjEQ_JOINT:
            continue
        follower = robot_joint[int(model.eq_obj1id[eq])]
        leader = robot_joint[int(model.eq_obj2id[eq])]
        polycoef = model.eq_data[eq, :5]
        if np.any(polycoef[[0, 2, 3, 4]] != 0.0):
            raise ValueError(f"joint equality {model.equality(eq).name!r} is not a pure ratio")
        coupling[follower] = polycoef[1] * coupling[leader]
    return {"actuated_joints": actuated, "coupling": coupling}


def _has_ancestor(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body != 0:
        if body == ancestor:
            return True
        body = model.body_parentid[body]
    return ancestor == 0
