"""3D mirrors of the 2D physics tests that had no 3D variant yet (issue #6, "3D everywhere").

The kernel-level 3D variants that already exist elsewhere are not repeated here: F1st/F2nd
patch tests (affine, quadratic with the 9-term basis), rigid rotation, variational consistency,
stretched bar and linear momentum in test_solid_tlsph.py; hourglass force for affine/quadratic
maps, zig-zag restoring, DHGC floor, RS rigid motion / energy, momentum with everything on in
test_solid_stabilisation.py; fused F2nd kernels in test_solid_pairs.py; divergence, inner set,
VEM/HPDC against brute force in test_divergence.py; kernel, neighbours, motions.

Here, in 3D: the fluid rates through a 3D Simulation (momentum balance, continuity, hydrostatic
patch test and wall extrapolation on the floor and the side walls), the generation of 3D tanks
and cases (wall layers on all five faces, counts, kernel support, default gravity, hydrostatic
density along z), the TLSPH hourglass error, DHGC growth, RS on approaching pairs, the
hourglass-stiffness time-step headroom, fused F1st kernels and their switches, a spinning cube
through the whole time loop, VEM/HPDC zero states, and the coupling: forces cancelling pair by
pair and a column on a rigid plate pushing with its weight.
"""
import csv
import math

import numpy as np
import pytest

from parsph.config.load import from_mapping
from parsph.config.schema import Case
from parsph.particles import generate
from parsph.particles.fields import FLUID, SOLID, WALL
from parsph.simulation import Simulation, generate_particles
from parsph.solid import materials, pairs, stabilisation as stab, tlsph

G = 9.81


def case3d(**over):
    m = {
        "case": {"name": "t3"},
        "dim": 3,
        "particles": {"dp": 0.02},
        "fluid": {"u_ref": 2.0},
        "fluid_blocks": [{"lo": [0.0, 0.0, 0.0], "hi": [0.2, 0.16, 0.12]}],
        "time": {"end": 0.01},
    }
    m.update(over)
    return from_mapping(Case, m)


def sim3d(tmp_path, **over):
    return Simulation(case3d(**over), str(tmp_path))


# =========================================================================== generation

def test_3d_tank_has_wall_layers_on_the_floor_and_all_four_sides():
    """Counts of a 3D open-top tank, the layers on each of the five faces, nothing above the
    rim or inside the fluid box, and full kernel support at every fluid particle except near
    the open top: the walls complete the lattice the fluid particles see."""
    dp, layers = 0.05, 4
    lo, hi = np.zeros(3), np.array([0.3, 0.2, 0.45])
    w = generate.tank_walls(lo, hi, dp, layers, True, 2)
    n = np.rint(hi / dp).astype(int)  # 6 x 4 x 9 inner cells
    assert len(w) == (n[0] + 2 * layers) * (n[1] + 2 * layers) * (n[2] + layers) - n.prod()
    assert not np.any(np.all((w > lo) & (w < hi), axis=1))      # none inside the fluid box
    assert w[:, 2].max() < hi[2] and w[:, 2].min() == pytest.approx(-(layers - 0.5) * dp)
    for axis in range(3):
        for side, face in ((-1, lo[axis]), (1, hi[axis])):
            if axis == 2 and side == 1:
                continue  # open top
            other = [a for a in range(3) if a != axis]
            # wall particles beyond this face, over the face's footprint
            beyond = (w[:, axis] - face) * side > 0
            over_face = np.all((w[:, other] > lo[other]) & (w[:, other] < hi[other]), axis=1)
            sel = w[beyond & over_face]
            depth = np.unique(np.round((sel[:, axis] - face) * side / dp - 0.5).astype(int))
            assert depth.tolist() == list(range(layers)), (axis, side)
            assert len(sel) == layers * np.prod(n[other])
    # kernel support: every fluid particle at least 2h below the rim sees a full lattice
    h = 2 * dp
    f = generate.lattice(lo, hi, dp)
    pts = np.vstack([f, w])
    full = generate.lattice([-1.0] * 3, [1.0] * 3, dp)
    r = 2 * h - 1e-9  # the kernel vanishes at 2h: leave the points at exactly 4 dp out (round-off)
    full_count = int((np.linalg.norm(full - full[np.argmin(np.linalg.norm(full, axis=1))], axis=1) < r).sum())
    low = f[:, 2] < hi[2] - 2 * h
    assert low.sum() == 6 * 4 * 5
    for x in f[low]:
        assert (np.linalg.norm(pts - x, axis=1) < r).sum() == full_count


