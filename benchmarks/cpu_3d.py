"""3D CPU benchmark: particle-steps per second (fluid-only and FSI) at 1 and 2 MPI ranks, and the
memory per particle in 3D with the largest case that fits in 80 GB of GPU memory by that count.

    python benchmarks/cpu_3d.py [--dp 0.0125] [--steps 10] [--settle 0] [--ranks 1 2] [--balance time]
                                [--json out.json]

Both runs are the 3D dam break of cases/dam_break_elastic_plate_3d.yaml at the coarse-tier
geometry scaled to --dp (tank 0.8 x 0.2 x 0.6 m, water 0.2 x 0.2 x 0.4 m, gate 4 dp thick, the
plate two particles thick with its bending stiffness and mass per area kept, see the case header):
  * fluid: the same case without the plate (water, tank, gate);
  * fsi:   with the plate (sub-cycled, VEM + HPDC as in the case file).
Each (run, ranks) pair is a separate process (mpiexec from PATH for 2 ranks, one Numba thread per
rank), which builds the case, warms up (3 steps: compilation, first list builds; then --settle
steps, default 0, for the time-based slab balance to act: it needs 100+ steps), then times
--steps steps. Particle-steps per second count all particles (walls included) per fluid step;
the FSI figure includes the structure's sub-steps. The ratio 2 ranks / 1 rank is taken between
processes of the same invocation (same machine state): quote ratios, not absolute numbers, on a
shared machine.

Memory per particle (rank 0 of the 1-rank runs, after the warm-up), counted from the arrays:
  * store: every field of the particle store (parsph.particles.fields; all fields exist for all
    particles, so this is the same per particle for fluid, wall and structure);
  * neighbour list: CSR start (int64) + nbr (int32), per particle of the list, by type;
  * structure extra: per structure particle, the reference data (tlsph.Reference arrays: L, G,
    cond, use2, reference start/nbr), the fused-kernel pair table (pairs.PairTable) and the
    per-particle parameter arrays of parsph.solid.bodies.
The projection to the full 3D case (dp = 0.001: 16.0 M water, 5.5 M tank, 0.72 M gate, 0.088 M
plate; counted by the generator's lattice rule) uses the store bytes, the neighbour-list bytes per
particle of each type (the measured fluid value and, as the bulk bound, 4/3 pi (2.2 h)^3 / dp^3 =
357 neighbours at h = 2 dp, skin 0.1) and the structure extra (measured, and scaled to a full
sphere of 268 reference neighbours as the bound); the largest case in 80 GB is
80e9 / (bytes per particle at the full case's composition). Device copies for the integrator
(x0, v0, rho0 are in the store already) and cell lists (O(cells)) are not extra.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CASE = REPO / "cases" / "dam_break_elastic_plate_3d.yaml"
FULL_COUNTS = {"fluid": 16.0e6, "wall": 5.51e6 + 0.72e6, "solid": 0.088e6}  # dp = 0.001 (see docstring)
GPU_BYTES = 80e9


def overrides(dp: float, fsi: bool) -> list[str]:
    """The coarse-tier overrides of the case header, scaled to dp (plate 2 dp thick, EI and
    mass per area of the 4 mm plate kept)."""
    t = 2 * dp
    sets = [f"particles.dp={dp}", f"walls.boxes[0].hi=[{0.2 + 4 * dp},0.2,0.45]", "time.end=100",
            f"structures[0].lo=[{0.6 - t},0.0,{-2 * dp}]", f"structures[0].clamps[0].lo=[{0.6 - t - 2 * dp},-0.01,{-3 * dp}]",
            f"structures[0].material.E={12e6 * (0.004 / t) ** 3}", f"structures[0].material.rho0={1161.54 * 0.004 / t}",
            f"output.probes[0].point=[{0.6 - dp},0.1,0.09]", "run.threads=1", "parallel.axis=0"]
    return sets


def arrays_nbytes(obj) -> int:
    if obj is None:
        return 0
    return sum(v.nbytes for v in vars(obj).values() if isinstance(v, np.ndarray))


def worker(args):
    from parsph.config.load import from_mapping, load_case, to_mapping
    from parsph.config.schema import Case
    from parsph.parallel.comm import world
    from parsph.particles.fields import FLUID, SOLID, WALL
    from parsph.simulation import Simulation

    comm = world()
    fsi = args.run == "fsi"
    case = load_case(CASE, Case, overrides(args.dp, fsi) + [f"parallel.balance={args.balance}"])
    if not fsi:  # the same case without the plate
        m = to_mapping(case)
        m["structures"] = []
        m["output"]["probes"] = []
        m["report"]["criteria"] = []
        case = from_mapping(Case, m)
    out = tempfile.mkdtemp(prefix="parsph-b3d-") if comm.rank == 0 else None
    out = comm.bcast(out)
    sim = Simulation(case, out, comm=comm)
    sim.rates()
    for _ in range(3 + args.settle):
        sim.advance()
    comm.barrier()
    t0 = time.perf_counter()
    for _ in range(args.steps):
        sim.advance()
    comm.barrier()
    el = time.perf_counter() - t0
    s = sim.store
    n = s.n_owned
    res = {"run": args.run, "ranks": comm.size, "particles": sim.n_total, "steps": args.steps, "seconds": el,
           "particle_steps_per_s": sim.n_total * args.steps / el, "substeps": sim.substeps,
           "settle": args.settle, "balance": case.parallel.balance, "rebalances": sim.rebalances,
           "owned": comm.allgather(int(sim.store.n_owned)),
           "counts": {k: comm.allreduce_sum(int((s.ptype[:n] == t).sum())) for k, t in
                      (("fluid", FLUID), ("wall", WALL), ("solid", SOLID))}}
    if comm.size == 1:
        nl = sim.nlist
        cnt = np.diff(nl.start)
        per_type = {}
        for k, t in (("fluid", FLUID), ("wall", WALL), ("solid", SOLID)):
            sel = s.ptype[:n] == t
            per_type[k] = float(cnt[sel].mean()) if sel.any() else 0.0
        fields = sorted(((name, a.nbytes / s.n) for name, a in s.arrays.items()), key=lambda kv: -kv[1])
        mem = {"store_bytes_per_particle": s.nbytes() / s.n, "store_fields": fields,
               "nlist_bytes_per_particle": nl.nbytes() / max(n, 1),
               "nlist_entries_per_particle": per_type, "nlist_start_bytes": 8}
        if sim.bodies:
            ns = sum(len(b.idx) for b in sim.bodies.list)
            extra = 0
            for b in sim.bodies.list:
                extra += arrays_nbytes(b.ref) + (b.pairs.nbytes if b.pairs is not None else 0)
                extra += sum(v.nbytes for k, v in vars(b).items() if isinstance(v, np.ndarray))
            mem["solid_extra_bytes_per_particle"] = extra / max(ns, 1)
            mem["solid_ref_neighbours"] = float(np.mean([np.diff(b.ref.start).mean() for b in sim.bodies.list]))
        res["memory"] = mem
    if comm.rank == 0:
        shutil.rmtree(out, ignore_errors=True)
        print("RESULT " + json.dumps(res), flush=True)


def launch(run, ranks, args):
    cmd = [sys.executable, __file__, "--worker", "--run", run, "--dp", str(args.dp), "--steps", str(args.steps),
           "--settle", str(args.settle), "--balance", args.balance]
    if ranks > 1:
        cmd = [shutil.which("mpiexec") or "mpiexec", "-n", str(ranks)] + cmd
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("PARSPH_NO_MPI", None)
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    if r.returncode != 0 or not line:
        sys.exit(f"run {run} on {ranks} rank(s) failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return json.loads(line[0][7:])


def projection(mem_fluid: dict, mem_fsi: dict) -> dict:
    """Bytes per particle of the full case (dp = 0.001) and the largest case in 80 GB."""
    store = mem_fsi["store_bytes_per_particle"]
    ent = mem_fsi["nlist_entries_per_particle"]
    bulk = 4.0 / 3.0 * math.pi * (2.2 * 2.0) ** 3  # neighbours within r_list = 2.2 h, h = 2 dp
    out = {}
    # the structure's extra data scale with its reference neighbours: measured here (a plate two
    # particles thick), bounded by a full sphere 4/3 pi (2h)^3 / dp^3 = 268 (the 4-layer plate of the
    # full tier has fewer)
    extra = mem_fsi.get("solid_extra_bytes_per_particle", 0.0)
    nref = mem_fsi.get("solid_ref_neighbours", 0.0)
    extra_bulk = extra / nref * 4.0 / 3.0 * math.pi * 4.0 ** 3 if nref else extra
    for label, nf, ex in (("measured", ent["fluid"], extra), ("bulk", bulk, extra_bulk)):
        nb = {"fluid": nf, "wall": ent["wall"], "solid": ent["solid"]}
        total = sum(FULL_COUNTS.values())
        by = sum(FULL_COUNTS[k] * (store + 8 + 4 * nb[k]) for k in FULL_COUNTS)
        by += FULL_COUNTS["solid"] * ex
        bpp = by / total
        out[label] = {"fluid_neighbours": nf, "bytes_per_particle": bpp, "full_case_GB": by / 1e9,
                      "max_particles_80GB": GPU_BYTES / bpp,
                      "fluid_bytes_per_particle": store + 8 + 4 * nf,
                      "solid_bytes_per_particle": store + 8 + 4 * ent["solid"] + ex}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dp", type=float, default=0.0125)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--settle", type=int, default=0,
                    help="steps after the warm-up and before the timing, for the time-based balance to move the "
                    "cuts (it measures over parallel.balance_every = 50 steps, the first window not used): "
                    "--settle 150 lets it rebalance twice")
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--balance", choices=["time", "count"], default="time", help="parallel.balance of the runs")
    ap.add_argument("--run", choices=["fluid", "fsi"], default="fluid", help=argparse.SUPPRESS)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json")
    args = ap.parse_args()
    if args.worker:
        return worker(args)
    res = {run: {r: launch(run, r, args) for r in args.ranks} for run in ("fluid", "fsi")}
    first = res["fsi"][args.ranks[0]]
    print(f"3D dam break, dp = {args.dp}: fluid-only {res['fluid'][args.ranks[0]]['particles']} particles, "
          f"FSI {first['particles']} ({first['counts']}), {args.settle} settling + {args.steps} timed steps, "
          f"1 thread per rank")
    for run in ("fluid", "fsi"):
        base = res[run][args.ranks[0]]["particle_steps_per_s"]
        for r in args.ranks:
            x = res[run][r]
            print(f"  {run:5s} {r} rank(s): {x['particle_steps_per_s'] / 1e6:7.4f} M particle-steps/s "
                  f"({x['seconds'] / args.steps:6.3f} s/step, {x['substeps']} structure sub-steps/step), "
                  f"x{x['particle_steps_per_s'] / base:.2f} vs {args.ranks[0]} rank(s)"
                  + (f"; owned {x['owned']}, {x['rebalances']} rebalance(s) ({x['balance']})" if r > 1 else ""))
    if 1 in args.ranks:
        mf, ms = res["fluid"][1]["memory"], res["fsi"][1]["memory"]
        print(f"  memory: store {ms['store_bytes_per_particle']:.0f} B/particle (largest fields: "
              + ", ".join(f"{k} {v:.0f}" for k, v in ms["store_fields"][:6]) + ")")
        print(f"          neighbour list {ms['nlist_bytes_per_particle']:.0f} B/particle here; entries per particle "
              + ", ".join(f"{k} {v:.0f}" for k, v in ms["nlist_entries_per_particle"].items()))
        print(f"          structure extra {ms.get('solid_extra_bytes_per_particle', 0):.0f} B per structure particle "
              f"({ms.get('solid_ref_neighbours', 0):.0f} reference neighbours)")
        proj = projection(mf, ms)
        res["projection"] = proj
        for label, p in proj.items():
            print(f"  full case (dp = 0.001, {sum(FULL_COUNTS.values()) / 1e6:.1f} M particles), fluid neighbours "
                  f"{p['fluid_neighbours']:.0f} ({label}): fluid {p['fluid_bytes_per_particle']:.0f} B, structure "
                  f"{p['solid_bytes_per_particle']:.0f} B per particle; {p['bytes_per_particle']:.0f} B/particle at the "
                  f"case's mix = {p['full_case_GB']:.1f} GB; largest case in 80 GB: "
                  f"{p['max_particles_80GB'] / 1e6:.1f} M particles")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
