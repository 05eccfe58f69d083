"""The CUDA backend (parsph.cuda) against the CPU backend, under numba-cuda's simulator.

NUMBA_ENABLE_CUDASIM must be set before numba is first imported, and the other test modules of
the same pytest process import numba normally; so the checks run in subprocesses (this file run
as a script with the variable set, two shards side by side: SHARDS), each writes one JSON report,
and the tests below read them:

  * every device kernel equals its CPU driver on a perturbed, moving state (2D and 3D, fluid +
    walls + an elastic plate, VEM + HPDC + DHGC + RS on): relative 1e-12 (in practice bitwise);
  * the cell list and CSR neighbour list built on the device equal the CPU's exactly;
  * a halo refresh staged through host buffers (driver.DeviceHalo) equals Halo.refresh (buffer
    layout, int8 fields, typed ghost rows), both over a loop-back exchange; the 2-rank runs are
    in tests/mpi/test_cuda_two_ranks.py;
  * the device stepper equals the CPU Simulation after a few steps (positions relative 1e-12),
    single-rate and sub-cycled, with neighbour-list rebuilds (skin 0: a rebuild at every check);
  * prescribed wall motion (walls.motions) on the device: a rolling tank (rotation) and a lifted
    gate (translation) removed mid-run equal the CPU after 10 and 9 steps, and differ from the
    CPU run with the motions switched off (so the comparison can fail); a plate whose clamp the
    rolling tank carries (structures[k].clamped_to, sub-cycled) after 3 steps;
  * thin plates (parsph.fsi.thin, plates thinner than the kernel support, fluid on both sides):
    the plate geometry and the culled list on the device equal the CPU's exactly, also when a
    row's candidates overflow the device's local buffer (the search-again branch), and the
    stepper equals the CPU with culling on, in 2D and 3D;
  * every kernel launched there also compiles for the real CUDA target (PTX for sm_90 through
    NVVM, no GPU needed) without FMA contraction: a second subprocess, without the simulator,
    skipped where NVVM/NVRTC are not installed.
A few hundred particles and a few steps: the simulator runs every thread as Python.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
CASES = REPO / "cases"
TOL = 1e-12

CASE_3D = """
case: {name: cuda_3d, description: small 3D dam break onto a plate for the CUDA checks}
dim: 3
gravity: [0.0, 0.0, -9.81]
particles: {dp: 0.025, h_over_dp: 1.3}
fluid: {u_ref: 1.5, viscosity: artificial, alpha: 0.05}
fluid_blocks:
  - {name: column, lo: [0.0, 0.0, 0.0], hi: [0.1, 0.075, 0.1]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0, 0.0], hi: [0.2, 0.075, 0.15], layers: 1}
structures:
  - name: plate
    lo: [0.125, 0.0, -0.025]
    hi: [0.175, 0.075, 0.075]
    material: {model: saint_venant_kirchhoff, rho0: 1100.0, E: 2.0e5, nu: 0.4}
    thin: false
    clamps:
      - {lo: [0.1, -0.1, -0.05], hi: [0.2, 0.2, 0.0]}
time: {end: 1.0}
"""

# walls.motions: a closed tank rolling about its bottom centre (rotation; in its 10 steps list
# builds after the predictor of step 5 and at the start of step 10) and a lifted gate
# (translation) removed after 0.0015 s, at the start of step 7 of 9
CASE_TANK = """
case: {name: cuda_rolling_tank, description: small closed 2D tank rolling about its bottom centre}
dim: 2
particles: {dp: 0.02, h_over_dp: 1.3, skin: 0.05}
fluid: {u_ref: 1.5}
fluid_blocks:
  - {name: oil, lo: [0.0, 0.0], hi: [0.3, 0.08]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0], hi: [0.3, 0.2], open_top: false}
  motions:
    - {group: tank, kind: rotation, angle: "5 * sin(2 * pi * t / 0.2)", unit: deg, center: [0.15, 0.0]}
domain: {lo: [-0.2, -0.2], hi: [0.5, 0.4]}
time: {end: 1.0}
"""

# thin plates (parsph.fsi.thin): a 2-particle plate (thinner than 2h) with water on both sides,
# clamped at its root, so that pairs across it are culled from the first step
CASE_THIN_2D = """
case: {name: cuda_thin_2d, description: small 2D tank with water on both sides of a thin elastic plate}
dim: 2
gravity: [0.0, -9.81]
particles: {dp: 0.02, skin: 0.0}
fluid: {u_ref: 2.0, viscosity: artificial, alpha: 0.1, vem: true, hpdc: true}
fluid_blocks:
  - {name: left, lo: [0.0, 0.0], hi: [0.18, 0.2]}
  - {name: right, lo: [0.22, 0.0], hi: [0.4, 0.1]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0], hi: [0.4, 0.3]}
structures:
  - name: plate
    lo: [0.18, -0.04]
    hi: [0.22, 0.15]
    material: {model: saint_venant_kirchhoff, rho0: 1000.0, E: 1.0e6, nu: 0.3}
    hourglass: {kind: dynamic}
    clamps:
      - {lo: [0.1, -0.1], hi: [0.3, 0.0]}
time: {end: 1.0}
"""

CASE_THIN_3D = """
case: {name: cuda_thin_3d, description: small 3D tank with water on both sides of a thin elastic plate}
dim: 3
gravity: [0.0, 0.0, -9.81]
particles: {dp: 0.025, h_over_dp: 1.3, skin: 0.0}
fluid: {u_ref: 1.5, viscosity: artificial, alpha: 0.05, vem: true, hpdc: true}
fluid_blocks:
  - {name: left, lo: [0.0, 0.0, 0.0], hi: [0.1, 0.05, 0.1]}
  - {name: right, lo: [0.15, 0.0, 0.0], hi: [0.25, 0.05, 0.05]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0, 0.0], hi: [0.25, 0.05, 0.15], layers: 1}
structures:
  - name: plate
    lo: [0.1, 0.0, -0.025]
    hi: [0.15, 0.05, 0.125]
    material: {model: saint_venant_kirchhoff, rho0: 1100.0, E: 2.0e5, nu: 0.4}
    clamps:
      - {lo: [0.05, -0.1, -0.05], hi: [0.2, 0.2, 0.0]}
time: {end: 1.0}
"""

CASE_GATE = """
case: {name: cuda_gate, description: small 2D dam break through a lifted gate that is removed}
dim: 2
particles: {dp: 0.02, h_over_dp: 1.3}
fluid: {u_ref: 2.0}
fluid_blocks:
  - {name: water, lo: [0.0, 0.0], hi: [0.1, 0.2]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0], hi: [0.4, 0.3]}
  boxes:
    - {name: gate, lo: [0.1, 0.0], hi: [0.14, 0.25]}
  motions:
    - {group: gate, kind: translation, displacement: ["0", "-285.115 * t**3 + 72.305 * t**2 + 0.1463 * t"],
       until: 0.0015}