def test_3d_case_generation_gids_default_gravity_and_hydrostatic_density(tmp_path):
    """A 3D case without a gravity key falls along z; the water starts at rest along z
    (hydrostatic density, layers compressed to match it); gids are 0..N-1 in block order; no fluid
    inside wall boxes or structures."""
    case = case3d(fluid_blocks=[{"name": "water", "lo": [0.0, 0.0, 0.0], "hi": [0.3, 0.2, 0.2]}],
                  walls={"tanks": [{"lo": [0.0, 0.0, 0.0], "hi": [0.3, 0.2, 0.3]}],
                         "boxes": [{"name": "gate", "lo": [0.1, 0.0, 0.0], "hi": [0.14, 0.2, 0.25]}]},
                  structures=[{"name": "plate", "lo": [0.22, 0.0, 0.0], "hi": [0.26, 0.2, 0.1],
                               "material": {"rho0": 1100.0, "E": 1e6, "nu": 0.4}}])
    assert case.gravity == (0.0, 0.0, -9.81)
    data, table = generate_particles(case)
    assert [t[:2] for t in table] == [("water", "fluid"), ("tank", "wall"), ("gate", "wall"), ("plate", "solid")]
    assert np.array_equal(data["gid"], np.arange(len(data["gid"])))
    assert sum(t[3] for t in table) == len(data["gid"])
    f = data["ptype"] == FLUID
    x = data["x"][f]
    for lo, hi in (([0.1, 0.0, 0.0], [0.14, 0.2, 0.25]), ([0.22, 0.0, 0.0], [0.26, 0.2, 0.1])):
        assert not np.any(np.all((x > lo) & (x < hi), axis=1))
    assert f.sum() == 15 * 10 * 10 - 2 * 10 * 10 - 2 * 10 * 5
    # the column at rest (generate.hydrostatic_column): layer k from the top carries the weight of
    # k + 1/2 layers, p = rho0 g (k + 1/2) dp, and the layers close up to the volume m / rho
    c0 = case.fluid.c0
    dp = 0.02
    assert np.allclose(np.round(x[:, :2] / dp - 0.5), x[:, :2] / dp - 0.5, atol=1e-9)  # across gravity: the lattice
    z = np.unique(np.round(x[:, 2], 12))[::-1]
    assert len(z) == 10
    rho_layer = np.array([data["rho"][f][np.isclose(x[:, 2], zz)] for zz in z], dtype=object)
    for k, r in enumerate(rho_layer):
        np.testing.assert_allclose(c0 ** 2 * (r - 1000.0), 1000.0 * G * (k + 0.5) * dp, rtol=1e-9)
    rho_mid = np.array([r[0] for r in rho_layer])
    spacing = -np.diff(z)  # between layers k and k+1: dp rho0 / rho at their interface (1e-6 here)
    rho_face = 1000.0 * (1 + G * (np.arange(1, 10) * dp) / c0 ** 2)
    np.testing.assert_allclose(spacing, dp * 1000.0 / rho_face, rtol=1e-6)
    assert np.isclose(z.min(), 0.5 * dp * 1000.0 / rho_mid[-1], rtol=1e-3)  # the floor face stays
    assert z.max() < 0.2 - 0.5 * dp
    s = data["ptype"] == SOLID
    assert np.allclose(data["m"][s], 1100.0 * 0.02 ** 3) and np.allclose(data["V0"][s], 0.02 ** 3)
    sim = Simulation(case, str(tmp_path))
    assert np.array_equal(sim.gvec, [0.0, 0.0, -9.81])


# =========================================================================== fluid

