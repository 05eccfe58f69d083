"""Thin plates (parsph.fsi.thin; VALIDATION.md "Thin plates"): pairs across a plate thinner than
the kernel support are culled exactly where their segment crosses the plate, symmetrically; the
mid-surface and normal follow the plate; the coupling forces still cancel to round-off; a rigid
thin plate keeps two water levels apart and carries their hydrostatic difference."""
import csv

import numpy as np
import pytest

from conftest import CASES, run_parsph
from parsph.config.load import load_case
from parsph.config.schema import Case
from parsph.fsi import thin
from parsph.particles.fields import FLUID, SOLID, WALL
from parsph.simulation import Simulation

TWO_LEVELS = "thin_plate_two_levels_2d.yaml"


def sim_of(path, tmp_path, *sets):
    case = load_case(CASES / path, Case, list(sets))
    return Simulation(case, str(tmp_path / "run"))


def test_thin_detection(tmp_path):
    """auto: thin when the block's smallest extent is below 2h (4 layers at h = 2 dp are not,
    despite round-off in hi - lo); thin: true/false override it."""
    c = load_case(CASES / TWO_LEVELS, Case, [])
    assert thin.thin_bodies(c, c.h) == [(0, 0, pytest.approx(0.02), pytest.approx(0.2))]
    assert thin.thin_bodies(c, c.h)[0][2] < 2 * c.h
    smoke = load_case(CASES / "fsi_smoke_2d.yaml", Case, [])  # plate 0.04 = 4 dp = 2h
    assert thin.thin_bodies(smoke, smoke.h) == []
    forced = load_case(CASES / "fsi_smoke_2d.yaml", Case, ["structures[0].thin=true"])
    assert [b[:2] for b in thin.thin_bodies(forced, forced.h)] == [(0, 0)]
    off = load_case(CASES / TWO_LEVELS, Case, ["structures[0].thin=false"])
    assert thin.thin_bodies(off, off.h) == []


def test_plate_geometry_follows_a_rigid_rotation(tmp_path):
    """Rotate the plate rigidly by 30 degrees about its root: F = R, so n = R e_x and every
    mid-surface point lies on the rotated mid-plane x = 0.2, at the particle's own height."""
    sim = sim_of(TWO_LEVELS, tmp_path)
    s = sim.store
    sol = np.flatnonzero(s.ptype[: s.n_owned] == SOLID)
    th = np.radians(30.0)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    c = np.array([0.2, 0.0])
    s.x[sol] = (s.X[sol] - c) @ R.T + c
    sim.build_neighbours()  # reorders the particles
    sim.fluid_rates()
    sol = np.flatnonzero(s.ptype[: s.n_owned] == SOLID)
    np.testing.assert_allclose(s.tn[sol], np.tile(R @ [1.0, 0.0], (len(sol), 1)), atol=1e-12)
    mid_ref = np.column_stack([np.full(len(sol), 0.2), s.X[sol, 1]])  # mid-plane point of each column
    np.testing.assert_allclose(s.tm[sol], (mid_ref - c) @ R.T + c, atol=1e-12)
    assert np.all(s.tT[sol] == pytest.approx(0.02))


def test_cull_removes_exactly_the_pairs_that_cross(tmp_path):
    """Water on both sides up to 0.2 m over a plate whose top is at 0.15 m: a fluid-fluid or
    wall-fluid pair closer than 2h is culled iff its segment crosses x = 0.2 below the plate top
    (the patch tolerance puts the edge between 0.15 and 0.151: pairs crossing there are not
    judged); pairs over the tip and pairs with the plate are kept; the culled list is symmetric."""
    sim = sim_of(TWO_LEVELS, tmp_path, "structures[0].hi=[0.21, 0.15]", "fluid_blocks[1].hi=[0.4, 0.2]")
    s = sim.store
    sim.fluid_rates()
    n = s.n_owned
    full = sim.nlist
    cs, cn = sim.fluid_lists
    x, pt = s.x, s.ptype
    h2 = 4 * sim.h ** 2
    kept = {(i, int(j)) for i in range(n) for j in cn[cs[i]:cs[i + 1]]}
    checked = crossing = over_tip = 0
    for i in range(n):
        for j in full.nbr[full.start[i]:full.start[i + 1]]:
            j = int(j)
            if pt[i] == SOLID or pt[j] == SOLID or ((x[i] - x[j]) ** 2).sum() >= h2:
                assert (i, j) in kept
                continue
            xi, xj = x[i], x[j]
            if (xi[0] - 0.2) * (xj[0] - 0.2) < 0:
                yc = xi[1] + (0.2 - xi[0]) / (xj[0] - xi[0]) * (xj[1] - xi[1])
                if 0.149 < yc < 0.152:
                    continue
                expect_cut = yc < 0.15
                crossing += expect_cut
                over_tip += not expect_cut
            else:
                expect_cut = False
            assert ((i, j) in kept) != expect_cut, (i, j, pt[i], pt[j], xi, xj)
            checked += 1
    assert crossing > 100 and over_tip > 20, (crossing, over_tip)  # 250 and 62 here
    assert sim.culled == len(full.nbr) - len(cn) > 0
    walls_cut = sum(1 for i in range(n) if pt[i] == WALL
                    for j in full.nbr[full.start[i]:full.start[i + 1]] if (i, int(j)) not in kept)
    assert walls_cut > 0  # the floor under the plate root sees each side's fluid only
    for i, j in kept:
        if j < n:
            assert (j, i) in kept


