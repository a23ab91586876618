"""Headless demo: put the hand over the towel roll, close it, print the fingertip load cells, and
write a rerun trace.

    python -m experiments.demo [--object towel_roll] [--rerun out/demo.rrd] [--seconds 3]

The trace goes to ``out/demo.rrd`` by default (replaced by the next demo; any other ``--rerun``
file that exists is refused), written under a temporary name and renamed when complete
(:func:`graspsim.files.write_with`). Open it
with ``rerun out/demo.rrd``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from graspsim.cli.parser import OneLineParser, object_name, output_path, positive_float
from graspsim.files import write_with
from graspsim.kinematics import RobotKinematics
from graspsim.load_cells import FingertipLoadCells
from graspsim.model_files import object_spec
from graspsim.posing import palm_over_object, place_palm
from graspsim.robot_index import FINGERS
from graspsim.scene import SceneConfig, build_scene

FINGER_CLOSE_TARGET = 1.0  # rad on the inner joints: past contact, so the fingers squeeze
#: Where the trace goes without ``--rerun``.
DEFAULT_TRACE = Path("out/demo.rrd")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = OneLineParser(prog="python -m experiments.demo", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--object",
        type=object_name,
        default="towel_roll",
        help="towel_roll (default), squirt_bottle (squirt) or detergent_bottle (detergent)",
    )
    parser.add_argument(
        "--rerun",
        type=output_path,
        default=DEFAULT_TRACE,
        metavar="FILE.rrd",
        help=f"trace to write (default {DEFAULT_TRACE}, replaced by each demo; another file "
        "that exists is refused)",
    )
    parser.add_argument(
        "--seconds", type=positive_float, default=3.0, help="simulated time, at most 60 (default 3)"
    )
    args = parser.parse_args(argv)
    if args.seconds > 60:
        parser.error("argument --seconds: at most 60")
    if args.rerun.is_dir():
        parser.error(f"--rerun {args.rerun} is a folder, not a file")
    if args.rerun.exists() and args.rerun != DEFAULT_TRACE:
        parser.error(f"{args.rerun} exists: remove it or choose another name (not overwritten)")
    try:
        args.rerun.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.error(f"cannot create folder {args.rerun.parent}: {error.strerror or error}")
    if not os.access(args.rerun.parent, os.W_OK):
        parser.error(f"cannot write in folder {args.rerun.parent}")
    return args


class _Warned(Exception):
    """MuJoCo warned during the demo: its trace is not kept."""


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    print(f"writing the trace to {args.rerun}", flush=True)
    try:
        cells, data = write_with(args.rerun, lambda temporary: _demo(args, temporary))
    except KeyboardInterrupt:
        print(f"\ninterrupted: {args.rerun} not written", file=sys.stderr)
        return 130
    except _Warned:
        print("error: MuJoCo warned during the demo", file=sys.stderr)
        return 1
    print(f"{args.object}: {args.seconds:.1f} s simulated, fingers closed to {FINGER_CLOSE_TARGET}")
    print(f"{'finger':6} {'Fx':>8} {'Fy':>8} {'Fz':>8} {'|F| N':>8}   (world frame, on the tip)")
    for finger, force in zip(FINGERS, cells.contact_wrench_world(data)[:, :3], strict=True):
        print(
            f"{finger:6} {force[0]:8.3f} {force[1]:8.3f} {force[2]:8.3f}"
            f" {np.linalg.norm(force):8.3f}"
        )
    print(f"trace: {args.rerun}  (open with: rerun {args.rerun})")
    return 0


def _demo(args: argparse.Namespace, temporary: Path) -> tuple[FingertipLoadCells, mujoco.MjData]:
    """Close the hand for ``args.seconds``, tracing to ``temporary``; the load cells and the
    final state. _Warned if MuJoCo warned."""
    scene = build_scene(SceneConfig(object=args.object))
    model, data, robot = scene.model, scene.data, scene.robot
    obj = object_spec(args.object)
    kinematics = RobotKinematics()
    palm = palm_over_object(scene, kinematics, tip_depth=0.07)
    place_palm(scene, kinematics, palm)
    cells = FingertipLoadCells(model, robot)
    cells.tare(data)

    rec = rr.RecordingStream("graspsim_demo")
    rec.save(str(temporary))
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
            raise _Warned
    rec.flush()
    return cells, data


if __name__ == "__main__":
    sys.exit(main())