@pytest.mark.parametrize("viscosity,diffusion", [("laminar", "fourtakas"), ("artificial", "molteni")])
def test_3d_internal_forces_cancel_free_blob(tmp_path, viscosity, diffusion):
    """No walls: sum_i m_i a_i = M g to round-off (antisymmetric pair terms), and the
    predictor-corrector changes the total momentum by exactly M g dt per step, in 3D."""
    sim = sim3d(tmp_path, fluid={"u_ref": 2.0, "viscosity": viscosity, "diffusion": diffusion, "nu": 1e-2,
                                 "alpha": 0.1})
    s = sim.store
    rng = np.random.default_rng(0)
    s.v[...] = rng.normal(0, 0.3, s.v.shape)
    s.rho[...] *= 1 + rng.normal(0, 0.01, s.n)
    sim.rates()
    M = s.m.sum()
    F = (s.m[:, None] * s.a).sum(axis=0)
    scale = np.abs(s.m[:, None] * s.a).sum()
    assert np.abs(F - M * sim.gvec).max() < 1e-13 * scale
    assert np.array_equal(sim.gvec, [0.0, 0.0, -9.81])
    P0 = (s.m[:, None] * s.v).sum(axis=0)
    t0 = sim.t
    for _ in range(3):
        sim.advance()
    P1 = (s.m[:, None] * s.v).sum(axis=0)
    assert np.abs(P1 - P0 - M * sim.gvec * (sim.t - t0)).max() < 1e-11 * np.abs(s.m[:, None] * s.v).sum()


def test_3d_continuity_compresses_converging_flow(tmp_path):
    """v = -eps x gives div v = -3 eps in 3D, so drho/dt = +3 eps rho at interior particles."""
    sim = sim3d(tmp_path, gravity=[0.0, 0.0, 0.0], fluid={"u_ref": 2.0, "diffusion": "none"},
                fluid_blocks=[{"lo": [0.0, 0.0, 0.0], "hi": [0.32, 0.32, 0.32]}])
    s = sim.store
    eps = 0.5
    s.v[...] = -eps * (s.x - s.x.mean(axis=0))
    sim.rates()
    lo, hi = s.x.min(axis=0) + 2.5 * sim.h, s.x.max(axis=0) - 2.5 * sim.h
    inner = np.all((s.x > lo) & (s.x < hi), axis=1)
    assert inner.sum() >= 27
    np.testing.assert_allclose(s.drho[inner], 3 * eps * s.rho[inner], rtol=1e-3)


def test_3d_pressure_gradient_patch_test_and_wall_extrapolation(tmp_path):
    """The column at rest as generated (generate.hydrostatic_column: hydrostatic density, layers
    compressed so that m / rho is each particle's volume): gravity is balanced at particles with
    full support, and the floor's and a side wall's first layers extrapolate the hydrostatic
    profile (Adami) in 3D."""
    dp = 0.025
    sim = sim3d(tmp_path, particles={"dp": dp}, fluid_blocks=[{"lo": [0.0, 0.0, 0.0], "hi": [0.4, 0.35, 0.3]}],
                walls={"tanks": [{"lo": [0.0, 0.0, 0.0], "hi": [0.4, 0.35, 0.35]}]})
    s = sim.store
    f = s.ptype == FLUID
    sim.rates()
    r = 2.0 * sim.h
    x = s.x
    deep = f & np.all((x > r) & (x < np.array([0.4, 0.35, 0.3]) - r), axis=1)
    assert deep.sum() >= 30
    assert np.abs(s.a[deep]).max() < 2e-3 * G
    c2 = sim.c0 ** 2
    # the floor's first layer (z = -dp/2), away from the side walls
    w = (s.ptype == WALL) & np.isclose(x[:, 2], -dp / 2) & np.all((x[:, :2] > 0.1) & (x[:, :2] < 0.25), axis=1)
    assert w.sum() >= 9
    k = G / c2  # rho = rho0 exp(k s) at depth s below the compressed surface, ln(1 + 0.3 k) / k above the floor
    surface = np.log1p(0.3 * k) / k
    np.testing.assert_allclose(s.p[w], 1000 * c2 * (np.exp(k * (surface + dp / 2)) - 1), rtol=1e-3)
    # the y = 0 side wall's first layer, mid-depth: the pressure of the fluid at the same height
    side = (s.ptype == WALL) & np.isclose(x[:, 1], -dp / 2) & (x[:, 0] > 0.1) & (x[:, 0] < 0.3) & \
        (x[:, 2] > 0.1) & (x[:, 2] < 0.2)
    assert side.sum() >= 9
    np.testing.assert_allclose(s.p[side], 1000 * c2 * (np.exp(k * (surface - x[side, 2])) - 1), rtol=2e-2)


# =========================================================================== structure kernels

