"""The regression references of ``tests/test_experiments_regression.py``, the reduced runs they
are compared with and the report of ``python -m experiments.regression`` (:func:`check_suite`).

A reference is a run of :data:`REFERENCE_TRIALS` seeds (0, 1, ...) of each experiment of
:data:`REGRESSION_EXPERIMENTS`, kept per seed (outcome, ticks, initial and final orientation) with
the platform it was made on (:func:`graspsim.fingerprint.platform_fingerprint`). The suite runs
the first :data:`REGRESSION_TRIALS` seeds and compares them statistically
(:mod:`graspsim.batch.regression_checks`), and seed by seed where the platform is the
reference's. Regenerate after a deliberate change of the trial, from a checkout:

    python -m experiments.regression --regenerate
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from graspsim.batch.experiment import Experiment
from graspsim.batch.pool import TrialRunner
from graspsim.batch.records import RECORDS, latest, read_records
from graspsim.batch.regression_checks import (
    ALPHA,
    CheckResult,
    check_run,
    converged_pairs,
    differing_seeds,
    paired_tick_shift,
)
from graspsim.batch.runs import run_batch
from graspsim.batch.summary import TARGET_ORIENTATION
from graspsim.files import write_json
from graspsim.fingerprint import platform_fingerprint
from graspsim.model_files import checkout_root
from graspsim.trial import TrialConfig

#: The checkout this module runs from (the references live in its tests/; an installed
#: package has none, and never writes into its install folder).
CHECKOUT = checkout_root()
REFERENCE_DIR = (CHECKOUT or Path(__file__).resolve().parents[2]) / "tests" / "reference"
REGENERATE = "python -m experiments.regression --regenerate"

#: Seeds of a reference run, and of the suite's reduced run (the reference's first ones).
REFERENCE_TRIALS = 40
REGRESSION_TRIALS = 10
REGRESSION_EXPERIMENTS = {
    "towel_roll_2": TrialConfig(object="towel_roll", contacts=2),
    "towel_roll_3": TrialConfig(object="towel_roll", contacts=3),
    "squirt_bottle": TrialConfig(object="squirt_bottle", contacts=2),
    "detergent_bottle": TrialConfig(object="detergent_bottle", contacts=2),
    "towel_roll_2_no_avoidance": TrialConfig(object="towel_roll", contacts=2, avoidance=False),
    "towel_roll_3_no_avoidance": TrialConfig(object="towel_roll", contacts=3, avoidance=False),
    "squirt_bottle_no_avoidance": TrialConfig(object="squirt_bottle", avoidance=False),
    "detergent_bottle_no_avoidance": TrialConfig(object="detergent_bottle", avoidance=False),
}


class NotACheckout(RuntimeError):
    """The references can only be written into a checkout of the repository."""


def trial_summary(record: dict) -> dict:
    """What a reference keeps of a trial."""
    return {
        "seed": record["seed"],
        "outcome": record["outcome"],
        "ticks": record["ticks"],
        "orientation_initial": record.get("orientation_initial"),
        "orientation_final": record.get("orientation_final"),
    }


def reference_of(summary: dict, records: list[dict]) -> dict:
    """What a regression reference keeps of a reference run."""
    by_seed = latest(records)
    return {
        "experiment": summary["experiment"],
        "regenerate": REGENERATE,
        "platform": platform_fingerprint(),
        "bin_edges": summary["orientation"]["bin_edges"],
        "initial": summary["orientation"]["initial"],
        "final": summary["orientation"]["final"],
        "outcomes": summary["outcomes"],
        "trials": [trial_summary(by_seed[seed]) for seed in sorted(by_seed)],
    }


def load_reference(name: str) -> dict:
    return json.loads((REFERENCE_DIR / f"{name}.json").read_text())


def run_reduced(
    name: str,
    out: Path,
    workers: int = 2,
    executor: TrialRunner | None = None,
    trials: int = REGRESSION_TRIALS,
    seed: int = 0,
    config: TrialConfig | None = None,
    quiet: bool = True,
) -> tuple[dict, list[dict]]:
    """A run of ``trials`` seeds of experiment ``name`` (its configuration, or ``config``) with
    base seed ``seed`` into ``out`` (no figures); returns (summary, the records sorted by
    seed)."""
    experiment = Experiment(name, config or REGRESSION_EXPERIMENTS[name], trials, seed=seed)
    summary = run_batch(
        experiment, out, workers=workers, quiet=quiet, figures=False, executor=executor
    )
    by_seed = latest(read_records(Path(out) / RECORDS))
    return summary, [by_seed[s] for s in sorted(by_seed)]


def checks(name: str, records: list[dict], reference: dict | None = None) -> list[CheckResult]:
    """The statistical checks of a reduced run's trial ``records`` of experiment ``name``."""
    reference = reference or load_reference(name)
    target, tolerance = TARGET_ORIENTATION[REGRESSION_EXPERIMENTS[name].contacts]
    return check_run(reference["trials"], records, target, tolerance)