domain: {lo: [-0.1, -0.1], hi: [0.5, 0.6]}
time: {end: 1.0}
"""


# ====================================================================== the checks (subprocess)
def _rel(a, b) -> float:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        return float("inf")
    if a.size == 0:
        return 0.0
    scale = float(np.max(np.abs(b)))
    d = float(np.max(np.abs(a - b)))
    if not np.isfinite(d):
        return 0.0 if np.array_equal(a, b, equal_nan=True) else float("inf")
    return d / scale if scale > 0 else d


def _sim(yaml_path, sets):
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.simulation import Simulation

    case = load_case(Path(yaml_path), Case, list(sets))
    return Simulation(case, tempfile.mkdtemp(prefix="parsph-cuda-"))


def _case_files(tmp):
    files = {}
    for key, text in (("3d", CASE_3D), ("tank", CASE_TANK), ("gate", CASE_GATE), ("thin2d", CASE_THIN_2D),
                      ("thin3d", CASE_THIN_3D)):
        path = Path(tmp) / f"cuda_{key}.yaml"
        path.write_text(text)
        files[key] = (path, [])
    files["2d"] = (CASES / "fsi_smoke_2d.yaml", ["particles.dp=0.02", "structures[0].thin=false"])
    sys.path.insert(0, str(REPO / "tests"))
    from conftest import MOUNTED_ROLLING_TANK  # a plate carried by its rolling tank (clamped_to)

    files["mounted"] = (Path(tmp) / "cuda_mounted.yaml", [])
    files["mounted"][0].write_text(MOUNTED_ROLLING_TANK)
    return files


def kernel_checks(yaml_path, sets) -> dict:
    """Each device kernel against its CPU driver on one perturbed state: {name: max rel diff}."""
    from numba import cuda

    from parsph.boundary import walls
    from parsph.cuda import kernels as K
    from parsph.cuda.cells import DeviceCells
    from parsph.fluid import divergence, eos, wcsph
    from parsph.fsi import coupling
    from parsph.particles.fields import FLUID, SOLID, WALL
    from parsph.solid import pairs, stabilisation
    from parsph.stepping import integrator, timestep

    sim = _sim(yaml_path, list(sets) + ["fluid.vem=true", "fluid.hpdc=true"])
    s, dim, n = sim.store, sim.dim, sim.store.n_owned
    rng = np.random.default_rng(7)
    f = s.ptype == FLUID
    sol = s.ptype == SOLID
    s.v[f] += 0.2 * rng.standard_normal((f.sum(), dim))
    s.x[f] += 0.05 * sim.dp * rng.standard_normal((f.sum(), dim))
    s.rho[f] *= 1 + 0.01 * rng.standard_normal(f.sum())
    s.x[sol] += 0.01 * sim.dp * rng.standard_normal((sol.sum(), dim))
    s.v[sol] += 0.05 * rng.standard_normal((sol.sum(), dim))
    s.aw[sol] = rng.standard_normal((sol.sum(), dim))
    s.psi[f] = 0.1 * rng.standard_normal(f.sum())
    s.divu[f] = rng.standard_normal(f.sum())
    sim.dt = 1e-4
    sim.build_neighbours()
    nl = sim.nlist
    up = cuda.to_device
    out = {}
    h, a_d, c0, rho0 = sim.h, sim.a_d, sim.c0, sim.rho0
    fl, c = sim.case.fluid, sim.case
    no_slip = c.walls.slip == "no_slip"
    visc = wcsph.VISCOSITY[fl.viscosity]
    gvec = np.ascontiguousarray(sim.gvec)

    # neighbour list built on the device from the same positions
    dc = DeviceCells(sim.cells.origin, sim.cells.cs, sim.r_list, dim)
    order = dc.sort(up(s.xb), up(s.gid), n).copy_to_host()
    out["cells_order"] = 0.0 if np.array_equal(order, np.arange(n)) else float("inf")
    dc.permuted(up(sim.cells.coords), n)
    dc.build_list(up(s.xb), up(s.ptype), n)
    same = (np.array_equal(dc.start.copy_to_host(), nl.start)
            and np.array_equal(dc.nbr[: dc.n_entries].copy_to_host(), nl.nbr)
            and np.array_equal(dc.cell_start.copy_to_host(), sim.cells.cell_start))
    out["neighbour_list"] = 0.0 if same else float("inf")
    start, nbr = up(nl.start), up(nl.nbr)

    # no thin plates; the wall contact force on, with r_c = 0.99 dp so that the jittered fluid's first row has it
    zeros_plates = wcsph.no_thin_plates(s.n, dim, wall_contact=(0.99 * sim.dp, 0.1))

    def plates_cpu():
        p = zeros_plates
        return (s.aw,) + tuple(p[1:]) if p is not None else None

    def plates_dev(aw_d):
        p = zeros_plates
        return (aw_d,) + tuple(up(a) for a in p[1:6]) + tuple(p[6:])  # the arrays, then the integer modes

    # EOS (on a fresh density)
    p_c = s.p.copy()
    eos.update_fluid_pressure(s.rho, p_c, s.ptype, s.n, sim.c2, rho0)
    p_d = up(s.p.copy())
    K.launch(K.k_eos, s.n, up(s.rho), p_d, up(s.ptype), s.n, sim.c2, rho0)
    out["eos"] = _rel(p_d.copy_to_host(), p_c)
    s.p[:] = p_c

    # wall / structure extrapolation
    rho_c, pw_c, vw_c = s.rho.copy(), s.p.copy(), s.vw.copy()
    pl = plates_cpu()
    walls.extrapolate_walls(s.x, s.v, rho_c, pw_c, vw_c, s.aw, s.ptype, nl.start, nl.nbr, n, h, a_d, gvec, sim.c2,
                            rho0, no_slip, pl[6], *pl[1:6])
    rho_d, pw_d, vw_d = up(s.rho.copy()), up(s.p.copy()), up(s.vw.copy())
    aw_d = up(s.aw)
    pd = plates_dev(aw_d)
    K.launch(K.k_walls, n, up(s.x), up(s.v), rho_d, pw_d, vw_d, aw_d, up(s.ptype), start, nbr, n, h, a_d, up(gvec),
             sim.c2, rho0, no_slip, pd[6], *pd[1:6])
    out["walls"] = max(_rel(rho_d.copy_to_host(), rho_c), _rel(pw_d.copy_to_host(), pw_c),
                       _rel(vw_d.copy_to_host(), vw_c))
    s.rho[:], s.p[:], s.vw[:] = rho_c, pw_c, vw_c

    # the continuity velocity at tank floors (walls.continuity: floors, the default)
    assert sim.wall_normals and np.any(s.wn[: s.n] != 0.0)
    vc_c = np.zeros_like(s.v)
    walls.continuity_velocity(s.v, s.vw, s.wn, s.n, vc_c)
    vc_d = up(np.zeros_like(s.v))
    K.launch(K.k_continuity_velocity, s.n, up(s.v), up(s.vw), up(s.wn), s.n, vc_d)
    out["continuity_velocity"] = _rel(vc_d.copy_to_host(), vc_c)
    assert not np.array_equal(vc_c, s.v)  # the mirror acts on this state

    X, V, VC, R, P, MF, PT = (up(s.x), up(s.v), up(vc_c), up(s.rho), up(s.p), up(s.mf), up(s.ptype))
    # divergence, inner set
    div_c = np.zeros(s.n)
    divergence.velocity_divergence(s.x, vc_c, s.rho, s.mf, s.ptype, nl.start, nl.nbr, n, h, a_d, div_c)
    div_d = up(np.zeros(s.n))
    K.launch(K.k_velocity_divergence, n, X, VC, R, MF, PT, start, nbr, n, h, a_d, div_d)
    out["velocity_divergence"] = _rel(div_d.copy_to_host(), div_c)
    inner_c = np.zeros(s.n, np.int8)
    surf_c = divergence.inner_set(s.x, s.rho, s.mf, s.ptype, nl.start, nl.nbr, n, h, a_d, dim, inner_c)
    thr = divergence.DIV_R_THRESHOLD[dim]
    surf_d, inner_d = up(np.zeros(s.n, np.int8)), up(np.zeros(s.n, np.int8))
    K.launch(K.k_free_surface, n, X, R, MF, PT, start, nbr, n, h, a_d, float(thr), surf_d)
    K.launch(K.k_inner_from_surface, n, X, PT, surf_d, start, nbr, n, h, inner_d)
    out["inner_set"] = _rel(surf_d.copy_to_host(), surf_c) + _rel(inner_d.copy_to_host(), inner_c)
    assert inner_c.any() and surf_c.any()
    s.inner[:] = inner_c

    # the VEM pressure, then the fluid rates with the VEM pressure switch and the VEM and HPDC
    # accelerations of the same loop
    pv_c = np.zeros(s.n)
    divergence.vem_pressure(s.rho, s.divu, c0, sim.dt, s.ptype, n, pv_c)
    pv_d = up(np.zeros(s.n))
    K.launch(K.k_vem_pressure, n, R, up(s.divu), c0, sim.dt, PT, n, pv_d)
    out["vem_pressure"] = _rel(pv_d.copy_to_host(), pv_c)
    assert np.abs(pv_c[:n]).max() > 0 and np.abs(s.psi[:n]).max() > 0
    a_c, dr_c = np.zeros((s.n, dim)), np.zeros(s.n)
    wcsph.fluid_rates(s.x, s.v, vc_c, s.vw, s.rho, s.p, s.mf, s.ptype, nl.start, nl.nbr, n, h, a_d, gvec, c0, rho0,
                      wcsph.DIFFUSION[fl.diffusion], fl.delta, visc, fl.nu, fl.alpha, no_slip, a_c, dr_c, s.inner,
                      True, plates_cpu(), (True, True, pv_c, s.psi))
    a_d_, dr_d = up(np.zeros((s.n, dim))), up(np.zeros(s.n))
    K.launch(K.k_fluid_rates, n, X, V, VC, up(s.vw), R, P, MF, PT, start, nbr, n, h, a_d, up(gvec), c0, rho0,
             wcsph.DIFFUSION[fl.diffusion], fl.delta, visc, fl.nu, fl.alpha, no_slip, a_d_, dr_d, up(s.inner), True,
             plates_dev(aw_d), (True, True, up(pv_c), up(s.psi)))
    out["fluid_rates"] = max(_rel(a_d_.copy_to_host(), a_c), _rel(dr_d.copy_to_host(), dr_c))

    # VEM, HPDC (the separate kernels)
    acc_c = np.zeros((s.n, dim))
    divergence.vem_acceleration(s.x, s.rho, s.mf, s.ptype, pv_c, s.inner, nl.start, nl.nbr, n, h, a_d, acc_c)
    acc_d = up(np.zeros((s.n, dim)))
    K.launch(K.k_vem_acceleration, n, X, R, MF, PT, up(pv_c), up(s.inner), start, nbr, n, h, a_d, acc_d)
    out["vem_acceleration"] = _rel(acc_d.copy_to_host(), acc_c)
    acc_c = np.zeros((s.n, dim))
    divergence.hpdc_acceleration(s.x, s.rho, s.mf, s.ptype, s.psi, nl.start, nl.nbr, n, h, a_d, acc_c)
    acc_d = up(np.zeros((s.n, dim)))
    K.launch(K.k_hpdc_acceleration, n, X, R, MF, PT, up(s.psi), start, nbr, n, h, a_d, acc_d)
    out["hpdc_acceleration"] = _rel(acc_d.copy_to_host(), acc_c)
    dp_c = np.zeros(s.n)
    divergence.hpdc_rate(s.psi, div_c, s.p, s.rho, s.ptype, n, c0, fl.hpdc_kp, h, dp_c)
    dp_d = up(np.zeros(s.n))
    K.launch(K.k_hpdc_rate, n, up(s.psi), up(div_c), P, R, PT, n, c0, fl.hpdc_kp, h, dp_d)
    out["hpdc_rate"] = _rel(dp_d.copy_to_host(), dp_c)

    # coupling force on the structure
    fs_c = np.zeros((s.n, dim))
    coupling.structure_force(s.x, s.v, s.vw, s.rho, s.p, s.mf, s.m, s.ptype, nl.start, nl.nbr, n, h, a_d, c0, visc,
                             fl.nu, fl.alpha, no_slip, s.inner, True, pv_c, True, s.psi, True, fs_c, rho0, gvec,
                             plates_cpu())
    fs_d = up(np.zeros((s.n, dim)))
    K.launch(K.k_structure_force, n, X, V, up(s.vw), R, P, MF, up(s.m), PT, start, nbr, n, h, a_d, c0, visc, fl.nu,
             fl.alpha, no_slip, up(s.inner), True, up(pv_c), True, up(s.psi), True, fs_d, rho0, up(gvec),
             plates_dev(aw_d))
    assert np.abs(fs_c[sol]).max() > 0
    out["structure_force"] = _rel(fs_d.copy_to_host(), fs_c)

    # structure: the fused passes of solid.pairs, DHGC, hourglass and RS bodies
    rel = 0.0
    for b in sim.bodies.list:
        m, t, ref = b.n_own, b.pairs, b.ref
        xc = np.ascontiguousarray(s.x[b.idx])
        vc = np.ascontiguousarray(s.v[b.idx])
        for model in (0, 1):  # SVK and neo-Hookean
            cpu = [np.empty((m, dim, dim)) for _ in range(3)] + [np.empty(m), np.empty((m, dim, dim)), np.empty(m)]
            pairs.first_all(xc, ref.X, ref.start, ref.nbr, t.gi, t.we, t.den, b.lama, b.mua, model, b.rho0a, *cpu)
            dev = [up(np.zeros_like(a)) for a in cpu]
            K.launch(K.k_first, m, up(xc), up(ref.X), up(ref.start), up(ref.nbr), up(t.gi), up(t.we), up(t.den),
                     up(b.lama), up(b.mua), model, up(b.rho0a), *dev, m)
            rel = max(rel, max(_rel(d.copy_to_host(), a) for d, a in zip(dev, cpu)))
        F, S, Pk, herr, B, rho = cpu
        alpha = 0.5 + rng.random(m)
        fixed = s.fixed[b.idx].astype(np.bool_)
        acc = np.empty((m, dim))
        pairs.second_all(xc, vc, ref.X, ref.start, ref.nbr, t.ga, t.gj, t.wh, t.fr, Pk, F, alpha, B, rho, b.rho0, b.E,
                         b.c_p, True, True, fixed, acc)
        acc_d = up(np.zeros((m, dim)))
        K.launch(K.k_second, m, up(xc), up(vc), up(ref.X), up(ref.start), up(ref.nbr), up(t.ga), up(t.gj), up(t.wh),
                 up(t.fr), up(Pk), up(F), up(alpha), up(B), up(rho), b.rho0, b.E, b.c_p, True, True, up(fixed), acc_d,
                 m)
        rel = max(rel, _rel(acc_d.copy_to_host(), acc))
        out["pairs_first_second"] = rel
        hist = np.ascontiguousarray(rng.random((stabilisation.DHGC_N, m)))
        err = herr + 1e-5
        al_c = np.empty(m)
        h_c = hist.copy()
        stabilisation._dhgc_all(err, h_c, 13, stabilisation.DHGC_ALPHA_MIN, stabilisation.DHGC_ALPHA_MAX,
                                stabilisation.DHGC_E_FLOOR, True, al_c)
        al_d, h_d = up(np.zeros(m)), up(hist)
        K.launch(K.k_dhgc, m, up(err), h_d, 13, stabilisation.DHGC_ALPHA_MIN, stabilisation.DHGC_ALPHA_MAX,
                 stabilisation.DHGC_E_FLOOR, True, al_d, m)
        out["dhgc"] = max(_rel(al_d.copy_to_host(), al_c), _rel(h_d.copy_to_host(), h_c))
        X0, V0 = ref.X, ref.V0
        ha_c = np.empty((m, dim))
        stabilisation._hourglass_all(xc, X0, V0, b.rho0a, ref.start, ref.nbr, h, ref.a_d, F, alpha, np.full(m, b.E),
                                     fixed, ha_c)
        ha_d = up(np.zeros((m, dim)))
        K.launch(K.k_hourglass, m, up(xc), up(X0), up(V0), up(b.rho0a), up(ref.start), up(ref.nbr), h, ref.a_d,
                 up(F), up(alpha), up(np.full(m, b.E)), up(fixed), ha_d, m)
        rs_c = np.empty((m, dim))
        stabilisation._rs_all(xc, vc, X0, V0, b.rho0a, ref.start, ref.nbr, h, ref.a_d, B, rho, b.c_p, True, fixed,
                              rs_c)
        rs_d = up(np.zeros((m, dim)))
        K.launch(K.k_rs, m, up(xc), up(vc), up(X0), up(V0), up(b.rho0a), up(ref.start), up(ref.nbr), h, ref.a_d,
                 up(B), up(rho), b.c_p, True, up(fixed), rs_d, m)
        out["hourglass_rs"] = max(_rel(ha_d.copy_to_host(), ha_c), _rel(rs_d.copy_to_host(), rs_c))

    # integrator, predictor and corrector (both, fluid only, rows)
    rel = 0.0
    s.a[:] = rng.standard_normal((s.n, dim))
    s.drho[:] = rng.standard_normal(s.n)
    for which in (integrator.BOTH, integrator.FLUID_ONLY):
        arrs = [a.copy() for a in (s.x, s.v, s.rho, s.x0, s.v0, s.rho0)]
        devs = [up(a) for a in arrs]
        integrator.save_start(*arrs, n, s.ptype, s.fixed, which)
        integrator.predict(*arrs, s.a, s.drho, s.ptype, s.fixed, n, 1e-3, which)
        integrator.correct(*arrs, s.a, s.drho, s.ptype, s.fixed, n, 1e-3, which)
        A, DR, FX = up(s.a), up(s.drho), up(s.fixed)
        K.launch(K.k_save_start, n, *devs, n, PT, FX, which)
        K.launch(K.k_predict, n, *devs, A, DR, PT, FX, n, 0.5 * 1e-3, which)
        K.launch(K.k_correct, n, *devs, A, DR, PT, FX, n, 1e-3, 0.5 * 1e-3, which)
        rel = max(rel, max(_rel(d.copy_to_host(), a) for d, a in zip(devs, arrs)))
    rows = np.flatnonzero(sol)
    arrs = [a.copy() for a in (s.x, s.v, s.x0, s.v0)]
    devs = [up(a) for a in arrs]
    integrator.save_rows(*arrs, rows)
    integrator.drift_rows(arrs[0], arrs[2], arrs[3], s.fixed, rows, 1e-4)
    integrator.correct_rows(*arrs, s.a, s.fixed, rows, 1e-4)
    R_ = up(rows.astype(np.int64))
    K.launch(K.k_save_rows, len(rows), *devs, R_, len(rows))
    K.launch(K.k_drift_rows, len(rows), devs[0], devs[2], devs[3], up(s.fixed), R_, 0.5 * 1e-4, len(rows))
    K.launch(K.k_correct_rows, len(rows), *devs, up(s.a), up(s.fixed), R_, 1e-4, 0.5 * 1e-4, len(rows))
    out["integrator"] = max(rel, max(_rel(d.copy_to_host(), a) for d, a in zip(devs, arrs)))

    # prescribed rigid motion (Motion.apply against k_rigid_motion), rows chosen by a gid range;
    # a rotation exercises R, omega and alpha (the translation rates are plain additions)
    from parsph.boundary.motion import Motion

    rot = Motion("rotation", dim, angle="0.3 * sin(7 * t) + 0.5 * t**2", center=s.x[0] + 0.01,
                 axis=(1.0, 2.0, 2.0) if dim == 3 else None)
    lo, hi = int(s.gid.min()) + 5, int(s.gid.max()) - 5
    rows = np.flatnonzero((s.gid >= lo) & (s.gid < hi))
    Xr = s.x + 0.1 * rng.standard_normal((s.n, dim))
    fields = [rng.standard_normal((s.n, dim)) for _ in range(3)]  # x, v, aw: untouched outside the range
    cpu = [f.copy() for f in fields]
    moved = [np.empty((rows.size, dim)) for _ in range(3)]
    rot.apply(Xr[rows], 0.37, *moved)
    for f, m in zip(cpu, moved):
        f[rows] = m
    devs = [up(f) for f in fields]
    K.launch(K.k_rigid_motion, s.n, up(s.gid), up(Xr), lo, hi, rot.frame(0.37), s.n, *devs)
    out["rigid_motion"] = max(_rel(d.copy_to_host(), c) for d, c in zip(devs, cpu))

    # tank-face guard (walls.guard): a unit tank with 4 layers of 0.01, open top, particles around its faces
    from parsph.boundary import guard

    rows_f = []
    for a in range(dim):
        for side, c in ((1.0, 0.0), (-1.0, 1.0)):
            if not (side < 0 and a == dim - 1):
                rows_f.append([a, side, c, 0.02] + [-0.04, 1.04] * dim + [-np.inf, np.inf] * (3 - dim))
    faces = np.asarray(rows_f)
    m = 400
    gx = rng.uniform(-0.05, 1.05, (m, dim))
    gv = rng.standard_normal((m, dim))
    gp = np.where(rng.random(m) < 0.9, FLUID, WALL).astype(s.ptype.dtype)
    cx, cv = gx.copy(), gv.copy()
    hits = guard.guard(cx, cv, gp, m, faces)
    dx, dv, cnt = up(gx.copy()), up(gv.copy()), up(np.zeros(1, np.int64))
    K.launch(K.k_guard, m, dx, dv, up(gp), m, up(faces), cnt)
    assert hits > 0 and int(cnt.copy_to_host()[0]) == hits, (hits, cnt.copy_to_host())
    out["guard"] = max(_rel(dx.copy_to_host(), cx), _rel(dv.copy_to_host(), cv))

    # time-step reductions
    from parsph.cuda.driver import device_max

    vmax, amax = timestep.fluid_extremes(s.v, s.a, s.ptype, n)
    s1, s2 = up(np.zeros(n)), up(np.zeros(n))
    K.launch(K.k_fluid_extremes, n, V, up(s.a), PT, n, s1, s2)
    out["fluid_extremes"] = max(_rel(np.sqrt(device_max(s1, n)), vmax), _rel(np.sqrt(device_max(s2, n)), amax))

    # halo refresh staged through host buffers (driver.DeviceHalo: k_pack, Halo._swap, k_unpack)
    # against the CPU's Halo.refresh (exchange._pack/_unpack), both through a loop-back swap (what
    # goes to the right comes back from the left): the buffer layout, the int8 conversion and the
    # ghost rows of the typed lists. The int8 field comes first, so that the PTX check below
    # compiles the converting variant of both kernels.
    from parsph.cuda.driver import DeviceHalo
    from parsph.parallel.exchange import Halo

    names = ("surface", "x", "F", "rho")
    fm = s.ptype == FLUID  # (f was reused above)
    fr = np.flatnonzero(fm[:n])
    lists = (fr[:7], fr[7:12], fr[-5:], fr[-12:-5])  # send left, send right, ghosts from the left, from the right
    halo = Halo(sim.comm, sim.slabs, sim.r_list)
    halo.size = 2
    halo.typed = {FLUID: lists}

    def loop_back(to_left, to_right, n_from_left, n_from_right, phase):
        assert (len(to_right), len(to_left)) == (n_from_left, n_from_right)
        return to_right.copy(), to_left.copy()

    halo._swap = loop_back
    s.surface[fm] = rng.integers(0, 2, fm.sum())
    s.F[fm] = rng.standard_normal((fm.sum(), dim, dim))
    dev = {k: up(np.ascontiguousarray(s.arrays[k])) for k in names}
    DeviceHalo(halo, s, []).refresh([dev[k] for k in names], FLUID)
    x_before = s.x.copy()
    halo.refresh(s, names, FLUID)
    # not vacuous: the ghosts from the left took what went to the right, which differed
    assert np.array_equal(s.x[lists[2]], x_before[lists[1]])
    assert not np.array_equal(x_before[lists[2]], x_before[lists[1]])
    out["halo_refresh"] = max(_rel(dev[k].copy_to_host(), s.arrays[k]) for k in names)
    return out


def thin_kernel_checks(yaml_path, sets) -> dict:
    """The thin-plate kernels (fsi.thin: plate geometry, cell flags, culling) against the CPU on a
    perturbed state: {name: max rel diff} (0 = bitwise), and the numbers that make the
    comparison able to fail (pairs culled, a row whose candidates exceed the small buffer)."""
    from numba import cuda

    from parsph.cuda import kernels as K
    from parsph.cuda.cells import DeviceCells
    from parsph.cuda.driver import cull_list
    from parsph.fsi import thin
    from parsph.particles.fields import FLUID, SOLID

    # contact radius 0.99 dp: the perturbed fluid beside the plate comes inside it (fluid.wcsph)
    sim = _sim(yaml_path, list(sets) + ["fsi.contact_radius=0.99"])
    assert sim.thin, "the case has no thin plate"
    s, dim = sim.store, sim.dim
    rng = np.random.default_rng(11)
    f = s.ptype == FLUID
    sol = s.ptype == SOLID
    s.x[f] += 0.1 * sim.dp * rng.standard_normal((f.sum(), dim))
    s.x[sol] += 0.05 * sim.dp * rng.standard_normal((sol.sum(), dim))
    sim.build_neighbours()
    s, n, nl, up = sim.store, sim.store.n_owned, sim.nlist, cuda.to_device
    out = {}
    # plate geometry from a perturbed F; one thin row with det F < 0 takes F = I
    rows = np.flatnonzero((s.ptype[:n] == SOLID) & (s.tT[:n] > 0))
    s.F[rows] = np.eye(dim) + 0.2 * rng.standard_normal((len(rows), dim, dim))
    s.F[rows[0]] = np.diag([-1.0] + [1.0] * (dim - 1))  # det F = -1
    tn_c, tm_c = np.zeros((s.n, dim)), np.zeros((s.n, dim))
    thin.plate_geometry(s.x, s.F, s.body, s.ptype, s.tT, s.td0, sim.thin_axes, n, tn_c, tm_c)
    tn_d, tm_d = up(np.zeros((s.n, dim))), up(np.zeros((s.n, dim)))
    X, PT, TT = up(s.x), up(s.ptype), up(s.tT)
    for b in sim.bodies.list:  # per body, compact rows as the stepper launches them
        idx = np.ascontiguousarray(b.idx[: b.n_own].astype(np.int64))
        K.launch(K.k_plate, len(idx), up(idx), up(np.ascontiguousarray(s.F[idx])), int(sim.thin_axes[b.index]), X, PT,
                 TT, up(s.td0), tn_d, tm_d, len(idx))
    out["plate_geometry"] = max(_rel(tn_d.copy_to_host(), tn_c), _rel(tm_d.copy_to_host(), tm_c))
    out["identity_normal"] = float(np.abs(tn_c[rows[0]] - np.eye(dim)[sim.thin[0][1]]).max())
    s.tn[:], s.tm[:] = tn_c, tm_c  # a geometry off the lattice: more pairs cross, at odd angles
    cs_c, cn_c = thin.cull(s.x, s.gid, s.ptype, s.tT, s.tn, s.tm, nl.start, nl.nbr, n, sim.h, sim.dp, sim.cells)
    out["culled_pairs"] = int(len(nl.nbr) - len(cn_c))
    # the cell list and the full list on the device (as the stepper's, one rank: the store is in
    # cell order), the flags of the thin-plate cells, then the stepper's culling (driver.cull_list)
    dc = DeviceCells(sim.cells.origin, sim.cells.cs, sim.r_list, dim)
    dc.sort(up(s.xb), up(s.gid), n)
    dc.permuted(up(sim.cells.coords), n)
    dc.load_list(nl.start, nl.nbr)
    flag = up(np.zeros(dc.ntot, np.int8))
    K.launch(K.k_thin_cells, n, dc.coords, PT, TT, dc.cmin, dc.ncell, flag, n)
    flag_c = thin._thin_cells(sim.cells.coords, s.ptype, s.tT, sim.cells.cmin, sim.cells.ncell, dc.ntot)
    out["thin_cells"] = 0.0 if np.array_equal(flag.copy_to_host(), flag_c) else float("inf")
    r2max, r2tan = thin.cull_radii(sim.h, sim.dp, dim)
    counts = np.zeros(n, np.int64)
    for i in np.flatnonzero(s.ptype[:n] != SOLID):  # the most candidates a row has
        counts[i] = thin._candidates(i, -1, s.x, s.gid, s.ptype, s.tT, s.tn, s.tm, sim.cells.coords, sim.cells.order,
                                     sim.cells.cell_start, sim.cells.cmin, sim.cells.ncell, flag_c, r2max, r2tan,
                                     np.empty(0, np.int64), 0)
    out["max_candidates"] = int(counts.max())
    for name, cap in (("cull", K.CULL_CAP), ("cull_search_again", 1)):
        cnbr = cuda.device_array(max(1, len(nl.nbr)), dtype=np.int32)
        cstart, total = cull_list(X, up(s.gid), PT, TT, up(s.tn), up(s.tm), dc, n, sim.h, sim.dp, cnbr, cap)
        cs_d = cstart.copy_to_host()
        same = total == cs_d[-1] and np.array_equal(cs_d, cs_c) and np.array_equal(cnbr.copy_to_host()[:total], cn_c)
        out[name] = 0.0 if same else float("inf")

    # fluid rates and coupling force over the culled list: one-sided boundary, copies, contact
    from parsph.fluid import wcsph
    from parsph.fsi import coupling

    sim.dt = 1e-4
    sim.fluid_rates()  # the CPU's extrapolation, plate geometry and culled list
    s, fl = sim.store, sim.case.fluid
    cs, cn = sim.fluid_lists
    pl = sim.plates()
    rc = pl[8]
    out["contact_pairs"] = int(sum(1 for i in np.flatnonzero(s.ptype[:n] == FLUID) for j in cn[cs[i]:cs[i + 1]]
                                   if s.tT[j] > 0 and np.sqrt(((s.x[i] - s.x[j]) ** 2).sum()) < rc))
    diff, visc = wcsph.DIFFUSION[fl.diffusion], wcsph.VISCOSITY[fl.viscosity]
    no_slip = sim.case.walls.slip == "no_slip"
    a_c, dr_c, fs_c = np.zeros((s.n, dim)), np.zeros(s.n), np.zeros((s.n, dim))
    wcsph.fluid_rates(s.x, s.v, s.v, s.vw, s.rho, s.p, s.mf, s.ptype, cs, cn, n, sim.h, sim.a_d, sim.gvec, sim.c0,
                      sim.rho0, diff, fl.delta, visc, fl.nu, fl.alpha, no_slip, a_c, dr_c, s.inner, True, pl,
                      (True, True, s.pvem, s.psi))
    coupling.structure_force(s.x, s.v, s.vw, s.rho, s.p, s.mf, s.m, s.ptype, cs, cn, n, sim.h, sim.a_d, sim.c0, visc,
                             fl.nu, fl.alpha, no_slip, s.inner, True, s.pvem, True, s.psi, True, fs_c, sim.rho0,
                             sim.gvec, pl)
    pl_d = tuple(up(np.ascontiguousarray(a)) for a in pl[:6]) + tuple(pl[6:])
    X, V, VW, R, P, G = up(s.x), up(s.v), up(s.vw), up(s.rho), up(s.p), up(np.ascontiguousarray(sim.gvec))
    CS, CN, PT, IN = up(cs), up(cn), up(s.ptype), up(s.inner)
    a_d, dr_d, fs_d = up(np.zeros((s.n, dim))), up(np.zeros(s.n)), up(np.zeros((s.n, dim)))
    K.launch(K.k_fluid_rates, n, X, V, V, VW, R, P, up(s.mf), PT, CS, CN, n, sim.h, sim.a_d, G, sim.c0, sim.rho0, diff,
             fl.delta, visc, fl.nu, fl.alpha, no_slip, a_d, dr_d, IN, True, pl_d, (True, True, up(s.pvem), up(s.psi)))
    K.launch(K.k_structure_force, n, X, V, VW, R, P, up(s.mf), up(s.m), PT, CS, CN, n, sim.h, sim.a_d, sim.c0, visc,
             fl.nu, fl.alpha, no_slip, IN, True, up(s.pvem), True, up(s.psi), True, fs_d, sim.rho0, G, pl_d)
    out["thin_fluid_rates"] = max(_rel(a_d.copy_to_host(), a_c), _rel(dr_d.copy_to_host(), dr_c))
    out["thin_structure_force"] = _rel(fs_d.copy_to_host(), fs_c)
    return out


def stepper_check(yaml_path, sets, steps) -> dict:
    """CPU Simulation and DeviceStepper side by side for ``steps`` steps: {field: max rel diff}."""
    from parsph.cuda.driver import DeviceStepper

    cpu = _sim(yaml_path, sets)
    gpu = _sim(yaml_path, sets)
    st = DeviceStepper.from_simulation(gpu)
    n0 = cpu.store.n
    frozen = None
    if cpu.motions:  # the same run with the walls held at their t = 0 pose (and no removal)
        frozen = _sim(yaml_path, sets)
        frozen.motions = []
        frozen.mounted = []
    for _ in range(steps):
        cpu.advance()
        st.advance()
        if frozen is not None:
            frozen.advance()
    st.download(gpu)
    assert np.array_equal(cpu.store.gid, gpu.store.gid), "memory order differs"
    out = {f: _rel(gpu.store.arrays[f], cpu.store.arrays[f]) for f in ("x", "v", "rho", "p", "a")}
    if cpu.bodies:
        out.update({f: _rel(gpu.store.arrays[f], cpu.store.arrays[f]) for f in ("afsi", "F", "pk1", "alpha")})
    if cpu.thin:  # the plate geometry and the per-side boundary values, and the pairs culled
        out.update({f: _rel(gpu.store.arrays[f], cpu.store.arrays[f]) for f in ("tn", "tm", "psd", "vwsd")})
        out["culled"] = [int(cpu.culled), int(gpu.culled)]
    out["t"] = _rel(gpu.t, cpu.t)
    out["builds_equal"] = 0.0 if gpu.builds == cpu.builds else float("inf")
    out["list_equal"] = 0.0 if np.array_equal(gpu.nlist.nbr, cpu.nlist.nbr) else float("inf")
    out["bitwise_x"] = bool(np.array_equal(gpu.store.x, cpu.store.x))
    out["n"] = int(cpu.store.n)
    out["builds"] = int(cpu.builds)
    if frozen is not None:
        out["removed"] = [n0 - int(cpu.store.n), n0 - int(gpu.store.n)]
        out["x_without_motion"] = _rel(_fluid_by_gid(frozen, "x"), _fluid_by_gid(cpu, "x"))
        if cpu.bodies:
            from parsph.particles.fields import SOLID

            out["solid_x_without_motion"] = _rel(_fluid_by_gid(frozen, "x", SOLID), _fluid_by_gid(cpu, "x", SOLID))
    return out


def _fluid_by_gid(sim, field, ptype=0):
    """``field`` of the owned fluid rows (or of another set) in gid order."""
    s = sim.store
    rows = np.flatnonzero(s.ptype[: s.n_owned] == ptype)
    return s.arrays[field][rows[np.argsort(s.gid[rows])]]


STEPPER_RUNS = {
    # name: (case key or file, extra sets, steps)
    "fluid_2d": ("smoke", ["particles.dp=0.04", "particles.skin=0.0"], 2),
    "fsi_2d_subcycled_vem_hpdc_dhgc": ("2d", ["particles.skin=0.0", "fluid.vem=true", "fluid.hpdc=true",
                                              "structures[0].hourglass.kind=dynamic"], 2),
    "fsi_2d_single_rate": ("2d", ["fsi.subcycling=false"], 2),
    "fsi_3d_subcycled": ("3d", ["particles.skin=0.0"], 2),
    # thin plates (parsph.fsi.thin): culled lists, one-sided boundary, sub-cycled, VEM + HPDC
    "thin_plate_2d": ("thin2d", [], 2),
    "thin_plate_3d": ("thin3d", [], 2),
    # a run without fluid: one structure evaluation per step (Simulation._advance_structures)
    "structure_2d": ("cantilever", ["particles.dp=0.005"], 2),
    # mirror clamps (bodies.Bodies): images, their zero stress and the force they pass back
    "structure_2d_mirror": ("cantilever", ["particles.dp=0.005", "structures[0].clamp_nodes=mirror"], 2),
}
MOTION_RUNS = {
    "rolling_tank_2d": ("tank", [], 10),
    "gate_removed_2d": ("gate", [], 9),
    # carried clamps (structures[k].clamped_to) at every sub-stage: E / 10 keeps it to ~10 sub-steps
    "mounted_plate_2d": ("mounted", ["structures[0].material.E=2e7"], 3),
}


def _desc(a):
    """JSON description of a kernel argument's numba type (for the PTX compilation check)."""
    if isinstance(a, tuple):
        return ["tuple", [_desc(x) for x in a]]
    a = getattr(a, "_ary", a)  # simulator device array -> its numpy array
    if isinstance(a, np.ndarray):
        return ["array", a.dtype.str, a.ndim]
    if isinstance(a, (bool, np.bool_)):
        return ["bool"]
    if isinstance(a, (int, np.integer)):
        return ["int64"]
    if isinstance(a, (float, np.floating)):
        return ["float64"]
    raise TypeError(f"kernel argument of type {type(a)}")


