"""The robot's own kinematic model: Pinocchio built from the same MJCF that MuJoCo simulates.

Pinocchio's model lives in the robot base frame; :class:`RobotKinematics` carries the base pose so
that its positions and Jacobians are in the world frame of the scene, like MuJoCo's
``site_xpos`` and ``mj_jacSite`` (with ``LOCAL_WORLD_ALIGNED``, rows are [linear; angular]).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from graspsim.model_files import ROBOT_XML


def load_pinocchio() -> pin.Model:
    """Pinocchio model of ``models/wam_bhand/wam_bhand.xml`` (q = 7 arm joints then 8 hand
    joints)."""
    return pin.buildModelFromMJCF(str(ROBOT_XML))


def quat_wxyz_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion (MuJoCo's order)."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


class RobotKinematics:
    """Forward kinematics, frame Jacobians and IK of the robot at a known base pose."""

    def __init__(
        self,
        base_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
        base_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    ) -> None:
        self.model = load_pinocchio()
        self.data = self.model.createData()
        self.base = pin.SE3(quat_wxyz_to_matrix(base_quat), np.asarray(base_pos, dtype=float))
        self._base_rot6 = np.kron(np.eye(2), self.base.rotation)
        # The scenes put the robot at the world origin: then the base transform is skipped (an
        # exact identity, so the results are the same to the bit).
        self._base_is_identity = bool(
            np.array_equal(self.base.rotation, np.eye(3)) and not self.base.translation.any()
        )
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()

    def frame_id(self, name: str) -> int:
        """Pinocchio frame id of a body or site name of the MJCF."""
        fid = self.model.getFrameId(name)
        if fid >= self.model.nframes:
            raise ValueError(f"no frame {name!r} in the robot model")
        return fid

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics and joint Jacobians at ``q`` (call once per tick)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def placement(self, frame: int) -> pin.SE3:
        """World placement of ``frame`` after :meth:`update` (valid until the next update)."""
        if self._base_is_identity:
            return self.data.oMf[frame]
        return self.base * self.data.oMf[frame]

    def jacobian(self, frame: int) -> np.ndarray:
        """``6 x nv`` world-aligned Jacobian [linear; angular] of ``frame``'s origin."""
        jac = pin.getFrameJacobian(self.model, self.data, frame, pin.LOCAL_WORLD_ALIGNED)
        return jac if self._base_is_identity else self._base_rot6 @ jac

    def solve_ik(
        self,
        frame: int,
        target: pin.SE3,
        q0: np.ndarray,
        joints: np.ndarray,
        iterations: int = 200,
        damping: float = 1e-4,
        tolerance: float = 1e-5,
    ) -> tuple[np.ndarray, float]:
        """Damped least-squares IK of ``frame`` to the world pose ``target`` over ``joints``.

        A hand-written loop (about 15 lines) rather than a QP library: it runs once per trial,
        needs no constraints beyond clipping to the joint limits, and stays deterministic.

        Returns the configuration and the final 6-D pose error norm (m, rad).
        """
        q = np.array(q0, dtype=float)
        target_base = self.base.inverse() * target
        error_norm = np.inf
        for _ in range(iterations):
            pin.forwardKinematics(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
            current = self.data.oMf[frame]
            error = pin.log6(current.actInv(target_base)).vector
            error_norm = float(np.linalg.norm(error))
            if error_norm < tolerance:
                break
            jac = pin.computeFrameJacobian(self.model, self.data, q, frame, pin.LOCAL)[:, joints]
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), error)
            q[joints] = np.clip(q[joints] + step, self.lower[joints], self.upper[joints])
        return q, error_norm