DP = 0.1
H = 2 * DP
E_Y, NU, RHO = 1e6, 0.3, 1000.0
LAM, MU = materials.lame(E_Y, NU)


def block(counts):
    return generate.lattice([0.0] * 3, [c * DP for c in counts], DP)


def ref_of(X, **kw):
    return tlsph.setup_reference(X, DP ** 3, H, DP, **kw)


def interior(X, layers=2 * H):
    lo = X.min(axis=0) + layers - 1e-9
    hi = X.max(axis=0) - layers + 1e-9
    return np.all((X > lo) & (X < hi), axis=1)


def zigzag(X, direction):
    idx = np.rint(X / DP - 0.5).astype(int)
    return ((-1.0) ** idx.sum(axis=1))[:, None] * np.asarray(direction, float)


def rotation3(rng):
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R[:, 0] *= np.sign(np.linalg.det(R))
    return R


def test_3d_f2nd_uses_the_nine_term_basis():
    """The 3D moment matrix is 9 x 9 (3 linear + 6 quadratic terms): G_i = first 3 rows of
    A_i^-1 is 3 x 9, regular in a 7^3 block (no fallback); a three-layer plate (the cantilever at
    H/dp = 4 has four) keeps F2nd, a two-layer one (the dam-break plate at dp = 2 mm) falls back
    to F1st everywhere."""
    assert tlsph.n_basis(3) == 9 and tlsph.n_basis(2) == 5
    X = block([7, 7, 7])
    ref = ref_of(X)
    assert ref.G.shape == (len(X), 3, 9)
    assert ref.n_fallback == 0
    assert np.all(np.isfinite(ref.cond)) and ref.cond.max() < tlsph.COND_MAX
    three = ref_of(block([8, 8, 3]))
    assert three.n_fallback == 0
    two = ref_of(block([8, 8, 2]))
    assert two.n_fallback == two.n


def test_3d_hourglass_error_vanishes_for_affine_maps_only():
    rng = np.random.default_rng(8)
    X = block([10, 10, 10])
    ref = ref_of(X)
    A = np.eye(3) + 0.3 * rng.uniform(-1, 1, (3, 3))
    x = X @ A.T + rng.normal(size=3)
    e = tlsph.hourglass_error(x, tlsph.deformation_gradient(x, ref), ref)
    assert e.max() < 1e-13
    for d in np.eye(3):
        zig = X + 0.01 * DP * zigzag(X, d)
        e = tlsph.hourglass_error(zig, tlsph.deformation_gradient(zig, ref), ref)
        assert e[interior(X)].min() > 1e-3


def test_3d_dhgc_alpha_grows_for_a_growing_zigzag_mode():
    X = block([10, 10, 10])
    ref = ref_of(X)
    d = DP * zigzag(X, [0.0, 0.0, 1.0])
    dh = stab.DHGC(len(X))
    inner = interior(X)
    assert inner.sum() >= 1
    alphas = []
    for k in range(3 * stab.DHGC_N):
        x = X + 1e-3 * 1.05 ** k * d
        err = stab.hourglass_error(x, tlsph.deformation_gradient(x, ref), ref)
        alphas.append(dh.update(err)[inner].mean())
    alphas = np.array(alphas)
    N = stab.DHGC_N
    assert alphas[0] == pytest.approx(1.0)
    assert np.all(np.diff(alphas[:N + 1]) > 0)
    np.testing.assert_allclose(alphas[N:], 1.05 ** N, rtol=1e-9)


def test_3d_rs_acts_only_on_approaching_pairs_and_decelerates_them():
    X = block([10, 10, 10])
    ref = ref_of(X)
    F = tlsph.deformation_gradient(X, ref)
    c0 = materials.c_K(E_Y, NU, RHO)
    xc = X - X.mean(axis=0)
    assert np.all(stab.rs_acceleration(X, 5.0 * xc, F, ref, RHO, c0) == 0.0)   # every pair separates
    a = stab.rs_acceleration(X, -5.0 * xc, F, ref, RHO, c0)                     # every pair approaches
    inner = interior(X, layers=2 * H)
    boundary = ~interior(X, layers=DP)
    assert inner.sum() >= 1
    assert np.abs(a[inner]).max() < 1e-9 * np.abs(a).max()
    assert np.all((a[boundary] * xc[boundary]).sum(axis=1) > 0)


