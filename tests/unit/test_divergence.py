"""Velocity divergence, free surface / inner set, VEM and HPDC (parsph.fluid.divergence)."""
import math

import numba
import numpy as np
import pytest

from parsph.backend import set_threads
from parsph.fluid import divergence as dv
from parsph.fluid import eos, wcsph
from parsph.particles.fields import FLUID, SOLID, WALL
from parsph.sph import smoothing
from parsph.sph.cells import CellList
from parsph.sph.neighbours import NeighbourList

RHO0 = 1000.0


def lattice(counts, dp, origin=None):
    """Cell-centred lattice of prod(counts) points, spacing dp, lower corner ``origin``."""
    dim = len(counts)
    origin = np.zeros(dim) if origin is None else np.asarray(origin, float)
    idx = np.meshgrid(*[np.arange(c) for c in counts], indexing="ij")
    return np.stack([origin[d] + (idx[d].ravel() + 0.5) * dp for d in range(dim)], axis=1)


def neighbours(x, ptype, h, n=None):
    n = len(x) if n is None else n
    r = 2.2 * h
    cells = CellList(x.min(axis=0) - h, r)
    cells.sort(x, np.arange(len(x), dtype=np.int64))
    nl = NeighbourList(r)
    nl.build(x, ptype, cells, n)
    return nl.start, nl.nbr


class Set:
    """Particles (fluid block, optional wall layers below it) with their neighbour list."""

    def __init__(self, counts, dp=0.01, h_over_dp=2.0, wall_layers=0, jitter=0.0, seed=0):
        dim = len(counts)
        self.dim, self.dp, self.h = dim, dp, h_over_dp * dp
        xf = lattice(counts, dp)
        if jitter:
            xf = xf + np.random.default_rng(seed).uniform(-jitter, jitter, xf.shape) * dp
        parts, types = [xf], [np.full(len(xf), FLUID, np.int8)]
        if wall_layers:
            # wall layers below the block, reaching 5 dp beyond its sides
            wc = [c + 10 for c in counts[:-1]] + [wall_layers]
            wo = [-5 * dp] * (dim - 1) + [-wall_layers * dp]
            xw = lattice(wc, dp, wo)
            parts.append(xw)
            types.append(np.full(len(xw), WALL, np.int8))
        self.x = np.vstack(parts)
        self.ptype = np.concatenate(types)
        self.n = len(self.x)
        self.nf = len(xf)
        self.fluid = self.ptype == FLUID
        self.rho = np.full(self.n, RHO0)
        self.m = self.rho * dp ** dim
        self.v = np.zeros((self.n, dim))
        self.a_d = smoothing.alpha(dim, self.h)
        self.start, self.nbr = neighbours(self.x, self.ptype, self.h)
        self.hi = np.asarray(counts) * dp  # the block's upper corner (lower corner at 0)

    def div(self):
        out = np.full(self.n, np.nan)
        dv.velocity_divergence(self.x, self.v, self.rho, self.m, self.ptype, self.start, self.nbr, self.n,
                               self.h, self.a_d, out)
        return out

    def inner(self):
        out = np.full(self.n, -1, np.int8)
        dv.inner_set(self.x, self.rho, self.m, self.ptype, self.start, self.nbr, self.n, self.h, self.a_d,
                     self.dim, out)
        return out

    def interior(self, margin):
        """Fluid particles at least ``margin`` from every face of the block."""
        x = self.x
        return self.fluid & np.all((x > margin) & (x < self.hi - margin), axis=1)


@pytest.fixture
def one_thread():
    """The integrator tests run many small kernel calls: on a shared machine one thread is far
    faster than a contended pool (results do not depend on the thread count)."""
    old = numba.get_num_threads()
    set_threads(1)
    yield
    numba.set_num_threads(old)


