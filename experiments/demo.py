"""Headless demo: put the hand over the towel roll, close it, print the fingertip load cells, and
write a rerun trace.

    python -m experiments.demo [--object towel_roll] [--rerun demo.rrd] [--seconds 3]

Open the trace with ``rerun demo.rrd``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from graspsim.kinematics import RobotKinematics
from graspsim.load_cells import FingertipLoadCells
from graspsim.model_files import OBJECTS
from graspsim.posing import palm_over_object, place_palm
from graspsim.robot_index import FINGERS
from graspsim.scene import SceneConfig, build_scene

FINGER_CLOSE_TARGET = 1.0  # rad on the inner joints: past contact, so the fingers squeeze


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m experiments.demo", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--object", default="towel_roll", choices=sorted(OBJECTS))
    parser.add_argument(
        "--rerun", type=Path, default=Path("demo.rrd"), help="trace to write (default demo.rrd)"
    )
    parser.add_argument("--seconds", type=float, default=3.0, help="simulated time (default 3)")
    args = parser.parse_args(argv)
    if not 0 < args.seconds <= 60:
        parser.error("--seconds must be in (0, 60]")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        args.rerun.parent.mkdir(parents=True, exist_ok=True)
        args.rerun.touch()
    except OSError as error:
        print(f"error: cannot write {args.rerun}: {error.strerror}", file=sys.stderr)
        return 2

    scene = build_scene(SceneConfig(object=args.object))
    model, data, robot = scene.model, scene.data, scene.robot
    obj = OBJECTS[args.object]
    kinematics = RobotKinematics()
    palm = palm_over_object(scene, kinematics, tip_depth=0.07)
    place_palm(scene, kinematics, palm)
    cells = FingertipLoadCells(model, robot)
    cells.tare(data)

    rec = rr.RecordingStream("graspsim_demo")
    rec.save(str(args.rerun))
    data.ctrl[robot.hand_actuators[1:]] = FINGER_CLOSE_TARGET
    steps_per_frame = round(0.02 / model.opt.timestep)
    for _ in range(round(args.seconds / 0.02)):
        for _ in range(steps_per_frame):
            mujoco.mj_step(model, data)
        wrench = cells.contact_wrench_world(data)
        rec.set_time("sim_time", duration=data.time)
        rec.log(
            "world/fingertip_forces",
            rr.Arrows3D(origins=data.site_xpos[robot.tip_sites], vectors=0.05 * wrench[:, :3]),
        )
        rec.log("world/object", rr.Points3D([data.xpos[scene.object_body]], radii=obj.radius))
        for finger, force in zip(FINGERS, wrench[:, :3], strict=True):
            rec.log(f"forces/{finger}", rr.Scalars([float(np.linalg.norm(force))]))
        if any(w.number for w in data.warning):
            print("error: MuJoCo warned during the demo", file=sys.stderr)
            return 1
    rec.flush()

    print(f"{args.object}: {args.seconds:.1f} s simulated, fingers closed to {FINGER_CLOSE_TARGET}")
    print(f"{'finger':6} {'Fx':>8} {'Fy':>8} {'Fz':>8} {'|F| N':>8}   (world frame, on the tip)")
    for finger, force in zip(FINGERS, cells.contact_wrench_world(data)[:, :3], strict=True):
        print(
            f"{finger:6} {force[0]:8.3f} {force[1]:8.3f} {force[2]:8.3f}"
            f" {np.linalg.norm(force):8.3f}"
        )
    print(f"trace: {args.rerun}  (open with: rerun {args.rerun})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
