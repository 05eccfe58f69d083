"""Fluid-structure coupling: the coupling forces cancel pair by pair, a column at rest on a rigid
plate pushes with its weight, sub-cycled and single-rate stepping agree, restarts are bitwise."""
import numpy as np
import pytest

from conftest import CASES, newest, run_parsph, two_evaluation_steps
from parsph.config.load import load_case
from parsph.config.schema import Case
from parsph.io.writer import read_state
from parsph.particles.fields import FLUID, SOLID, STATE_FIELDS
from parsph.simulation import Simulation


def sim_of(path, tmp_path, *sets):
    case = load_case(CASES / path, Case, list(sets))
    return Simulation(case, str(tmp_path / "run"))


@pytest.mark.parametrize("viscosity", ["artificial", "laminar"])
def test_coupling_forces_cancel(tmp_path, viscosity):
    """No tank walls: the fluid feels only itself and the plate. Internal fluid forces cancel by
    antisymmetry, so sum_f m_f (a_f - g) is the plate's push on the fluid; the coupling force on
    the plate, sum_s m_s a_s^FSI, must be its exact opposite (to round-off), in a moving state."""
    sim = sim_of("fsi_smoke_2d.yaml", tmp_path, f"fluid.viscosity={viscosity}", "fluid.nu=1e-3",
                 "fsi.subcycling=false")
    s = sim.store
    # drop the tank: keep fluid and structure only
    keep = np.flatnonzero(s.ptype != 1)
    s.drop_ghosts()
    for k in list(s.arrays):
        s.arrays[k] = np.ascontiguousarray(s.arrays[k][keep])
    s.n_owned = len(keep)
    f = s.ptype == FLUID
    s.x[f, 0] += 0.03  # the column against the plate
    sim.build_neighbours()
    rng = np.random.default_rng(0)
    s.v[f] += 0.3 * rng.standard_normal((f.sum(), 2))
    s.x[f] += 0.05 * sim.dp * rng.standard_normal((f.sum(), 2))
    s.rho[f] *= 1 + 0.01 * rng.standard_normal(f.sum())
    sim.fluid_rates()
    sol = s.ptype == SOLID
    on_fluid = (s.m[f, None] * (s.a[f] - sim.gvec)).sum(axis=0)
    on_plate = (s.m[sol, None] * s.afsi[sol]).sum(axis=0)
    scale = np.abs(s.m[f, None] * (s.a[f] - sim.gvec)).sum()
    assert np.abs(on_plate).max() > 1e-3 * scale  # the plate really is loaded
    np.testing.assert_allclose(on_fluid + on_plate, 0.0, atol=1e-12 * scale)


def test_column_on_rigid_plate_pushes_with_its_weight(tmp_path):
    """Case 4 geometry, a 0.5 m column at dp = 0.025 on the plate clamped everywhere (rigid):
    the vertical coupling force averaged over 0.05..0.25 s (six acoustic periods 4H/c_f of the
    column's ringing) equals the water's weight within 1 % (VALIDATION.md coupling test)."""
    sim = sim_of("hydrostatic_plate_2d.yaml", tmp_path, "particles.dp=0.025", "fluid_blocks[0].hi=[1.0, 0.5]",
                 "structures[0].clamps[0].hi=[1.2, 0.1]", "structures[0].clamp_nodes=fill", "time.end=0.25")
    s = sim.store
    weight = float(s.m[s.ptype == FLUID].sum()) * 9.81
    sol = s.ptype == SOLID
    assert np.all(s.fixed[sol] == 1)
    forces = []
    while sim.t < 0.25 - 1e-12:
        sim.advance()
        if sim.t > 0.05:
            forces.append((s.m[sol] * s.afsi[sol, 1]).sum())
    F = -np.mean(forces)
    assert abs(F / weight - 1.0) < 0.01, (F, weight)


def test_subcycling_matches_single_rate(tmp_path):
    """The smoke dam break onto the soft plate: tip displacement with sub-cycling against one
    common time step, at the end of the run (impact under way). The added-mass step limits are off
    here (with them this plate's fluid step falls to its own structure step: nothing to sub-cycle)."""
    tips = {}
    for mode in ("true", "false"):
        sim = sim_of("fsi_smoke_2d.yaml", tmp_path / mode, f"fsi.subcycling={mode}", "structures[0].material.E=2e6",
                     "fsi.added_mass_limit=0", "fsi.interface_limit=0")
        s = sim.store
        i0 = np.flatnonzero(s.gid == sim.probe_gids[0])[0]
        gid = s.gid[i0]
        x0 = s.X[i0].copy()
        while sim.t < 0.06 - 1e-12:
            sim.advance()
        i = np.flatnonzero(s.gid[: s.n_owned] == gid)[0]
        tips[mode] = s.x[i] - x0
        if mode == "true":
            assert sim.substeps > 1
    d = np.linalg.norm(tips["false"])
    assert d > 1e-5  # about 0.5 % of the plate height: the impact has bent it
    assert np.linalg.norm(tips["true"] - tips["false"]) < 0.01 * d, tips