def regenerate(
    workers: int = 2, executor: TrialRunner | None = None, scratch: Path | None = None
) -> list[Path]:
    """Rerun the reference runs and write ``tests/reference/*.json`` of the checkout; raises
    :class:`NotACheckout` from an installed package (it never writes into its install)."""
    import tempfile

    if CHECKOUT is None:
        raise NotACheckout(
            "the references live in a checkout's tests/reference/, and this is an installed "
            "package: run python -m experiments.regression --regenerate from a clone"
        )
    REFERENCE_DIR.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory(dir=scratch) as tmp:
        for name in REGRESSION_EXPERIMENTS:
            out = Path(tmp) / name
            summary = run_batch(
                Experiment(name, REGRESSION_EXPERIMENTS[name], REFERENCE_TRIALS, seed=0),
                out,
                workers=workers,
                quiet=False,
                figures=False,
                executor=executor,
            )
            path = REFERENCE_DIR / f"{name}.json"
            write_json(path, reference_of(summary, read_records(out / RECORDS)))
            written.append(path)
    return written


# -- the regression's report ---------------------------------------------------------------------


def check_experiment(
    name: str,
    out: Path,
    workers: int,
    executor: TrialRunner | None = None,
    trials: int = REGRESSION_TRIALS,
    seed: int = 0,
    config: TrialConfig | None = None,
) -> dict:
    """Run and check one experiment's reduced run; the report's entry for it."""
    reference = load_reference(name)
    _, records = run_reduced(name, out / name, workers, executor, trials, seed, config)
    results = checks(name, records, reference)
    same_platform = reference.get("platform", {}).get("id") == platform_fingerprint()["id"]
    # The exact comparison means something for the reference's own seeds and configuration.
    exact = seed == 0 and (config is None or config == REGRESSION_EXPERIMENTS[name])
    differing = differing_seeds(reference["trials"], records) if exact else []
    return {
        "experiment": name,
        "trials": len(records),
        "checks": [r.to_json() for r in results],
        "fired": [r.name for r in results if r.fired],
        "same_platform": same_platform,
        "differing_seeds": differing,
        "tick_pairs": converged_pairs(reference["trials"], records) if seed == 0 else [],
    }


def tick_shift(entries: list[dict], echo: Callable[[str], None] = print) -> dict:
    """The suite's paired tick-count check over the entries' converged seeds (its line to
    ``echo``)."""
    pairs = [tuple(pair) for entry in entries for pair in entry["tick_pairs"]]
    higher, lower, p_value = paired_tick_shift(pairs)
    fired = p_value < ALPHA
    verdict = "FIRED" if fired else "ok"
    echo(
        f"{'paired ticks (suite)':<30} {verdict}  ({higher} slower, {lower} faster of "
        f"{len(pairs)} seeds converged in both; p={p_value:.3g})"
    )
    return {
        "pairs": len(pairs),
        "higher": higher,
        "lower": lower,
        "p_value": p_value,
        "fired": fired,
    }


def entry_lines(entry: dict) -> list[str]:
    """An experiment's entry of the report as the command prints it."""
    cells = ", ".join(f"{c['check']} p={c['p_value']:.3g}" for c in entry["checks"])
    verdict = "FIRED: " + ", ".join(entry["fired"]) if entry["fired"] else "ok"
    lines = [f"{entry['experiment']:<30} {verdict}  ({cells})"]
    if entry["differing_seeds"]:
        kind = "FAIL" if entry["same_platform"] else "information (another platform)"
        lines.append(f"  seeds differing from the reference: {entry['differing_seeds']} [{kind}]")
    return lines


def check_suite(
    configs: dict[str, TrialConfig],
    out: Path,
    workers: int,
    executor: TrialRunner | None = None,
    trials: int = REGRESSION_TRIALS,
    seed: int = 0,
    echo: Callable[[str], None] = print,
) -> dict:
    """Each experiment of ``configs`` (name -> its configuration) run and checked, its lines to
    ``echo`` as it finishes, then the suite's paired tick check; the report (also written to
    ``out/report.json``)."""
    report = {"platform": platform_fingerprint(), "seed": seed, "experiments": []}
    for name, config in configs.items():
        entry = check_experiment(name, out, workers, executor, trials, seed, config)
        for line in entry_lines(entry):
            echo(line)
        report["experiments"].append(entry)
    report["paired_ticks"] = tick_shift(report["experiments"], echo)
    write_json(out / "report.json", report)
    return report
