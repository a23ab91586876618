"""The force loop's plant, measured on held towel rolls (the library: graspsim/force_plant.py).

    python -m experiments.force_loop [--seeds 0 1 2 3 4 5] [--figure out/force_loop_step.png]

Prints 1. the stiffness along the contact normal at about 1 N per element and in series; 2. the
loop gain g = k_a dt K and the model's τ = −1/ln(1 − g) against the measured 0.5 → 1.0 N step
(law off, no servo lead); 3. the servo lead's factor 1 + 2ℓ/dt at 25 Hz and the period-2
amplitude of a held contact per servo lead at 1, 2, 4 and 8 × k_a; 4. the free object's tipping
moment (first 200 ticks) by part, against m g R. The figure: the steps against the model's.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from graspsim import force_plant as fp
from graspsim.cli.parser import OneLineParser, non_negative_int, output_path
from graspsim.files import write_with


def _loops(title: str, loops: list[fp.LoopComparison]) -> list[str]:
    lines = [f"   {title}: seed, g, τ model, τ fit (its delay), ratio, overshoot (model), QP held"]
    for x in loops:
        lines.append(
            f"     {x.seed:4d} {x.gain:.3f} {x.tau_model:5.1f} {x.fit.tau:5.1f} ({x.fit.delay}) "
            f"{x.ratio:5.2f} {x.overshoot:5.2f} ({x.model_overshoot:.2f}) {x.constrained:4.2f}"
            + ("" if x.isolated else " *")
        )
    s = fp.summarise_loops(loops)
    delay = "no delay" if s.delay == 0 else "a one-tick delay"
    rms = [f"{1e3 * s.model_rms[d]:.1f} mN" for d in (0, 1)]
    lines.append(
        f"     {s.isolated} isolated seeds (*: not, a QP bound or row held): τ fit / model "
        f"{s.ratio:.2f} [{s.ratio_low:.2f}, {s.ratio_high:.2f}]; model RMS {rms[0]} without "
        f"delay, {rms[1]} with one: {delay} fits better"
    )
    return lines


def _figure(path: Path, panels: list[tuple[str, list[fp.LoopComparison]]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.5), squeeze=False)
    for ax, (title, loops) in zip(axes[0], panels, strict=True):
        delay = fp.summarise_loops(loops).delay
        for i, loop in enumerate(loops):
            mark = "" if loop.isolated else " (QP held)"
            ax.plot(loop.forces, color=f"C{i}", lw=1.2, label=f"seed {loop.seed}{mark}")
            ax.plot(loop.model(delay), color=f"C{i}", lw=1, ls="--")
        ax.plot([], [], "k--", lw=1, label=f"model F_k, g of each seed, delay {delay}")
        ax.set(title=title, xlabel="tick after the step (20 ms)", ylabel="sensed normal force (N)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_with(path, lambda temporary: fig.savefig(temporary, dpi=110))


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m experiments.force_loop",
        description=__doc__.split("\n\n")[2].replace("\n", " "),
    )
    parser.add_argument(
        "--seeds",
        nargs="+",
        type=non_negative_int,
        default=list(range(6)),
        help="trial seeds (placements) to measure on (default 0 1 2 3 4 5)",
    )
    parser.add_argument(
        "--figure",
        type=output_path,
        default=Path("out/force_loop_step.png"),
        help="where to write the step-response figure (default out/force_loop_step.png)",
    )
    args = parser.parse_args(argv)
    study = fp.plant_study(args.seeds)
    cfg, n, dt = study.config, len(study.seeds), 1.0 / study.config.control_hz
    k = fp.summarise_stiffness(study.stiffness)
    out = [
        f"1. K = ΔN/Δdeflection along the normal (N/mm), setpoints 0.7 -> 1.3 N, median "
        f"[quartiles] over {len(study.stiffness)} contacts of {n} seeds; share of deflection"
    ]
    for name, e in k.items():
        out.append(f"   {name:16s} {e.median / 1e3:7.2f} [{e.low / 1e3:.2f}, {e.high / 1e3:.2f}]")
        out[-1] += f" {100 * e.share:3.0f} %"
    closure = max(abs(c.total / c.commanded - 1) for c in study.stiffness)
    out.append(f"   (the elements add up to the commanded pad motion within {100 * closure:.1f} %)")
    g = cfg.admittance_gain * dt * k["series"].median
    out.append(
        f"2. g = k_a dt K_series = {cfg.admittance_gain:g} x {dt:g} x {k['series'].median:.0f} = "
        f"{g:.3f}; model τ = -1/ln(1-g) = {fp.time_constant(g):.1f} ticks. Step 0.5 -> 1.0 N:"
    )
    panels = [("proportional loop, servo_lead none", study.loops)]
    for title, loops in panels:
        out += _loops(title, loops)
    out.append(f"3. The servo lead multiplies the loop gain at 25 Hz by 1 + 2ℓ/dt (dt {dt:g} s):")
    out += [f"   {names:20s} ℓ = {1e3 * lead:4.1f} ms: x{f:.2f}" for names, lead, f in study.leads]
    out.append(
        "   period-2 amplitude of a held 1 N contact (half the RMS of N_k − (N_k−1 + N_k+1)/2), "
        f"median over seeds (N); limit cycles (> {fp.LIMIT_CYCLE:g} N) of runs; share of ticks lost"
    )
    for c in fp.period2_table(study.period2, cfg.admittance_gain):
        out.append(f"   servo_lead {c.servo_lead:4s} {c.factor:g} x k_a: {c.amplitude:6.3f} ")
        out[-1] += f"{c.cycles}/{c.runs} {c.lost:4.2f}"
    tip = np.median([[t.total, t.normal, t.tangential] for t in study.tipping], axis=0)
    out.append(
        f"4. Free object, first {fp.TIPPING_TICKS} ticks: tipping moment of the sensed forces "
        f"about the base centre, mean over ticks, median over {n} seeds: {tip[0]:.3f} N·m, of "
        f"the normal parts {tip[1]:.3f}, of the friction parts {tip[2]:.3f}; m g R = "
        f"{study.tipping[0].weight_moment:.3f} N·m"
    )
    _figure(args.figure, panels)
    print("\n".join([*out, f"figure: {args.figure}"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
