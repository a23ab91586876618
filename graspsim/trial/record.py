"""What a trial produces: its record (the experiments' schema), and what observers see per tick."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import mujoco
import numpy as np

from controllers import LAW_SPECS
from graspsim.contact_sensing import SensedContacts
from graspsim.trial.config import TrialConfig
from graspsim.trial.outcome import Outcome


def curvature_source(config: TrialConfig) -> str | None:
    """The record's ``curvature``: where the law's shape operators came from ("oracle" or
    "estimated", ``TrialConfig.curvature``), None for a law that needs none (or that cannot be
    loaded in this process: the ``error`` record of a worker that lacks it)."""
    try:
        needs_curvature = LAW_SPECS[config.law].needs_curvature
    except ValueError:  # controllers.registry.LawError
        return None
    return config.curvature if needs_curvature else None


def oracle_curvature(config: TrialConfig) -> bool:
    """The record's ``oracle_curvature``: the law was handed the object's analytic curvature."""
    return curvature_source(config) == "oracle"


@dataclass
class TrialRecord:
    """What a trial produced. ``to_json`` gives the experiments' record schema. ``curvature``
    says where a law that needs curvature (eq. 7) got it: "oracle" or "estimated" (None for the
    other laws); ``oracle_curvature`` is true for "oracle"."""

    seed: int
    object: str
    contacts: int
    law: str
    outcome: str
    ticks: int
    orientation_initial: float
    orientation_final: float
    eps_f_final: float
    eps_m_final: float
    eps_f_sensed_final: float
    eps_m_sensed_final: float
    grasp_size: float
    final_contacts: list[dict]
    wall_s: float
    initial_contacts: list[dict] = field(default_factory=list)
    avoidance: bool = True
    reason: str = ""
    epsilon: float | None = None
    lift: dict | None = None
    oracle_curvature: bool = False
    curvature: str | None = None
    history: dict[str, list[float]] = field(default_factory=dict)
    #: The object's motion during synthesis (graspsim.ground_truth.ObjectMotion; ground truth).
    object_motion: dict = field(default_factory=dict)
    trace: list[dict] = field(default_factory=list, repr=False)
    #: Every attempt of a trial run with ``regrasps > 0`` (graspsim/trial/regrasp/
    #: ``Attempt.to_json``: outcome, ticks, start and final orientation, reason, approach,
    #: transit ticks, what the planner avoided), first to last; the fields above are the last
    #: attempt's. Empty, and left out of ``to_json``, when the trial ran without regrasps.
    attempts: list[dict] = field(default_factory=list)

    @classmethod
    def failed(
        cls,
        config: TrialConfig,
        seed: int,
        reason: str,
        wall_s: float,
        outcome: Outcome = Outcome.UNSTABLE,
    ) -> TrialRecord:
        """The record of a trial that produced none (it raised, or its process died:
        ``unstable``; its law could not be loaded in the worker: ``error``)."""
        nan = float("nan")
        return cls(
            seed=seed,
            object=config.object,
            contacts=config.contacts,
            law=config.law,
            outcome=outcome,
            ticks=0,
            orientation_initial=nan,
            orientation_final=nan,
            eps_f_final=nan,
            eps_m_final=nan,
            eps_f_sensed_final=nan,
            eps_m_sensed_final=nan,
            grasp_size=nan,
            final_contacts=[],
            wall_s=wall_s,
            reason=reason,
            avoidance=config.avoidance,
            oracle_curvature=oracle_curvature(config),
            curvature=curvature_source(config),
        )

    def to_json(self, with_history: bool = True) -> dict:
        """A JSON-ready dict (no per-tick contact trace; the rerun recording holds that)."""
        skip = {"trace"} if with_history else {"trace", "history"}
        if not self.attempts:
            skip.add("attempts")
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}


@dataclass(frozen=True)
class Tick:
    """What one control tick did, handed to the trial's observers (benchmark, recorders).

    Attributes:
        index: control tick, from 1.
        sensed: the fingertip cells' contacts the tick acted on.
        commanded: ``(3, 3)`` tangential contact velocities the law asked for (world, m/s).
        mode: what the law was doing (its spec's ``mode``), or "no contact".
        qp_path: what shaped the tick's QP solution ("unconstrained", "box", "active_set" or
            "failed", :class:`graspsim.qp.solver.Solution`).
        avoidance_rows: collision rows held at their bound.
        ctrl_before: the servo commands at the tick's start.
        setpoint: the command the tick ramped to over its ``substeps`` physics steps
            (``ctrl += (setpoint - ctrl_before) / substeps`` before each ``mj_step``).
        substeps: physics steps per control tick.
        seconds: wall time of the tick's parts: "sensing" (cells, contact grouping), "law",
            "qp" (hybrid layer), "physics" (the mj_step calls) and "tick" (all of it, outcome
            checks and the record included, observers excluded).
    """

    index: int
    sensed: SensedContacts
    commanded: np.ndarray
    mode: str
    qp_path: str
    avoidance_rows: int
    ctrl_before: np.ndarray
    setpoint: np.ndarray
    substeps: int
    seconds: dict[str, float]


class TrialObserver:
    """Watches a trial without changing it: ``run_trial(config, seed, observers=[...])``.
    Subclasses override what they need (dm_control-style hooks around the loop)."""

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Called once, with the state the first control tick starts from."""

    def tick(self, tick: Tick) -> None:
        """Called after every control tick."""
