"""Holding that is physical: a converged grasp, lifted off the table and held at rest with a
tangential load three times inside the friction cone, does not creep (MuJoCo's no-slip pass,
``LIFT_NOSLIP_ITERATIONS``, as in the lift test); without the pass the same grasp creeps."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import LAW_SPECS
from graspsim.trial.closing import prepare
from graspsim.trial.config import TrialConfig
from graspsim.trial.lift import contact_slip, contacts_on_object, grip, lift_physics
from graspsim.trial.outcome import Outcome
from graspsim.trial.robot import TrialRobot
from graspsim.trial.synthesis import synthesize
from graspsim.validation import pose_in_palm, relative_motion

#: The grasp: towel roll, two contacts, the first of SEEDS whose synthesis converges (seed 4 on
#: this machine, 189 ticks). Which seeds converge differs between machines; P(converged) ≈ 0.9
#: per seed (full-size main job: 105 of 116; these four all converge here, 2026-12-15), so all
#: four fail with probability ≈ 0.1⁴ = 1e-4 under numerical noise alone.
OBJECT, SEEDS = "towel_roll", (4, 2, 10, 0)
#: The load's margin: the pads' friction capacity μ Σ N_i is this many times the weight.
CONE_MARGIN = 3.0
#: Lift clear of the table (m, at 5 cm/s), let the lift's transient settle (s), then hold (s).
CLEARANCE, SETTLE_S, HOLD_S = 0.02, 2.0, 10.0


def _held_motion(seed: int, noslip: bool) -> tuple[float, float] | None:
    """(object motion relative to the palm, largest slide of a contact on the object), in m,
    over HOLD_S at rest after the lift, the grip at CONE_MARGIN times the weight; None if the
    trial of ``seed`` does not start or does not converge."""
    config = TrialConfig(object=OBJECT, contacts=2)
    placement_rng, noise_rng = np.random.default_rng(seed).spawn(2)
    robot = TrialRobot(config, noise_rng)
    spec = LAW_SPECS[config.law]
    if prepare(robot, placement_rng).start_failure:
        return None
    if synthesize(robot, spec, dict(spec.closed_loop_params)).outcome != Outcome.CONVERGED:
        return None
    scene, model = robot.scene, robot.model
    mu = float(model.geom_friction[scene.robot.tip_geoms[0]][0])
    weight = float(model.body_mass[scene.object_body] * np.linalg.norm(model.opt.gravity))
    # Two virtual fingers at F each (F1 and F2 share theirs): Σ N = 2 F, μ Σ N = margin · weight.
    force = CONE_MARGIN * weight / (2.0 * mu)
    saved = int(model.opt.noslip_iterations)
    with lift_physics(model):
        if not noslip:
            model.opt.noslip_iterations = saved
        assert grip(robot, 1.5, force, follow_load=False) == ""
        scene.hold_object(False)
        up = np.array([0.0, 0.0, 0.05])
        assert grip(robot, CLEARANCE / 0.05, force, up, follow_load=False) == ""
        assert grip(robot, SETTLE_S, force, follow_load=False) == ""
        before, on_object = pose_in_palm(scene), contacts_on_object(scene)
        assert grip(robot, HOLD_S, force, follow_load=False) == ""
        shift, _ = relative_motion(before, pose_in_palm(scene))
        slid = contact_slip(on_object, contacts_on_object(scene))
    assert model.opt.noslip_iterations == saved  # restored for the next trial of the process
    assert slid is not None
    return shift, slid


@pytest.fixture(scope="module")
def with_noslip() -> tuple[int, tuple[float, float]]:
    """(the seed of the grasp, its held motion with the no-slip pass)."""
    for seed in SEEDS:
        motion = _held_motion(seed, noslip=True)
        if motion is not None:
            return seed, motion
    pytest.fail(f"none of the seeds {SEEDS} converged")


def test_a_grasp_held_at_rest_does_not_creep(with_noslip):
    """10 s at rest, the weight a third of the friction capacity: the object moves less than
    1 mm relative to the palm, and the contacts slide less than 0.5 mm on it."""
    _, (shift, slid) = with_noslip
    assert shift < 1e-3, f"object moved {shift * 1e3:.2f} mm in the hand"
    assert slid < 5e-4, f"contacts slid {slid * 1e3:.2f} mm on the object"


def test_without_the_noslip_pass_the_same_grasp_creeps(with_noslip):
    """The main solver's regularised friction alone: the same load creeps several times as far
    (the reason the lift test adds the no-slip pass)."""
    seed, (_, slid_noslip) = with_noslip
    _, slid = _held_motion(seed, noslip=False)  # the same grasp: same machine, same seed
    assert slid > 3 * slid_noslip and slid > 1e-3, (slid, slid_noslip)