# ------------------------------------------------------------------ velocity divergence
@pytest.mark.parametrize("jitter", [0.0, 0.05])
def test_div_of_linear_field_is_its_trace_2d(jitter):
    s = Set((24, 24), jitter=jitter)
    A = np.array([[0.8, 0.3], [-0.4, 0.5]])
    s.v[:] = s.x @ A.T
    d = s.div()
    inner = s.interior(2.0 * s.h + s.dp)
    assert inner.sum() >= 100
    np.testing.assert_allclose(d[inner], np.trace(A), rtol=1e-2 if jitter == 0 else 5e-2)


def test_div_of_linear_field_is_its_trace_3d():
    s = Set((12, 12, 12))
    A = np.array([[0.6, 0.2, -0.3], [0.1, -0.2, 0.4], [-0.5, 0.3, 0.9]])
    s.v[:] = s.x @ A.T
    d = s.div()
    inner = s.interior(2.0 * s.h)
    assert inner.sum() >= 27
    np.testing.assert_allclose(d[inner], np.trace(A), rtol=1e-2)


@pytest.mark.parametrize("dim", [2, 3])
def test_div_of_rigid_motion(dim):
    """Translation: u_ij = 0, so exactly 0. Rotation: u_ij . r_ij = (Omega x r_ij) . r_ij = 0 pair
    by pair, so 0 to round-off at every particle, free surface included (not only inside)."""
    s = Set((16, 14) if dim == 2 else (9, 8, 7))
    s.v[:] = np.arange(1, dim + 1) * 0.7
    d = s.div()
    assert np.array_equal(d[s.fluid], np.zeros(s.nf))
    omega = 3.0
    xc = s.x - s.x.mean(axis=0)
    if dim == 2:
        s.v[:] = omega * np.stack([-xc[:, 1], xc[:, 0]], axis=1)
    else:
        s.v[:] = np.cross(omega * np.array([0.3, -0.5, 0.8]), xc)
    d = s.div()
    assert np.abs(d[s.fluid]).max() < 1e-12 * omega
    s.v[:] = 0.5 * xc  # the control: div = dim * 0.5 inside
    assert np.abs(s.div()[s.fluid]).max() > 0.5


@pytest.mark.parametrize("dim", [2, 3])
def test_div_is_the_continuity_sum_including_moving_walls(dim):
    """Without density diffusion the fluid rates give drho_i/dt = -rho_i (div u)_i to the last
    bit; a wall's own velocity enters (a moving floor changes the divergence at the bottom)."""
    s = Set((14, 10) if dim == 2 else (8, 7, 6), wall_layers=4, jitter=0.1)
    rng = np.random.default_rng(3)
    s.v[s.fluid] = rng.normal(0.0, 0.5, (s.nf, dim))
    s.rho[s.fluid] *= 1.0 + rng.normal(0.0, 0.01, s.nf)
    s.v[~s.fluid] = 0.3 * np.arange(1, dim + 1)  # a moving floor
    d = s.div()
    c0 = 20.0
    p = np.zeros(s.n)
    eos.update_fluid_pressure(s.rho, p, s.ptype, s.n, c0 * c0, RHO0)
    a = np.zeros((s.n, dim))
    drho = np.zeros(s.n)
    wcsph.fluid_rates(s.x, s.v, s.v, s.v, s.rho, p, s.m, s.ptype, s.start, s.nbr, s.n, s.h, s.a_d, np.zeros(3), c0,
                      RHO0, wcsph.DIFFUSION["none"], 0.0, wcsph.VISCOSITY["none"], 0.0, 0.0, False, a, drho,
                      np.zeros(s.n, np.int8), False, wcsph.no_thin_plates(s.n, dim), wcsph.NO_DIVERGENCE_CONTROL)
    np.testing.assert_array_equal(drho[s.fluid], -s.rho[s.fluid] * d[s.fluid])
    assert np.isnan(d[~s.fluid]).all()  # boundary entries are not written
    s.v[~s.fluid] = 0.0
    d0 = s.div()
    bottom = s.fluid & (s.x[:, -1] < s.h)
    assert np.abs(d0[bottom] - d[bottom]).min() > 1e-3