def _record_launches(sigs):
    """Wrap parsph.cuda's launch helper: remember each kernel's argument types."""
    from parsph.cuda import cells, driver, kernels

    orig = kernels.launch

    def launch(kernel, n, *args):
        fn = kernel.py_func
        sigs.setdefault(f"{fn.__module__}:{fn.__name__}", json.dumps([_desc(a) for a in args]))
        return orig(kernel, n, *args)

    kernels.launch = launch
    cells.launch = launch
    _ = driver


def _numba_type(d):
    from numba import types
    from numba.np.numpy_support import from_dtype

    if d[0] == "tuple":
        return types.BaseTuple.from_types([_numba_type(x) for x in d[1]])
    if d[0] == "array":
        return types.Array(from_dtype(np.dtype(d[1])), d[2], "C")
    return {"bool": types.boolean, "int64": types.int64, "float64": types.float64}[d[0]]


def ptx_check(sigs: dict) -> dict:
    """Compile every recorded kernel for the CUDA target (PTX, sm_90) without a GPU: NVVM and NVRTC
    from pip (cuda-toolkit[nvvm,nvrtc]). {kernel: "ok" | error}, plus whether any fused
    multiply-add (fma.rn.f64) was emitted (it must not be: parsph.cuda.kernels.NO_FMA)."""
    import importlib

    from numba import cuda

    def probe(a, n):
        i = cuda.grid(1)
        if i < n:
            a[i] = a[i] * a[i] + 1.0

    from numba import float64, int64

    try:
        ptx, _ = cuda.compile_ptx(probe, (float64[:], int64), cc=(9, 0))
    except Exception as e:  # no NVVM / NVRTC here
        return {"available": False, "reason": f"{type(e).__name__}: {str(e)[:200]}"}
    # device functions are compiled for the current device's compute capability: without a
    # GPU, name one (sm_90, an H100) to the dispatcher (test-only; no context is created)
    from numba.cuda import dispatcher

    class _Device:
        compute_capability = (9, 0)

    dispatcher.get_current_device = lambda: _Device()
    importlib.import_module("parsph.cuda.kernels")
    res = {"available": True, "kernels": {}, "fma": []}
    for key, js in sorted(sigs.items()):
        mod, name = key.split(":")
        kern = getattr(importlib.import_module(mod), name)
        sig = tuple(_numba_type(d) for d in json.loads(js))
        try:
            ptx, _ = cuda.compile_ptx(kern.py_func, sig, cc=(9, 0))
            res["kernels"][key] = "ok"
            if "fma.rn.f64" in ptx:
                res["fma"].append(key)
        except Exception as e:
            res["kernels"][key] = f"{type(e).__name__}: {str(e)[:400]}"
    return res


