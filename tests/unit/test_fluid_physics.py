"""Physics of the fluid rates: conservation, continuity sign, hydrostatic balance, wall pressure."""
import numpy as np
import pytest

from parsph.config.load import from_mapping
from parsph.config.schema import Case
from parsph.particles.fields import FLUID, SOLID, WALL
from parsph.simulation import Simulation


def make(tmp_path, **over):
    m = {
        "case": {"name": "t"},
        "particles": {"dp": 0.02},
        "fluid": {"u_ref": 2.0},
        "fluid_blocks": [{"lo": [0.0, 0.0], "hi": [0.4, 0.3]}],
        "time": {"end": 0.01},
    }
    for k, v in over.items():
        m[k] = v
    return Simulation(from_mapping(Case, m), str(tmp_path))


@pytest.mark.parametrize("viscosity", ["laminar", "artificial"])
@pytest.mark.parametrize("diffusion", ["fourtakas", "molteni"])
def test_internal_forces_cancel_free_blob(tmp_path, viscosity, diffusion):
    """No walls: sum_i m_i a_i = M g to round-off (pressure and viscous pair terms are antisymmetric),
    and the predictor-corrector then changes total momentum by exactly M g dt per step."""
    sim = make(tmp_path, fluid={"u_ref": 2.0, "viscosity": viscosity, "diffusion": diffusion, "nu": 1e-2, "alpha": 0.1})
    s = sim.store
    rng = np.random.default_rng(0)
    s.v[...] = rng.normal(0, 0.3, s.v.shape)
    s.rho[...] *= 1 + rng.normal(0, 0.01, s.n)
    sim.rates()
    M = s.m.sum()
    F = (s.m[:, None] * s.a).sum(axis=0)
    scale = np.abs(s.m[:, None] * s.a).sum()
    assert np.abs(F - M * sim.gvec).max() < 1e-13 * scale
    P0 = (s.m[:, None] * s.v).sum(axis=0)
    t0 = sim.t
    for _ in range(5):
        sim.advance()
    P1 = (s.m[:, None] * s.v).sum(axis=0)
    assert np.abs(P1 - P0 - M * sim.gvec * (sim.t - t0)).max() < 1e-11 * np.abs(s.m[:, None] * s.v).sum()
    assert s.m.sum() == M


def test_continuity_compresses_converging_flow(tmp_path):
    """v = -eps x gives div v = -2 eps, so drho/dt = +2 eps rho at interior particles."""
    sim = make(tmp_path, gravity=[0.0, 0.0], fluid={"u_ref": 2.0, "diffusion": "none"})
    s = sim.store
    eps = 0.5
    s.v[...] = -eps * (s.x - s.x.mean(axis=0))
    sim.rates()
    lo, hi = s.x.min(axis=0) + 2.5 * sim.h, s.x.max(axis=0) - 2.5 * sim.h
    inner = np.all((s.x > lo) & (s.x < hi), axis=1)
    assert inner.sum() > 20
    np.testing.assert_allclose(s.drho[inner], 2 * eps * s.rho[inner], rtol=1e-3)


