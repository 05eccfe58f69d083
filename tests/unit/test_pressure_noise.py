"""Pressure noise (parsph.fluid.noise): near zero for a smooth (hydrostatic) pressure field in the
interior, of the order of the oscillation for a particle-scale checkerboard; reported as the
diagnostics column p_noise_rms over the inner set."""
import csv

import numpy as np

from conftest import CASES, run_parsph
from parsph.config.load import load_case
from parsph.config.schema import Case
from parsph.fluid import divergence, noise
from parsph.particles.fields import FLUID
from parsph.simulation import Simulation


def _setup(tmp_path):
    case = load_case(CASES / "hydrostatic_tank_2d.yaml", Case, ["particles.dp=0.05"])
    sim = Simulation(case, str(tmp_path / "run"))
    sim.fluid_rates()  # the walls' extrapolated pressures
    s = sim.store
    n = s.n_owned
    nl = sim.nlist
    inner = np.zeros(s.n, np.int8)
    divergence.inner_set(s.x, s.rho, s.mf, s.ptype, nl.start, nl.nbr, n, sim.h, sim.a_d, sim.dim, inner,
                         threshold=case.fluid.surface_threshold)
    sel = np.flatnonzero((s.ptype[:n] == FLUID) & (inner[:n] == 1))
    return sim, s, n, nl, sel


def test_noise_small_for_hydrostatic_and_large_for_checkerboard(tmp_path):
    sim, s, n, nl, sel = _setup(tmp_path)
    assert len(sel) > 100
    out = np.zeros(s.n)
    noise.pressure_noise(s.x, s.p, s.rho, s.mf, s.ptype, nl.start, nl.nbr, n, sim.h, sim.a_d, out)
    scale = 1000.0 * 9.81 * 1.0  # rho g H
    # a linear field on a regular lattice: the Shepard mean is exact up to the rho variation in V_j
    assert np.sqrt(np.mean(out[sel] ** 2)) < 1e-4 * scale  # measured 0.075 Pa = 7.7e-6 rho g H
    f = s.ptype == FLUID
    ij = np.rint(s.x[f] / sim.dp - 0.5).astype(int)
    A = 50.0
    p = s.p.copy()
    p[f] += A * (-1.0) ** (ij[:, 0] + ij[:, 1])
    noise.pressure_noise(s.x, p, s.rho, s.mf, s.ptype, nl.start, nl.nbr, n, sim.h, sim.a_d, out)
    rms = np.sqrt(np.mean(out[sel] ** 2))
    assert 0.5 * A < rms < 2.0 * A, rms  # measured 49.7 Pa for A = 50 Pa


def test_diagnostics_report_p_noise_rms(tmp_path):
    out = tmp_path / "run"
    assert run_parsph(CASES / "smoke_2d.yaml", "--out", out, "--quiet", "--set", "time.end=0.02") == 0
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    vals = [float(r["p_noise_rms"]) for r in rows]
    assert all(np.isfinite(v) and v >= 0 for v in vals) and max(vals) > 0
