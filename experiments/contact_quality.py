"""Measure how well the closed loop keeps its contacts (the figures of graspsim.contact_quality).

    python -m experiments.contact_quality [--trials 4] [--seed 5] [--hold-object] \
        [--no-avoidance] [--set NAME=VALUE] [--config FILE.toml]

Runs ``--trials`` two-contact trials on each of the three objects (trial seeds as in the batch
runner: ``S * 100000 + i``) and prints, per trial and pooled over all of them, the share of
control ticks with every virtual finger in true contact (>= 0.05 N), the share with a fingertip
above 3x the force setpoint, the share of sliding ticks with the normal force within ±50 % of
the setpoint and the share of moving ticks whose tangential displacement is within 20 % and 15°
of the command, the share of sliding ticks on the friction cone, and the object's motion during
synthesis (largest tilt, translation, whether it tipped past 20°) and the median net horizontal
force the fingertips applied to it. Ground truth is read for these figures only.
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, replace

import numpy as np

from graspsim.batch.experiment import trial_seed
from graspsim.cli.config_flags import add_config_arguments, config_from_args
from graspsim.cli.flags import (
    add_avoidance_argument,
    add_max_ticks_argument,
    add_object_hold_arguments,
    add_workers_argument,
)
from graspsim.cli.parser import OneLineParser, non_negative_int, positive_int
from graspsim.contact_quality import ContactQuality, contact_quality
from graspsim.trial import TrialConfig, run_trial
from graspsim.trial.robot import scene_for

OBJECTS = ("towel_roll", "squirt_bottle", "detergent_bottle")


def _measure(job: tuple[TrialConfig, int]) -> tuple[str, int, str, ContactQuality, dict]:
    config, seed = job
    name = config.object
    record = run_trial(config, seed)
    friction = config.friction
    if friction is None:  # the pads' modelled μ (ground truth, for the figure only)
        scene = scene_for(name)
        friction = float(scene.model.geom_friction[scene.robot.tip_geoms[0], 0])
    quality = contact_quality(
        record.trace,
        config.contacts,
        config.force_setpoint,
        1.0 / config.control_hz,
        friction=friction,
    )
    return name, seed, record.outcome, quality, record.object_motion


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m experiments.contact_quality",
        description="How well the closed loop keeps its contacts while sliding (two contacts, "
        "towel roll and both bottles).",
    )
    parser.add_argument(
        "--trials", type=positive_int, default=4, help="trials per object (default 4)"
    )
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=5,
        help="base seed S: trial i runs with seed S*100000+i (default 5)",
    )
    add_workers_argument(parser)
    add_object_hold_arguments(parser)
    add_avoidance_argument(parser)
    add_max_ticks_argument(parser)
    add_config_arguments(parser)
    args = parser.parse_args(argv)
    # Two contacts and no validation (this command's figures); every object in turn.
    config = config_from_args(parser, args, contacts=2, validate=False)
    named = {name for name, _ in args.set} | set(args.config or {})
    if "object" in named:
        parser.error(f"object: this command runs each of {', '.join(OBJECTS)}")
    jobs = [
        (replace(config, object=name), trial_seed(args.seed, i))
        for name in OBJECTS
        for i in range(args.trials)
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(_measure, jobs))
    print(
        "object            seed      outcome          ticks contact  >3x   force  track  cone"
        "  tilt°  moved_mm  tipped  Fh_N"
    )
    weights, motions = [], []
    for name, seed, outcome, q, motion in results:
        print(
            f"{name:17s} {seed:<9d} {outcome:16s} {q.ticks:5d} {q.contact_share:7.3f} "
            f"{q.over_force_share:5.3f} {q.force_in_band:6.3f} {q.tracking_in_band:6.3f} "
            f"{q.cone_saturated:5.3f} {np.degrees(motion.get('max_tilt_rad', np.nan)):6.1f} "
            f"{1e3 * motion.get('translation_m', np.nan):8.1f}  {motion.get('tipped')!s:6s} "
            f"{motion.get('net_horizontal_force_median_n', np.nan):5.2f}"
        )
        weights.append(asdict(q))
        motions.append(motion)
    ticks = np.array([w["ticks"] for w in weights], dtype=float)
    sliding = np.array([w["sliding_pairs"] for w in weights], dtype=float)
    tracking = np.array([w["tracking_pairs"] for w in weights], dtype=float)

    def pooled(key: str, by: np.ndarray) -> float:
        values = np.array([w[key] for w in weights], dtype=float)
        keep = np.isfinite(values) & (by > 0)
        return float(np.sum(values[keep] * by[keep]) / max(np.sum(by[keep]), 1))

    print(
        f"pooled over {len(results)} trials ({int(ticks.sum())} ticks): "
        f"every virtual finger in contact {pooled('contact_share', ticks):.3f} (target >= 0.99), "
        f"a fingertip above 3x setpoint {pooled('over_force_share', ticks):.3f} (<= 0.02), "
        f"normal force within ±50 % {pooled('force_in_band', sliding):.3f} (>= 0.98), "
        f"displacement within 20 %/15° {pooled('tracking_in_band', tracking):.3f} (>= 0.90), "
        f"sliding on the friction cone {pooled('cone_saturated', sliding):.3f}"
    )
    moved = [1e3 * m.get("translation_m", np.nan) for m in motions]
    print(
        f"object: tipped in {sum(bool(m.get('tipped')) for m in motions)} of {len(motions)} "
        f"trials, moved {np.nanmedian(moved):.1f} mm (median) during synthesis"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