def test_hydrostatic_start_is_in_discrete_equilibrium_and_walls_extrapolate_it(tmp_path, monkeypatch):
    """The generated column at rest (generate.hydrostatic_column: rho from the weight above, the
    lattice compressed so that m_j / rho_j is each particle's volume) balances gravity at the
    particles with full support: the pressure term is exact for a linear field with consistent
    volumes. (The uncompressed lattice with the same densities leaves 3 p_i |g| / (rho_i c0^2) of
    |g| there, 2.9 % at this tank's floor at c0 = 20 m/s: the second half of the test.) And the
    floor's wall layers extrapolate the hydrostatic profile."""
    sim = make(tmp_path, fluid_blocks=[{"lo": [0.0, 0.0], "hi": [0.6, 0.4]}],
               walls={"tanks": [{"lo": [0.0, 0.0], "hi": [0.6, 0.5]}]})
    s = sim.store
    f = s.ptype == FLUID
    sim.rates()
    r = 2.0 * sim.h
    deep = f & (s.x[:, 1] > r) & (s.x[:, 1] < 0.4 - r) & (s.x[:, 0] > r) & (s.x[:, 0] < 0.6 - r)
    assert deep.sum() > 50
    assert np.abs(s.a[deep]).max() < 2e-3 * 9.81
    # the floor's first wall layer (y = -dp/2), away from the side walls
    w = (s.ptype == WALL) & np.isclose(s.x[:, 1], -0.01) & (s.x[:, 0] > 0.1) & (s.x[:, 0] < 0.5)
    assert w.sum() > 10
    c2 = sim.c0 ** 2  # the hydrostatic profile continued to y = -dp/2 below the compressed surface:
    k = 9.81 / c2     # rho = rho0 exp(k s) at depth s, and the 0.4 m column is ln(1 + 0.4 k) / k deep
    np.testing.assert_allclose(s.p[w], 1000 * c2 * ((1 + 0.4 * k) * np.exp(0.01 * k) - 1), rtol=1e-3)

    # the lattice uncompressed, rho0 exp(|g| depth / c0^2) (the start before 2026-12-24): out of balance
    from parsph.particles import generate
    column = generate.hydrostatic_column

    def lattice_start(x, lo, hi, dp, rho0, c0, g):
        rho = column(x, lo, hi, dp, rho0, c0, g)[1]  # rho0 (1 + k d): d = (rho / rho0 - 1) / k
        return x, rho0 * np.exp(rho / rho0 - 1.0)

    monkeypatch.setattr(generate, "hydrostatic_column", lattice_start)
    old = make(tmp_path / "lattice", fluid_blocks=[{"lo": [0.0, 0.0], "hi": [0.6, 0.4]}],
               walls={"tanks": [{"lo": [0.0, 0.0], "hi": [0.6, 0.5]}]})
    o = old.store
    old.rates()
    deep = (o.ptype == FLUID) & (o.x[:, 1] > r) & (o.x[:, 1] < 0.4 - r) & (o.x[:, 0] > r) & (o.x[:, 0] < 0.6 - r)
    # volumes m / rho_j smaller than dp^2 by rho0 / rho and varying with depth: the pressure term
    # falls short of rho g by 3 p / (rho c0^2) (generate.hydrostatic_column's docstring)
    predicted = -3 * o.p[deep] / (o.rho[deep] * c2) * 9.81
    assert o.a[deep, 1].min() < -10 * 2e-3 * 9.81
    np.testing.assert_allclose(o.a[deep, 1], predicted, rtol=0.05, atol=2e-3 * 9.81)
    assert np.abs(o.a[deep, 0]).max() < 2e-3 * 9.81


def _push_of_a_wall(gap, suction="none", p0=1000.0, kind=WALL, contact=(0.0, 0.0)):
    """y-acceleration of one fluid particle ``gap`` (in dp) above the first row of a 3-row lattice
    of boundary particles of type ``kind`` (walls or a structure), everything at p = p0, no
    gravity, no viscosity; ``contact``: the wall contact force's (r_c in dp, kappa)."""
    from parsph.boundary import walls
    from parsph.fluid import wcsph
    from parsph.sph import smoothing

    dp, rho0, c0 = 0.01, 1000.0, 20.0
    h = 2.0 * dp
    wx = np.arange(-6, 7) * dp
    wall = np.array([(xx, -k * dp) for k in range(3) for xx in wx])
    x = np.vstack([[0.0, gap * dp], wall])
    n = len(x)
    ptype = np.full(n, kind, np.int8)
    ptype[0] = FLUID
    # fluid particle 0 lists every wall particle within 2h; the walls list nothing
    r = np.linalg.norm(x - x[0], axis=1)
    nbr = np.flatnonzero((r < 2 * h) & (np.arange(n) > 0)).astype(np.int64)
    start = np.array([0, len(nbr)] + [len(nbr)] * (n - 1), np.int64)
    v = np.zeros((n, 2))
    rho = np.full(n, rho0)
    p = np.full(n, p0)
    m = np.full(n, rho0 * dp * dp)
    a = np.zeros((n, 2))
    drho = np.zeros(n)
    plates = wcsph.no_thin_plates(n, 2, suction=walls.SUCTION[suction], wall_contact=(contact[0] * dp, contact[1]))
    wcsph.fluid_rates(x, v, v, v, rho, p, m, ptype, start, nbr, n, h, smoothing.alpha(2, h), np.zeros(3), c0, rho0,
                      wcsph.DIFFUSION["none"], 0.1, wcsph.VISCOSITY["none"], 0.0, 0.0, True, a, drho,
                      np.zeros(n, np.int8), False, plates, wcsph.NO_DIVERGENCE_CONTROL)
    assert abs(a[0, 0]) <= 1e-9 * abs(a[0, 1])  # symmetric lattice: the push is normal to the wall
    return a[0, 1]