def test_3d_hourglass_stiffness_leaves_the_default_time_step_stable():
    """Largest frequency of the linearised 3D structure (F2nd + hourglass control at the DHGC
    cap) against dt = 0.2 h / c_p: omega_max dt < 2 with a 1.5x margin, as in 2D. The largest
    eigenvalue of the stiffness K = -d(a)/d(x) comes from power iteration on matrix-free products
    (central differences along the iterate; 3 x 125 unknowns), converged to 1e-4."""
    X = block([5, 5, 5])
    ref = ref_of(X)
    dt = tlsph.time_step(H, materials.c_p(E_Y, NU, RHO))

    def acc(x):
        a, F, _ = tlsph.elastic_acceleration(x, ref, LAM, MU, RHO)
        return a + stab.hourglass_acceleration(x, F, ref, stab.DHGC_ALPHA_MAX, E_Y, RHO)

    eps = 1e-7 * DP
    v = np.random.default_rng(11).normal(size=X.shape)
    v /= np.linalg.norm(v)
    lam = 0.0
    for _ in range(200):
        w = -(acc(X + eps * v) - acc(X - eps * v)) / (2 * eps)
        new = float(np.linalg.norm(w))
        v = w / new
        if abs(new - lam) < 1e-4 * new:
            break
        lam = new
    else:
        pytest.fail(f"power iteration did not converge: {lam} -> {new}")
    wmax = np.sqrt(new)
    assert wmax * dt < 2.0 / 1.5, wmax * dt


@pytest.mark.parametrize("scheme", ["f1", "f2"])
def test_3d_fused_kernels_equal_the_separate_ones_with_switches(scheme):
    """pairs.first_all / second_all against tlsph + stabilisation in 3D (F1st too: the 3D F2nd
    case is in test_solid_pairs.py), with each of hourglass control and RS switched off."""
    rng = np.random.default_rng(4)
    X = generate.lattice([0.0] * 3, [0.6, 0.5, 0.4], DP)
    n = len(X)
    V0 = np.full(n, DP ** 3)
    ref = tlsph.setup_reference(X, V0, H, DP, scheme=scheme)
    A = np.eye(3) + 0.05 * rng.standard_normal((3, 3))
    x = X @ A.T + 0.02 * np.sin(3 * X[:, ::-1]) + 0.002 * rng.standard_normal(X.shape)
    v = 0.3 * rng.standard_normal(X.shape)
    alpha = rng.uniform(0.1, 10.0, n)
    fixed = np.zeros(n, np.bool_)
    c0 = materials.c_p(E_Y, NU, RHO)
    F = tlsph.deformation_gradient(x, ref)
    P, _ = materials.stress(F, LAM, MU)
    t = pairs.build_table(ref)
    Ff, Sf, Pf, Bf = (np.empty((n, 3, 3)) for _ in range(4))
    ef, rhof = np.empty(n), np.empty(n)
    pairs.first_all(x, ref.X, ref.start, ref.nbr, t.gi, t.we, t.den, np.full(n, LAM), np.full(n, MU), 0,
                    np.full(n, RHO), Ff, Sf, Pf, ef, Bf, rhof)
    np.testing.assert_allclose(Ff, F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ef, tlsph.hourglass_error(x, F, ref), rtol=1e-11, atol=1e-15)
    a_pk = tlsph.pk1_acceleration(tlsph.stress_moment(P, ref), ref, RHO, fixed)
    a_hg = stab.hourglass_acceleration(x, F, ref, alpha, E_Y, RHO, fixed)
    a_rs = stab.rs_acceleration(x, v, F, ref, RHO, c0, fixed=fixed)
    sc = np.abs(a_pk).max()
    m = RHO * V0
    for hg in (False, True):
        for rs in (False, True):
            a = np.empty((n, 3))
            pairs.second_all(x, v, ref.X, ref.start, ref.nbr, t.ga, t.gj, t.wh, t.fr, Pf, Ff, alpha, Bf, rhof, RHO,
                             E_Y, c0, hg, rs, fixed, a)
            np.testing.assert_allclose(a, a_pk + hg * a_hg + rs * a_rs, rtol=0, atol=1e-11 * sc)
            mom = (m[:, None] * a).sum(axis=0)
            assert np.abs(mom).max() < 1e-11 * (m[:, None] * np.abs(a)).sum()


