"""Physics of the fluid rates: conservation, continuity sign, hydrostatic balance, wall pressure."""
import numpy as np
import pytest

from parsph.config.load import from_mapping
from parsph.config.schema import Case
from parsph.particles.fields import FLUID, WALL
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


def test_pressure_gradient_patch_test_and_wall_extrapolation(tmp_path):
    """Hydrostatic density with volumes consistent with the lattice (m_j = rho_j dp^2, so
    V_j = dp^2): the pressure term is exact for a linear field at particles with full support,
    so gravity is balanced there; and the floor's wall layers extrapolate the hydrostatic profile."""
    sim = make(tmp_path, fluid_blocks=[{"lo": [0.0, 0.0], "hi": [0.6, 0.4]}],
               walls={"tanks": [{"lo": [0.0, 0.0], "hi": [0.6, 0.5]}]})
    s = sim.store
    f = s.ptype == FLUID
    s.m[f] = s.rho[f] * sim.dp ** 2
    s.mf[f] = s.m[f]  # the mass the fluid kernels read (= m for fluid particles)
    sim.rates()
    r = 2.0 * sim.h
    deep = f & (s.x[:, 1] > r) & (s.x[:, 1] < 0.4 - r) & (s.x[:, 0] > r) & (s.x[:, 0] < 0.6 - r)
    assert deep.sum() > 50
    assert np.abs(s.a[deep]).max() < 2e-3 * 9.81
    # the floor's first wall layer (y = -dp/2), away from the side walls
    w = (s.ptype == WALL) & np.isclose(s.x[:, 1], -0.01) & (s.x[:, 0] > 0.1) & (s.x[:, 0] < 0.5)
    assert w.sum() > 10
    c2 = sim.c0 ** 2  # the hydrostatic profile continued to y = -dp/2
    np.testing.assert_allclose(s.p[w], 1000 * c2 * (np.exp(9.81 * 0.41 / c2) - 1), rtol=1e-3)
