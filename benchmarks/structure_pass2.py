"""Pass 2 of the structure (parsph.solid.pairs.second_all) alone, with its hourglass and RS terms
switched on and off: where the enhanced model's extra time goes.

    python benchmarks/structure_pass2.py [--dp 0.01] [--calls 40] [--repeats 5] [--threads 1]

Builds the rotating square of benchmarks/structure_2d.py (enhanced model, 10 steps), records the
arguments of the last pass-2 call of a step and times that call repeatedly (best of --repeats
blocks of --calls calls) with (hg, rs) = (off, off), (on, off), (off, on), (on, on): PK1 only,
plus the hourglass term, plus RS, both (the enhanced model). Reports ms per call and ns per
reference pair.
"""
from __future__ import annotations

import argparse
import inspect
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dp", type=float, default=0.01)
    ap.add_argument("--calls", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()

    from parsph.solid import pairs

    import structure_2d

    recorded = {}
    second_all = pairs.second_all

    def record(*args):
        recorded["args"] = args
        return second_all(*args)

    pairs.second_all = record  # bodies.Bodies.second_pass calls it through the module
    try:
        structure_2d.build("enhanced", a)
    finally:
        pairs.second_all = second_all
    args = list(recorded["args"])
    at = {name: k for k, name in enumerate(inspect.signature(second_all.py_func).parameters)}
    n_pairs = args[at["nbr"]].shape[0]
    print(f"rotating square, {args[at['start']].shape[0] - 1} rows, {n_pairs} reference pairs, {a.threads} thread(s)")
    for hg, rs, what in ((False, False, "PK1 only"), (True, False, "PK1 + hourglass"), (False, True, "PK1 + RS"),
                         (True, True, "PK1 + hourglass + RS (enhanced)")):
        args[at["hg"]], args[at["rs"]] = hg, rs
        second_all(*args)
        best = float("inf")
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            for _ in range(a.calls):
                second_all(*args)
            best = min(best, (time.perf_counter() - t0) / a.calls)
        print(f"  {what:34s} {best * 1e3:7.3f} ms per call  {best * 1e9 / n_pairs:6.2f} ns per pair")


if __name__ == "__main__":
    main()