def test_3d_spinning_cube_conserves_momenta(tmp_path):
    """Case-1 material, a 6^3 cube spinning about z at 50 rad/s, 0.02 s of the full loop
    (F2nd + DHGC + RS): linear momentum at round-off, angular momentum within 1e-4, energy never
    above its start (the 3D counterpart of test_spinning_square_conserves_momenta)."""
    case = from_mapping(Case, {
        "case": {"name": "cube"}, "dim": 3, "gravity": [0.0, 0.0, 0.0], "particles": {"dp": 0.1},
        "structures": [{"name": "cube", "lo": [-0.3, -0.3, -0.3], "hi": [0.3, 0.3, 0.3],
                        "material": {"rho0": 1100.0, "E": 17e6, "nu": 0.45},
                        "initial_velocity": {"kind": "rotation", "omega": 50.0}}],
        "domain": {"lo": [-1.0, -1.0, -1.0], "hi": [1.0, 1.0, 1.0]},  # the corners sweep beyond the default box
        "time": {"end": 0.02}, "output": {"diagnostics_every": 5, "snapshot_every": 0.01}})
    sim = Simulation(case, str(tmp_path / "cube"))
    assert sim.run() == 0
    with open(tmp_path / "cube" / "diagnostics.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) > 10
    H0 = float(rows[0]["angular_momentum"])
    E0 = float(rows[0]["solid_kinetic_energy"]) + float(rows[0]["strain_energy"])
    assert H0 == pytest.approx(1100.0 * 0.001 * 50.0 * sum(
        (x * x + y * y) for x in np.arange(-0.25, 0.3, 0.1) for y in np.arange(-0.25, 0.3, 0.1)) * 6, rel=1e-9)
    for r in rows:
        for ax in "xyz":
            assert abs(float(r[f"solid_momentum_{ax}"])) < 1e-10 * abs(H0)
        assert abs(float(r["angular_momentum"]) - H0) < 1e-4 * abs(H0)
        assert float(r["solid_kinetic_energy"]) + float(r["strain_energy"]) <= E0 * (1 + 1e-3)


# =========================================================================== divergence control

def test_3d_vem_and_hpdc_stay_zero_for_rigid_translation(tmp_path):
    """A 3D blob in rigid translation (no gravity): the velocity divergence is exactly 0, so
    p_VEM and the VEM acceleration are 0 and HPDC's psi stays 0 over a few steps; the blob moves
    rigidly."""
    sim = sim3d(tmp_path, gravity=[0.0, 0.0, 0.0], fluid={"u_ref": 2.0, "vem": True, "hpdc": True, "viscosity": "none"})
    s = sim.store
    s.v[...] = [0.7, -0.4, 0.3]
    x0 = s.x.copy()
    for _ in range(4):
        sim.advance()
    f = s.ptype == FLUID
    assert np.array_equal(s.psi[f], np.zeros(f.sum()))
    assert np.array_equal(s.divu[f], np.zeros(f.sum()))
    assert np.array_equal(s.pvem[f], np.zeros(f.sum()))
    np.testing.assert_allclose(s.v[f], np.tile([0.7, -0.4, 0.3], (f.sum(), 1)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.x[f] - x0[f], np.tile([0.7, -0.4, 0.3], (f.sum(), 1)) * sim.t, rtol=0, atol=1e-12)


# =========================================================================== coupling

def fsi_case(**over):
    m = {
        "case": {"name": "fsi3"}, "dim": 3, "particles": {"dp": 0.02},
        "fluid": {"u_ref": 2.0, "viscosity": "artificial", "alpha": 0.1},
        "fluid_blocks": [{"lo": [0.0, 0.0, 0.0], "hi": [0.12, 0.12, 0.12]}],
        "structures": [{"name": "plate", "lo": [0.12, -0.02, -0.02], "hi": [0.22, 0.14, 0.14],
                        "material": {"rho0": 1100.0, "E": 1e6, "nu": 0.4}}],
        "fsi": {"subcycling": False},
        "time": {"end": 0.01},
    }
    m.update(over)
    return from_mapping(Case, m)


@pytest.mark.parametrize("viscosity", ["artificial", "laminar"])
def test_3d_coupling_forces_cancel(tmp_path, viscosity):
    """3D: a water cube against a block structure, no walls, moving state. Internal fluid forces
    cancel, so sum_f m_f (a_f - g) is the structure's push on the fluid; the coupling force on the
    structure, sum_s m_s a_s^FSI, is its exact opposite, and it acts along all three axes."""
    sim = Simulation(fsi_case(fluid={"u_ref": 2.0, "viscosity": viscosity, "nu": 1e-3, "alpha": 0.1}),
                     str(tmp_path / "run"))
    s = sim.store
    f = s.ptype == FLUID
    rng = np.random.default_rng(0)
    s.x[f, 0] += 0.005  # against the structure
    sim.build_neighbours()
    f = s.ptype == FLUID
    s.v[f] += 0.3 * rng.standard_normal((f.sum(), 3))
    s.x[f] += 0.05 * sim.dp * rng.standard_normal((f.sum(), 3))
    s.rho[f] *= 1 + 0.01 * rng.standard_normal(f.sum())
    sim.fluid_rates()
    sol = s.ptype == SOLID
    on_fluid = (s.m[f, None] * (s.a[f] - sim.gvec)).sum(axis=0)
    on_plate = (s.m[sol, None] * s.afsi[sol]).sum(axis=0)
    scale = np.abs(s.m[f, None] * (s.a[f] - sim.gvec)).sum()
    assert np.abs(on_plate[0]) > 1e-3 * scale and np.abs(on_plate[1:]).min() > 0
    np.testing.assert_allclose(on_fluid + on_plate, 0.0, atol=1e-12 * scale)


def test_3d_column_on_rigid_plate_pushes_with_its_weight(tmp_path):
    """A 0.2 x 0.2 x 0.3 m column at dp = 0.025 between four wall boxes, on a plate clamped
    everywhere (rigid, 4 layers: not thin): the vertical coupling force averaged over 0.05..0.25 s
    (about five acoustic periods 4H/c_f) is the water's weight within 1 % (the coupling test of
    VALIDATION.md, in 3D)."""
    dp, L, Hc, Hw = 0.025, 0.2, 0.3, 0.35
    t = 4 * dp
    case = from_mapping(Case, {
        "case": {"name": "col3"}, "dim": 3, "particles": {"dp": dp},
        "fluid": {"u_ref": math.sqrt(2 * G * Hc), "viscosity": "artificial", "alpha": 0.05},
        "fluid_blocks": [{"lo": [0.0, 0.0, 0.0], "hi": [L, L, Hc]}],
        "walls": {"boxes": [{"name": "xm", "lo": [-t, -t, 0.0], "hi": [0.0, L + t, Hw]},
                            {"name": "xp", "lo": [L, -t, 0.0], "hi": [L + t, L + t, Hw]},
                            {"name": "ym", "lo": [0.0, -t, 0.0], "hi": [L, 0.0, Hw]},
                            {"name": "yp", "lo": [0.0, L, 0.0], "hi": [L, L + t, Hw]}]},
        # clamped everywhere, so the material only sets the structure's time step: a soft one
        # (c_p ~ 8 m/s) needs no sub-steps (aluminium would need ~250 per fluid step)
        "structures": [{"name": "plate", "lo": [-t, -t, -t], "hi": [L + t, L + t, 0.0],
                        "material": {"rho0": 2700.0, "E": 1.0e5, "nu": 0.34},
                        "clamps": [{"lo": [-1.0, -1.0, -1.0], "hi": [1.0, 1.0, 1.0]}]}],
        "domain": {"lo": [-0.2, -0.2, -0.2], "hi": [0.4, 0.4, 0.6]},
        "time": {"end": 0.25}})
    sim = Simulation(case, str(tmp_path / "run"))
    s = sim.store
    sol = s.ptype == SOLID
    assert np.all(s.fixed[sol] == 1)
    weight = float(s.m[s.ptype == FLUID].sum()) * G
    forces = []
    while sim.t < 0.25 - 1e-12:
        sim.advance()
        if sim.t > 0.05:
            forces.append((s.m[sol, None] * s.afsi[sol]).sum(axis=0))
    F = -np.mean(forces, axis=0)
    assert abs(F[2] / weight - 1.0) < 0.01, (F, weight)
    assert np.abs(F[:2]).max() < 1e-3 * weight   # symmetric column: no net side force
