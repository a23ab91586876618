"""The held contact the force loop's plant is measured on (graspsim.force_plant): a trial robot
closed on its object as a trial would be, regulated to a fixed setpoint, stepped with the law
off, and MuJoCo's pad contacts read as ground truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from graspsim.contact_sensing import SensedContacts
from graspsim.robot_index import FINGERS
from graspsim.trial.closing import prepare
from graspsim.trial.config import TrialConfig
from graspsim.trial.robot import TrialRobot


def fixed_setpoint_config(config: TrialConfig, setpoint: float) -> TrialConfig:
    """``config`` with every contact regulated to ``setpoint`` (the balance schedule off:
    ``min_force_setpoint = force_setpoint``, graspsim/trial/force_schedule.py)."""
    return replace(config, force_setpoint=setpoint, min_force_setpoint=setpoint)


def set_setpoint(robot: TrialRobot, setpoint: float) -> None:
    """Regulate every contact of ``robot`` to ``setpoint`` from the next tick on."""
    robot.config = fixed_setpoint_config(robot.config, setpoint)
    robot.schedule = robot.new_schedule()


def held_robot(config: TrialConfig, seed: int) -> tuple[TrialRobot, SensedContacts] | None:
    """A trial robot of ``config`` placed and closed on its object as trial ``seed`` would be
    (the same placement and noise streams as graspsim.trial.run_trial), and the cells' first
    reading; None when the placement or the closing failed."""
    placement_rng, noise_rng = np.random.default_rng(seed).spawn(2)
    robot = TrialRobot(config, noise_rng)
    preparation = prepare(robot, placement_rng)
    if preparation.start_failure or preparation.stop is not None:
        return None
    return robot, robot.sensor.read(robot.data)


def hold_tick(robot: TrialRobot, sensed: SensedContacts) -> SensedContacts:
    """One control tick with the law off (every tangential velocity zero): the normal
    admittance alone, then the physics; the cells' next reading."""
    robot.track(sensed, np.zeros((len(FINGERS), 3)))
    robot.step()
    return robot.sensor.read(robot.data)


def pad_contacts(robot: TrialRobot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per finger, MuJoCo's deepest pad-object contact now: ``(normals (3, 3) from the object to
    the pad, positions (3, 3), dist (3,))``; NaN for a finger without one (ground truth)."""
    scene, data = robot.scene, robot.data
    normals = np.full((len(FINGERS), 3), np.nan)
    positions = np.full((len(FINGERS), 3), np.nan)
    dist = np.full(len(FINGERS), np.nan)
    finger_of = scene.robot.finger_of_geom
    for c in range(data.ncon):
        contact = data.contact[c]
        g0, g1 = int(contact.geom[0]), int(contact.geom[1])
        if scene.object_geom_mask[g0] and finger_of[g1] >= 0:
            finger, sign = int(finger_of[g1]), 1.0
        elif scene.object_geom_mask[g1] and finger_of[g0] >= 0:
            finger, sign = int(finger_of[g0]), -1.0
        else:
            continue
        if np.isnan(dist[finger]) or contact.dist < dist[finger]:
            dist[finger] = contact.dist
            normals[finger] = sign * contact.frame[:3]
            positions[finger] = contact.pos
    return normals, positions, dist
