"""Shared fixtures: the robot file alone in MuJoCo and Pinocchio, and a seeded generator."""

from __future__ import annotations

# isort: off
import graspsim  # noqa: F401  (first: pins the BLAS kernels before numpy loads)

# isort: on
import mujoco
import numpy as np
import pytest

from graspsim.kinematics import load_pinocchio
from graspsim.model_files import ROBOT_XML


@pytest.fixture(scope="session")
def robot_mj() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ROBOT_XML))


@pytest.fixture(scope="session")
def robot_pin():
    return load_pinocchio()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
