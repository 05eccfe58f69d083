"""2D dam-break benchmark: particle-steps per second at 1 and 2 Numba threads, memory per particle.

    python benchmarks/fluid_2d.py [--fluid 50000] [--steps 200] [--threads 1 2] [--set KEY=VALUE ...]

Builds the dam break of cases/dam_break_2d.yaml at the resolution that gives about --fluid fluid
particles, compiles and warms up (20 steps), then times --steps steps per thread count on the
same state. Reports particle-steps per second (all particles, walls included, per full
predictor-corrector step), neighbour interactions per second (pairs within 2h, both rate
evaluations, walls included), and memory: bytes per particle held in the particle store and the
neighbour list, and the process's peak RSS divided by the particle count.
Numbers are only comparable when measured in the same run on the same machine.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fluid", type=int, default=50000, help="target number of fluid particles")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", help="also write the results here")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="case override, e.g. --set fluid.vem=true --set fluid.hpdc=true (repeatable)")
    args = ap.parse_args()

    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.simulation import Simulation
    from parsph.particles.fields import FLUID

    a = 0.146
    dp = a * math.sqrt(2.0 / args.fluid)
    case = load_case(REPO / "cases" / "dam_break_2d.yaml", Case, [f"particles.dp={dp}", "time.end=100", *args.set])
    sim = Simulation(case, tempfile.mkdtemp(prefix="parsph-bench-"))
    s = sim.store
    n = s.n
    nf = int((s.ptype == FLUID).sum())
    sim.rates()
    for _ in range(20):
        sim.advance()
    # neighbours actually within the support (the list also holds the skin)
    x = s.x
    pairs = 0
    for i in range(s.n_owned):
        js = sim.nlist.nbr[sim.nlist.start[i]:sim.nlist.start[i + 1]]
        pairs += int((((x[js] - x[i]) ** 2).sum(axis=1) < (2 * sim.h) ** 2).sum())
    results = {"particles": n, "fluid": nf, "dp": dp, "a_over_dp": a / dp, "steps": args.steps,
               "mean_neighbours_in_support": pairs / n, "runs": []}
    print(f"overrides: {' '.join(args.set) or 'none'}")
    print(f"dam break 2D: {n} particles ({nf} fluid), dp = {dp:.3e} m, a/dp = {a / dp:.0f}, "
          f"{pairs / n:.1f} neighbours within 2h per particle, {sim.nlist.nbr.size / n:.1f} in the list")
    for th in args.threads:
        th = min(th, numba.config.NUMBA_NUM_THREADS)
        numba.set_num_threads(th)
        sim.advance()
        b0 = sim.builds
        t0 = time.perf_counter()
        for _ in range(args.steps):
            sim.advance()
        el = time.perf_counter() - t0
        ps = n * args.steps / el
        inter = 2 * pairs * args.steps / el
        r = {"threads": th, "seconds": el, "particle_steps_per_s": ps, "interactions_per_s": inter,
             "list_builds": sim.builds - b0}
        results["runs"].append(r)
        print(f"  {th} thread(s): {el:7.2f} s for {args.steps} steps  {ps / 1e6:6.3f} M particle-steps/s  "
              f"{inter / 1e6:7.1f} M interactions/s  ({r['list_builds']} list builds)")
    base = results["runs"][0]["particle_steps_per_s"]
    for r in results["runs"][1:]:
        print(f"  speed-up {r['threads']} vs {results['runs'][0]['threads']} thread(s): {r['particle_steps_per_s'] / base:.2f}x")
    store_b = s.nbytes() / n
    list_b = sim.nlist.nbytes() / n
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / n
    results.update(store_bytes_per_particle=store_b, list_bytes_per_particle=list_b, peak_rss_bytes_per_particle=rss)
    print(f"  memory per particle: store {store_b:.0f} B + neighbour list {list_b:.0f} B; "
          f"peak RSS / particles {rss:.0f} B (includes Python, Numba and the compiled kernels)")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