# ------------------------------------------------------------------ free surface, inner set
def test_position_divergence_values_and_thresholds():
    """(div r) ~ d with full support, ~ d/2 on a flat free surface: the thresholds lie between."""
    for counts in ((20, 20), (10, 10, 10)):
        s = Set(counts)
        out = np.full(s.n, np.nan)
        dv.position_divergence(s.x, s.rho, s.m, s.ptype, s.start, s.nbr, s.n, s.h, s.a_d, out)
        full = s.interior(2.0 * s.h)
        np.testing.assert_allclose(out[full], s.dim, rtol=2e-3)
        top_face = s.fluid & (s.x[:, -1] > s.hi[-1] - s.dp) & np.all(
            (s.x[:, :-1] > 2 * s.h) & (s.x[:, :-1] < s.hi[:-1] - 2 * s.h), axis=1)
        assert top_face.sum() > 0
        assert (out[top_face] < dv.DIV_R_THRESHOLD[s.dim]).all()
        assert (out[top_face] > 0.5 * s.dim - 0.1).all()


def test_inner_set_free_block_2d():
    s = Set((30, 20))
    inner = s.inner()
    # inside: more than 2h (+ the surface row) from every face
    deep = s.interior(2.0 * s.h + s.dp)
    assert deep.sum() > 100 and (inner[deep] == 1).all()
    top = s.fluid & (s.x[:, 1] > s.hi[1] - 2.0 * s.h)
    assert top.sum() >= 3 * 30 and (inner[top] == 0).all()
    bottom = s.fluid & (s.x[:, 1] < 2.0 * s.h)  # free here too
    assert (inner[bottom] == 0).all()


def test_inner_set_block_on_wall_keeps_bottom_rows():
    """Walls fill the support: the bottom rows are inner, the top rows are not."""
    s = Set((30, 20), wall_layers=4)
    inner = s.inner()
    assert (inner[~s.fluid] == 0).all()
    x = s.x
    away_from_sides = (x[:, 0] > 2.0 * s.h + s.dp) & (x[:, 0] < s.hi[0] - 2.0 * s.h - s.dp)
    bottom = s.fluid & away_from_sides & (x[:, 1] < 2.0 * s.h)
    assert bottom.sum() >= 4 * 20 and (inner[bottom] == 1).all()
    top = s.fluid & (x[:, 1] > s.hi[1] - 2.0 * s.h)
    assert (inner[top] == 0).all()


def test_inner_set_3d_cube():
    s = Set((12, 12, 12))
    inner = s.inner()
    deep = s.interior(2.0 * s.h + s.dp)
    assert deep.sum() >= 8 and (inner[deep] == 1).all()
    near = s.fluid & ~s.interior(2.0 * s.h)
    assert (inner[near] == 0).all()


def test_inner_set_with_ghosts_uses_the_exchanged_flags():
    """The last particles play ghosts: without an exchange inner_set refuses; with one that fills
    the ghost flags, the owned result equals the all-owned result."""
    s = Set((24, 16))
    ref = s.inner()
    surf_ref = np.zeros(s.n, np.int8)
    dv.free_surface(s.x, s.rho, s.m, s.ptype, s.start, s.nbr, s.n, s.h, s.a_d, dv.DIV_R_THRESHOLD[2], surf_ref)
    n_owned = s.n - 60
    start, nbr = neighbours(s.x, s.ptype, s.h, n_owned)
    out = np.full(s.n, -1, np.int8)
    with pytest.raises(ValueError):
        dv.inner_set(s.x, s.rho, s.m, s.ptype, start, nbr, n_owned, s.h, s.a_d, 2, out)

    def exchange(flags):
        flags[n_owned:] = surf_ref[n_owned:]

    dv.inner_set(s.x, s.rho, s.m, s.ptype, start, nbr, n_owned, s.h, s.a_d, 2, out, exchange=exchange)
    np.testing.assert_array_equal(out[:n_owned], ref[:n_owned])