KERNEL_CHECKS = {"2d": kernel_checks, "3d": kernel_checks, "thin2d": thin_kernel_checks,
                 "thin3d": thin_kernel_checks}
# Two subprocesses side by side (CI has two cores), balanced by the jobs' times in one process
# with a cold numba cache (s, 2026-12-24): 117 + 3 + 20 + 32 + 14 + 33 + 2 + 4 = 225 against
# 37 + 109 + 50 + 26 + 21 + 14 + 21 = 278 (warm: 43 against 88). One process for all of it took
# 500 s cold, close to pytest's 600 s per test, and CI ran past it; the two shards, cold, were
# done after 199 and 244 s of wall time with the blocks run in turn (each compiles the kernels it
# shares with the other).
SHARDS = (
    ("kernels:2d", "kernels:3d", "fluid_2d", "fsi_2d_subcycled_vem_hpdc_dhgc", "fsi_2d_single_rate",
     "fsi_3d_subcycled", "structure_2d", "structure_2d_mirror"),
    ("kernels:thin2d", "kernels:thin3d", "thin_plate_2d", "thin_plate_3d", *MOTION_RUNS),
)


def main(path_out, jobs):
    """Run the named checks (``kernels:<key>`` or a stepper / motion run) and write their JSON
    report: results, wall seconds and the launched kernels' signatures."""
    res = {"kernels": {}, "stepper": {}, "seconds": {}, "signatures": {}}
    _record_launches(res["signatures"])
    runs = {**STEPPER_RUNS, **MOTION_RUNS}
    with tempfile.TemporaryDirectory() as tmp:
        files = _case_files(tmp)
        files["smoke"] = (CASES / "smoke_2d.yaml", [])
        files["cantilever"] = (CASES / "cantilever_plate_2d.yaml", [])
        for job in jobs:
            t0 = time.perf_counter()
            if job.startswith("kernels:"):
                key = job.split(":", 1)[1]
                yaml_path, sets = files[key]
                try:
                    res["kernels"][key] = KERNEL_CHECKS[key](yaml_path, sets)
                except Exception as e:  # reported, the tests fail with the message
                    res["kernels"][key] = {"error": f"{type(e).__name__}: {e}"}
                seconds_key = f"kernels_{key}"
            else:
                key, extra, steps = runs[job]
                yaml_path, sets = files[key]
                try:
                    res["stepper"][job] = stepper_check(yaml_path, list(sets) + extra, steps)
                except Exception as e:
                    res["stepper"][job] = {"error": f"{type(e).__name__}: {e}"}
                seconds_key = job
            res["seconds"][seconds_key] = time.perf_counter() - t0
            # progress in the shard's log: a test that times out waiting shows how far it got
            print(f"{job}: {res['seconds'][seconds_key]:.1f} s", flush=True)
    Path(path_out).write_text(json.dumps(res, indent=1))


