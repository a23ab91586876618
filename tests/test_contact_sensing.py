"""Intrinsic contact sensing: exact on synthetic wrenches, and measured against MuJoCo's contacts.

The ground-truth test closes the hand on each object from random palm poses, drags the arm while
the fingertips touch (so the contact forces carry friction), and compares every sensed fingertip
contact with the solver's contact between that pad and the object: the object's outward normal
(``contact.frame[0:3]`` pointing from ``geom[0]`` to ``geom[1]``, flipped when the object is
``geom[1]``) and the contact point ``contact.pos``. The cells run with the default Nano17-class
noise and bias, tared before contact.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from graspsim.contact_sensing import ContactSensor, sense_contacts
from graspsim.kinematics import RobotKinematics
from graspsim.load_cell_noise import LoadCellNoise
from graspsim.model_files import OBJECTS
from graspsim.posing import arm_configuration_for_palm, look_at_rotation
from graspsim.robot_index import RobotIndex
from graspsim.scene import HOME_ARM_QPOS, Scene, SceneConfig, build_scene

RADIUS = 0.012


def random_rotations(rng: np.random.Generator, k: int) -> np.ndarray:
    rotations = []
    for _ in range(k):
        q, r = np.linalg.qr(rng.normal(size=(3, 3)))
        q = q * np.sign(np.diag(r))
        rotations.append(q if np.linalg.det(q) > 0 else -q)
    return np.array(rotations)


def synthetic_contacts(rng: np.random.Generator, k: int = 3):
    """Pad normals s, forces inside a 50° cone about -s, torsions, and their site wrenches."""
    s = rng.normal(size=(k, 3))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    tangent = rng.normal(size=(k, 3))
    tangent -= np.sum(tangent * s, axis=1, keepdims=True) * s
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    angle = rng.uniform(0.0, np.radians(50.0), size=(k, 1))
    magnitude = rng.uniform(0.2, 20.0, size=(k, 1))
    force = magnitude * (-np.cos(angle) * s + np.sin(angle) * tangent)
    torsion = rng.uniform(-0.005, 0.005, size=k) * magnitude[:, 0]
    moment = RADIUS * np.cross(s, force) + torsion[:, None] * s
    return s, force, torsion, np.concatenate([force, moment], axis=1)


def test_sphere_solution_is_exact_on_synthetic_soft_contacts(rng):
    for _ in range(200):
        s, force, torsion, wrench = synthetic_contacts(rng)
        rotations = random_rotations(rng, 3)
        centres = rng.normal(size=(3, 3))
        sensed = sense_contacts(wrench, centres, rotations, RADIUS)
        s_world = np.einsum("kij,kj->ki", rotations, s)
        assert sensed.active.all()
        np.testing.assert_allclose(sensed.normals, -s_world, atol=1e-8)
        np.testing.assert_allclose(sensed.positions, centres + RADIUS * s_world, atol=1e-10)
        np.testing.assert_allclose(sensed.torsion, torsion, atol=1e-10)
        np.testing.assert_allclose(sensed.normal_force, -np.sum(force * s, axis=1), rtol=1e-8)
        np.testing.assert_allclose(
            sensed.force_world, np.einsum("kij,kj->ki", rotations, force), atol=1e-12
        )


def test_frictionless_contact_lies_on_the_line_of_action(rng):
    s, force, _, _ = synthetic_contacts(rng)
    force = -np.linalg.norm(force, axis=1, keepdims=True) * s  # along the normal, no torsion
    wrench = np.concatenate([force, np.zeros((3, 3))], axis=1)
    sensed = sense_contacts(wrench, np.zeros((3, 3)), np.tile(np.eye(3), (3, 1, 1)), RADIUS)
    np.testing.assert_allclose(sensed.normals, -s, atol=1e-12)
    np.testing.assert_allclose(sensed.torsion, 0.0, atol=1e-12)


def test_inactive_fingers_are_flagged_and_finite():
    wrench = np.zeros((3, 6))
    wrench[0, :3] = [0.0, 0.0, -2.0]  # in contact
    wrench[1, :3] = [0.05, 0.0, 0.0]  # below the threshold
    wrench[1, 3:] = [0.0, 1e-3, 0.0]  # a moment no contact on the pad could give
    rotations = np.tile(np.eye(3), (3, 1, 1))
    with np.errstate(all="raise"):
        sensed = sense_contacts(wrench, np.zeros((3, 3)), rotations, RADIUS, threshold=0.1)
    assert sensed.active.tolist() == [True, False, False]
    for field in ("positions", "normals", "normal_force", "force_world", "torsion"):
        assert np.all(np.isfinite(getattr(sensed, field))), field
    np.testing.assert_allclose(np.linalg.norm(sensed.normals, axis=1), 1.0)
    np.testing.assert_allclose(sensed.normals[1], [1.0, 0.0, 0.0])  # along the measured force
    np.testing.assert_allclose(sensed.normals[2], [0.0, 0.0, -1.0])  # no force: the pad tip
    np.testing.assert_allclose(sensed.torsion[1:], 0.0)


def test_noise_is_deterministic_in_the_seed_and_switchable():
    raw = np.arange(18.0).reshape(3, 6)
    a = LoadCellNoise(np.random.default_rng(7))
    b = LoadCellNoise(np.random.default_rng(7))
    np.testing.assert_array_equal(a.bias, b.bias)
    np.testing.assert_array_equal(a.corrupt(raw), b.corrupt(raw))
    off = LoadCellNoise(np.random.default_rng(7), enabled=False)
    np.testing.assert_array_equal(off.corrupt(raw), raw)
    samples = np.array([a.corrupt(np.zeros((3, 6))) - a.bias for _ in range(4000)])
    assert np.std(samples[:, :, :3]) == pytest.approx(3e-3, rel=0.05)
    assert np.std(samples[:, :, 3:]) == pytest.approx(1.5e-5, rel=0.05)
    assert 5e-3 < np.abs(a.bias[:, :3]).max() < 0.2  # a few tens of mN


def test_tare_removes_the_bias_of_the_noisy_cells(robot_mj):
    data = mujoco.MjData(robot_mj)
    robot = RobotIndex.from_model(robot_mj)
    mujoco.mj_forward(robot_mj, data)
    sensor = ContactSensor(robot_mj, robot, noise=LoadCellNoise(np.random.default_rng(3)))
    assert sensor.radius == pytest.approx(RADIUS)
    before = sensor.contact_wrench(data)
    assert np.abs(before[:, :3]).max() > 0.01  # bias and tip weight
    sensor.tare(data)
    after = np.array([sensor.contact_wrench(data) for _ in range(50)])
    assert np.abs(after[:, :, :3].mean(axis=0)).max() < 4e-3
    assert not sensor.read(data).active.any()


# --- measured against MuJoCo's contacts -------------------------------------------------------

POSES_PER_OBJECT = 16
BACKOFF_STEPS, BACKOFF = 6, 0.015  # m: the palm backs off until the open hand touches nothing
PRESHAPE_S = 0.2  # spread the fingers, let the hand settle, then tare
CLOSE_SPEED = 1.5  # rad/s of the finger targets during the guarded close
GUARD_EVERY = 5  # physics steps between the guarded move's readings
DRAG_START_S, DRAG_S, END_S = 0.6, 0.6, 1.4  # the arm moves while the fingertips touch
SAMPLE_EVERY = 15  # physics steps (30 ms) between readings compared with the truth
INNER = [1, 4, 6]  # the inner joints within RobotIndex.hand_qpos


def true_tip_contacts(scene: Scene, local: np.ndarray) -> tuple[list, np.ndarray]:
    """Per fingertip, the list of (normal force, outward object normal, point) of its contacts with
    the object, and whether it touches anything else (which the cell would sum in)."""
    model, data = scene.model, scene.data
    tips = scene.robot.tip_geoms
    objects = scene.object_geoms
    contacts: list[list] = [[] for _ in tips]
    touches_other = np.zeros(len(tips), dtype=bool)
    for c in range(data.ncon):
        contact = data.contact[c]
        g0, g1 = contact.geom
        for k, tip in enumerate(tips):
            if tip not in (g0, g1):
                continue
            other = g1 if g0 == tip else g0
            if other not in objects:
                touches_other[k] = True
                continue
            mujoco.mj_contactForce(model, data, c, local)
            normal = contact.frame[:3].copy()  # from geom[0] to geom[1]
            if g1 in objects:
                normal = -normal
            contacts[k].append((local[0], normal, contact.pos.copy()))
    return contacts, touches_other


def palm_touches(scene: Scene) -> bool:
    """A robot geom that is not a fingertip pad touches the object (a trial would stop here)."""
    data = scene.data
    geoms = data.contact.geom[: data.ncon]
    on_object = np.isin(geoms, scene.object_geoms)
    links = np.isin(geoms, np.setdiff1d(scene.robot.robot_geoms, scene.robot.tip_geoms))
    return bool(np.any((on_object[:, 0] & links[:, 1]) | (on_object[:, 1] & links[:, 0])))


def robot_touches_anything(scene: Scene) -> bool:
    data = scene.data
    return bool(np.isin(data.contact.geom[: data.ncon], scene.robot.robot_geoms).any())


def random_palm(
    rng: np.random.Generator, scene: Scene, name: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A random palm pose about the object: the aim point, the approach direction, the palm
    rotation and the palm face's standoff from the aim point along the approach.

    Approaches range from slightly upwards through side-on to near top-down, with azimuths over
    ±57° about the robot's line of sight. The roll is a random ±0.4 rad about the one that puts
    the fingers across the object's narrow side (``look_at_rotation``'s roll 0 for this scene),
    either way round, so that the open hand can come close without its fingers in the object.
    """
    obj = OBJECTS[name]
    centre = np.array([*scene.config.object_xy, scene.config.table_pos[2] + obj.half_height])
    elevation = rng.uniform(-0.2, 1.5)
    azimuth = rng.uniform(-1.0, 1.0)
    approach = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            -np.sin(elevation),
        ]
    )
    lateral = np.cross(approach, [0.0, 0.0, 1.0])
    lateral /= np.linalg.norm(lateral)
    if elevation > 1.0:  # from above, palm face over the top
        aim = centre + np.array([*rng.uniform(-0.015, 0.015, 2), obj.half_height])
        standoff = rng.uniform(0.01, 0.05)
    else:  # from the side, at a height along the body
        height = rng.uniform(-0.5, 0.4) * obj.half_height
        aim = centre + np.array([0.0, 0.0, height]) + rng.uniform(-0.015, 0.015) * lateral
        standoff = obj.radius + rng.uniform(0.01, 0.05)
    roll = rng.uniform(-0.4, 0.4) + np.pi * rng.integers(2)
    return aim, approach, look_at_rotation(approach, roll), standoff


