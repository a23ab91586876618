"""The portable regression of the experiments, as a command.

    python -m experiments.regression                    # the suite's reduced runs, checked
    python -m experiments.regression --seed 3           # on another seed base (false alarms)
    python -m experiments.regression --set state_jitter=1e-12   # under a last-bit perturbation
    python -m experiments.regression --demonstrate      # planted regressions it must catch
    python -m experiments.regression --regenerate       # new references (from a checkout)

Each experiment of :data:`graspsim.batch.references.REGRESSION_EXPERIMENTS` runs its first
``--trials`` seeds (10, as ``tests/test_experiments_regression.py``) and five statistical checks
compare them with the reference run of ``tests/reference/`` (outcomes, near-target share, final
and initial orientation histograms, converged tick quartiles; :mod:`graspsim.batch.
regression_checks`: a check fires at p < 0.002, at most 1 % false alarms per experiment under
numerical noise). Where the platform fingerprint is the reference's, the records must also
match seed by seed; elsewhere the differing seeds are listed as information. The report is
printed and written to ``OUT/report.json``; the exit code is 1 if a check fired (0 otherwise,
2 for bad input).

``--demonstrate`` plants, one at a time, changes a regression must catch (the law's speed gain
halved; the contact tracking's sign flipped on the world x axis; the two-contact starts narrowed
to the old placement's 1.35-1.57 rad; collision avoidance off) and reports which checks fired for
each; nothing is committed or written into the source tree: the plants are patches of this
process, which the forked workers inherit.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from graspsim.batch.records import BatchError
from graspsim.batch.references import (
    REFERENCE_TRIALS,
    REGRESSION_EXPERIMENTS,
    REGRESSION_TRIALS,
    NotACheckout,
    checks,
    load_reference,
    regenerate,
    run_reduced,
)
from graspsim.batch.regression_checks import (
    ALPHA,
    converged_pairs,
    differing_seeds,
    paired_tick_shift,
)
from graspsim.cli.config_flags import add_config_arguments
from graspsim.cli.flags import add_executor_arguments, add_workers_argument, executor_from_args
from graspsim.cli.parser import OneLineParser, output_path, positive_int
from graspsim.files import write_json
from graspsim.fingerprint import platform_fingerprint
from graspsim.trial import TrialConfig

DEFAULT_OUT = Path("out/regression")


def check_experiment(
    name: str,
    out: Path,
    workers: int,
    executor=None,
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


def tick_shift(entries: list[dict]) -> dict:
    """The suite's paired tick-count check over the entries' converged seeds."""
    pairs = [tuple(pair) for entry in entries for pair in entry["tick_pairs"]]
    higher, lower, p_value = paired_tick_shift(pairs)
    fired = p_value < ALPHA
    verdict = "FIRED" if fired else "ok"
    print(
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


# -- planted regressions (the demonstration) ------------------------------------------------------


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


def demonstrate(out: Path, workers: int, executor=None, trials: int = REGRESSION_TRIALS) -> dict:
    """Each plant's reduced runs and checks: {plant: {experiment: entry}}."""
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
                _print_entry(entries[name])
        shift = tick_shift(list(entries.values()))
        fired = sum(bool(e["fired"]) for e in entries.values())
        print(
            f"== {plant.name}: checks fired in {fired} of {len(entries)} experiments; "
            f"paired ticks {'fired' if shift['fired'] else 'ok'}"
        )
        report[plant.name] = {"experiments": entries, "paired_ticks": shift}
    return report


# -- the command ---------------------------------------------------------------------------------


def _print_entry(entry: dict) -> None:
    cells = ", ".join(f"{c['check']} p={c['p_value']:.3g}" for c in entry["checks"])
    verdict = "FIRED: " + ", ".join(entry["fired"]) if entry["fired"] else "ok"
    print(f"{entry['experiment']:<30} {verdict}  ({cells})")
    if entry["differing_seeds"]:
        kind = "FAIL" if entry["same_platform"] else "information (another platform)"
        print(f"  seeds differing from the reference: {entry['differing_seeds']} [{kind}]")


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m experiments.regression",
        description="The portable regression of the experiments' results: reduced runs checked "
        f"statistically against tests/reference/ (a check fires at p < {ALPHA}); "
        "--demonstrate shows it catching planted regressions, --regenerate writes new "
        "references.",
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--demonstrate",
        action="store_true",
        help="plant each of: speed gain halved, tracking sign flipped on x, narrowed starts, "
        "avoidance off; report which checks fire",
    )
    mode.add_argument(
        "--regenerate",
        action="store_true",
        help=f"rerun the reference runs ({REFERENCE_TRIALS} seeds of each experiment) and "
        "overwrite tests/reference/*.json of this checkout",
    )
    parser.add_argument(
        "--trials",
        type=positive_int,
        default=REGRESSION_TRIALS,
        help=f"seeds per experiment of the reduced run (default {REGRESSION_TRIALS})",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="base seed of the reduced runs (default 0, the reference's; another measures "
        "the false alarms of fully independent trials)",
    )
    parser.add_argument(
        "--only",
        metavar="NAME[,NAME]",
        default=None,
        help="check only these experiments (default all: " + ", ".join(REGRESSION_EXPERIMENTS),
    )
    parser.add_argument(
        "--out", type=output_path, default=DEFAULT_OUT, help=f"default {DEFAULT_OUT}"
    )
    add_workers_argument(parser, default=2)
    add_executor_arguments(parser)
    add_config_arguments(parser)
    args = parser.parse_args(argv)
    executor = executor_from_args(parser, args)
    names = list(REGRESSION_EXPERIMENTS)
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = [n for n in names if n not in REGRESSION_EXPERIMENTS]
        if unknown:
            parser.error(f"argument --only: unknown experiment {unknown[0]!r}")
    try:
        if args.regenerate:
            for path in regenerate(args.workers, executor):
                print(f"wrote {path}")
            return 0
        if args.demonstrate:
            report = {"demonstration": demonstrate(args.out, args.workers, executor, args.trials)}
            write_json(args.out / "demonstration.json", report)
            return 0
        overrides = dict(args.config or {})
        overrides.update(dict(args.set))
        report = {"platform": platform_fingerprint(), "seed": args.seed, "experiments": []}
        configs = {}
        for name in names:
            try:
                configs[name] = dataclasses.replace(REGRESSION_EXPERIMENTS[name], **overrides)
            except (TypeError, ValueError) as error:
                parser.error(str(error))
        for name in names:
            config = configs[name]
            entry = check_experiment(
                name, args.out, args.workers, executor, args.trials, args.seed, config
            )
            _print_entry(entry)
            report["experiments"].append(entry)
        report["paired_ticks"] = tick_shift(report["experiments"])
        write_json(args.out / "report.json", report)
    except (BatchError, NotACheckout, OSError) as error:
        parser.error(str(error))
    fired = [e["experiment"] for e in report["experiments"] if e["fired"]]
    print(f"checks fired in {len(fired)} of {len(report['experiments'])} experiments")
    print(json.dumps({"fired": fired, "paired_ticks_fired": report["paired_ticks"]["fired"]}))
    return 1 if fired or report["paired_ticks"]["fired"] else 0


if __name__ == "__main__":
    sys.exit(main())