def _substepped_plate(tmp_path, monkeypatch, old, *sets):
    sim = sim_of("fsi_smoke_2d.yaml", tmp_path, "structures[0].material.E=2e6", "fsi.added_mass_limit=0",
                 "fsi.interface_limit=0", *sets)
    if old:
        two_evaluation_steps(monkeypatch, sim)
    s = sim.store
    X0 = {int(g): s.X[i].copy() for i, g in enumerate(s.gid) if s.ptype[i] == SOLID}
    while sim.t < 0.06 - 1e-12:
        sim.advance()
    assert sim.substeps > 1
    sol = np.flatnonzero(s.ptype[: s.n_owned] == SOLID)
    order = sol[np.argsort(s.gid[sol])]
    u = s.x[order] - np.array([X0[int(g)] for g in s.gid[order]])
    monkeypatch.undo()
    return u, s.v[order].copy()


@pytest.mark.parametrize("hourglass", ["none", "constant"])
def test_structure_substep_needs_one_evaluation(tmp_path, monkeypatch, hourglass):
    """The sub-step's rate evaluation at its start fed only RS (the one velocity-dependent force)
    and DHGC's history: without RS and with a constant alpha, one evaluation at the predicted state
    gives the two-evaluation sub-steps' plate bit for bit, through the impact of the smoke dam
    break (Simulation._advance_multirate)."""
    sets = ("structures[0].riemann=false", f"structures[0].hourglass.kind={hourglass}",
            "structures[0].hourglass.alpha=1")
    u1, v1 = _substepped_plate(tmp_path / "one", monkeypatch, False, *sets)
    u2, v2 = _substepped_plate(tmp_path / "two", monkeypatch, True, *sets)
    assert np.abs(u1).max() > 1e-5  # the impact has bent the plate
    assert np.array_equal(u1, u2) and np.array_equal(v1, v2)


def test_structure_substep_with_rs_and_dhgc_stays_with_two_evaluations(tmp_path, monkeypatch):
    """With the enhanced model (RS sees the sub-step's start velocity, DHGC samples its error at
    the midpoint) the plate's displacement field stays within 0.5 % (of its largest value) of the
    two-evaluation sub-steps' at t = 0.06 s of the smoke dam break's impact (measured 2026-12-15:
    0.39 %; the most displaced particle 0.13 %)."""
    u1, _ = _substepped_plate(tmp_path / "one", monkeypatch, False)
    u2, _ = _substepped_plate(tmp_path / "two", monkeypatch, True)
    scale = np.abs(u2).max()
    assert scale > 1e-5
    assert not np.array_equal(u1, u2)  # RS does see the changed velocity
    assert np.abs(u1 - u2).max() < 5e-3 * scale, np.abs(u1 - u2).max() / scale


@pytest.mark.parametrize("control", [[], ["fluid.vem=true", "fluid.hpdc=true"]], ids=["plain", "vem_hpdc"])
def test_fsi_restart_is_bitwise(tmp_path, control):
    """A run stopped at step 123 and continued from its checkpoint ends bitwise where the
    uninterrupted run does. With VEM on, this needs the last step in the checkpoint: VEM's
    pressure at a step's start is rho c^2 dt div u of the previous step, and before 2026-12-24 a
    restart began with dt = 0 (measured then: fluid x 8e-9 m apart after 29 steps here; case 5
    restarted at 2 threads drifted to different outflow times 0.05 s of flow later)."""
    args = ["--quiet"] + [a for c in control for a in ("--set", c)]
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_parsph(CASES / "fsi_smoke_2d.yaml", "--out", full, *args) == 0
    assert run_parsph(CASES / "fsi_smoke_2d.yaml", "--out", part, *args, "--set", "time.max_steps=123") == 75
    assert run_parsph(CASES / "fsi_smoke_2d.yaml", "--out", part, *args, "--restart", "auto") == 0
    _, ca, sa = read_state(str(newest(full)))
    _, cb, sb = read_state(str(newest(part)))
    assert ca["step"] == cb["step"]
    for name in ("fluid", "solid"):
        for f in STATE_FIELDS:
            if f in sa[name]:
                assert np.array_equal(sa[name][f], sb[name][f]), (name, f)


