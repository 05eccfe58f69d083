"""The CUDA backend on 2 ranks (mpiexec -n 2, numba-cuda's simulator) against the CPU on 1 rank.

A small 2D dam break onto an elastic plate (fluid, tank walls, one structure; VEM + HPDC, DHGC),
slabs along y with the cut through the fluid column and the plate, so that both
ranks own and receive fluid, wall and structure particles. The state is perturbed the same way
on every run (by gid): the fluid gets a velocity field of 1 m/s and its bottom row of particles
is put on top of the column, across the cut, so that the first list build (at the first step)
moves the cut and migrates them; later builds follow every few steps. The runs go through
Simulation.run (diagnostics, health checks and the final checkpoint sync the device state to
the host) for 5 steps (``STEPS``), sub-cycled, single-rate, and sub-cycled with the plate as a
thin plate (parsph.fsi.thin: water on both sides, pairs across it culled):

  * 1 rank, CPU: the reference;
  * 2 ranks, CPU: the halo traffic (bytes of every refresh) and the builds the device run must
    repeat;
  * 2 ranks, CUDA (DeviceStepper; list builds on the host, halo refreshes packed on the device).
The tests compare the checkpoints field by field (relative 1e-12; bitwise in practice, reported)
and check that ghosts of every particle type exist on both ranks, that lists were rebuilt and
particles migrated during the run, and that the device sent exactly the CPU's refresh bytes.

The checks run in one mpiexec subprocess (this file as a script, NUMBA_ENABLE_CUDASIM=1 set
before numba is imported), which writes a JSON report; 40 to 80 s here (2 busy cores).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
TOL = 1e-12
STEPS = 5
# name: extra settings. The fluid-step limits of light plates are raised out of the way so that the
# CFL step, which differs between the ranks' particles, sets dt (the minimum must be taken over the
# ranks); _wetted still runs every step
RUNS = {
    "subcycled": ["fsi.added_mass_limit=1.0", "fsi.interface_limit=1.0"],
    "single_rate": ["fsi.subcycling=false"],
    # the plate as a thin plate (parsph.fsi.thin) with water on both sides: pairs across it are
    # culled on the device from the host's cell list (several ranks)
    "thin_plate": ["structures[0].thin=true", "fluid_blocks[0].hi=[0.2, 0.12]", "fsi.added_mass_limit=1.0",
                   "fsi.interface_limit=1.0"],
}

# E = 3e5 Pa: the structures' CFL step binds in the single-rate run and needs 2 sub-steps in the
# sub-cycled one (so the structures' max |v| must be reduced over the ranks); skin 0.04: with the
# perturbation below, two list builds in the run (the first at step 1) besides the initial one
CASE = """
case: {name: cuda_two_ranks, description: small 2D dam break onto an elastic plate cut by the slab boundary}
dim: 2
particles: {dp: 0.02, skin: 0.04}
fluid: {u_ref: 2.0, viscosity: artificial, alpha: 0.05, vem: true, hpdc: true}
fluid_blocks:
  - {name: column, lo: [0.0, 0.0], hi: [0.08, 0.12]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0], hi: [0.2, 0.16], layers: 2}
structures:
  - name: plate
    lo: [0.12, -0.04]
    hi: [0.16, 0.1]
    material: {model: saint_venant_kirchhoff, rho0: 1100.0, E: 3.0e5, nu: 0.4}
    thin: false
    hourglass: {kind: dynamic}
    clamps:
      - {lo: [0.1, -0.05], hi: [0.2, 0.0]}