def place_open_hand(scene: Scene, kinematics: RobotKinematics, aim, approach, rotation, standoff):
    """Arm joints for the palm pose, backed off along the approach until the open hand touches
    nothing; None if out of reach or never clear."""
    arm = HOME_ARM_QPOS
    for backoff in np.arange(BACKOFF_STEPS) * BACKOFF:
        target = pin.SE3(rotation, aim - approach * (standoff + backoff))
        arm, error = arm_configuration_for_palm(kinematics, target, arm_seed=arm)
        if error > 1e-3:
            return None
        scene.reset(arm)
        if not robot_touches_anything(scene):
            return arm
    return None


def collect_errors(seed: int) -> dict:
    """Normal and point errors of every sensed fingertip contact over random grasps."""
    rng, noise_rng = np.random.default_rng(seed).spawn(2)  # poses and cells drawn apart
    kinematics = RobotKinematics()
    local = np.zeros(6)
    normal_err, point_err, force, tangential, objects = [], [], [], [], []
    counts = dict(poses=0, rejected=0, multi=0, sensed_without_truth=0, missed=0)
    touched_pads: set[tuple[int, int]] = set()  # (grasp, finger) pairs that gave a reading
    for name in sorted(OBJECTS):
        scene = build_scene(SceneConfig(object=name))
        model, data, robot = scene.model, scene.data, scene.robot
        dt = model.opt.timestep
        sensor = ContactSensor(model, robot, noise=LoadCellNoise(noise_rng))
        for _ in range(POSES_PER_OBJECT):
            arm = place_open_hand(scene, kinematics, *random_palm(rng, scene, name))
            if arm is None:
                counts["rejected"] += 1
                continue
            # Preshape, settle, and tare out of contact, as a trial does.
            data.ctrl[robot.hand_actuators[0]] = rng.uniform(0.0, 0.6)
            for _ in range(round(PRESHAPE_S / dt)):
                mujoco.mj_step(model, data)
            if robot_touches_anything(scene):
                counts["rejected"] += 1
                continue
            counts["poses"] += 1
            sensor.noise.redraw_bias()
            sensor.tare(data)
            # Guarded close: each finger closes until its cell senses contact, then its target
            # is set a random amount past the contact angle (light to firm grips).
            squeeze = rng.uniform(0.003, 0.1, size=3)
            closing = np.ones(3, dtype=bool)
            targets = data.qpos[robot.hand_qpos[INNER]].copy()
            drag = rng.normal(scale=0.04, size=7) * np.array([0.3, 0.3, 0.3, 0.3, 1.0, 1.0, 1.0])
            for step in range(round(END_S / dt)):
                t = step * dt
                if step % GUARD_EVERY == 0 and closing.any():
                    touched = closing & sensor.read(data).active
                    targets[touched] = data.qpos[robot.hand_qpos[INNER]][touched] + squeeze[touched]
                    closing &= ~touched
                    targets[closing] += CLOSE_SPEED * dt * GUARD_EVERY
                    data.ctrl[robot.hand_actuators[1:]] = targets
                if t > DRAG_START_S:
                    data.ctrl[robot.arm_actuators] = arm + drag * min(
                        1.0, (t - DRAG_START_S) / DRAG_S
                    )
                mujoco.mj_step(model, data)
                if palm_touches(scene):
                    break  # the trial's palm-collision stop
                if step % SAMPLE_EVERY:
                    continue
                sensed = sensor.read(data)
                truth, touches_other = true_tip_contacts(scene, local)
                for k in range(3):
                    pressing = sum(c[0] for c in truth[k])
                    if touches_other[k]:
                        continue
                    if not sensed.active[k]:
                        counts["missed"] += pressing > 2 * sensor.threshold
                        continue
                    if pressing <= 0.0:
                        counts["sensed_without_truth"] += 1
                        continue
                    counts["multi"] += len(truth[k]) > 1
                    # Several contacts of one pad (seams between primitives): their force-weighted
                    # resultant normal and centre of pressure, the single contact the cell sees.
                    normal = sum(c[0] * c[1] for c in truth[k])
                    normal /= np.linalg.norm(normal)
                    point = sum(c[0] * c[2] for c in truth[k]) / pressing
                    cosine = np.clip(normal @ sensed.normals[k], -1.0, 1.0)
                    normal_err.append(np.degrees(np.arccos(cosine)))
                    point_err.append(np.linalg.norm(point - sensed.positions[k]))
                    force.append(pressing)
                    f = sensed.force_world[k]
                    tangential.append(np.linalg.norm(f - (f @ normal) * normal) / pressing)
                    objects.append(name)
                    touched_pads.add((counts["poses"], k))
    return dict(
        normal_deg=np.array(normal_err),
        point_m=np.array(point_err),
        force=np.array(force),
        friction_ratio=np.array(tangential),
        object=np.array(objects),
        pads=len(touched_pads),
        **counts,
    )


