"""Cost of the whole enhanced model over the original one, on the dam break onto the elastic plate.

    python benchmarks/model_cost.py [--dims 2 3] [--dp2 0.002] [--dp3 0.0125] [--steps 60] [--rounds 6]
                                    [--threads 1]

The talk behind parsph (../shared/seed, "3.4 Dam break with elastic plate: 3D simulation") quotes
"computational time and memory increases ~20 % and 25 %" for the whole enhanced model
(F2nd-DHGC-RS-VEM-HPDC) on the 3D dam break onto the elastic plate. This benchmark measures the
same comparison on parsph's versions of that case:
  * enhanced: the case file as it is (structure preset "enhanced": F2nd + DHGC + RS; fluid VEM +
    HPDC);
  * original: the same file with structures[0].preset=original (F1st, no hourglass control, no RS)
    and fluid.vem=false, fluid.hpdc=false (plain delta-SPH);
  * F2nd-DHGC-RS: the enhanced structure with plain delta-SPH (the talk's model (a) of the same
    slide), to split the cost between the structure and the fluid's divergence control.
2D: cases/dam_break_elastic_plate_2d.yaml at --dp2 (the file's geometry). 3D:
cases/dam_break_elastic_plate_3d.yaml at the coarse-tier geometry scaled to --dp3 (the overrides
of benchmarks/cpu_3d.py: plate two particles thick, its bending stiffness and mass per area kept).
The three models of a dimension are built in one process, warmed up by 5 steps, then timed in --rounds
rounds of --steps / --rounds fluid steps that alternate between the models, so both see the same
machine load (this machine is shared: speeds move by 20 % and more); each model's figure is its
best round (the median round is printed too). Time is reported per fluid step (structure
sub-steps included) and per simulated second (the two models may take different steps: HPDC has
no step limit of its own, but the flows differ).

Memory is counted from the arrays the run keeps between steps: every NumPy array reachable from
the Simulation object (particle store, neighbour lists, the structure's reference data and pair
tables, cell lists, halo plans), each counted once. Scratch arrays that live inside one kernel
call are not counted. The particle store holds every field for every particle whatever the model
(parsph.particles.fields), so the fields that only VEM, HPDC, DHGC or RS use cost the original
model the same bytes.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

# the models compared, as --set overrides of the case file (the file is the enhanced model)
MODELS = {
    "original": ["structures[0].preset=original", "fluid.vem=false", "fluid.hpdc=false"],
    "F2nd-DHGC-RS": ["fluid.vem=false", "fluid.hpdc=false"],  # the enhanced structure, plain delta-SPH
    "enhanced": [],
}


def build(dim, model, args):
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.simulation import Simulation

    if dim == 2:
        path = REPO / "cases" / "dam_break_elastic_plate_2d.yaml"
        sets = [f"particles.dp={args.dp2}", "time.end=100", f"run.threads={args.threads}"]
    else:
        import cpu_3d

        path = cpu_3d.CASE
        sets = [s for s in cpu_3d.overrides(args.dp3, True) if not s.startswith("run.threads")]
        sets.append(f"run.threads={args.threads}")
    sets += MODELS[model]
    case = load_case(path, Case, sets)
    sim = Simulation(case, tempfile.mkdtemp(prefix="parsph-mcost-"))
    sim.rates()
    for _ in range(5):
        sim.advance()
    return sim


def timed(sim, steps):
    """(wall seconds, simulated seconds, structure sub-steps) of ``steps`` fluid steps."""
    t_sim = sim.t
    sub = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.advance()
        sub += sim.substeps
    return time.perf_counter() - t0, sim.t - t_sim, sub


def kept_bytes(root) -> int:
    """Bytes of the NumPy arrays reachable from ``root`` through parsph objects, dicts, lists and
    tuples, each array (or the base it views) counted once."""
    seen_obj, seen_buf = set(), set()
    total = 0
    stack = [root]
    while stack:
        o = stack.pop()
        if id(o) in seen_obj:
            continue
        seen_obj.add(id(o))
        if isinstance(o, np.ndarray):
            base = o
            while isinstance(base.base, np.ndarray):
                base = base.base
            if id(base) not in seen_buf:
                seen_buf.add(id(base))
                total += base.nbytes
            continue
        if isinstance(o, dict):
            stack.extend(o.values())
        elif isinstance(o, (list, tuple)):
            stack.extend(o)
        elif type(o).__module__.startswith("parsph") and hasattr(o, "__dict__"):
            stack.extend(vars(o).values())
        elif type(o).__module__.startswith("parsph") and hasattr(type(o), "__slots__"):
            stack.extend(getattr(o, s) for s in type(o).__slots__ if hasattr(o, s))
    return total


def measure(dim, args):
    models = tuple(MODELS)
    sims = {m: build(dim, m, args) for m in models}
    per = max(1, args.steps // args.rounds)
    rounds = {m: [] for m in models}
    for _ in range(args.rounds):
        for m in models:
            rounds[m].append(timed(sims[m], per))
    out = {}
    for m, sim in sims.items():
        best = min(rounds[m], key=lambda r: r[0])
        walls = [r[0] for r in rounds[m]]
        simt = sum(r[1] for r in rounds[m])
        out[m] = {"n": sim.store.n, "step_s": best[0] / per, "step_median_s": statistics.median(walls) / per,
                  "dt": simt / (per * args.rounds), "sub": sum(r[2] for r in rounds[m]) / (per * args.rounds),
                  "bytes": kept_bytes(sim), "store": sim.store.nbytes()}
        out[m]["per_sim_s"] = out[m]["step_s"] / out[m]["dt"]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dims", type=int, nargs="+", choices=[2, 3], default=[2, 3])
    ap.add_argument("--dp2", type=float, default=0.002)
    ap.add_argument("--dp3", type=float, default=0.0125)
    ap.add_argument("--steps", type=int, default=60, help="timed fluid steps per model, over all rounds")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    for dim in args.dims:
        r = measure(dim, args)
        o, s, e = r["original"], r["F2nd-DHGC-RS"], r["enhanced"]
        dp = args.dp2 if dim == 2 else args.dp3
        print(f"{dim}D dam break onto the elastic plate, dp = {dp}, {o['n']} particles, {args.rounds} rounds of "
              f"{max(1, args.steps // args.rounds)} steps per model (alternating), {args.threads} thread(s)")
        for m, x in r.items():
            print(f"  {m:12s} {x['step_s'] * 1e3:8.2f} ms/step (median round {x['step_median_s'] * 1e3:.2f}), "
                  f"dt {x['dt']:.3e} s, {x['sub']:.1f} structure sub-steps/step, {x['per_sim_s']:8.1f} s per "
                  f"simulated s; {x['bytes'] / x['n']:.0f} B/particle kept ({x['store'] / x['n']:.0f} in the store)")
        print(f"  F2nd-DHGC-RS / original: time per step x{s['step_s'] / o['step_s']:.2f} (median rounds "
              f"x{s['step_median_s'] / o['step_median_s']:.2f}), memory x{s['bytes'] / o['bytes']:.2f}")
        print(f"  enhanced / original: time per step x{e['step_s'] / o['step_s']:.2f} (median rounds "
              f"x{e['step_median_s'] / o['step_median_s']:.2f}), per simulated s x{e['per_sim_s'] / o['per_sim_s']:.2f}, "
              f"memory x{e['bytes'] / o['bytes']:.2f}")


if __name__ == "__main__":
    main()