# ------------------------------------------------------------------ VEM
def vem_acc(s, p_vem, inner):
    out = np.full((s.n, s.dim), np.nan)
    dv.vem_acceleration(s.x, s.rho, s.m, s.ptype, p_vem, inner, s.start, s.nbr, s.n, s.h, s.a_d, out)
    return out


def test_vem_pressure_formula():
    s = Set((6, 5), wall_layers=2)
    rng = np.random.default_rng(1)
    div_prev = rng.normal(0, 2.0, s.n)
    s.rho[:] *= 1 + rng.normal(0, 0.01, s.n)
    out = np.full(s.n, np.nan)
    c, dt = 15.0, 2e-4
    dv.vem_pressure(s.rho, div_prev, c, dt, s.ptype, s.n, out)
    np.testing.assert_allclose(out[s.fluid], -s.rho[s.fluid] * c * c * dt * div_prev[s.fluid], rtol=1e-15)
    assert np.isnan(out[~s.fluid]).all()


def test_vem_is_zero_without_divergence():
    s = Set((20, 12), wall_layers=4, jitter=0.1)
    p_vem = np.full(s.n, np.nan)  # wall entries are never read
    dv.vem_pressure(s.rho, np.zeros(s.n), 10.0, 1e-4, s.ptype, s.n, p_vem)
    assert np.array_equal(p_vem[s.fluid], np.zeros(s.nf))
    inner = s.inner()
    a = vem_acc(s, p_vem, inner)
    assert np.array_equal(a[s.fluid], np.zeros((s.nf, 2)))


def test_vem_switch_between_sum_and_difference_forms():
    """Uniform negative p^VEM: F = p_b - p_a = 0 exactly in Omega_IN; outside it F = 2 p_a, which
    pulls a top-surface particle into the fluid. Marking that particle inner removes its force;
    for positive p^VEM the inner flags change nothing (sum form everywhere)."""
    s = Set((20, 16))
    inner = s.inner()
    fin = s.fluid & (inner == 1)
    assert fin.sum() > 50
    p_vem = np.full(s.n, -100.0)
    a = vem_acc(s, p_vem, inner)
    assert np.array_equal(a[fin], np.zeros((fin.sum(), 2)))
    top = np.flatnonzero(s.fluid & (s.x[:, 1] > s.hi[1] - s.dp) & np.isclose(s.x[:, 0], 10.5 * s.dp))[0]
    scale = 100.0 / (RHO0 * s.h)
    assert inner[top] == 0 and a[top, 1] < -0.1 * scale
    flipped = inner.copy()
    flipped[top] = 1
    assert np.array_equal(vem_acc(s, p_vem, flipped)[top], [0.0, 0.0])
    p_vem[:] = 100.0
    a_pos = vem_acc(s, p_vem, inner)
    np.testing.assert_array_equal(a_pos, vem_acc(s, p_vem, np.zeros_like(inner)))
    assert a_pos[top, 1] > 0.1 * scale


def test_vem_wall_mirrors_the_fluid_value():
    """A uniform p^VEM has no gradient: next to a wall (which mirrors p_a) the force vanishes to
    round-off, as it does in the bulk; the wall entries (NaN here) are never read."""
    s = Set((20, 12), wall_layers=4)
    inner = s.inner()
    p_vem = np.where(s.fluid, 250.0, np.nan)
    a = vem_acc(s, p_vem, inner)
    x = s.x
    bottom = s.fluid & (x[:, 1] < s.h) & (x[:, 0] > 2 * s.h) & (x[:, 0] < s.hi[0] - 2 * s.h)
    top = s.fluid & (x[:, 1] > s.hi[1] - s.dp) & (x[:, 0] > 2 * s.h) & (x[:, 0] < s.hi[0] - 2 * s.h)
    assert bottom.sum() > 10 and top.sum() > 5
    atop = np.abs(a[top, 1]).min()
    assert atop > 0.1 * 250.0 / (RHO0 * s.h)
    assert np.abs(a[bottom]).max() < 1e-10 * atop
    p_vem = np.where(s.fluid, -250.0, np.nan)
    a = vem_acc(s, p_vem, inner)
    assert (inner[bottom] == 1).all() and np.array_equal(a[bottom], np.zeros((bottom.sum(), 2)))