# Seconds a shard may take from its start. Cold, here, they take 199 and 244 s (2026-12-24, the
# simulator's blocks run in turn: parsph.cuda.kernels.sequential_simulator_blocks). Under the
# simulator's own polling loop shard 1 ran past 1500 s in CI and 600 s here (kernels:thin3d,
# every block thread waiting for the GIL). The tests that wait carry a timeout above this, and a
# shard past it fails the waiting test with its log (which job it was on, what each finished job took)
SHARD_SECONDS = 1500


class _ShardedChecks:
    """The shards of SHARDS started at once as subprocesses (the simulator needs its own
    interpreter); ``get(job)`` waits only for the shard that holds ``job``, at most until
    SHARD_SECONDS after the shards started."""

    def __init__(self, tmp: Path):
        env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", PYTHONPATH=str(REPO))
        env.setdefault("NUMBA_CACHE_DIR", str(REPO / ".numba_cache"))
        env.setdefault("NUMBA_NUM_THREADS", "1")  # one core per shard
        self.tmp, self.reports, self.procs = tmp, {}, []
        self.started = time.monotonic()
        for i, jobs in enumerate(SHARDS):
            log = open(tmp / f"shard{i}.log", "w")
            self.procs.append(subprocess.Popen([sys.executable, __file__, str(tmp / f"shard{i}.json"), *jobs],
                                               env=env, stdout=log, stderr=subprocess.STDOUT))
            log.close()

    def shard(self, i: int) -> dict:
        if i not in self.reports:
            left = self.started + SHARD_SECONDS - time.monotonic()
            try:
                rc = self.procs[i].wait(timeout=max(left, 1.0))
            except subprocess.TimeoutExpired:
                rc = None
            log = (self.tmp / f"shard{i}.log").read_text()
            assert rc is not None, (f"simulator checks (shard {i}, jobs {SHARDS[i]}) still running {SHARD_SECONDS} s "
                                    f"after they started; finished so far:\n{log[-4000:]}")
            assert rc == 0, f"simulator checks (shard {i}) failed:\n{log[-8000:]}"
            self.reports[i] = json.loads((self.tmp / f"shard{i}.json").read_text())
        return self.reports[i]

    def get(self, job: str) -> dict:
        i = next(i for i, jobs in enumerate(SHARDS) if job in jobs)
        rep = self.shard(i)
        return rep["kernels"][job.split(":", 1)[1]] if job.startswith("kernels:") else rep["stepper"][job]

    def merged(self) -> dict:
        out = {"kernels": {}, "stepper": {}, "seconds": {}, "signatures": {}}
        for i in range(len(SHARDS)):
            for k, v in self.shard(i).items():
                out[k].update(v)
        return out

    def close(self):
        for p in self.procs:
            if p.poll() is None:
                p.kill()
                p.wait()


