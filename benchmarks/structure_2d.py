"""Structure (TLSPH) benchmark: particle-steps per second of the enhanced and the original model.

    python benchmarks/structure_2d.py [--dp 0.01] [--steps 100] [--rounds 5] [--threads 1]

The rotating square of cases/spinning_square_2d.yaml at spacing --dp (L/dp = 100: 10 000
particles) with the enhanced model (F2nd + DHGC + RS) and the original one (F1st, no hourglass
control, no RS), both built in the same process and warmed up by 10 steps. The --steps steps
are timed in --rounds rounds that alternate between the two models, so both see the same
machine load (this machine is shared: run-to-run speeds vary by 20 %); each model's speed is
its best round (the median round is printed too). Reports particle-steps per second, the
enhanced/original time ratio and the memory per particle (particle store plus the reference
data: neighbour lists, L, G, the per-pair table).
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def build(preset, args):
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
    return sim


def timed(sim, steps):
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.advance()
    return time.perf_counter() - t0


def memory(sim):
    n = sim.store.n
    ref = sim.bodies.list[0].ref
    ref_bytes = sum(a.nbytes for a in (ref.start, ref.nbr, ref.L, ref.G, ref.use2, ref.cond, ref.X, ref.V0))
    ref_bytes += sim.bodies.list[0].pairs.nbytes  # the per-pair table of the fused kernels
    return {"n": n, "store_b": sim.store.nbytes() / n, "ref_b": ref_bytes / n, "nbr": ref.nbr.size / n}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dp", type=float, default=0.01)
    ap.add_argument("--steps", type=int, default=100, help="timed steps per model, over all rounds")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    presets = ("original", "enhanced")
    sims = {p: build(p, args) for p in presets}
    per = max(1, args.steps // args.rounds)
    rounds = {p: [] for p in presets}
    for _ in range(args.rounds):
        for p in presets:
            rounds[p].append(timed(sims[p], per))
    res = {}
    for p in presets:
        r = memory(sims[p])
        n = r["n"]
        r["ps"] = n * per / min(rounds[p])
        r["ps_median"] = n * per / statistics.median(rounds[p])
        res[p] = r
    o, e = res["original"], res["enhanced"]
    print(f"rotating square, {o['n']} particles, {o['nbr']:.1f} reference neighbours, {args.rounds} rounds of "
          f"{per} steps per model (alternating), {args.threads} thread(s)")
    for p, r in res.items():
        print(f"  {p:9s} {r['ps'] / 1e6:6.3f} M particle-steps/s (median round {r['ps_median'] / 1e6:.3f})  memory "
              f"{r['store_b']:.0f} B store + {r['ref_b']:.0f} B reference data per particle")
    print(f"  enhanced / original: time x{o['ps'] / e['ps']:.2f} (median rounds x{o['ps_median'] / e['ps_median']:.2f}), "
          f"memory x{(e['store_b'] + e['ref_b']) / (o['store_b'] + o['ref_b']):.2f}")


if __name__ == "__main__":
    main()