def brute_force(s, p_vem, inner, psi):
    """O(N^2) oracles of the VEM and HPDC accelerations (module docstring formulas)."""
    a_vem = np.zeros((s.n, s.dim))
    a_h = np.zeros((s.n, s.dim))
    for i in np.flatnonzero(s.fluid):
        r = s.x[i] - s.x
        d = np.sqrt((r * r).sum(axis=1))
        for j in np.flatnonzero((d < 2 * s.h) & (np.arange(s.n) != i)):
            grad = smoothing.f(d[j], s.h, s.a_d) * r[j]
            vj = s.m[j] / s.rho[j]
            pj = p_vem[j] if s.ptype[j] == FLUID else p_vem[i]
            F = pj - p_vem[i] if (p_vem[i] < 0 and inner[i] == 1) else pj + p_vem[i]
            a_vem[i] -= F * grad * vj / s.rho[i]
            psij = psi[j] if s.ptype[j] == FLUID else 0.0
            a_h[i] -= s.m[j] * (psi[i] + psij) / s.rho[j] * grad
    return a_vem, a_h


@pytest.mark.parametrize("dim", [2, 3])
def test_vem_and_hpdc_accelerations_against_brute_force(dim):
    s = Set((10, 8) if dim == 2 else (6, 5, 5), wall_layers=3, jitter=0.15, seed=dim)
    s.ptype[s.n - 7:] = SOLID  # a few structure particles count as boundary too
    s.fluid = s.ptype == FLUID
    s.start, s.nbr = neighbours(s.x, s.ptype, s.h)
    rng = np.random.default_rng(5)
    s.rho[:] *= 1 + rng.normal(0, 0.02, s.n)
    p_vem = rng.normal(0, 50.0, s.n)
    inner = rng.integers(0, 2, s.n).astype(np.int8)
    psi = rng.normal(0, 3.0, s.n)
    ref_vem, ref_h = brute_force(s, p_vem, inner, psi)
    p_vem[~s.fluid] = np.nan  # never read
    psi[~s.fluid] = np.nan
    a = vem_acc(s, p_vem, inner)
    ah = np.full((s.n, dim), np.nan)
    dv.hpdc_acceleration(s.x, s.rho, s.m, s.ptype, psi, s.start, s.nbr, s.n, s.h, s.a_d, ah)
    f = s.fluid
    np.testing.assert_allclose(a[f], ref_vem[f], rtol=1e-10, atol=1e-10 * np.abs(ref_vem[f]).max())
    np.testing.assert_allclose(ah[f], ref_h[f], rtol=1e-10, atol=1e-10 * np.abs(ref_h[f]).max())
    assert np.isnan(a[~f]).all() and np.isnan(ah[~f]).all()