def test_fluid_step_limits_of_light_plates():
    """simulation.added_mass_dt: the smaller of added_mass_limit mu / (rho_f c_f) and
    interface_limit sqrt(mu dp / rho_f) / c_f (mu = rho_s T of the lightest moving structure);
    each switched off by 0; a structure whose particles are all clamped (by one clamp box or
    several) does not count."""
    import math

    from parsph.simulation import added_mass_dt

    case = load_case(CASES / "rolling_tank_plate_2d.yaml", Case)
    mu, rho, c, dp = 1100.0 * 0.004, 917.0, case.fluid.c0, 0.002
    impedance = 0.05 * mu / (rho * c)
    interface = 0.045 * math.sqrt(mu * dp / rho) / c
    assert interface < impedance  # at dp = 0.002 the interface limit binds (1.72x smaller)
    assert math.isclose(added_mass_dt(case), interface, rel_tol=1e-12)
    off = load_case(CASES / "rolling_tank_plate_2d.yaml", Case, ["fsi.interface_limit=0"])
    assert math.isclose(added_mass_dt(off), impedance, rel_tol=1e-12)
    loose = load_case(CASES / "rolling_tank_plate_2d.yaml", Case, ["fsi.interface_limit=0.1"])
    assert math.isclose(added_mass_dt(loose), impedance, rel_tol=1e-12)  # 0.1: 1.29x the impedance limit
    both = load_case(CASES / "rolling_tank_plate_2d.yaml", Case, ["fsi.interface_limit=0", "fsi.added_mass_limit=0"])
    assert added_mass_dt(both) is None
    rigid = load_case(CASES / "rolling_tank_plate_2d.yaml", Case, ["structures[0].clamps=[{lo: [0.29, -0.03], hi: [0.32, 0.2]}]"])
    assert added_mass_dt(rigid) is None
    halves = ["structures[0].clamps=[{lo: [0.29, -0.03], hi: [0.32, 0.05]}, {lo: [0.29, 0.05], hi: [0.32, 0.2]}]"]
    assert added_mass_dt(load_case(CASES / "rolling_tank_plate_2d.yaml", Case, halves)) is None  # two boxes
    part = ["structures[0].clamps=[{lo: [0.29, -0.03], hi: [0.32, 0.05]}]"]
    assert math.isclose(added_mass_dt(load_case(CASES / "rolling_tank_plate_2d.yaml", Case, part)), interface,
                        rel_tol=1e-12)


def test_closest_fluid_pair_reports_where_and_breaks_ties_by_gid():
    """coupling.closest_fluid: the distance and the fluid particle's position of the closest
    fluid-structure pair; at equal distances the lower fluid gid wins whatever the list order."""
    from parsph.fsi import coupling
    from parsph.parallel.comm import SerialComm

    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.3], [0.3, 0.0], [1.0, 0.5]])
    ptype = np.array([SOLID, SOLID, FLUID, FLUID, FLUID], np.int8)
    for gid in (np.array([0, 1, 7, 5, 9]), np.array([0, 1, 5, 7, 9])):
        for order in ([2, 3, 4], [4, 3, 2]):
            start = np.array([0, 3, 6, 6, 6, 6])
            nbr = np.array(order + order, np.int32)
            d, where = coupling.closest_fluid(x, ptype, gid, start, nbr, 2, SerialComm())
            assert d == 0.3
            lower = 2 if gid[2] < gid[3] else 3
            assert np.array_equal(where, x[lower])
    none = coupling.closest_fluid(x, ptype, gid, np.zeros(6, np.int64), np.zeros(0, np.int32), 2, SerialComm())
    assert none[0] == np.inf and np.isnan(none[1]).all()


def test_diagnostics_of_an_older_run_keep_their_values_under_new_columns(tmp_path):
    """A restart of a run begun by a parsph with other diagnostics columns: the kept rows are
    rewritten under the new header by column name, nan where a column is new."""
    from parsph.io.diagnostics import DiagnosticsWriter, columns

    path = tmp_path / "diagnostics.csv"
    old = [c for c in columns(2, solid=True, fluid=True) if not c.startswith("min_fs_") or c == "min_fs_distance"]
    rows = [[str(k if c == "step" else 10 * k + i) for i, c in enumerate(old)] for k in range(5)]
    path.write_text("\n".join(",".join(r) for r in [old] + rows) + "\n")
    w = DiagnosticsWriter(str(path), 2, 0, restart_step=2, solid=True, fluid=True)
    lines = [ln.split(",") for ln in path.read_text().splitlines()]
    assert lines[0] == w.cols and len(lines) == 4
    for r in lines[1:]:
        assert len(r) == len(w.cols)
        for c, v in zip(w.cols, r):
            if c in ("min_fs_x", "min_fs_y"):
                assert v == "nan"
            elif c != "step":
                assert v == str(10 * int(r[0]) + old.index(c))
