"""A run's summary (deterministic, from the records sorted by seed) and the mean residual curves
of its figures (:mod:`graspsim.batch.figures`)."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from graspsim.batch.experiment import Experiment
from graspsim.batch.records import finite, latest
from graspsim.trial import OUTCOMES, TrialConfig

HISTOGRAM_BINS = 10
HISTOGRAM_RANGE = (0.0, math.pi / 2)
#: Where converged grasps should end (the paper's main peaks): 2 contacts orthogonal to the
#: major axis (Fig. 4b), 3 contacts with the contact plane's normal along it (Fig. 6b).
TARGET_ORIENTATION = {2: (math.pi / 2, 0.25), 3: (0.0, 0.3)}


def to_number(value) -> float:
    return float("nan") if value is None else float(value)


def stats(values: list[float]) -> dict:
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return {"n": 0, "median": None, "mean": None, "min": None, "max": None}
    array = np.asarray(values, dtype=float)
    return {
        "n": len(values),
        "median": float(np.median(array)),
        "mean": float(np.mean(array)),
        "min": float(array.min()),
        "max": float(array.max()),
    }


def histogram(values: list, edges: np.ndarray) -> list[int]:
    """Counts of the finite ``values`` in the bins of ``edges`` (the last bin is closed)."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return [int(c) for c in np.histogram(finite, bins=edges)[0]]


def bin_edges() -> np.ndarray:
    return np.linspace(*HISTOGRAM_RANGE, HISTOGRAM_BINS + 1)


def summarise(experiment: Experiment, records: list[dict]) -> dict:
    """The run's summary from its records (any order; only the planned seeds count, and of a seed
    recorded twice, a crash and its re-run, the last record)."""
    planned = set(experiment.seeds())
    by_seed = {seed: r for seed, r in latest(records).items() if seed in planned}
    records = [by_seed[seed] for seed in sorted(by_seed)]
    config = experiment.config
    edges = bin_edges()
    outcomes = Counter(r["outcome"] for r in records)
    converged = [r for r in records if r["outcome"] == "converged"]
    initial = [r.get("orientation_initial") for r in records]
    final = [r.get("orientation_final") for r in records]
    target, tolerance = TARGET_ORIENTATION[config.contacts]
    near = [
        r
        for r in converged
        if r.get("orientation_final") is not None
        and abs(r["orientation_final"] - target) <= tolerance
    ]
    epsilons = [r.get("epsilon") for r in converged]
    closure = [e for e in epsilons if e is not None and e > 0]
    lifts = [r.get("lift") for r in converged]
    held = [lift for lift in lifts if isinstance(lift, dict) and lift.get("held")]
    tested = [lift for lift in lifts if isinstance(lift, dict)]
    reasons = Counter(
        f"{r['outcome']}: {r.get('reason') or '-'}" for r in records if r["outcome"] != "converged"
    )
    return finite(
        {
            "experiment": experiment.name,
            "object": config.object,
            "contacts": config.contacts,
            "law": config.law,
            "hold_object": config.hold_object,
            "avoidance": config.avoidance,
            "max_ticks": config.max_ticks,
            "seed": experiment.seed,
            "trials_planned": experiment.trials,
            "trials": len(records),
            "missing_seeds": sorted(planned - set(by_seed)),
            "outcomes": {name: outcomes.get(name, 0) for name in OUTCOMES}
            | {name: n for name, n in outcomes.items() if name not in OUTCOMES},
            "orientation": {
                "definition": "rad; 2 contacts: line through the contacts vs the major axis; "
                "3 contacts: normal of the contact plane vs the major axis (docs/design.md)",
                "bin_edges": edges.tolist(),
                "initial": histogram(initial, edges),
                "final": histogram(final, edges),
                "final_converged": histogram(
                    [r.get("orientation_final") for r in converged], edges
                ),
                "initial_stats": stats(initial),
                "final_stats": stats(final),
                "initial_below": {
                    "pi/8": sum(v is not None and v < math.pi / 8 for v in initial),
                    "pi/4": sum(v is not None and v < math.pi / 4 for v in initial),
                },
                "missing_initial": sum(v is None for v in initial),
                "missing_final": sum(v is None for v in final),
            },
            "convergence": {
                "converged": len(converged),
                "rate": len(converged) / len(records) if records else None,
                "ticks": stats([r["ticks"] for r in converged]),
                "eps_f_final": stats([r.get("eps_f_final") for r in converged]),
                "eps_m_final": stats([r.get("eps_m_final") for r in converged]),
                "eps_f_sensed_final": stats([r.get("eps_f_sensed_final") for r in converged]),
                "eps_m_sensed_final": stats([r.get("eps_m_sensed_final") for r in converged]),
                "orientation_final": stats([r.get("orientation_final") for r in converged]),
                "near_target": {
                    "target": target,
                    "tolerance": tolerance,
                    "converged_within": len(near),
                },
            },
            "force_closure": {
                "definition": "converged trials whose true final contacts have Ferrari-Canny "
                "epsilon > 0; a converged trial without an epsilon counts as not validated",
                "converged": len(converged),
                "validated": sum(e is not None for e in epsilons),
                "force_closure": len(closure),
                "rate": len(closure) / len(converged) if converged else None,
                "epsilon": stats(epsilons),
            },
            "lift": {
                "definition": "converged trials whose lift test held the object (< 1 cm and "
                "< 10 deg relative to the palm); a converged trial without a lift test counts "
                "as not held",
                "converged": len(converged),
                "tested": len(tested),
                "held": len(held),
                "rate": len(held) / len(converged) if converged else None,
                "slip_m": stats([lift.get("slip_m") for lift in tested]),
                "slip_rad": stats([lift.get("slip_rad") for lift in tested]),
            },
            "reasons": dict(sorted(reasons.items())),
        }
        | ({"regrasp": regrasp_summary(records, config)} if config.regrasps else {})
    )