@pytest.mark.parametrize("dim", [2, 3])
def test_fused_passes_are_bitwise_the_separate_ones(dim):
    """The one-loop drivers the simulation uses (div u with the surface flags; the VEM and HPDC
    accelerations together) give exactly the separate kernels' values, which the tests above
    check against formulas and brute force."""
    s = Set((10, 8) if dim == 2 else (6, 5, 5), wall_layers=3, jitter=0.15, seed=dim + 7)
    s.ptype[s.n - 7:] = SOLID
    s.fluid = s.ptype == FLUID
    s.start, s.nbr = neighbours(s.x, s.ptype, s.h)
    rng = np.random.default_rng(11)
    s.rho[:] *= 1 + rng.normal(0, 0.02, s.n)
    s.v[:] = rng.normal(0, 0.3, s.v.shape)
    thr = dv.DIV_R_THRESHOLD[dim]
    div_a, surf_a = np.full(s.n, np.nan), np.full(s.n, -1, np.int8)
    dv.velocity_divergence(s.x, s.v, s.rho, s.m, s.ptype, s.start, s.nbr, s.n, s.h, s.a_d, div_a)
    dv.free_surface(s.x, s.rho, s.m, s.ptype, s.start, s.nbr, s.n, s.h, s.a_d, thr, surf_a)
    div_b, surf_b = np.full(s.n, np.nan), np.full(s.n, -1, np.int8)
    dv.divergence_and_surface(s.x, s.v, s.rho, s.m, s.ptype, s.start, s.nbr, s.n, s.h, s.a_d, thr, div_b, surf_b)
    assert surf_a.any() and not surf_a.all()
    np.testing.assert_array_equal(div_a, div_b)
    np.testing.assert_array_equal(surf_a, surf_b)
    p_vem = rng.normal(0, 50.0, s.n)
    inner = rng.integers(0, 2, s.n).astype(np.int8)
    psi = rng.normal(0, 3.0, s.n)
    a_v, a_h = np.full((s.n, dim), np.nan), np.full((s.n, dim), np.nan)
    dv.vem_acceleration(s.x, s.rho, s.m, s.ptype, p_vem, inner, s.start, s.nbr, s.n, s.h, s.a_d, a_v)
    dv.hpdc_acceleration(s.x, s.rho, s.m, s.ptype, psi, s.start, s.nbr, s.n, s.h, s.a_d, a_h)
    b_v, b_h = np.full((s.n, dim), np.nan), np.full((s.n, dim), np.nan)
    dv.vem_hpdc_acceleration(s.x, s.rho, s.m, s.ptype, p_vem, inner, psi, s.start, s.nbr, s.n, s.h, s.a_d, b_v, b_h)
    assert np.abs(a_v[s.fluid]).max() > 0 and np.abs(a_h[s.fluid]).max() > 0
    np.testing.assert_array_equal(a_v, b_v)
    np.testing.assert_array_equal(a_h, b_h)
    # the fluid-rates loop with VEM and/or HPDC summed in (wcsph, ``dc``) against the plain rates
    # plus the separate accelerations, added in the simulation's former order (VEM, then HPDC);
    # viscosity and diffusion on, walls and structure particles as neighbours, the pressure switch on
    p = 20.0 ** 2 * (s.rho - RHO0)  # the linear EOS (fluid.eos)
    g = np.array([0.0, -9.81, 0.0]) if dim == 2 else np.array([0.0, 0.0, -9.81])
    plates = wcsph.no_thin_plates(s.n, dim)

    def rates(dc):
        a, drho = np.full((s.n, dim), np.nan), np.full(s.n, np.nan)
        wcsph.fluid_rates(s.x, s.v, s.v, s.v, s.rho, p, s.m, s.ptype, s.start, s.nbr, s.n, s.h, s.a_d, g, 20.0, RHO0,
                          wcsph.DIFFUSION["fourtakas"], 0.1, wcsph.VISCOSITY["laminar"], 1e-6, 0.0, True, a, drho,
                          inner, True, plates, dc)
        return a, drho

    a0, d0 = rates(wcsph.NO_DIVERGENCE_CONTROL)
    f = s.fluid
    for want_vem, want_hpdc in ((True, True), (True, False), (False, True)):
        ref = a0.copy()
        if want_vem:
            ref[f] += a_v[f]
        if want_hpdc:
            ref[f] += a_h[f]
        a1, d1 = rates((want_vem, want_hpdc, p_vem, psi))
        assert not np.array_equal(ref[f], a0[f])
        np.testing.assert_array_equal(a1[f], ref[f])
        np.testing.assert_array_equal(d1[f], d0[f])


