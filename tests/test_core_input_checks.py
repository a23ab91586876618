"""Input checks of the per-tick core that no other test gives a bad value (docs/testing.md,
"What is left uncovered in the core"): each raises ``ValueError`` saying what is wrong, instead
of running on with a wrong object (a frame id past the model's, a shape estimate from a memory
that keeps no windows, a perturbation that drops every reading or drifts with no clock)."""

from __future__ import annotations

import numpy as np
import pytest

from graspsim.contact_memory import ContactMemory
from graspsim.kinematics import RobotKinematics
from graspsim.load_cell_noise import LoadCellNoise, PerturbedLoadCellNoise


def test_an_unknown_frame_is_refused():
    """Pinocchio answers an unknown name with ``nframes`` (one past the last frame)."""
    kinematics = RobotKinematics()
    assert kinematics.frame_id("bhand_palm_site") < kinematics.model.nframes
    with pytest.raises(ValueError, match=r"^no frame 'no_such_site' in the robot model$"):
        kinematics.frame_id("no_such_site")


def test_a_memory_without_shape_windows_has_no_shape_estimate():
    with pytest.raises(ValueError, match=r"keeps no shape windows \(shapes=False\)$"):
        ContactMemory(3, 5).shape_operators(1.0)
    assert ContactMemory(3, 5, shapes=True).shape_operators(1.0).shape == (3, 3, 3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dropout": 1.0}, r"^dropout must be in \[0, 1\), got 1.0$"),
        ({"dropout": -0.1}, r"^dropout must be in \[0, 1\), got -0.1$"),
        ({"bias_drift": 0.01}, r"^a drifting bias needs a clock$"),
    ],
)
def test_a_perturbation_outside_its_range_is_refused(kwargs, message):
    base = LoadCellNoise(np.random.default_rng(0))
    with pytest.raises(ValueError, match=message):
        PerturbedLoadCellNoise(base, **kwargs)
    # the edges of the ranges are accepted: no dropout, a drift with its clock
    PerturbedLoadCellNoise(base, dropout=0.0, bias_drift=0.01, clock=lambda: 0.0)
