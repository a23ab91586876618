"""The plant study (graspsim.force_plant): every measurement on several seeds, and the
summaries experiments/force_loop.py prints: the chain's elements, the servo leads and the
period-2 table."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from graspsim.force_plant.loop_model import lead_factor, servo_leads
from graspsim.force_plant.loop_response import Period2Run, period2_run
from graspsim.force_plant.measured_loop import LoopComparison, loop_comparison
from graspsim.force_plant.stiffness import ELEMENTS, ContactStiffness, measure_stiffness
from graspsim.force_plant.tipping import TippingParts, tipping_parts
from graspsim.trial.config import TrialConfig
from graspsim.trial.robot import scene_for

#: A period-2 amplitude above this (N) is a limit cycle (measured: a stable held contact shows
#: 2-6 mN, a limit cycle 0.2-4 N).
LIMIT_CYCLE = 0.1


@dataclass(frozen=True)
class ElementSummary:
    """An element's ``K = ΔN / Δdeflection`` (N/m) over contacts: median and quartiles, and
    the median share of the chain's deflection it takes."""

    median: float
    low: float
    high: float
    share: float


def summarise_stiffness(contacts: Sequence[ContactStiffness]) -> dict[str, ElementSummary]:
    """Per element of :data:`ELEMENTS`, and "series" for the whole chain, the
    :class:`ElementSummary` over ``contacts``."""
    summary = {}
    for name in (*ELEMENTS, "series"):
        element = None if name == "series" else name
        values = np.array([c.stiffness(element) for c in contacts])
        shares = np.array(
            [1.0 if element is None else c.deflections[element] / c.total for c in contacts]
        )
        low, median, high = np.percentile(values, [25, 50, 75])
        summary[name] = ElementSummary(
            float(median), float(low), float(high), float(np.median(shares))
        )
    return summary


def lead_groups(model: mujoco.MjModel, dt: float) -> list[tuple[str, float, float]]:
    """``(actuators, ℓ (s), 1 + 2ℓ/dt)`` for each run of consecutive actuators of ``model``
    with the same servo lead (e.g. "wam_a1-wam_a2")."""
    leads = servo_leads(model)
    groups: list[list[int]] = []
    for a, lead in enumerate(leads):
        if groups and np.isclose(leads[groups[-1][0]], lead):
            groups[-1].append(a)
        else:
            groups.append([a])
    names = [model.actuator(a).name for a in range(model.nu)]
    return [
        (
            names[g[0]] if len(g) == 1 else f"{names[g[0]]}-{names[g[-1]]}",
            float(leads[g[0]]),
            float(lead_factor(leads[g[0]], dt)),
        )
        for g in groups
    ]


@dataclass(frozen=True)
class Period2Cell:
    """The period-2 runs of one servo lead and gain factor: the median amplitude (N) and share
    of ticks without contact, and how many of the ``runs`` were limit cycles."""

    servo_lead: str
    factor: float
    amplitude: float
    lost: float
    cycles: int
    runs: int


def period2_table(runs: Sequence[Period2Run], base_gain: float) -> list[Period2Cell]:
    """A :class:`Period2Cell` per servo lead and gain factor (``gain / base_gain``) of ``runs``
    (those a stop check ended are left out), in the order they appear."""
    cells = []
    keys = dict.fromkeys((r.servo_lead, round(r.gain / base_gain, 9)) for r in runs)
    for lead, factor in keys:
        kept = [
            r
            for r in runs
            if r.servo_lead == lead and np.isclose(r.gain / base_gain, factor) and not r.stopped
        ]
        amplitudes = [r.amplitude for r in kept]
        cells.append(
            Period2Cell(
                lead,
                factor,
                float(np.median(amplitudes)) if kept else float("nan"),
                float(np.median([r.lost for r in kept])) if kept else float("nan"),
                sum(a > LIMIT_CYCLE for a in amplitudes),
                len(kept),
            )
        )
    return cells


@dataclass
class PlantStudy:
    """The figures of experiments/force_loop.py over ``seeds`` (see the module docstring)."""

    seeds: list[int]
    config: TrialConfig
    stiffness: list[ContactStiffness]
    #: The step responses of the proportional loop.
    loops: list[LoopComparison]
    period2: list[Period2Run]
    tipping: list[TippingParts]
    leads: list[tuple[str, float, float]]


def plant_study(
    seeds: Sequence[int],
    gain_factors: Sequence[float] = (1.0, 2.0, 4.0, 8.0),
    servo_leads_tried: Sequence[str] = ("none", "arm", "all"),
    config: TrialConfig | None = None,
) -> PlantStudy:
    """Every measurement of this module on each of ``seeds``: the chain and the isolated step
    response (:func:`measure_stiffness`, :func:`step_response`, :func:`compare_loop`), the
    period-2 runs at each servo lead and ``k_a`` times each of ``gain_factors``
    (:func:`period2_run`), and the free object's tipping moment (:func:`tipping_parts`)."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled")
    dt = 1.0 / config.control_hz
    stiffness, loops, period2, tipping = [], [], [], []
    for seed in seeds:
        chain = measure_stiffness(seed, config=config)
        stiffness.extend(chain)
        loop = loop_comparison(seed, config, chain) if chain else None
        loops.extend([loop] if loop else [])
        for lead in servo_leads_tried:
            for factor in gain_factors:
                run = period2_run(seed, lead, factor * config.admittance_gain, config=config)
                if run is not None:
                    period2.append(run)
        tipping.append(tipping_parts(seed, config=replace(config, hold_object=False)))
    model = scene_for(config.object).model
    return PlantStudy(
        list(seeds),
        config,
        stiffness,
        loops,
        period2,
        tipping,
        lead_groups(model, dt),
    )