def test_sensed_contacts_match_mujoco_contacts_under_default_noise():
    """Every sensed reading of a pad touching the object counts (readings every 30 ms of ~30
    grasps). Readings above the threshold with no true contact (the cell feels the tip's own
    inertia when a finger jerks, about 0.1-0.4 N) have no truth to compare with and are counted
    apart."""
    result = collect_errors(seed=4)
    normal, point = result["normal_deg"], result["point_m"] * 1e3
    per_object = ", ".join(
        f"{name} {np.sum(result['object'] == name)} "
        f"({np.median(normal[result['object'] == name]):.2f} deg)"
        for name in sorted(OBJECTS)
    )
    summary = (
        f"{normal.size} sensed readings of {result['pads']} pad contacts in {result['poses']} "
        f"grasps [{per_object}]: normal error median {np.median(normal):.3f} deg, p95 "
        f"{np.percentile(normal, 95):.3f} deg, max {normal.max():.2f} deg; point error median "
        f"{np.median(point):.3f} mm, p95 {np.percentile(point, 95):.3f} mm; pressing force "
        f"{result['force'].min():.2f} .. {result['force'].max():.1f} N (median "
        f"{np.median(result['force']):.1f}); |f_t|/N median "
        f"{np.median(result['friction_ratio']):.2f}; {result['multi']} multi-contact readings, "
        f"{result['sensed_without_truth']} sensed "
        f"without a true contact, {result['missed']} contacts above 0.2 N missed"
    )
    print(summary)
    assert normal.size >= 200, summary
    assert result["pads"] >= 30 and result["poses"] >= 12, summary
    assert all(np.sum(result["object"] == name) >= 30 for name in OBJECTS), summary
    assert np.median(normal) <= 2.0, summary
    assert np.percentile(normal, 95) <= 5.0, summary
    assert np.median(point) <= 2.0, summary