parallel: {axis: 1, imbalance: 1.01, balance: count}
time: {end: 1.0, max_steps: %d}
output: {snapshot_every: 1.0, diagnostics_every: 4, progress_every: 0.0}
health: {every: 4}
""" % STEPS


# ====================================================================== the runs (mpiexec subprocess)
def _perturb(sim) -> None:
    """The same state change on any rank count (a function of gid and position)."""
    from parsph.particles.fields import FLUID, SOLID

    s = sim.store
    g = s.gid.astype(np.float64)
    f = s.ptype == FLUID
    s.v[f, 0] += np.sin(1.7 * g[f])
    s.v[f, 1] += np.cos(2.3 * g[f])
    moving = (s.ptype == SOLID) & (s.fixed == 0)
    s.v[moving, 0] += 0.05 * np.sin(0.9 * g[moving])
    # the bottom row (y = dp/2, a little less in the compressed hydrostatic start) on top: over the cut
    s.x[f & (s.x[:, 1] < 0.015), 1] += 0.12


def _ghosts(sim) -> dict:
    """{particle type: [ghosts from the left, ghosts from the right]} of the last list build."""
    return {int(k): [len(v[2]), len(v[3])] for k, v in getattr(sim.halo, "typed", {}).items()}


def _run(case_path, sets, out, comm, cuda: bool) -> dict:
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.log import Log
    from parsph.simulation import Simulation

    case = load_case(Path(case_path), Case, list(sets))
    sim = Simulation(case, str(out), comm=comm, log=Log(comm.rank, quiet=True))
    _perturb(sim)
    if cuda:
        from parsph.cuda.driver import DeviceStepper

        sim.device = DeviceStepper.from_simulation(sim)  # from the perturbed state
    ghosts0 = _ghosts(sim)
    t0 = time.perf_counter()
    code = sim.run()
    return {"code": code, "seconds": time.perf_counter() - t0, "ghosts_start": ghosts0, "ghosts_end": _ghosts(sim),
            "owned_end": int(sim.store.n_owned), "builds": int(sim.builds), "migrated": int(sim.halo.migrated),
            "rebalances": int(sim.rebalances), "refresh_bytes": int(sim.halo.bytes["refresh"]),
            "substeps": int(sim.substeps), "dt": float(sim.dt), "culled": int(sim.culled), "thin": bool(sim.thin), "cuts": [float(c) for c in sim.slabs.bounds[1:-1]]}


def main(case_path, out_dir) -> None:
    from parsph.parallel.comm import SerialComm, world

    comm = world()
    assert comm.size == 2, "run under mpiexec -n 2"
    out = Path(out_dir)
    rep = {}
    for name, sets in RUNS.items():
        r = rep[name] = {}
        if comm.rank == 0:
            r["cpu1"] = _run(case_path, sets, out / name / "cpu1", SerialComm(), cuda=False)
        comm.barrier()
        r["cpu2"] = _run(case_path, sets, out / name / "cpu2", comm, cuda=False)
        r["cuda2"] = _run(case_path, sets, out / name / "cuda2", comm, cuda=True)
    reports = comm.gather(rep)
    if comm.rank == 0:
        (out / "report.json").write_text(json.dumps(reports, indent=1))


# ====================================================================== pytest side
if __name__ != "__main__":
    import pytest

    MPIEXEC = shutil.which("mpiexec")
    pytestmark = [pytest.mark.two_ranks, pytest.mark.skipif(MPIEXEC is None, reason="mpiexec not on PATH")]
    pytest.importorskip("numba_cuda", reason="numba-cuda is not installed (pip install numba-cuda, extra 'gpu')")

    @pytest.fixture(scope="module")
    def runs(tmp_path_factory):
        out = tmp_path_factory.mktemp("cuda2")
        case = out / "case.yaml"
        case.write_text(CASE)
        env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_NUM_THREADS="1", PYTHONPATH=str(REPO))
        env.pop("PARSPH_NO_MPI", None)
        env.setdefault("NUMBA_CACHE_DIR", str(REPO / ".numba_cache"))
        t0 = time.time()
        r = subprocess.run([MPIEXEC, "-n", "2", sys.executable, __file__, str(case), str(out)], env=env,
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"2-rank CUDA runs failed:\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
        reports = json.loads((out / "report.json").read_text())
        return out, reports, time.time() - t0

    def test_runs_ended_at_max_steps(runs):
        _, reports, _ = runs
        for rank, rep in enumerate(reports):
            for run, rr in rep.items():
                for name, r in rr.items():
                    assert r["code"] == 75, (rank, run, name, r)  # EXIT_INCOMPLETE: time.max_steps reached

    @pytest.mark.parametrize("run", list(RUNS))
    def test_ghosts_of_every_type_on_both_ranks(runs, run):
        """Both ranks receive fluid, wall and structure ghosts (so every refresh carries rows both
        ways), at the start and after the last list build; lists were rebuilt during the run and
        particles migrated (builds go through the host's Simulation.build_neighbours)."""
        from parsph.particles.fields import FLUID, SOLID, WALL

        _, reports, _ = runs
        reports = [rep[run] for rep in reports]
        for rank, rep in enumerate(reports):
            r = rep["cuda2"]
            for when in ("ghosts_start", "ghosts_end"):
                for code in (FLUID, WALL, SOLID):
                    assert sum(r[when].get(str(code), [0, 0])) > 0, (rank, when, code, r[when])
            assert r["owned_end"] > 0
        cuda = [rep["cuda2"] for rep in reports]
        cpu = [rep["cpu2"] for rep in reports]
        assert cuda[0]["builds"] >= 3 and cuda[0]["builds"] == cpu[0]["builds"], (cuda, cpu)
        assert sum(r["migrated"] for r in cuda) > 0 and cuda[0]["rebalances"] >= 1, cuda
        assert [r["migrated"] for r in cuda] == [r["migrated"] for r in cpu]

    @pytest.mark.parametrize("run", list(RUNS))
    def test_device_halo_traffic_is_the_cpu_traffic(runs, run):
        """The device made the CPU's refreshes: the same fields of the same rows, to the byte."""
        _, reports, _ = runs
        for rank, rep in enumerate(reports):
            rep = rep[run]
            assert rep["cuda2"]["refresh_bytes"] == rep["cpu2"]["refresh_bytes"] > 0, (rank, rep)

    @pytest.mark.parametrize("run", list(RUNS))
    def test_two_rank_cuda_equals_one_rank_cpu(runs, run):
        """Every state field of every particle in the final checkpoint (relative 1e-12; measured:
        identical to the last bit under the simulator)."""
        from conftest import newest
        from parsph.io.writer import read_state
        from parsph.particles.fields import STATE_FIELDS

        out, _, _ = runs
        _, ca, sa = read_state(str(newest(out / run / "cpu1")))
        _, cb, sb = read_state(str(newest(out / run / "cuda2")))
        assert ca["step"] == cb["step"] == STEPS and ca["time"] == cb["time"]
        assert set(sa) == set(sb) == {"fluid", "wall", "solid"}
        worst, bitwise = {}, True
        for name in sa:
            assert np.array_equal(sa[name]["gid"], sb[name]["gid"])
            for f in STATE_FIELDS:
                if f not in sa[name]:
                    continue
                a, b = np.asarray(sa[name][f], float), np.asarray(sb[name][f], float)
                scale = float(np.abs(a).max()) if a.size else 0.0
                d = float(np.abs(a - b).max()) if a.size else 0.0
                worst[f"{name}.{f}"] = d / scale if scale > 0 else d
                bitwise = bitwise and np.array_equal(a, b)
        bad = {k: v for k, v in worst.items() if not v <= TOL}
        assert not bad, f"2-rank CUDA differs from 1-rank CPU: {bad}"
        print(f"{run}: 2-rank CUDA vs 1-rank CPU: max relative difference {max(worst.values()):.3e}, bitwise {bitwise}")

    def test_thin_plate_culls_the_same_pairs(runs):
        """The thin-plate run culled pairs on the device, the same number as the CPU on each rank
        (at the last fluid evaluation); the other runs have no thin plate."""
        _, reports, _ = runs
        for rank, rep in enumerate(reports):
            r = rep["thin_plate"]
            assert r["cuda2"]["thin"] and r["cuda2"]["culled"] == r["cpu2"]["culled"], (rank, r)
            assert not rep["subcycled"]["cuda2"]["thin"]
        assert sum(rep["thin_plate"]["cuda2"]["culled"] for rep in reports) > 0

    def test_runs_stay_small(runs):
        _, reports, seconds = runs
        assert seconds < 300, seconds


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
