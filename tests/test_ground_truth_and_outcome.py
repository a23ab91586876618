"""Ground truth and the stop check, in both contact orders.

MuJoCo lists a contact's two geoms in an order of its own choosing (by geom type and id), so every
check that looks for "robot geom against object geom" has two branches, one per order; a real
trial exercises only the order MuJoCo happens to produce (one branch of the palm check ran 0 times
in 62,826 checks). These tests take real contacts from a closing hand and present each of them in
both orders (geoms swapped, contact frame negated: the force on the new geom[1] along its +normal is
the same vector as before, so nothing physical changes) and check that the answers do not change.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from graspsim.ground_truth import (
    Collisions,
    collisions,
    combine_tip_contacts,
    object_axis,
    read_tip_contacts,
    true_contacts,
)
from graspsim.kinematics import RobotKinematics
from graspsim.load_cells import FingertipLoadCells
from graspsim.posing import palm_over_object, place_palm
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial.outcome import OUTCOMES, Outcome, check_stop, check_unstable


def _swap(data: mujoco.MjData, c: int) -> None:
    """Present contact ``c`` in the other order (the same physical contact)."""
    g0, g1 = data.contact.geom[c].copy()
    data.contact.geom[c] = (g1, g0)
    data.contact.frame[c] = -data.contact.frame[c]


@pytest.fixture(scope="module")
def gripping():
    """F1 and F3 closed on the towel roll until their pads press on it (real contacts), F2 left
    open (touching nothing); the fingertip load cells tared before the close."""
    scene = build_scene(SceneConfig(object="towel_roll"))
    kinematics = RobotKinematics()
    assert place_palm(scene, kinematics, palm_over_object(scene, kinematics, 0.05)) < 1e-4
    model, data = scene.model, scene.data
    cells = FingertipLoadCells(model, scene.robot)
    cells.tare(data)
    data.ctrl[scene.robot.hand_actuators] = [0.0, 1.0, 0.0, 1.0]
    for _ in range(round(1.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    return scene, cells


def test_true_contacts_do_not_depend_on_the_contact_order(gripping):
    scene, _ = gripping
    data = scene.data
    before = true_contacts(scene)
    # F1 and F3 touch with a few newtons (>> the 1e-9 weight floor), F2 touches nothing
    assert before.touching.tolist() == [True, False, True]
    assert np.all(np.linalg.norm(before.forces[[0, 2]], axis=1) > 0.1)
    pads = [
        c
        for c in range(data.ncon)
        if scene.robot.tip_geom_mask[data.contact.geom[c]].any()
        and scene.object_geom_mask[data.contact.geom[c]].any()
    ]
    assert pads
    saved_geom, saved_frame = data.contact.geom.copy(), data.contact.frame.copy()
    try:
        for c in pads:
            _swap(data, c)
        after = true_contacts(scene)
    finally:
        data.contact.geom[:], data.contact.frame[:] = saved_geom, saved_frame
    # The same contacts: the only difference is the order of a few sums (rounding, 1e-15).
    np.testing.assert_allclose(after.positions, before.positions, atol=1e-12)
    np.testing.assert_allclose(after.normals, before.normals, atol=1e-12)
    np.testing.assert_allclose(after.forces, before.forces, atol=1e-12)
    # and what they say is physical: the normal points out of the object towards the pad, and
    # the object pushes the pad outwards (force along the outward normal)
    for k in (0, 2):
        assert before.forces[k] @ before.normals[k] > 0.0
    # the object's major axis: its body z (the roll stands upright, tilted a little by the squeeze)
    axis = np.zeros(3)
    mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, 1.0]), data.xquat[scene.object_body])
    np.testing.assert_allclose(object_axis(scene), axis, atol=1e-12)
    assert axis[2] > 0.99


def test_tip_contacts_read_now_and_combined_later_are_the_true_contacts_of_then(gripping):
    """The record reads each tick's fingertip contacts as the tick ends and combines them after
    the last tick: what it reads are copies, so the combination is the true contacts of the
    moment read, bit for bit, whatever MuJoCo's arrays hold since (here every contact's frame,
    point and force overwritten)."""
    scene, _ = gripping
    data = scene.data
    now = true_contacts(scene)
    read = read_tip_contacts(scene)
    assert sorted(set(read.fingers)) == [0, 2] and len(read.rows) == len(read.signs)
    saved = data.contact.frame.copy(), data.contact.pos.copy(), data.efc_force.copy()
    try:
        data.contact.frame[:], data.contact.pos[:], data.efc_force[:] = 0.0, 1.0, 7.0
        later = combine_tip_contacts(read, len(scene.robot.tip_geoms))
    finally:
        data.contact.frame[:], data.contact.pos[:], data.efc_force[:] = saved
    for name in ("positions", "normals", "forces", "touching"):
        np.testing.assert_array_equal(getattr(later, name), getattr(now, name))
    assert later.touching.tolist() == [True, False, True]


def test_true_contacts_agree_with_the_load_cells_and_the_pads(gripping):
    """An independent measurement of the same forces: the tared, weight-compensated fingertip
    cells read the wrench the object applies to each tip (measured agreement 1e-4 N on presses
    of 14 N; tolerance 1e-3 N, far below the tip's weight of 0.12 N that the cells compensate).
    The force-weighted contact point lies at the pad (12 mm sphere) within 4 mm: the soft
    contact's penetration and the averaging of the several contact points a faceted mesh gives
    (measured 2.3 mm inside); a point from a wrong weighting or sum is off by centimetres. The
    normal is a unit vector pointing from it towards the pad's centre (measured 0°, within 5°),
    and a finger touching nothing reports zeros."""
    scene, cells = gripping
    data = scene.data
    truth = true_contacts(scene)
    measured = cells.contact_wrench_world(data)[:, :3]
    for k in (0, 2):
        np.testing.assert_allclose(truth.forces[k], measured[k], atol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(truth.normals[[0, 2]], axis=1), 1.0, atol=1e-12)
    pads = data.geom_xpos[scene.robot.tip_geoms]
    radius = scene.model.geom_size[scene.robot.tip_geoms[0], 0]
    for k in (0, 2):
        offset = pads[k] - truth.positions[k]
        assert abs(np.linalg.norm(offset) - radius) < 4e-3
        assert offset @ truth.normals[k] > np.cos(np.radians(5.0)) * np.linalg.norm(offset)
    assert not truth.positions[1].any() and not truth.normals[1].any()
    assert not truth.forces[1].any()


def _first_geom(scene, mask) -> int:
    return int(np.flatnonzero(mask)[0])


@pytest.mark.parametrize("swapped", [False, True], ids=["object first", "robot first"])
def test_collisions_name_the_culprits_in_either_order(gripping, swapped):
    """A link (not a pad) on the object is a palm collision, named; any robot geom (pads included)
    on the table or floor is a table collision; pads on the object are neither."""
    scene, _ = gripping
    model, data = scene.model, scene.data
    saved_geom, saved_frame = data.contact.geom.copy(), data.contact.frame.copy()
    try:
        if swapped:  # the pads' real contacts in the other order: still no stop
            for c in range(data.ncon):
                _swap(data, c)
        assert collisions(scene) == Collisions(False, False)
        assert check_stop(scene) is None
    finally:
        data.contact.geom[:], data.contact.frame[:] = saved_geom, saved_frame
    link = scene.robot.robot_geom_mask & ~scene.robot.tip_geom_mask
    link_geom = _first_geom(scene, link)
    object_geom = int(scene.object_geoms[0])
    table_geom = int(scene.table_geoms[0])
    pad_geom = int(scene.robot.tip_geoms[1])
    saved = data.contact.geom.copy()
    try:
        # contact 0: a link on the object
        data.contact.geom[0] = (object_geom, link_geom) if not swapped else (link_geom, object_geom)
        hits = collisions(scene)
        assert hits.palm_object and not hits.robot_table
        assert hits.culprits == (model.geom(link_geom).name,)
        stop = check_stop(scene)
        assert stop.outcome == Outcome.PALM_COLLISION
        assert stop.reason == model.geom(link_geom).name  # the record names the link
        # contact 0: a pad on the table (pads count against the table, not against the object)
        data.contact.geom[0] = (table_geom, pad_geom) if not swapped else (pad_geom, table_geom)
        hits = collisions(scene)
        assert hits.robot_table and not hits.palm_object
        assert hits.culprits == (model.geom(pad_geom).name,)
        stop = check_stop(scene)
        assert stop.outcome == Outcome.TABLE_COLLISION
        assert stop.reason == model.geom(pad_geom).name
        # both at once: the palm collision wins, both culprits are named (sorted)
        data.contact.geom[1] = (object_geom, link_geom) if not swapped else (link_geom, object_geom)
        hits = collisions(scene)
        assert hits.palm_object and hits.robot_table
        names = sorted({model.geom(link_geom).name, model.geom(pad_geom).name})
        assert hits.culprits == tuple(names)
        stop = check_stop(scene)
        assert stop.outcome == Outcome.PALM_COLLISION and stop.reason == ", ".join(names)
        # the object on the table is no robot contact at all
        pair = (object_geom, table_geom)
        data.contact.geom[0] = pair[::-1] if swapped else pair
        data.contact.geom[1] = saved[1]
        hits = collisions(scene)
        assert not hits.robot_table and not hits.palm_object and hits.culprits == ()
    finally:
        data.contact.geom[:] = saved
    # no contact at all
    ncon = data.ncon
    data.ncon = 0
    try:
        assert collisions(scene) == Collisions(False, False)
        assert true_contacts(scene).touching.tolist() == [False] * 3
    finally:
        data.ncon = ncon


def test_the_unstable_check_names_the_warning_and_finds_nan(gripping):
    scene, _ = gripping
    data = scene.data
    assert check_unstable(data) is None
    warning = int(mujoco.mjtWarning.mjWARN_BADQACC)
    other = int(mujoco.mjtWarning.mjWARN_CONTACTFULL)
    data.warning[warning].number = 1
    try:
        stop = check_unstable(data)
        assert stop.outcome == Outcome.UNSTABLE and stop.reason == "MuJoCo warning: mjWARN_BADQACC"
        data.warning[other].number = 2
        first, second = sorted([warning, other])  # in the enum's order
        names = [mujoco.mjtWarning(first).name, mujoco.mjtWarning(second).name]
        assert check_unstable(data).reason == "MuJoCo warning: " + ", ".join(names)
        assert check_stop(scene).outcome == Outcome.UNSTABLE  # instability before collisions
    finally:
        data.warning[warning].number = 0
        data.warning[other].number = 0
    for field in ("qpos", "qvel"):
        array = getattr(data, field)
        kept = array[0]
        array[0] = np.nan
        try:
            stop = check_unstable(data)
            assert stop.outcome == Outcome.UNSTABLE and stop.reason == "NaN in the state", field
        finally:
            array[0] = kept
    assert check_unstable(data) is None
    assert OUTCOMES[0] == "converged" and len(set(OUTCOMES)) == len(Outcome) == 10
    assert OUTCOMES[-1] == "error"  # a law that raised (issue 34), last: the summaries' key order
