"""The robot's state as the hybrid layer sees it on one tick: encoders, kinematics, the model.

Like mink's ``Configuration``: one object the tasks and limits read, updated once per tick. It
holds the actuated joints' position targets (the integrator's state, which the QP's velocities
move), the Pinocchio kinematics at the encoder reading (frame placements and Jacobians, cached
for the tick), and MuJoCo's model and data for the distance queries of
:mod:`graspsim.qp.limits.collision_avoidance` (the robot's geoms there are at the same encoder
reading; the object's pose is the one vision reports).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from graspsim.kinematics import RobotKinematics
from graspsim.robot_index import RobotIndex


class Configuration:
    """Encoder reading, integrator state and cached kinematics of one control tick."""

    def __init__(
        self,
        kinematics: RobotKinematics,
        robot: RobotIndex,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        dt: float,
    ) -> None:
        self.kinematics = kinematics
        self.robot = robot
        self.model = model
        self.data = data
        self.dt = dt
        #: ``(15, n)`` robot joint velocities of the QP's variables (the MJCF's couplings).
        self.coupling = robot.coupling
        self.n = robot.n_actuated
        self.q_target = np.zeros(self.n)
        self._jacobians: dict[int, np.ndarray] = {}
        self._stacks: dict[tuple[int, ...], np.ndarray] = {}
        self._origins: dict[int, tuple[float, float, float]] = {}

    def update(self, q_target: np.ndarray) -> None:
        """Read the encoders from MuJoCo's state and recompute the kinematics (once per tick)."""
        self.q_target = q_target
        self.kinematics.update(self.data.qpos[self.robot.robot_qpos])
        self._jacobians.clear()
        self._stacks.clear()
        self._origins.clear()

    def frame_jacobian(self, frame: int) -> np.ndarray:
        """``(6, n)`` world-aligned [linear; angular] Jacobian of ``frame``'s origin with respect
        to the QP's variables (the couplings applied), cached for the tick."""
        jacobian = self._jacobians.get(frame)
        if jacobian is None:
            jacobian = self.kinematics.jacobian(frame) @ self.coupling
            self._jacobians[frame] = jacobian
        return jacobian

    def frame_jacobians(self, frames: list[int]) -> np.ndarray:
        """``(m, 6, n)`` :meth:`frame_jacobian` of each of ``frames``, stacked once per tick (the
        contact tasks of a tick share the stack)."""
        key = tuple(frames)
        stack = self._stacks.get(key)
        if stack is None:
            stack = np.array([self.frame_jacobian(frame) for frame in frames]).reshape(
                len(frames), 6, self.n
            )
            self._stacks[key] = stack
        return stack

    def linear_jacobians(self, frames: list[int]) -> np.ndarray:
        """``(m, 3, n)`` linear rows of :meth:`frame_jacobians`."""
        return self.frame_jacobians(frames)[:, :3]

    def angular_jacobians(self, frames: list[int]) -> np.ndarray:
        """``(m, 3, n)`` angular rows of :meth:`frame_jacobians`."""
        return self.frame_jacobians(frames)[:, 3:]

    def placement(self, frame: int) -> pin.SE3:
        """World placement of ``frame`` at the encoder reading."""
        return self.kinematics.placement(frame)

    def origin(self, frame: int) -> tuple[float, float, float]:
        """World position of ``frame``'s origin as three floats, cached for the tick."""
        origin = self._origins.get(frame)
        if origin is None:
            origin = tuple(self.placement(frame).translation.tolist())
            self._origins[frame] = origin
        return origin

    def point_jacobian(self, frame: int, point: np.ndarray) -> np.ndarray:
        """``(3, n)`` Jacobian of a world point rigidly attached to ``frame``'s body:
        ``v_p = v_o + ω × (p − o)``."""
        jacobian = self.frame_jacobian(frame)
        offset = point - self.placement(frame).translation
        return jacobian[:3] - pin.skew(offset) @ jacobian[3:]
