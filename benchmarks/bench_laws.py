"""Median wall time of one grasp-control-law evaluation for k = 2 and k = 3 (issue 3, item 7).

    python benchmarks/bench_laws.py [--repeat 2000]

Two figures per law: the law call on ready Contacts, and Contacts construction (validation)
plus the law call, which is what a control tick pays.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controllers import LAWS, Contacts, Ellipsoid


def median_us(fn, repeat: int) -> float:
    for _ in range(50):
        fn()
    t = np.empty(repeat)
    for i in range(repeat):
        t0 = time.perf_counter()
        fn()
        t[i] = time.perf_counter() - t0
    return float(np.median(t) * 1e6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2000, help="timed calls per figure (2000)")
    args = ap.parse_args()
    surf = Ellipsoid((0.6, 0.8, 1.0))
    rng = np.random.default_rng(0)
    print("| law | k | law call (µs, median) | Contacts + law call (µs, median) |")
    print("|---|---|---|---|")
    for k in (2, 3):
        x = surf.sample(rng, (k,))
        c = surf.contacts(x)
        r, n, s = c.positions.copy(), c.normals.copy(), c.shape_operators.copy()
        for name, law in LAWS.items():
            t_law = median_us(lambda law=law, c=c: law(c), args.repeat)
            t_all = median_us(lambda law=law, r=r, n=n, s=s: law(Contacts(r, n, s)), args.repeat)
            print(f"| {name} | {k} | {t_law:.1f} | {t_all:.1f} |")


if __name__ == "__main__":
    main()
