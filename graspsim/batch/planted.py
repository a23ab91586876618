"""Planted regressions, which the regression must catch (``python -m experiments.regression
--demonstrate``): the law's speed gain halved; the contact tracking's sign flipped on the world
x axis; the two-contact starts narrowed to the old placement's 1.35-1.57 rad; collision avoidance
off. Nothing is committed or written into the source tree: the plants are patches of this
process, which the forked workers inherit."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from graspsim.batch.pool import TrialRunner
from graspsim.batch.references import (
    REGRESSION_EXPERIMENTS,
    REGRESSION_TRIALS,
    check_experiment,
    entry_lines,
    tick_shift,
)
from graspsim.trial import TrialConfig


@contextlib.contextmanager
def _tracking_sign_flipped() -> Iterator[None]:
    """The contact tracking task asked for the tangential velocities with their world x
    component negated (a sign error on one axis)."""
    import graspsim.trial.robot as robot_module

    original = robot_module.ContactTrackingTask

    class Flipped(original):
        def __init__(self, frames, velocities, *args, **kwargs):
            velocities = np.asarray(velocities, dtype=float) * np.array([-1.0, 1.0, 1.0])
            super().__init__(frames, velocities, *args, **kwargs)

    robot_module.ContactTrackingTask = Flipped
    try:
        yield
    finally:
        robot_module.ContactTrackingTask = original


@contextlib.contextmanager
def _narrow_starts() -> Iterator[None]:
    """Two-contact starts drawn over 1.35-1.57 rad only (what the placement before the broad
    starts produced)."""
    import graspsim.trial.placement as placement

    original = placement.draw_line_angle
    placement.draw_line_angle = lambda rng: float(rng.uniform(1.35, np.pi / 2))
    try:
        yield
    finally:
        placement.draw_line_angle = original


@dataclasses.dataclass(frozen=True)
class Plant:
    name: str
    patch: Callable[[], contextlib.AbstractContextManager] = contextlib.nullcontext
    config: dict = dataclasses.field(default_factory=dict)
    #: Only the experiments whose configuration the plant can change.
    avoidance_only: bool = False


PLANTS = (
    Plant("speed gain halved", config={"speed_gain": TrialConfig.speed_gain / 2}),
    Plant("tracking sign flipped on x", patch=_tracking_sign_flipped),
    Plant("starts narrowed to 1.35-1.57 rad", patch=_narrow_starts),
    Plant("avoidance off", config={"avoidance": False}, avoidance_only=True),
)


def demonstrate(
    out: Path,
    workers: int,
    executor: TrialRunner | None = None,
    trials: int = REGRESSION_TRIALS,
    echo: Callable[[str], None] = print,
) -> dict:
    """Each plant's reduced runs and checks, their lines to ``echo``: {plant: {experiment:
    entry}}."""
    report = {}
    for plant in PLANTS:
        entries = {}
        with plant.patch():
            for name, base in REGRESSION_EXPERIMENTS.items():
                if plant.avoidance_only and not base.avoidance:
                    continue
                config = dataclasses.replace(base, **plant.config)
                folder = out / plant.name.replace(" ", "_")
                entries[name] = check_experiment(
                    name, folder, workers, executor, trials, config=config
                )
                for line in entry_lines(entries[name]):
                    echo(line)
        shift = tick_shift(list(entries.values()), echo)
        fired = sum(bool(e["fired"]) for e in entries.values())
        echo(
            f"== {plant.name}: checks fired in {fired} of {len(entries)} experiments; "
            f"paired ticks {'fired' if shift['fired'] else 'ok'}"
        )
        report[plant.name] = {"experiments": entries, "paired_ticks": shift}
    return report