def test_cull_plan_gives_the_full_search_list_until_the_next_build(tmp_path):
    """The culling searches only the rows its plan (thin.cull_plan, made at each neighbour build)
    marks near a plate. After every particle has moved as far as the skin rule allows before a
    rebuild (skin*h, each in its own random direction: pairs approach by up to 2 skin h), the
    culled list is still exactly the one of the search over every row; and the plan leaves most
    rows out (otherwise it would save nothing)."""
    sim = sim_of(TWO_LEVELS, tmp_path, "structures[0].hi=[0.21, 0.15]", "fluid_blocks[1].hi=[0.4, 0.2]")
    s = sim.store
    n = s.n_owned
    plan = sim.cull_plan
    assert 0 < len(plan.rows) < n / 3
    rng = np.random.default_rng(3)
    u = rng.standard_normal((n, 2))
    s.x[:n] += 0.999 * sim.skin_limit * u / np.linalg.norm(u, axis=1)[:, None]
    sim.fluid_rates()  # plate geometry at the moved positions, then the culling with the plan
    assert sim.nlist.start is not None and sim.cull_plan is plan  # no rebuild happened
    cs, cn = sim.fluid_lists
    full = sim.nlist
    cs_all, cn_all = thin.cull(s.x, s.gid, s.ptype, s.tT, s.tn, s.tm, full.start, full.nbr, n, sim.h, sim.dp,
                               sim.cells)
    np.testing.assert_array_equal(cs, cs_all)
    np.testing.assert_array_equal(cn, cn_all)
    assert sim.culled == len(full.nbr) - len(cn) > 100