# ====================================================================== pytest side
if __name__ != "__main__":
    import pytest

    pytest.importorskip("numba_cuda", reason="numba-cuda is not installed (pip install numba-cuda, extra 'gpu')")

    # the tests that wait for a shard: pytest's timeout above the shards' own (SHARD_SECONDS)
    waits = pytest.mark.timeout(SHARD_SECONDS + 60)

    @pytest.fixture(scope="module")
    def checks(tmp_path_factory):
        sharded = _ShardedChecks(tmp_path_factory.mktemp("cuda"))
        yield sharded
        sharded.close()

    @waits
    @pytest.mark.parametrize("dim", ["2d", "3d"])
    def test_device_kernels_equal_cpu(checks, dim):
        res = checks.get(f"kernels:{dim}")
        assert "error" not in res, res.get("error")
        expected = {"neighbour_list", "cells_order", "eos", "walls", "continuity_velocity", "velocity_divergence", "inner_set", "fluid_rates",
                    "vem_pressure", "vem_acceleration", "hpdc_acceleration", "hpdc_rate", "structure_force",
                    "pairs_first_second", "dhgc", "hourglass_rs", "integrator", "fluid_extremes", "rigid_motion",
                    "halo_refresh", "guard"}
        assert expected <= set(res), sorted(expected - set(res))
        bad = {k: v for k, v in res.items() if not v <= TOL}
        assert not bad, f"device kernels differ from the CPU ({dim}): {bad}"

    @waits
    @pytest.mark.parametrize("name", list(STEPPER_RUNS) + list(MOTION_RUNS))
    def test_device_stepper_equals_cpu(checks, name):
        res = checks.get(name)
        assert "error" not in res, res.get("error")
        for k in ("x", "v", "rho", "p", "a", "t"):
            assert res[k] <= TOL, f"{name}: {k} differs by {res[k]:.3e} (relative)"
        assert res["builds_equal"] == 0.0 and res["list_equal"] == 0.0, res
        for k in ("afsi", "F", "pk1", "alpha", "tn", "tm", "psd", "vwsd"):
            if k in res:
                assert res[k] <= TOL, f"{name}: {k} differs by {res[k]:.3e}"
        if name.startswith("thin_plate"):  # the culling ran and dropped the same pairs
            assert res["culled"][0] == res["culled"][1] > 0, res["culled"]

    @waits
    @pytest.mark.parametrize("dim", ["thin2d", "thin3d"])
    def test_thin_plate_kernels_equal_cpu(checks, dim):
        """Plate geometry, cell flags and the culled list on the device are the CPU's exactly, with
        the candidates in the local buffer and with a buffer of one (every row with two or more
        candidates takes the search-again branch), and so are the fluid rates and the coupling
        force over the culled list (one-sided boundary, copies, contact force); not vacuous: pairs
        are culled, rows have many candidates, fluid particles are inside the contact radius, and
        the det F <= 0 row got the reference normal."""
        res = checks.get(f"kernels:{dim}")
        assert "error" not in res, res.get("error")
        for k in ("plate_geometry", "thin_cells", "cull", "cull_search_again", "thin_fluid_rates",
                  "thin_structure_force"):
            assert res[k] <= TOL, f"{dim}: {k} differs ({res[k]})"
        assert res["culled_pairs"] > 0 and res["max_candidates"] > 1 and res["contact_pairs"] > 0, res
        assert res["identity_normal"] < 1e-15, res

    @waits
    @pytest.mark.parametrize("name", list(MOTION_RUNS))
    def test_device_wall_motion_is_the_cpu_motion(checks, name):
        """walls.motions on the device (test_device_stepper_equals_cpu compares the fields): the
        moving walls change the fluid far beyond the tolerance (the CPU run with the motions off
        differs), and the gate is removed, on both backends, within the run."""
        res = checks.get(name)
        assert "error" not in res, res.get("error")
        moved = res["solid_x_without_motion"] if name == "mounted_plate_2d" else res["x_without_motion"]
        assert moved > 1e6 * TOL, res  # the carried clamp: the plate, within 3 steps
        removed = res["removed"]
        assert removed[0] == removed[1], f"{name}: {removed[0]} removed on the CPU, {removed[1]} on the device"
        assert (removed[0] > 0) == (name == "gate_removed_2d"), res  # the gate's until falls inside its run

    # kernels whose PTX may contain fma.rn.f64 from libdevice itself (math.log of the neo-Hookean
    # stress is implemented with fused multiply-adds inside __nv_log): not a contraction of ours
    LIBDEVICE_FMA = {"parsph.cuda.kernels:k_first"}

    @waits
    def test_kernels_compile_for_the_cuda_target(checks, tmp_path):
        """Every kernel the checks launched compiles to PTX (sm_90) through NVVM without a GPU, and
        none contains a contracted fused multiply-add (parsph.cuda.kernels.NO_FMA). Needs NVVM
        and NVRTC (pip install 'cuda-toolkit[nvvm,nvrtc]==13.*'); skipped without them."""
        rep = tmp_path / "report.json"
        rep.write_text(json.dumps(checks.merged()))
        out = tmp_path / "ptx.json"
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_CUDASIM"}
        env["PYTHONPATH"] = str(REPO)
        r = subprocess.run([sys.executable, __file__, "--ptx", str(rep), str(out)], env=env, capture_output=True,
                           text=True, timeout=900)
        assert r.returncode == 0, r.stderr[-4000:]
        res = json.loads(out.read_text())
        if not res["available"]:
            pytest.skip(f"no NVVM/NVRTC to compile PTX here: {res['reason']}")
        assert len(res["kernels"]) >= 40
        bad = {k: v for k, v in res["kernels"].items() if v != "ok"}
        assert not bad, bad
        assert set(res["fma"]) <= LIBDEVICE_FMA, f"FMA contraction in {sorted(set(res['fma']) - LIBDEVICE_FMA)}"

    @waits
    def test_simulator_runs_stay_small(checks):
        """The checks stay CI-sized: a few hundred particles, a few steps. Their wall times are in
        the report (``seconds``) but not asserted: timing belongs in benchmarks/, and the same run
        took 4x longer on a loaded CI machine than here."""
        sizes = {name: r.get("n", 0) for name, r in checks.merged()["stepper"].items()}
        assert sorted(sizes) == sorted({**STEPPER_RUNS, **MOTION_RUNS}), sorted(sizes)  # every run in a shard
        assert all(0 < n <= 600 for n in sizes.values()), sizes
        assert all(steps <= 10 for _, _, steps in {**STEPPER_RUNS, **MOTION_RUNS}.values())


