"""The robot MJCF: MuJoCo and Pinocchio agree, and the arm is the WAM of the DH table."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from graspsim.robot_index import FINGERS

# Standard DH (Spong) of docs/design.md: (a, alpha, d) per joint; J1/J2 cross 0.346 m above
# the base.
WAM_DH = [
    (0.0, -np.pi / 2, 0.0),
    (0.0, np.pi / 2, 0.0),
    (0.045, -np.pi / 2, 0.55),
    (-0.045, np.pi / 2, 0.0),
    (0.0, -np.pi / 2, 0.30),
    (0.0, np.pi / 2, 0.0),
    (0.0, 0.0, 0.0609),
]
SHOULDER_HEIGHT = 0.346


def dh_flange(theta: np.ndarray) -> np.ndarray:
    """Flange pose (4×4) by the textbook product Rz(θ) Tz(d) Tx(a) Rx(α)."""
    transform = np.eye(4)
    transform[2, 3] = SHOULDER_HEIGHT
    for (a, alpha, d), th in zip(WAM_DH, theta, strict=True):
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(alpha), np.sin(alpha)
        transform = transform @ np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0.0, sa, ca, d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return transform


def random_configuration(model: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    low, high = model.jnt_range.T
    return rng.uniform(low, high)


def test_mujoco_and_pinocchio_agree_on_fingertip_sites(robot_mj, robot_pin, rng):
    data = mujoco.MjData(robot_mj)
    pdata = robot_pin.createData()
    assert robot_pin.nq == robot_mj.nq == 15
    sites = [f"{f}_tip_site" for f in FINGERS]
    for _ in range(60):
        q = random_configuration(robot_mj, rng)
        data.qpos[:] = q
        mujoco.mj_kinematics(robot_mj, data)
        mujoco.mj_comPos(robot_mj, data)
        pin.computeJointJacobians(robot_pin, pdata, q)
        pin.updateFramePlacements(robot_pin, pdata)
        for site in sites:
            sid = robot_mj.site(site).id
            fid = robot_pin.getFrameId(site)
            jacp = np.zeros((3, robot_mj.nv))
            jacr = np.zeros((3, robot_mj.nv))
            mujoco.mj_jacSite(robot_mj, data, jacp, jacr, sid)
            jac_pin = pin.getFrameJacobian(robot_pin, pdata, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(pdata.oMf[fid].translation, data.site_xpos[sid], atol=1e-6)
            np.testing.assert_allclose(jac_pin, np.vstack([jacp, jacr]), atol=1e-6)


def test_flange_matches_dh_table(robot_mj, rng):
    """Site ``wam_flange`` is DH frame 7, position AND orientation, at random configurations.

    Measured agreement: 1e-15 (both are the same products of sines and cosines). Tolerances:
    1e-9 m and 1e-9 (rotation entries), far above that rounding and far below any modelling
    error that matters (a wrong link offset is >= 1 mm; a wrong axis or a frame turned by a
    twist of even 1e-3 rad changes the rotation entries by 1e-3)."""
    data = mujoco.MjData(robot_mj)
    flange = robot_mj.site("wam_flange").id
    arm = [robot_mj.joint(f"wam_j{i}").qposadr[0] for i in range(1, 8)]
    for _ in range(8):
        q = random_configuration(robot_mj, rng)
        data.qpos[:] = q
        mujoco.mj_kinematics(robot_mj, data)
        expected = dh_flange(q[arm])
        np.testing.assert_allclose(data.site_xpos[flange], expected[:3, 3], atol=1e-9)
        rotation = data.site_xmat[flange].reshape(3, 3)
        np.testing.assert_allclose(rotation, expected[:3, :3], atol=1e-9)


def test_joint_limits_are_radians(robot_mj):
    ranges = {robot_mj.joint(j).name: robot_mj.jnt_range[j] for j in range(robot_mj.njnt)}
    np.testing.assert_allclose(ranges["wam_j1"], [-2.6, 2.6])
    np.testing.assert_allclose(ranges["wam_j4"], [-0.9, 3.1])
    np.testing.assert_allclose(ranges["wam_j5"], [-4.76, 1.24])
    np.testing.assert_allclose(ranges["f1_inner"], [0.0, 2.44])
    np.testing.assert_allclose(ranges["f3_outer"], [0.0, 0.84])
    np.testing.assert_allclose(ranges["f2_spread"], [0.0, 3.14159])


def test_link_masses_follow_libbarrett(robot_mj):
    masses = [robot_mj.body(f"wam_link{i}").mass[0] for i in range(1, 8)]
    np.testing.assert_allclose(
        masses, [10.7677, 3.8749, 1.8023, 2.17266, 0.35656, 0.40916, 0.07548], rtol=1e-9
    )