@pytest.mark.parametrize("viscosity", ["artificial", "laminar"])
def test_coupling_forces_cancel_with_a_thin_plate(tmp_path, viscosity):
    """A 2-layer (thin) plate, bent and moving, fluid on both sides and over its tip, VEM (with a
    non-zero p_VEM and the pressure switch active) and HPDC on. The plate's push on the fluid is
    recomputed by the same fluid kernels over the fluid-structure pairs of the culled lists only
    (the switch makes fluid-fluid pairs non-antisymmetric, so the total fluid force is not the
    plate's push); the coupling force on the plate (copies included) must be its exact opposite
    to round-off. Without VEM the culled fluid-fluid pairs also cancel: the total balances."""
    from parsph.fluid import divergence, wcsph

    sim = sim_of("fsi_smoke_2d.yaml", tmp_path, "structures[0].lo=[0.15, -0.04]", "structures[0].hi=[0.17, 0.1]",
                 f"fluid.viscosity={viscosity}", "fluid.nu=1e-3", "fsi.subcycling=false", "fluid.vem=true",
                 "fluid.hpdc=true")
    assert sim.thin
    s = sim.store
    keep = np.flatnonzero(s.ptype != WALL)
    s.drop_ghosts()
    for k in list(s.arrays):
        s.arrays[k] = np.ascontiguousarray(s.arrays[k][keep])
    s.n_owned = len(keep)
    f = s.ptype == FLUID
    sol = s.ptype == SOLID
    right = f & (s.x[:, 1] > 0.1)
    s.x[f & ~right, 0] += 0.05  # left part: x up to 0.145, against the plate's face at 0.15
    s.x[right, 0] += 0.175  # right part: from x = 0.18, y = 0.02..0.12 (over the tip at 0.1)
    s.x[right, 1] -= 0.08
    rng = np.random.default_rng(1)
    s.x[sol, 0] += 0.02 * (s.X[sol, 1] + 0.04) ** 2 / 0.14 ** 2  # a bent plate: F != I, n tilted
    s.v[sol] = 0.1 * rng.standard_normal((sol.sum(), 2))
    s.aw[sol] = 5.0 * rng.standard_normal((sol.sum(), 2))  # the plate's acceleration (copies' pressure)
    s.v[f] += 0.3 * rng.standard_normal((f.sum(), 2))
    s.x[f] += 0.05 * sim.dp * rng.standard_normal((f.sum(), 2))
    s.rho[f] *= 0.995 + 0.005 * rng.standard_normal(f.sum())  # mostly tension: the switch acts
    s.divu[f] = 5.0 * rng.standard_normal(f.sum())  # a previous step's divergence: p_VEM != 0
    s.psi[f] = 10.0 * rng.standard_normal(f.sum())
    sim.build_neighbours()  # reorders the particles
    f = s.ptype == FLUID
    sol = s.ptype == SOLID
    sim.dt = 1e-4
    sim.fluid_rates()
    assert sim.culled > 0 and np.abs(s.pvem[f]).max() > 0 and (s.inner[f] == 1).any()
    assert ((s.p[f] < 0) & (s.inner[f] == 1)).any()  # the pressure switch is active
    on_plate = (s.m[sol, None] * s.afsi[sol]).sum(axis=0)
    # the plate's push on the fluid: fluid rows, structure neighbours only, same kernels
    cs, cn = sim.fluid_lists
    n = s.n_owned
    rows = [[int(j) for j in cn[cs[i]:cs[i + 1]] if s.ptype[j] == SOLID] if f[i] else [] for i in range(n)]
    fs_start = np.zeros(n + 1, np.int64)
    fs_start[1:] = np.cumsum([len(r) for r in rows])
    fs_nbr = np.array([j for r in rows for j in r], dtype=cn.dtype)
    a = np.zeros_like(s.a)
    acc = np.zeros_like(s.a)
    fl = sim.case.fluid
    wcsph.fluid_rates(s.x, s.v, s.v, s.vw, s.rho, s.p, s.mf, s.ptype, fs_start, fs_nbr, n, sim.h, sim.a_d, sim.gvec,
                      sim.c0, sim.rho0, wcsph.DIFFUSION[fl.diffusion], fl.delta, wcsph.VISCOSITY[fl.viscosity], fl.nu,
                      fl.alpha, True, a, np.zeros(s.n), s.inner, True, sim.plates(), wcsph.NO_DIVERGENCE_CONTROL)
    a[f] -= sim.gvec[:2]
    divergence.vem_acceleration(s.x, s.rho, s.mf, s.ptype, s.pvem, s.inner, fs_start, fs_nbr, n, sim.h, sim.a_d, acc)
    a[f] += acc[f]
    divergence.hpdc_acceleration(s.x, s.rho, s.mf, s.ptype, s.psi, fs_start, fs_nbr, n, sim.h, sim.a_d, acc)
    a[f] += acc[f]
    on_fluid = (s.m[f, None] * a[f]).sum(axis=0)
    scale = np.abs(s.m[f, None] * a[f]).sum()
    assert np.abs(on_plate).max() > 1e-2 * scale  # the plate really is loaded
    np.testing.assert_allclose(on_fluid + on_plate, 0.0, atol=1e-12 * scale)


def test_culled_fluid_pairs_cancel_without_vem(tmp_path):
    """Plain delta-SPH (no pressure switch) with the thin plate: the total fluid force (fluid-fluid
    pairs of the culled, symmetric lists cancel) is the exact opposite of the coupling force."""
    sim = sim_of("fsi_smoke_2d.yaml", tmp_path, "structures[0].lo=[0.15, -0.04]", "structures[0].hi=[0.17, 0.1]",
                 "fsi.subcycling=false")
    s = sim.store
    keep = np.flatnonzero(s.ptype != WALL)
    s.drop_ghosts()
    for k in list(s.arrays):
        s.arrays[k] = np.ascontiguousarray(s.arrays[k][keep])
    s.n_owned = len(keep)
    f = s.ptype == FLUID
    right = f & (s.x[:, 1] > 0.1)
    s.x[f & ~right, 0] += 0.05
    s.x[right, 0] += 0.175
    s.x[right, 1] -= 0.08
    rng = np.random.default_rng(2)
    s.v[f] += 0.3 * rng.standard_normal((f.sum(), 2))
    s.x[f] += 0.05 * sim.dp * rng.standard_normal((f.sum(), 2))
    sim.build_neighbours()
    f = s.ptype == FLUID
    sol = s.ptype == SOLID
    sim.fluid_rates()
    assert sim.culled > 0
    on_fluid = (s.m[f, None] * (s.a[f] - sim.gvec)).sum(axis=0)
    on_plate = (s.m[sol, None] * s.afsi[sol]).sum(axis=0)
    scale = np.abs(s.m[f, None] * (s.a[f] - sim.gvec)).sum()
    np.testing.assert_allclose(on_fluid + on_plate, 0.0, atol=1e-12 * scale)


def _force_and_distance(out):
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    t = np.array([float(r["time"]) for r in rows])
    fx = np.array([float(r["fsi_force_x"]) for r in rows])
    dmin = np.array([float(r["min_fs_distance"]) for r in rows])
    return fx[t >= 0.1].mean(), dmin.min()