if __name__ == "__main__":
    if sys.argv[1] == "--ptx":  # without the simulator: compile the recorded kernels
        rep = json.loads(Path(sys.argv[2]).read_text())
        Path(sys.argv[3]).write_text(json.dumps(ptx_check(rep["signatures"]), indent=1))
    else:
        main(sys.argv[1], sys.argv[2:] or [job for shard in SHARDS for job in shard])


# ====================================================================== the CLI path
def _cli(out, *extra, cudasim=False):
    env = dict(os.environ)
    env.pop("PARSPH_NO_MPI", None)
    env["NUMBA_NUM_THREADS"] = "1"
    if cudasim:
        env["NUMBA_ENABLE_CUDASIM"] = "1"
    else:
        env.pop("NUMBA_ENABLE_CUDASIM", None)
    cmd = [sys.executable, "-m", "parsph", "run", str(CASES / "smoke_2d.yaml"), "--out", str(out), "--quiet",
           "--set", "time.end=0.002", "--set", "particles.dp=0.04", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)


def test_backend_cuda_from_the_command_line_equals_cpu(tmp_path):
    """``parsph run case --backend cuda`` (Simulation drives parsph.cuda.driver.DeviceStepper,
    syncing to the host for output) under the simulator writes the same checkpoint as the CPU
    backend, to the last bit (measured: identical after 4 steps, about 35 s here)."""
    from parsph.io.writer import read_state

    r = _cli(tmp_path / "gpu", "--backend", "cuda", cudasim=True)
    assert r.returncode == 0, r.stderr
    r = _cli(tmp_path / "cpu")
    assert r.returncode == 0, r.stderr

    def newest(d):
        return sorted((d / "checkpoints").glob("checkpoint_" + "[0-9]" * 9 + ".h5"))[-1]

    _, ca, sa = read_state(str(newest(tmp_path / "cpu")))
    _, cb, sb = read_state(str(newest(tmp_path / "gpu")))
    assert ca["step"] == cb["step"] >= 3
    for name in sa:
        for f in sa[name]:
            assert np.array_equal(sa[name][f], sb[name][f]), (name, f)


