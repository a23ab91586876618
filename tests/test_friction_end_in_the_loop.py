"""The friction-aware end of the grasp in the closed loop (issue 30): on a tapered paper cup, a
mesh of one's own, the paper's eq. 25 cannot end the grasp (no two side normals are opposite, so
the residual of eq. 1 never vanishes on the side: the pads slide down to the table), and
``friction_end`` (eq. 25 stopped where the sensed contacts admit equilibrium in the assumed pad
friction cones) ends it in the grasp a person would make, which the lift then holds.

Statistics over several seeds, with margins from sampling: measured on 16 trials of seed bases
0 and 11 (docs/results.md), friction_end converged in 15 and 13 and eq. 25 in none. Here at least
half of 8 must converge and hold (P(fewer | p = 0.8) = 0.01), and at most one of 3 may converge
under eq. 25 within 400 ticks (it was blocked after 570-870 ticks in all 32).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspsim.model_files import _file_object_spec
from graspsim.trial import TrialConfig
from graspsim.trial.run import run_trial


@pytest.fixture()
def cup(tmp_path, monkeypatch) -> str:
    """A solid paper cup: 6 cm across at one end, 9 cm at the other, 11 cm tall (walls 7.8° off
    vertical), in a private object cache."""
    monkeypatch.setenv("GRASPSIM_CACHE", str(tmp_path / "cache"))
    _file_object_spec.cache_clear()
    mesh = trimesh.creation.cylinder(radius=1.0, height=0.11, sections=96)
    vertices = mesh.vertices.copy()
    share = (vertices[:, 2] + 0.055) / 0.11
    vertices[:, :2] *= (0.03 + 0.015 * share)[:, None]
    mesh.vertices = vertices
    path = tmp_path / "cup.stl"
    mesh.export(path)
    yield str(path)
    _file_object_spec.cache_clear()


def test_the_friction_end_grasps_a_tapered_cup_that_eq25_cannot(cup):
    held = []
    for seed in range(8):
        record = run_trial(TrialConfig(object=cup, law="friction_end"), seed)
        lifted = record.lift is not None and record.lift["held"]
        held.append(record.outcome == "converged" and lifted)
        if record.outcome == "converged":
            # The end it accepted: the assumed pads' friction suffices, eq. 1 has not vanished.
            assert np.sqrt(2 * record.eps_f_sensed_final) > 0.05
    assert sum(held) >= 4, held
    paper = [
        run_trial(TrialConfig(object=cup, max_ticks=400, validate=False), seed).outcome
        for seed in range(3)
    ]
    assert paper.count("converged") <= 1, paper
