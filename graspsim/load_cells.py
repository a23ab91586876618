"""The fingertip six-axis load cells: raw readings, tare, tip-weight compensation.

MuJoCo's ``force``/``torque`` sensors on ``fK_tip_site`` give the wrench that the distal link
applies to the fingertip body, in the site frame. At rest and out of contact that wrench only
carries the tip's weight, so the wrench the ENVIRONMENT applies to the tip is

    w_contact = -(w_raw - w_bias) - w_weight(R),

with ``w_bias`` the tare (sensor offset) and ``w_weight(R)`` the tip's weight in the current site
orientation ``R``, both known to a real robot: the tare from a reading before contact, the weight
from the tip's mass in the robot model and the joint encoders. The tip's centre of mass is the
site origin, so the weight has no moment there.
"""

from __future__ import annotations

import mujoco
import numpy as np

from graspsim.compiled import kernel
from graspsim.robot_index import FINGERS, RobotIndex


def raw_readings(data: mujoco.MjData, robot: RobotIndex) -> np.ndarray:
    """``(3, 6)`` raw [force, torque] of every fingertip cell in its site frame (FINGERS order)."""
    return _gather(data.sensordata, robot.tip_force_adr, robot.tip_torque_adr)


@kernel
def _gather(sensordata: np.ndarray, force_adr: np.ndarray, torque_adr: np.ndarray) -> np.ndarray:
    """``[sensordata[force_adr], sensordata[torque_adr]]`` side by side, ``(k, 6)``."""
    k = force_adr.shape[0]
    raw = np.empty((k, 6))
    for i in range(k):
        for j in range(3):
            raw[i, j] = sensordata[force_adr[i, j]]
            raw[i, 3 + j] = sensordata[torque_adr[i, j]]
    return raw


@kernel
def _compensate(
    bias: np.ndarray,
    raw: np.ndarray,
    weight_world: np.ndarray,
    site_xmat: np.ndarray,
    sites: np.ndarray,
) -> np.ndarray:
    """``bias − raw − weight`` of each cell, the weight ``Rᵀ g m`` in the site frame (no moment
    about the site): :meth:`FingertipLoadCells.contact_wrench` from MuJoCo's row-major
    ``site_xmat`` as it is."""
    k = sites.shape[0]
    wrench = np.empty((k, 6))
    for i in range(k):
        rot = site_xmat[sites[i]]
        g0, g1, g2 = weight_world[i, 0], weight_world[i, 1], weight_world[i, 2]
        for j in range(3):
            weight = rot[j] * g0 + rot[3 + j] * g1 + rot[6 + j] * g2
            wrench[i, j] = (bias[i, j] - raw[i, j]) - weight
            wrench[i, 3 + j] = bias[i, 3 + j] - raw[i, 3 + j]
    return wrench


def site_rotations(data: mujoco.MjData, robot: RobotIndex) -> np.ndarray:
    """``(3, 3, 3)`` world-from-site rotation of every fingertip site."""
    return data.site_xmat[robot.tip_sites].reshape(-1, 3, 3)


def to_world(wrench_site: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """Rotate ``(k, 6)`` site-frame wrenches into the world frame (about the same point)."""
    force = np.einsum("kij,kj->ki", rotations, wrench_site[:, :3])
    torque = np.einsum("kij,kj->ki", rotations, wrench_site[:, 3:])
    return np.concatenate([force, torque], axis=1)


class FingertipLoadCells:
    """The three fingertip cells of one model, tared and weight-compensated.

    Call :meth:`tare` out of contact (the paper tares the cells before every trial), then
    :meth:`contact_wrench` gives the wrench the environment applies to each fingertip.
    """

    def __init__(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        self.robot = robot
        tip_mass = model.body_mass[robot.tip_bodies]
        # Weight in world coordinates; its site-frame value is R^T g m.
        self._weight_world = tip_mass[:, None] * np.asarray(model.opt.gravity)[None, :]
        self.bias = np.zeros((len(FINGERS), 6))

    def weight_site(self, rotations: np.ndarray) -> np.ndarray:
        """``(3, 6)`` weight wrench of each tip in its site frame."""
        wrench = np.zeros((len(FINGERS), 6))
        wrench[:, :3] = np.einsum("kji,kj->ki", rotations, self._weight_world)
        return wrench

    def tare(self, data: mujoco.MjData, raw: np.ndarray | None = None) -> None:
        """Record the offset that makes the compensated reading zero now (no contact assumed).

        ``raw`` lets a caller tare on the readings a noisy cell reports (e.g. averaged).
        """
        rotations = site_rotations(data, self.robot)
        raw = raw_readings(data, self.robot) if raw is None else raw
        self.bias = raw + self.weight_site(rotations)

    def contact_wrench(self, data: mujoco.MjData, raw: np.ndarray | None = None) -> np.ndarray:
        """``(3, 6)`` [force, torque] the environment applies to each tip, site frame, at the site.

        ``raw`` lets a noise model hand in corrupted readings; by default the sensors are read.
        """
        raw = raw_readings(data, self.robot) if raw is None else raw
        return _compensate(
            self.bias,
            np.ascontiguousarray(raw, dtype=float),
            self._weight_world,
            data.site_xmat,
            self.robot.tip_sites,
        )

    def contact_wrench_world(self, data: mujoco.MjData) -> np.ndarray:
        """:meth:`contact_wrench` rotated into the world frame (moments still about each site)."""
        return to_world(self.contact_wrench(data), site_rotations(data, self.robot))