def test_boundary_never_pulls_without_suction():
    """walls.suction (fluid.wcsph docstring): under tension (p = -1 kPa on both sides of the pair)
    Adami's p_f + p_w pulls a fluid particle into the wall; with suction = none the pair term is
    max(p_f + p_w, 0) and the wall does not act, while the push under compression is unchanged
    (and away from the wall)."""
    for gap in (1.0, 0.5, 0.2):
        assert _push_of_a_wall(gap, "allow", -1000.0) < 0.0
        assert _push_of_a_wall(gap, "none", -1000.0) == 0.0
        push = _push_of_a_wall(gap, "none", 1000.0)
        assert push > 0.0 and push == _push_of_a_wall(gap, "allow", 1000.0)


def test_wall_contact_force_acts_only_within_its_radius():
    """walls.contact_radius / walls.contact_stiffness (fluid.wcsph, "Contact with walls"): a fluid
    particle 1 dp above the wall's first row (the lattice spacing: fluid at rest) feels exactly the
    Adami push; at 0.4 dp it gets kappa c_f^2 / r_c (1 - r/r_c)^2 more, away from the wall, also
    under tension, where Adami's form pulls it in; structure lattices (kind SOLID, not thin) never
    get it (they would owe the structure a reaction)."""
    c0, rc, kappa = 20.0, 0.75, 0.1
    for p0 in (1000.0, -1000.0):
        assert _push_of_a_wall(1.0, "allow", p0, contact=(rc, kappa)) == _push_of_a_wall(1.0, "allow", p0)
        extra = _push_of_a_wall(0.4, "allow", p0, contact=(rc, kappa)) - _push_of_a_wall(0.4, "allow", p0)
        assert extra == pytest.approx(kappa * c0 ** 2 / (rc * 0.01) * (1 - 0.4 / rc) ** 2, rel=1e-9)
        assert _push_of_a_wall(0.4, "allow", p0, SOLID, (rc, kappa)) == _push_of_a_wall(0.4, "allow", p0, SOLID)
    assert _push_of_a_wall(0.4, "allow", -1000.0, contact=(rc, kappa)) > 0.0 > _push_of_a_wall(0.4, "allow", -1000.0)


def test_by_default_structures_never_pull_and_walls_keep_adamis_form():
    """walls.suction = structures (the default): under tension a structure lattice does not act
    on the fluid particle, a wall lattice pulls it as in Adami's form."""
    for gap in (1.0, 0.5):
        assert _push_of_a_wall(gap, "structures", -1000.0, SOLID) == 0.0
        assert _push_of_a_wall(gap, "structures", -1000.0, WALL) == _push_of_a_wall(gap, "allow", -1000.0, WALL) < 0.0
        assert _push_of_a_wall(gap, "structures", 1000.0, SOLID) == _push_of_a_wall(gap, "allow", 1000.0, SOLID) > 0.0
