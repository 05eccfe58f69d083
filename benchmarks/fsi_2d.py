"""FSI benchmark: particle-steps per second and where the time goes, on case 4 (water column on
an aluminium plate, cases/hydrostatic_plate_2d.yaml).

    python benchmarks/fsi_2d.py [--dp 0.0125] [--steps 20] [--threads 1]

Runs, in one process, after a warm-up:
  * sub-cycled (the default) with VEM + HPDC off: particle-steps/s of the fluid step, and the
    time split fluid rates / structure sub-steps / the rest (neighbour lists, integration, halo);
  * the same with VEM + HPDC on: their cost over plain delta-SPH;
  * single-rate (fsi.subcycling=false): the cost per simulated second against sub-cycling.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def make(args, *sets):
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.simulation import Simulation

    case = load_case(REPO / "cases" / "hydrostatic_plate_2d.yaml", Case,
                     [f"particles.dp={args.dp}", "time.end=100", f"run.threads={args.threads}", *sets])
    return Simulation(case, tempfile.mkdtemp(prefix="parsph-fsibench-"))


def timed(sim, steps):
    """(wall seconds, simulated seconds, seconds in fluid_rates, seconds in structure_rates)."""
    spent = {"fluid": 0.0, "structure": 0.0}

    def wrap(name, fn):
        def inner(*a, **k):
            t0 = time.perf_counter()
            fn(*a, **k)
            spent[name] += time.perf_counter() - t0
        return inner

    sim.fluid_rates = wrap("fluid", sim.fluid_rates)
    sim.structure_rates = wrap("structure", sim.structure_rates)
    t_sim = sim.t
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.advance()
    return time.perf_counter() - t0, sim.t - t_sim, spent["fluid"], spent["structure"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dp", type=float, default=0.0125)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    res = {}
    for label, sets in (("sub-cycled", ()), ("sub-cycled + VEM + HPDC", ("fluid.vem=true", "fluid.hpdc=true")),
                        ("single-rate", ("fsi.subcycling=false",))):
        sim = make(args, *sets)
        sim.rates()
        for _ in range(3):
            sim.advance()
        steps = args.steps if "single" not in label else args.steps * 20
        wall, simt, tf, ts = timed(sim, steps)
        res[label] = dict(n=sim.store.n, wall=wall, simt=simt, tf=tf, ts=ts, steps=steps, sub=sim.substeps,
                          mem=sim.store.nbytes() / sim.store.n)
    base = res["sub-cycled"]
    print(f"case 4, dp = {args.dp}, {base['n']} particles, {args.threads} thread(s)")
    for label, r in res.items():
        ps = r["n"] * r["steps"] / r["wall"]
        print(f"  {label:25s} {ps / 1e6:6.3f} M particle-steps/s, {r['wall'] / r['simt']:8.1f} s per simulated s, "
              f"fluid {100 * r['tf'] / r['wall']:4.1f} %, structure {100 * r['ts'] / r['wall']:4.1f} %, other "
              f"{100 * (1 - (r['tf'] + r['ts']) / r['wall']):4.1f} %; {r['sub']} sub-steps/step; "
              f"{r['mem']:.0f} B/particle store")
    v = res["sub-cycled + VEM + HPDC"]
    s = res["single-rate"]
    print(f"  VEM + HPDC over plain delta-SPH: time x{(v['wall'] / v['simt']) / (base['wall'] / base['simt']):.2f}")
    print(f"  sub-cycling speed-up over single-rate: x{(s['wall'] / s['simt']) / (base['wall'] / base['simt']):.2f}")


if __name__ == "__main__":
    main()