def test_backend_cuda_without_a_device_is_a_clear_error(tmp_path):
    """No GPU and no simulator: exit 2 with what to install, not a traceback."""
    try:
        from numba import cuda

        if cuda.is_available():
            import pytest

            pytest.skip("a CUDA device is present")
    except ImportError:
        pass
    r = _cli(tmp_path / "run", "--backend", "cuda")
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "run.backend" in r.stderr and "Traceback" not in r.stderr, r.stderr


SEQUENTIAL_BLOCKS_SCRIPT = """
import numpy as np
from numba import cuda
from parsph.cuda import kernels as K

assert K.SEQUENTIAL_SIMULATOR and K.sequential_simulator_blocks()  # in place, idempotent

@cuda.jit
def where(out, tid, bid):
    i = cuda.grid(1)
    if i < out.shape[0]:
        out[i] += 1
        tid[i] = cuda.threadIdx.x
        bid[i] = cuda.blockIdx.x

n, tpb = 37, 8
out, tid, bid = (cuda.to_device(np.zeros(n, np.int64)) for _ in range(3))
where[(n + tpb - 1) // tpb, tpb](out, tid, bid)
assert np.array_equal(out.copy_to_host(), np.ones(n)), out.copy_to_host()
assert np.array_equal(tid.copy_to_host(), np.arange(n) % tpb)
assert np.array_equal(bid.copy_to_host(), np.arange(n) // tpb)

@cuda.jit
def fails(out):
    i = cuda.grid(1)
    out[i + 100 * (i == 5)] = i  # an index error in thread 5 only

try:
    fails[1, 8](cuda.to_device(np.zeros(8)))
    raise SystemExit("an exception in a block thread was not re-raised")
except IndexError as e:
    assert "tid=[5, 0, 0]" in str(e), str(e)

@cuda.jit
def synchronises(out):
    cuda.syncthreads()
    out[cuda.grid(1)] = 1

try:
    synchronises[1, 4](cuda.to_device(np.zeros(4)))
    raise SystemExit("syncthreads did not raise")
except RuntimeError as e:
    assert "may not call syncthreads" in str(e), str(e)
print("ok")
"""


def test_simulator_runs_the_threads_of_a_block_in_turn():
    """Under the simulator parsph.cuda.kernels runs a block's threads one after another
    (sequential_simulator_blocks): every thread of every block runs once with its own threadIdx
    and blockIdx, a thread's exception reaches the launcher as the simulator reports it, and
    syncthreads (which would wait forever) raises."""
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", PYTHONPATH=str(REPO), NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", SEQUENTIAL_BLOCKS_SCRIPT], capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stdout[-2000:] + r.stderr[-4000:]
