"""Run trials for seeds 0..N-1 in one process and print the outcome counts (a quick look, not the
experiments' batch runner: no parallel workers, no resume, no figures).

    python -m experiments.sweep --object towel_roll --contacts 2 --trials 20
"""

from __future__ import annotations

import sys
import time
from collections import Counter

import numpy as np

from controllers import LAWS
from experiments.cli import OneLineParser, object_name, positive_int
from graspsim.trial import TrialConfig, run_trial


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m experiments.sweep", description=__doc__.split("\n\n")[0])
    parser.add_argument("--object", type=object_name, default="towel_roll")
    parser.add_argument("--contacts", type=int, choices=(2, 3), default=2)
    parser.add_argument("--law", choices=sorted(LAWS), default="approx_null_space")
    parser.add_argument("--trials", type=positive_int, default=20)
    parser.add_argument("--max-ticks", type=positive_int, default=3000)
    args = parser.parse_args(argv)
    config = TrialConfig(
        object=args.object, contacts=args.contacts, law=args.law, max_ticks=args.max_ticks
    )
    outcomes: Counter[str] = Counter()
    final, ticks = [], []
    start = time.perf_counter()
    for seed in range(args.trials):
        record = run_trial(config, seed)
        outcomes[record.outcome] += 1
        print(
            f"seed {seed:3d} {record.outcome:15s} ticks {record.ticks:5d} orientation "
            f"{record.orientation_initial:.2f} -> {record.orientation_final:.2f}",
            flush=True,
        )
        if record.outcome == "converged":
            final.append(record.orientation_final)
            ticks.append(record.ticks)
    wall = time.perf_counter() - start
    print(f"outcomes: {dict(outcomes)}; wall {wall:.1f} s ({wall / args.trials:.2f} s per trial)")
    if final:
        print(
            f"converged: median ticks {np.median(ticks):.0f}, final orientation median "
            f"{np.median(final):.2f} rad (range {min(final):.2f} .. {max(final):.2f})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
