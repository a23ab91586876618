"""Findings the paper leaves open, measured on analytic surfaces (issue 3, item 6).

On the same random starts (fixed seed) this compares the switching law (eq. 18), the
approximate null-space law (eq. 25, damped projector, and the strict pseudo-inverse for
reference) and the exact null-space law (eq. 7, oracle curvature) on an ellipsoid, rounded
boxes (superellipsoids) and a capsule, for 2 and 3 contacts, and prints a Markdown table:
success rate (ε_f < 1e-6 and ε_m < 1e-6 at the end, characteristic length 1), median and
90th-percentile steps to convergence, the median over the starts on which all three main
laws converge (a like-for-like speed comparison) and how failures end (stalled: no motion;
slow: residual still falling; cycling: moving without net decrease).

    python -m experiments.compare_laws            # the README table
    python -m experiments.compare_laws --starts 40 --steps 500
    python -m experiments.compare_laws --law ~/laws/scheduled.py:SPEC   # and a law of one's own

``--law`` (repeatable) adds rows for an installed law by name or a law of one's own,
``module:NAME`` or ``path/to/file.py:NAME`` (controllers/registry.py), run with its function's
defaults (as the paper's rows: kinematic, not closed-loop, parameters) and, when its spec says it
needs curvature, the surface's shape operators. The
simulator calls it on the whole batch of starts at once (contacts of shape (B, k, 3)): it is
checked on batched test contacts first, one error line if it fails.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import numpy as np

from controllers import (
    LAW_SPECS,
    Capsule,
    Ellipsoid,
    Superellipsoid,
    Surface,
    random_starts,
    simulate,
)
from controllers.simulate import TOL, Trajectory
from graspsim.cli.parser import OneLineParser, law_argument

SURFACES: dict[str, Surface] = {
    "ellipsoid 0.6×0.8×1": Ellipsoid((0.6, 0.8, 1.0)),
    "rounded box p=4": Superellipsoid((0.6, 0.8, 1.0), 4.0),
    "rounded box p=8": Superellipsoid((0.6, 0.8, 1.0), 8.0),
    "capsule ρ=0.5 h=0.5": Capsule(0.5, 0.5),
}

LAW_VARIANTS: dict[str, tuple[str, dict[str, float]]] = {
    "switching (β=1e-3)": ("switching", {"beta": 1e-3}),
    "approx_null_space (λ=0.1)": ("approx_null_space", {"damping": 0.1}),
    "approx_null_space strict (λ=0)": ("approx_null_space", {"damping": 0.0}),
    "null_space (oracle K)": ("null_space", {}),
}
MAIN = ("switching (β=1e-3)", "approx_null_space (λ=0.1)", "null_space (oracle K)")


def failure_modes(tr: Trajectory, window: int = 200) -> dict[str, int]:
    """Classify the failed starts by the last ``window`` steps of max(ε_f, ε_m)."""
    e = np.maximum(tr.eps_f, tr.eps_m)
    w = min(window, e.shape[0] - 1)
    modes = {"stalled": 0, "slow": 0, "cycling": 0}
    for b in np.flatnonzero(~tr.success):
        if tr.speed[-w:, b].max() < 1e-7:
            modes["stalled"] += 1
        elif e[-1, b] < 0.5 * e[-w - 1, b] and e[-1, b] <= e[-w:, b].min() * 1.5:
            modes["slow"] += 1
        else:
            modes["cycling"] += 1
    return modes


def _fmt_steps(steps: np.ndarray) -> tuple[str, str]:
    if steps.size == 0:
        return "–", "–"
    return f"{np.median(steps):.0f}", f"{np.percentile(steps, 90):.0f}"


def run(
    n_starts: int,
    steps: int,
    seed: int,
    ks: Sequence[int],
    variants: Mapping[str, tuple[str, dict[str, float]]] = LAW_VARIANTS,
) -> str:
    """The Markdown table: one row per surface, contact count and law variant (label ->
    (law, parameters)); a law's spec says whether it gets the surface's curvature."""
    rows = [
        "| surface | k | law | success | median steps | p90 steps | median steps, common "
        "starts | failures (stalled/slow/cycling) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for sname, surf in SURFACES.items():
        for k in ks:
            starts = random_starts(surf, k, n_starts, seed)
            runs = {
                name: simulate(
                    surf,
                    starts,
                    LAW_SPECS[law].law,
                    steps=steps,
                    params=params,
                    oracle_curvature=LAW_SPECS[law].needs_curvature,
                )
                for name, (law, params) in variants.items()
            }
            common = np.logical_and.reduce([runs[name].success for name in MAIN])
            for name, tr in runs.items():
                cs = tr.converged_step
                med, p90 = _fmt_steps(cs[cs >= 0])
                cmed, _ = _fmt_steps(cs[common & (cs >= 0)])
                fm = failure_modes(tr)
                rows.append(
                    f"| {sname} (dt={tr.dt:.3f}) | {k} | {name} | "
                    f"{100 * tr.success.mean():.0f} % | {med} | {p90} | "
                    f"{cmed} (n={int((common & (cs >= 0)).sum())}) | "
                    f"{fm['stalled']}/{fm['slow']}/{fm['cycling']} |"
                )
    return "\n".join(rows)


def _variants(parser: OneLineParser, laws: Sequence[str]) -> dict[str, tuple[str, dict]]:
    """The paper's variants and a row per law of ``--law`` (checked on batched test contacts,
    one error line if it fails), labelled by its spec's name and equation."""
    variants = dict(LAW_VARIANTS)
    for law in laws:
        try:
            LAW_SPECS.check(law, {}, batch=True)
        except ValueError as error:
            parser.error(f"argument --law: {error}")
        spec = LAW_SPECS[law]
        label = f"{spec.name} ({spec.equation})"
        if label in variants:
            parser.error(f"argument --law: two rows would be labelled {label!r}")
        variants[label] = (law, {})
    return variants


def main(argv: Sequence[str] | None = None) -> None:
    ap = OneLineParser(
        prog="python -m experiments.compare_laws",
        description="Compare switching (eq. 18), approximate null-space (eq. 25) and exact "
        "null-space (eq. 7) grasp control on analytic surfaces from the same random starts; "
        f"convergence means eps_f < {TOL:g} and eps_m < {TOL:g} (characteristic length 1). "
        "Prints a Markdown table.",
    )
    ap.add_argument("--starts", type=int, default=100, help="random starts per cell (100)")
    ap.add_argument("--steps", type=int, default=1000, help="step budget per run (1000)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random starts (0)")
    ap.add_argument("--k", type=int, nargs="+", default=[2, 3], help="contact counts (2 3)")
    ap.add_argument(
        "--law",
        type=law_argument,
        action="append",
        default=[],
        metavar="LAW",
        help="also compare this law (repeatable): an installed law's name or one's own, "
        "MODULE:NAME or PATH.py:NAME; it must accept batched contacts (B, k, 3)",
    )
    args = ap.parse_args(argv)
    variants = _variants(ap, args.law)
    t0 = time.perf_counter()
    table = run(args.starts, args.steps, args.seed, args.k, variants)
    print(table)
    print(
        f"\n{args.starts} starts per row, seed {args.seed}, budget {args.steps} steps, "
        f"dt = 1 / (k · max curvature); {time.perf_counter() - t0:.0f} s."
    )


if __name__ == "__main__":
    main()