def test_two_levels_kept_apart_with_the_hydrostatic_difference(tmp_path):
    """The VALIDATION.md thin-plate test at T = 2 dp < 2h: with the treatment the mean horizontal
    force over 0.1..0.2 s is rho g (H1^2 - H2^2)/2 = 147.15 N/m within 3 % (measured -2.1 %), no
    fluid comes closer than 0.5 dp to the plate and no particle changes side; the plain moving-wall
    treatment (thin: false) lets fluid into the plate (closer than 0.25 dp: measured 0.19 dp; 0.07 dp
    while the tank's floor overlapped the plate's root, before 2026-12-14)."""
    out = tmp_path / "thin"
    assert run_parsph(CASES / TWO_LEVELS, "--out", out, "--quiet", "--set", "time.end=0.2") == 0
    F, dmin = _force_and_distance(out)
    assert abs(F / 147.15 - 1) < 0.03, F
    assert dmin > 0.005, dmin
    from parsph.io.writer import read_state
    import glob
    _, _, sets = read_state(sorted(glob.glob(str(out / "checkpoints" / "*.h5")))[-1])
    x = sets["fluid"]["x"]
    assert (x[:, 0] < 0.2).sum() == 19 * 20 and (x[:, 0] > 0.2).sum() == 19 * 10
    plain = tmp_path / "plain"
    assert run_parsph(CASES / TWO_LEVELS, "--out", plain, "--quiet", "--set", "time.end=0.2",
                      "--set", "structures[0].thin=false") == 0
    _, dmin_plain = _force_and_distance(plain)
    assert dmin_plain < 0.0025, dmin_plain


def test_contact_force_is_the_stated_central_force_and_balances(tmp_path):
    """fsi.contact_radius / fsi.contact_stiffness (fluid.wcsph, "Contact with thin plates"): a
    fluid particle i moved to 0.4 dp of thin-plate particle j, every other plate particle farther
    than r_c = 0.75 dp. The fluid rates with the contact minus those without are exactly
    kappa c_f^2 / r_c (1 - r/r_c)^2 r_ij / r on i and zero on every other fluid particle; the
    coupling force on j differs by exactly -m_i times that, and on no other plate particle."""
    def state(*sets):
        sim = sim_of(TWO_LEVELS, tmp_path, *sets)
        s = sim.store
        sol = np.flatnonzero(s.ptype == SOLID)
        j = sol[np.argmin(np.abs(s.x[sol, 0] - 0.195) + np.abs(s.x[sol, 1] - 0.105))]  # left layer, mid-height
        f = np.flatnonzero(s.ptype == FLUID)
        i = f[np.argmin(((s.x[f] - s.x[j]) ** 2).sum(axis=1))]
        gi, gj = int(s.gid[i]), int(s.gid[j])
        s.x[i] = s.x[j] + [-0.4 * sim.dp, 0.0]
        sim.build_neighbours()  # reorders the particles
        sim.fluid_rates()
        row = {int(g): k for k, g in enumerate(s.gid[: s.n_owned])}
        return sim, row[gi], row[gj]

    on, i, j = state()
    off, i2, j2 = state("fsi.contact_stiffness=0")
    assert (i, j) == (i2, j2) and np.array_equal(on.store.gid, off.store.gid)
    s, dp = on.store, on.dp
    assert s.tT[j] > 0 and s.ptype[i] == FLUID
    sol = s.ptype == SOLID
    d = np.sqrt(((s.x[sol] - s.x[i]) ** 2).sum(axis=1))
    assert np.sort(d)[0] == pytest.approx(0.4 * dp) and np.sort(d)[1] > 0.75 * dp
    fc = on.case.fsi
    assert (fc.contact_radius, fc.contact_stiffness) == (0.75, 0.1)  # the defaults
    rc, r = fc.contact_radius * dp, 0.4 * dp
    rij = s.x[i] - s.x[j]
    expect = fc.contact_stiffness * on.c0 ** 2 / rc * (1 - r / rc) ** 2 * rij / r
    da = s.a - off.store.a
    np.testing.assert_allclose(da[i], expect, rtol=1e-9)
    others = np.flatnonzero(s.ptype[: s.n_owned] == FLUID)
    others = others[others != i]
    assert np.abs(da[others]).max() == 0.0
    dfs = s.m[:, None] * (s.afsi - off.store.afsi)
    np.testing.assert_allclose(dfs[j], -s.mf[i] * expect, rtol=1e-9)
    assert np.abs(np.delete(dfs[sol], np.flatnonzero(np.flatnonzero(sol) == j), axis=0)).max() == 0.0
    assert np.linalg.norm(expect) > 10 * abs(on.gvec[1])  # a real push: over 10 g here