# ------------------------------------------------------------------ HPDC
def test_hpdc_rate_and_time_step():
    rng = np.random.default_rng(2)
    n = 50
    ptype = np.where(np.arange(n) < 40, FLUID, WALL).astype(np.int8)
    psi = rng.normal(0, 5.0, n)
    div = rng.normal(0, 2.0, n)
    rho = RHO0 * (1 + rng.normal(0, 0.01, n))
    p = rng.normal(0, 1e4, n)
    p[:5] = [4e5, -9e5, 1e6, 0.0, 2e3]  # some above rho (c/K_p)^2: the pressure branch
    c, K_p, h = 20.0, 1.5, 0.02
    out = np.full(n, np.nan)
    dv.hpdc_rate(psi, div, p, rho, ptype, n, c, K_p, h, out)
    rate = np.maximum(c, K_p * np.sqrt(np.abs(p) / rho)) / h
    f = ptype == FLUID
    np.testing.assert_allclose(out[f], -c * c * div[f] - psi[f] * rate[f], rtol=1e-14)
    assert (K_p * np.sqrt(np.abs(p[:3]) / rho[:3]) > c).all()
    assert np.isnan(out[~f]).all()
    p_wall = p.copy()
    p_wall[~f] = 1e12  # boundary pressures do not limit the step
    dt = dv.hpdc_time_step(p_wall, rho, ptype, n, h, K_p)
    assert dt == pytest.approx(h / (K_p * np.sqrt((np.abs(p[f]) / rho[f]).max())), rel=1e-14)
    assert dv.hpdc_time_step(np.where(f, 0.0, 1e9), rho, ptype, n, h, K_p) == math.inf
    assert dv.HPDC_KP == 1.0


def integrate(s, c0, nsteps, hpdc, record_from=None, delta=0.1):
    """Midpoint predictor-corrector of the fluid with optional HPDC (psi advected as a state):

        x* = x + dt/2 v, v* = v + dt/2 a, rho* = rho + dt/2 drho, psi* = psi + dt/2 dpsi
        v' = v + dt a*, x' = x + dt/2 (v + v'), rho' = rho + dt drho*, psi' = psi + dt dpsi*

    with dt = 0.2 h / c0, delta-SPH (Molteni, delta = 0.1), no viscosity, no gravity, no walls.
    Returns psi, div and the RMS over Omega_IN of div u at each step from ``record_from``."""
    n, dim, h = s.n, s.dim, s.h
    dt = 0.2 * h / c0
    x, v, rho, m, ptype = s.x, s.v, s.rho, s.m, s.ptype
    gid = np.arange(n, dtype=np.int64)
    p = np.zeros(n)
    a = np.zeros((n, dim))
    ah = np.zeros((n, dim))
    drho = np.zeros(n)
    psi = np.zeros(n)
    dpsi = np.zeros(n)
    div = np.zeros(n)
    inner = np.zeros(n, np.int8)
    g = np.zeros(3)
    rms = []

    def rates(start, nbr):
        eos.update_fluid_pressure(rho, p, ptype, n, c0 * c0, RHO0)
        wcsph.fluid_rates(x, v, v, v, rho, p, m, ptype, start, nbr, n, h, s.a_d, g, c0, RHO0,
                          wcsph.DIFFUSION["molteni"], delta, wcsph.VISCOSITY["none"], 0.0, 0.0, False, a, drho,
                          np.zeros(len(x), np.int8), False, wcsph.no_thin_plates(len(x), x.shape[1]),
                          wcsph.NO_DIVERGENCE_CONTROL)
        dv.velocity_divergence(x, v, rho, m, ptype, start, nbr, n, h, s.a_d, div)
        if hpdc:
            dv.hpdc_rate(psi, div, p, rho, ptype, n, c0, dv.HPDC_KP, h, dpsi)
            dv.hpdc_acceleration(x, rho, m, ptype, psi, start, nbr, n, h, s.a_d, ah)
            a[:] += ah

    for step in range(nsteps):
        cells = CellList(x.min(axis=0) - h, 2.4 * h)
        cells.sort(x, gid)
        nl = NeighbourList(2.4 * h)
        nl.build(x, ptype, cells, n)
        rates(nl.start, nl.nbr)
        if hpdc:  # the HPDC limit (times the same CFL factor) never binds here
            assert dt <= 0.2 * dv.hpdc_time_step(p, rho, ptype, n, h, dv.HPDC_KP)
        if record_from is not None and step >= record_from:
            dv.inner_set(x, rho, m, ptype, nl.start, nl.nbr, n, h, s.a_d, dim, inner)
            rms.append(dv.rms_divergence(div, inner))
        x0, v0, rho0, psi0 = x.copy(), v.copy(), rho.copy(), psi.copy()
        a0, drho0, dpsi0 = a.copy(), drho.copy(), dpsi.copy()
        x[:] = x0 + 0.5 * dt * v0
        v[:] = v0 + 0.5 * dt * a0
        rho[:] = rho0 + 0.5 * dt * drho0
        psi[:] = psi0 + 0.5 * dt * dpsi0
        rates(nl.start, nl.nbr)
        v[:] = v0 + dt * a
        x[:] = x0 + 0.5 * dt * (v0 + v)
        rho[:] = rho0 + dt * drho
        psi[:] = psi0 + dt * dpsi
    return psi, div, np.array(rms)