def first_attempt(record: dict) -> dict:
    """The first attempt of a record (its ``attempts[0]``; the record itself for a trial
    without regrasps or a failure record)."""
    attempts = record.get("attempts") or []
    return attempts[0] if attempts else record


def regrasp_summary(records: list[dict], config: TrialConfig) -> dict:
    """The regrasp block of a run with ``regrasps > 0``: the first attempt's rates against the
    rates within ``regrasps`` regrasps (the records' own outcome, that of their last attempt),
    how many attempts the trials took, and the orientation histograms of the first attempt."""
    target, tolerance = TARGET_ORIENTATION[config.contacts]
    edges = bin_edges()

    def rates(attempts: list[dict]) -> dict:
        converged = [a for a in attempts if a["outcome"] == "converged"]
        near = [
            a
            for a in converged
            if a.get("orientation_final") is not None
            and abs(a["orientation_final"] - target) <= tolerance
        ]
        total = len(attempts)
        return {
            "outcomes": dict(sorted(Counter(a["outcome"] for a in attempts).items())),
            "converged": len(converged),
            "rate": len(converged) / total if total else None,
            "near_target": len(near),
            "near_target_rate": len(near) / total if total else None,
        }

    firsts = [first_attempt(r) for r in records]
    counts = Counter(len(r.get("attempts") or [r]) for r in records)
    transit = sum(
        str(a.get("reason", "")).startswith("regrasp transit")
        for r in records
        for a in r.get("attempts") or []
    )
    return {
        "definition": "first_attempt: each trial's first attempt (the paper's procedure); "
        f"within: its outcome after at most {config.regrasps} regrasps (the last attempt); "
        f"near_target: converged within {tolerance} rad of {target:.4g} rad",
        "regrasps": config.regrasps,
        "first_attempt": rates(firsts),
        "within": rates(records),
        "attempts": {str(n): counts[n] for n in sorted(counts)},
        "regrasped": sum(n for k, n in counts.items() if k > 1),
        "transit_stops": transit,
        "orientation": {
            "initial": histogram([a.get("orientation_initial") for a in firsts], edges),
            "first_final": histogram([a.get("orientation_final") for a in firsts], edges),
            "first_final_converged": histogram(
                [a.get("orientation_final") for a in firsts if a["outcome"] == "converged"],
                edges,
            ),
        },
    }


def mean_residuals(records: list[dict]) -> dict[str, np.ndarray]:
    """Mean true ε_f and ε_m against controller step over the converged trials (Figs. 5, 7, 8).

    Each trial's history is held at its final value after it ends (a converged grasp stays
    converged), up to the longest converged trial; a tick without a true grasp (a finger's
    true contact flickering) holds the trial's previous value."""
    histories = [r.get("history") or {} for r in records if r["outcome"] == "converged"]
    histories = [h for h in histories if h.get("eps_f_true")]
    if not histories:
        return {"eps_f": np.zeros(0), "eps_m": np.zeros(0), "trials": 0}
    length = max(len(h["eps_f_true"]) for h in histories)
    means = {}
    for key in ("eps_f", "eps_m"):
        rows = np.full((len(histories), length), np.nan)
        for row, h in zip(rows, histories, strict=True):
            values = np.array([to_number(v) for v in h[f"{key}_true"]])
            # Hold the last known value over ticks without a true grasp and after the end.
            known = np.where(np.isfinite(values), np.arange(values.size), -1)
            known = np.maximum.accumulate(known)
            filled = np.where(known >= 0, values[np.maximum(known, 0)], np.nan)
            row[: values.size] = filled
            row[values.size :] = filled[-1]
        with np.errstate(all="ignore"):
            counts = np.isfinite(rows).sum(axis=0)
            means[key] = np.where(counts > 0, np.nansum(rows, axis=0) / np.maximum(counts, 1), 0)
    means["trials"] = len(histories)
    return means
