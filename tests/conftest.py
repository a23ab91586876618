"""Shared fixtures: the robot file alone in MuJoCo and Pinocchio, and a seeded generator; and
``--shuffle SEED``, which runs the collected tests in a shuffled order (docs/testing.md)."""

from __future__ import annotations

import random

# isort: off
import graspsim  # noqa: F401  (first: pins the BLAS kernels before numpy loads)

# isort: on
import mujoco
import numpy as np
import pytest

from graspsim.kinematics import load_pinocchio
from graspsim.model_files import ROBOT_XML


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--shuffle",
        metavar="SEED",
        type=int,
        default=None,
        help="run the tests in an order shuffled with random.Random(SEED): the files in a "
        "shuffled order, and the tests of each file shuffled among themselves (default: the "
        "files' order)",
    )


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    """The seed of a shuffled run, last (the suite runs with -q, which hides the header)."""
    seed = config.getoption("shuffle")
    if seed is not None:
        terminalreporter.write_line(f"tests shuffled: --shuffle {seed}")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """With ``--shuffle SEED``: the files in an order drawn by ``random.Random(SEED)``, then each
    file's tests in a drawn order. A file's tests stay together so that its module-scoped fixtures
    (closed-loop trials, batches) are built once, as in the default order; a test that depends on
    another's state, in its own file or another, still meets a different predecessor."""
    seed = config.getoption("shuffle")
    if seed is None:
        return
    draw = random.Random(seed)
    files: dict[str, list[pytest.Item]] = {}
    for item in items:
        files.setdefault(item.nodeid.split("::", 1)[0], []).append(item)
    order = list(files)
    draw.shuffle(order)
    items[:] = []
    for name in order:
        draw.shuffle(files[name])
        items.extend(files[name])


@pytest.fixture(scope="session")
def robot_mj() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ROBOT_XML))


@pytest.fixture(scope="session")
def robot_pin():
    return load_pinocchio()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def _place_hand(scene, kinematics, palm, inner: float):
    """The robot of ``scene`` with its palm at ``palm`` (a pin.SE3, by the arm's IK) and every
    finger's inner joint at ``inner`` (rad): the state in ``scene.data`` (kinematics done) and
    its QP ``Configuration``."""
    from graspsim.posing import arm_configuration_for_palm
    from graspsim.qp import Configuration
    from graspsim.robot_index import ARM_JOINTS, FINGERS

    robot = scene.robot
    inner_vars = robot.actuated(*(f"{f}_inner" for f in FINGERS))
    x = np.zeros(robot.n_actuated)
    x[inner_vars] = inner
    hand = (robot.coupling @ x)[len(ARM_JOINTS) :]
    arm, error = arm_configuration_for_palm(kinematics, palm, hand)
    assert error < 1e-4
    q = x.copy()
    q[robot.actuated(*ARM_JOINTS)] = arm
    scene.data.qpos[robot.robot_qpos] = robot.coupling @ q
    mujoco.mj_kinematics(scene.model, scene.data)
    config = Configuration(kinematics, robot, scene.model, scene.data, dt=0.02)
    config.update(q)
    return config


@pytest.fixture(scope="session")
def place_hand():
    """:func:`_place_hand`: pose the hand over a scene's object or table (the limits' tests)."""
    return _place_hand
