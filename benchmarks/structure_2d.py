"""Structure (TLSPH) benchmark: particle-steps per second of the enhanced and the original model.

    python benchmarks/structure_2d.py [--dp 0.01] [--steps 100] [--threads 1]

The rotating square of cases/spinning_square_2d.yaml at spacing --dp (L/dp = 100: 10 000
particles), run for --steps steps after a 10-step warm-up with the enhanced model (F2nd + DHGC
+ RS) and the original one (F1st, no hourglass control, no RS), same state, same process.
Reports particle-steps per second, the enhanced/original time ratio and the memory per particle
(particle store plus the reference data: neighbour lists, L, G, the per-pair table).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run(preset, args):
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.simulation import Simulation

    case = load_case(REPO / "cases" / "spinning_square_2d.yaml", Case,
                     [f"particles.dp={args.dp}", "time.end=100", f"structures[0].preset={preset}",
                      f"run.threads={args.threads}"])
    sim = Simulation(case, tempfile.mkdtemp(prefix="parsph-sbench-"))
    sim.rates()
    for _ in range(10):
        sim.advance()
    t0 = time.perf_counter()
    for _ in range(args.steps):
        sim.advance()
    el = time.perf_counter() - t0
    n = sim.store.n
    ref = sim.bodies.list[0].ref
    ref_bytes = sum(a.nbytes for a in (ref.start, ref.nbr, ref.L, ref.G, ref.use2, ref.cond, ref.X, ref.V0))
    ref_bytes += sim.bodies.list[0].pairs.nbytes  # the per-pair table of the fused kernels
    return {"n": n, "seconds": el, "ps": n * args.steps / el, "store_b": sim.store.nbytes() / n,
            "ref_b": ref_bytes / n, "nbr": ref.nbr.size / n}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dp", type=float, default=0.01)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    res = {p: run(p, args) for p in ("original", "enhanced")}
    o, e = res["original"], res["enhanced"]
    print(f"rotating square, {o['n']} particles, {o['nbr']:.1f} reference neighbours, {args.steps} steps, "
          f"{args.threads} thread(s)")
    for p, r in res.items():
        print(f"  {p:9s} {r['ps'] / 1e6:6.3f} M particle-steps/s  memory {r['store_b']:.0f} B store + "
              f"{r['ref_b']:.0f} B reference data per particle")
    print(f"  enhanced / original: time x{o['ps'] / e['ps']:.2f}, memory x"
          f"{(e['store_b'] + e['ref_b']) / (o['store_b'] + o['ref_b']):.2f}")


if __name__ == "__main__":
    main()