def test_psi_stays_zero_for_rigid_translation(one_thread):
    s = Set((14, 12), dp=0.02)
    s.v[:] = [0.7, -0.4]
    x_start = s.x.copy()
    psi, div, _ = integrate(s, c0=10.0, nsteps=6, hpdc=True)
    assert np.array_equal(psi, np.zeros(s.n))
    assert np.array_equal(div, np.zeros(s.n))
    assert np.abs(s.x - x_start - 6 * 0.2 * s.h / 10.0 * np.array([0.7, -0.4])).max() < 1e-12


def test_hpdc_reduces_divergence_of_a_compressed_patch(one_thread):
    """Patch impact: a free 2D square (L = 1 m, 30 x 30 particles, h = 2 dp) starts with the
    compressive field u = -k (x - x_c) (k = 1/s, div u = -2k), c_f = 10 m/s, no walls, no
    gravity. The compression rings as acoustic (breathing) oscillations; HPDC damps them. Both
    runs last 1 s (10 acoustic crossings L/c_f); the measure is the RMS over time of the RMS of
    div u over Omega_IN during the second half. Measured: 0.445 without, 0.0255 with HPDC (17.5x).
    The ratio grows with time (0.1-s windows: 1.3x at the start, 10x after 0.4 s, 27x at 0.75 s),
    then shrinks again after ~1.1 s as delta-SPH diffusion also damps the run without HPDC."""
    res = {}
    N, dp = 30, 1.0 / 30
    c0 = 10.0
    nsteps = int(round(1.0 / (0.2 * 2 * dp / c0)))
    for hpdc in (False, True):
        s = Set((N, N), dp=dp)
        s.v[:] = -1.0 * (s.x - s.x.mean(axis=0))
        _, _, rms = integrate(s, c0, nsteps, hpdc, record_from=nsteps // 2)
        assert np.isfinite(rms).all()
        res[hpdc] = math.sqrt(np.mean(rms ** 2))
    ratio = res[False] / res[True]
    assert ratio >= 10.0, f"RMS div u: {res[False]:.4g} without, {res[True]:.4g} with HPDC (ratio {ratio:.2f})"
