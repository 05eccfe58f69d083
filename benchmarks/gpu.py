"""GPU benchmark of the CUDA backend (parsph.cuda): fluid, structure and FSI steps in 3D.

    python benchmarks/gpu.py [--sizes 1e6 4e6 16e6] [--steps 5] [--json out/gpu_benchmark.json]
    python benchmarks/gpu.py --simulate          # tiny sizes under numba-cuda's simulator (no GPU)

For each total particle count N the geometry is the 3D Liao dam break of issue 6 (tank
0.8 x 0.2 x 0.6 m, water 0.2 x 0.2 x 0.4 m, 4 wall layers, plate 0.09 m high spanning the width),
generated directly (no case file) at the dp that gives N particles (dp = 0.001 m gives ~24 M),
with the fluid settings of cases/dam_break_elastic_plate_2d.yaml (laminar viscosity, VEM, HPDC,
delta-SPH) and its plate material. Three runs per size, each a device-resident
parsph.cuda.driver.DeviceStepper after one warm-up step (JIT compilation):
  fluid      water + tank, no plate: particle-steps per second of the full predictor-corrector step;
  fsi        water + tank + plate, sub-cycled (the structure sub-steps inside each fluid step);
  structure  a structure block of N_s = min(N, --max-structure) particles alone (its pair table
             needs ~25 kB per particle in 3D, so 4 M and 16 M do not fit in 80 GB: reported).
Memory per particle: what the stepper allocates (fields, work arrays, cell and neighbour lists)
over N, and the device's free-memory drop. The projected wall time of the full case: 1 s of flow
over dt = CFL h / (c_f + u_ref) at dp = 0.001 m (c_f, u_ref from the 2D case file), at the FSI
rate of the largest size measured (linear in N, which holds once the GPU is saturated).
Prints a table and writes JSON. Without a GPU it exits with a message (exit code 2).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

FULL_DP = 0.001
TANK = (0.8, 0.2, 0.6)
WATER = (0.2, 0.2, 0.4)
PLATE_X, PLATE_T, PLATE_H = 0.6, 0.004, 0.09


def case_text(dp: float, fluid: bool, walls: bool, plate: bool, structure_block: int = 0) -> str:
    """A 3D case (YAML) of the benchmark geometry at resolution dp."""
    src = (REPO / "cases" / "dam_break_elastic_plate_2d.yaml").read_text()
    import yaml

    ref = yaml.safe_load(src)
    fl = dict(ref["fluid"])
    mat = ref["structures"][0]["material"]
    t = max(PLATE_T, 4 * dp)  # at least 4 layers through the thickness (a valid reference set)
    lines = {"case": {"name": "gpu_benchmark", "description": "3D dam break onto a plate (benchmark)"},
             "dim": 3, "gravity": [0.0, 0.0, -9.81], "particles": {"dp": dp}, "fluid": fl,
             "time": {"end": 10.0, "dt_max": 1e-3}}
    if fluid:
        lines["fluid_blocks"] = [{"name": "water", "lo": [0.0, 0.0, 0.0], "hi": list(WATER)}]
    if walls:
        lines["walls"] = {"tanks": [{"name": "tank", "lo": [0.0, 0.0, 0.0], "hi": list(TANK), "layers": 1 if SIM else 4}]}
    structs = []
    if plate:
        structs.append({"name": "plate", "lo": [PLATE_X - t, 0.0, -4 * dp], "hi": [PLATE_X, TANK[1], PLATE_H],
                        "material": mat, "thin": False,
                        "clamps": [{"lo": [PLATE_X - 0.05, -0.1, -0.1], "hi": [PLATE_X + 0.05, 0.3, 0.0]}]})
    if structure_block:
        side = structure_block ** (1.0 / 3.0) * dp
        structs.append({"name": "block", "lo": [0.0, 0.0, 0.0], "hi": [side, side, side], "material": mat,
                        "clamps": [{"lo": [-1.0, -1.0, -1.0], "hi": [side + 1.0, side + 1.0, 2 * dp]}]})
    if structs:
        lines["structures"] = structs
    if not fluid:
        lines.pop("fluid")
    return yaml.safe_dump(lines, sort_keys=False)


class BenchSim:
    """The parts of parsph.simulation.Simulation that DeviceStepper reads, without the CPU
    neighbour list (which would take minutes at 16 M particles): generation, store, bodies."""

    def __init__(self, case):
        import numpy as np

        from parsph.parallel.comm import SerialComm
        from parsph.particles.store import ParticleStore
        from parsph.simulation import default_domain, generate_particles
        from parsph.solid.bodies import Bodies
        from parsph.sph import smoothing

        class _Cells:
            pass

        class _NoHalo:
            def refresh(self, *a, **k):
                pass

        self.case, self.dim, self.dp, self.h = case, case.dim, case.particles.dp, case.h
        self.a_d = smoothing.alpha(self.dim, self.h)
        self.has_fluid = bool(case.fluid_blocks)
        self.c0 = case.fluid.c0 if case.fluid.c0 is not None else 1.0
        self.c2 = self.c0 * self.c0
        self.rho0 = case.fluid.rho0
        self.gvec = np.asarray(case.gravity, float)
        self.r_list = 2.0 * self.h * (1.0 + case.particles.skin)
        self.skin_limit = case.particles.skin * self.h
        self.comm = SerialComm()
        self.motions, self.thin = [], []
        self.bodies = Bodies(case, self.h, self.dp)
        self.subcycle = bool(self.bodies) and self.has_fluid and case.fsi.subcycling
        self.t, self.step, self.dt, self.substeps = 0.0, 0, 0.0, 1
        data, _ = generate_particles(case)
        data["xb"] = data["x"].copy()
        lo, _ = default_domain(case, data["x"])
        self.store = ParticleStore.from_fields(self.dim, data)
        self.cells = _Cells()
        self.cells.origin, self.cells.cs = lo, self.r_list
        if self.bodies:
            self.bodies.rebuild(self.store, self.comm, _NoHalo())

    def _clip_dt(self, dt):
        return min(dt, self.case.time.end - self.t)


def make(dp, **kw):
    from parsph.config.load import load_case
    from parsph.config.schema import Case

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "bench.yaml"
        p.write_text(case_text(dp, **kw))
        case = load_case(p, Case, [])
    return BenchSim(case)


def run(label, sim, steps, cuda):
    from parsph.cuda.driver import DeviceStepper

    free0 = cuda.current_context().get_memory_info()[0] if not SIM else 0
    t0 = time.perf_counter()
    st = DeviceStepper.from_simulation(sim)
    cuda.synchronize()
    t_up = time.perf_counter() - t0
    free1 = cuda.current_context().get_memory_info()[0] if not SIM else 0
    st.advance()  # warm-up: compiles every kernel
    cuda.synchronize()
    builds0 = st.builds
    t0 = time.perf_counter()
    for _ in range(steps):
        st.advance()
    cuda.synchronize()
    wall = time.perf_counter() - t0
    n = st.n
    r = {"run": label, "n": int(n), "dp": sim.dp, "steps": steps, "seconds": wall,
         "particle_steps_per_s": n * steps / wall if wall > 0 else math.nan,
         "step_ms": 1e3 * wall / steps, "bytes_per_particle": st.nbytes() / n,
         "device_drop_bytes_per_particle": (free0 - free1) / n if not SIM else None,
         "upload_and_list_s": t_up, "list_builds": st.builds - builds0, "substeps": sim.substeps,
         "neighbour_entries_per_particle": st.cells.n_entries / n,
         "n_solid": int(sum(db.n for db in st.bodies))}
    del st
    return r


def main():
    global SIM
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e6, 4e6, 16e6])
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--max-structure", type=float, default=1e6, help="largest structure-only block")
    ap.add_argument("--json", default=str(REPO / "out" / "gpu_benchmark.json"))
    ap.add_argument("--simulate", action="store_true", help="tiny sizes under NUMBA_ENABLE_CUDASIM (checks it runs)")
    args = ap.parse_args()
    SIM = args.simulate
    if SIM:
        os.environ["NUMBA_ENABLE_CUDASIM"] = "1"
        if "numba" in sys.modules:
            sys.exit("--simulate must set NUMBA_ENABLE_CUDASIM before numba is imported")
        args.sizes = [24e6 * (FULL_DP / 0.05) ** 3]  # dp = 50 mm, one wall layer: ~800 particles
        args.steps = 1
        args.max_structure = 300
    try:
        from numba import cuda
    except ImportError:
        print("benchmarks/gpu.py: numba-cuda is not installed (pip install -e '.[gpu]')", file=sys.stderr)
        return 2
    if not SIM and not cuda.is_available():
        print("benchmarks/gpu.py: no CUDA device is visible; nothing measured (use --simulate to check the script "
              "under the simulator)", file=sys.stderr)
        return 2
    import numpy as np

    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.cuda import kernels

    dev = "simulator" if SIM else cuda.get_current_device().name
    dev = dev.decode() if isinstance(dev, bytes) else str(dev)
    rows = []
    t_all = time.perf_counter()
    for N in args.sizes:
        dp = FULL_DP * (24e6 / N) ** (1.0 / 3.0)
        rows.append(run("fluid", make(dp, fluid=True, walls=True, plate=False), args.steps, cuda))
        rows.append(run("fsi", make(dp, fluid=True, walls=True, plate=True), args.steps, cuda))
        ns = int(min(N, args.max_structure))
        rows.append(run("structure", make(dp, fluid=False, walls=False, plate=False, structure_block=ns),
                        args.steps, cuda))
        print(f"  ... N = {N:.3g} done after {time.perf_counter() - t_all:.0f} s", flush=True)

    # projection of the full 3D case (1 s of flow, dp = 0.001 m)
    ref = load_case(REPO / "cases" / "dam_break_elastic_plate_2d.yaml", Case, [])
    c_f, u_ref, cfl = ref.fluid.c0, ref.fluid.u_ref, ref.time.cfl
    h_full = ref.particles.h_over_dp * FULL_DP
    dt_full = cfl * h_full / (c_f + u_ref)
    steps_full = int(math.ceil(1.0 / dt_full))
    fsi = [r for r in rows if r["run"] == "fsi"]
    big = max(fsi, key=lambda r: r["n"])
    n_full = 24e6 * 1.0  # ~24 M at dp = 0.001 (water 16 M + walls)
    t_step_full = n_full / big["particle_steps_per_s"]
    solid = [r for r in rows if r["run"] == "structure"]
    bpp_s = max(r["bytes_per_particle"] for r in solid)
    bpp_f = max(r["bytes_per_particle"] for r in rows if r["run"] == "fsi")
    proj = {"c_f": c_f, "u_ref": u_ref, "cfl": cfl, "h": h_full, "dt": dt_full, "steps": steps_full,
            "step_s_at_24M": t_step_full, "wall_hours": steps_full * t_step_full / 3600.0,
            "from_run": f"fsi at N = {big['n']}", "fsi_bytes_per_particle": bpp_f,
            "largest_fsi_case_in_80GB": 80e9 / bpp_f, "structure_bytes_per_particle": bpp_s,
            "largest_structure_in_80GB": 80e9 / bpp_s}
    print(f"\nparsph CUDA benchmark on {dev} (3D; {args.steps} timed steps after one warm-up step; "
          f"FMA contraction {'off' if kernels.NO_FMA else 'default'})")
    hdr = f"{'run':10s} {'N':>10s} {'dp [mm]':>8s} {'step [ms]':>10s} {'p-steps/s':>11s} {'B/particle':>10s} " \
          f"{'nbrs/p':>7s} {'substeps':>8s}"
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['run']:10s} {r['n']:10d} {1e3 * r['dp']:8.3f} {r['step_ms']:10.2f} {r['particle_steps_per_s']:11.3e} "
              f"{r['bytes_per_particle']:10.0f} {r['neighbour_entries_per_particle']:7.1f} {r['substeps']:8d}")
    for N in args.sizes:
        if N > args.max_structure:
            print(f"structure  {int(N):10d}  not run: the pair table alone needs ~{N * bpp_s / 1e9:.0f} GB "
                  f"({bpp_s:.0f} B/particle)")
    print(f"\nfull 3D dam break (dp = 1 mm, ~24 M particles, 1 s): c_f = {c_f:g} m/s, dt = {dt_full:.3e} s, "
          f"{steps_full} steps x {t_step_full:.3f} s = {proj['wall_hours']:.1f} h on one such GPU "
          f"(from {proj['from_run']}); FSI memory {bpp_f:.0f} B/particle -> {proj['largest_fsi_case_in_80GB'] / 1e6:.0f} M "
          f"particles in 80 GB")
    out = {"device": dev, "simulated": SIM, "no_fma": kernels.NO_FMA, "rows": rows, "projection": proj,
           "seconds_total": time.perf_counter() - t_all, "numpy": np.__version__}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1))
    print(f"wrote {args.json}")
    return 0


SIM = False

if __name__ == "__main__":
    sys.exit(main())
