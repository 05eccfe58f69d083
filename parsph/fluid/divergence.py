"""Velocity-divergence error control of the fluid: VEM and HPDC (VALIDATION.md, "Divergence-error
control in the fluid"), with the velocity divergence and the free-surface / inner-set detection
they rely on.

Notation as in ``fluid.wcsph``: F_ij = (dW/dr)/r, so grad_i W_ij = F_ij r_ij with r_ij = x_i - x_j;
u_ij = v_i - v_j; V_j = m_j / rho_j; every kernel tests |r_ij| < 2h itself (the Verlet list has a
skin). Particle types: FLUID, WALL, SOLID (boundary = not FLUID).

Velocity divergence (the sum of the continuity equation):
    (div u)_i = -sum_j u_ij . grad_i W_ij V_j = -sum_j (u_ij . r_ij) F_ij V_j,
over every neighbour, fluid and boundary; a boundary particle contributes with its own velocity
v_j, so a moving wall or a deforming structure counts. ``wcsph`` computes
drho_i/dt = rho_i sum_j (u_ij . r_ij) F_ij V_j + D_i with the same products in the same order, so
without density diffusion drho_i/dt = -rho_i (div u)_i to the last bit (tested).

Free surface and the inner set Omega_IN (two passes):
    (div r)_i = -sum_j r_ij . grad_i W_ij V_j = -sum_j |r_ij|^2 F_ij V_j      (all neighbours)
  1. ``free_surface``: fluid i is a surface particle when (div r)_i < theta_d;
  2. ``inner_from_surface``: fluid i is in Omega_IN when it is not a surface particle and no fluid
     surface particle lies within 2h of it.
  (div r) is the SPH estimate of div x = d: about d where the support is full, about d/2 on a
  flat free surface, less at corners and splashes. Thresholds theta_2 = 1.5, theta_3 = 2.4
  (Lee et al. 2008, JCP 227:8417, free-surface detection of ISPH; the same test is discussed
  against the eigenvalue criterion of the renormalisation matrix by Marrone et al. 2010,
  JCP 229:3652, "Fast free-surface detection and level-set function definition in SPH
  solvers"). The divergence of position is chosen over Marrone's eigenvalue test because
  it needs no matrix inversion per particle, is the same in 2D and 3D and is one more sum of
  the kind the continuity loop already does. Walls and structure particles are summed like
  fluid ones, so a particle whose support is filled by boundary particles has (div r) ~ d: a
  block resting on a floor keeps its bottom rows in Omega_IN. The second pass widens the
  surface band to a layer at least 2h thick: Omega_IN is where the difference form of VEM
  (below) is allowed, and that form is only consistent where the whole support of a particle
  is free of surface particles (Khayyer et al. 2023). Pass 1 alone marks only the outermost row
  on a lattice at h = 2 dp ((div r) = 1.18 there, 1.63 one row below, 2.00 from the fourth row
  on, in 2D), which would let particles one row from the surface use it.

VEM, velocity-divergence error mitigation (Khayyer, Shimizu, Gotoh & Hattori 2023, Appl. Math.
Model. 116, "Enhanced resolution of the continuity equation in explicit weakly compressible SPH
simulations of incompressible free-surface fluid flows"; reference quoted from memory):
    p_a^VEM = -rho_a c^2 dt <div u>_a^(k-1)        (div u of the previous step)
    a_a^VEM = -(1/rho_a) sum_b F(p_a, p_b) grad_a W_ab V_b,
    F(p_a, p_b) = p_b + p_a   if p_a >= 0 or a not in Omega_IN,
                = p_b - p_a   otherwise (negative p_a inside the fluid: no tensile clumping).
  Boundary neighbours b carry p_b = p_a ("mirror"). p^VEM is a projection-like pressure: it is
  driven by the fluid's own velocity divergence and has no hydrostatic or wall-acceleration part,
  so its condition at an impermeable wall is a zero normal gradient (the wall velocity is
  imposed; nothing is to be corrected across it). The mirror value is the pairwise form of that
  Neumann condition, the counterpart of the Adami extrapolation the main pressure term uses
  without its g and a_w terms. Consequences: a uniform p^VEM gives no force next to a wall (a
  constant pressure has no gradient; a zero wall value would push or pull the fluid at the wall
  by 2 p_a sum grad W V and act like a free surface, releasing the correction through the wall);
  compressed fluid next to a wall (p_a > 0) is pushed off the wall like in the main term; in the
  difference form the wall pair vanishes. With p^VEM = 0 everywhere every F is zero and the term
  is exactly zero. The boundary entries of ``p_vem`` are never read.

HPDC, hyperbolic/parabolic divergence cleaning (Fourtakas, Vacondio & Rogers 2025, Comput.
Fluids 295:106638, "Divergence cleaning for weakly compressible SPH"; after Dedner et al. 2002):
    d psi_i/dt = -c_h^2 (div u)_i - psi_i / tau_i,   c_h = c_f,
    1/tau_i = max(c_f, K_p sqrt(|p_i| / rho_i)) / h,
    a_i^HPDC = -sum_j m_j (psi_i + psi_j) / rho_j grad_i W_ij,   psi_j = 0 for boundary j,
    extra time-step limit dt <= C h / max_i (K_p sqrt(|p_i| / rho_i)) (C: the caller's CFL factor).
  psi has the units of p/rho (m^2/s^2) and travels with the particles (a state variable of the
  integrator, refreshed on ghosts like v). Without the decay the pair (psi, u) carries
  divergence errors away at c_h; the decay removes them: where tau is short, psi ~ -c_h^2 tau
  div u and the momentum term acts like a bulk viscosity of order c_f h that damps the
  compressive (acoustic) part of the velocity only. The pair term is not antisymmetric when
  rho_i != rho_j (m_i V_j != m_j V_i), as written in VALIDATION.md; momentum is conserved to
  O(rho_i - rho_j) only.
  K_p: default ``HPDC_KP = 1``. The value used by the paper could not be looked up from this
  workplace; the default was chosen so that 1/tau = c_f/h (tau = h/(sigma c_h) with sigma = 1
  in the SPH form of Dedner's parabolic term, Tricco & Price 2012, JCP 231:7214) wherever the
  weakly compressible regime holds (|p| < rho c_f^2, i.e. density errors below 100 %): the
  pressure-based branch then acts only as a safeguard, and its time-step limit is never below the
  acoustic one. A larger K_p makes psi decay faster where the pressure is high (impacts: p ~ rho c U,
  so sqrt(p/rho) ~ c_f sqrt(Ma)); with K_p > 1 the extra limit can bind. Note that a larger
  1/tau shortens tau and so weakens the bulk-viscosity-like damping c_h^2 tau of long waves:
  K_p trades long-wave cleaning for a faster local decay of psi.

Parallel runs: ``inner_from_surface`` reads the surface flags of ghost neighbours, and
``vem_acceleration`` / ``hpdc_acceleration`` read p^VEM / psi of ghost fluid neighbours; the
caller refreshes those on ghosts between the passes (``inner_set`` takes an ``exchange``
callable for this). Each body gathers over neighbours and writes only particle i (no atomics), so
the bodies run under numba.prange and as one CUDA thread per particle.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.particles.fields import FLUID
from parsph.sph import smoothing

DIV_R_THRESHOLD = {2: 1.5, 3: 2.4}
"""(div r) below which a fluid particle is a free-surface particle (Lee et al. 2008)."""

HPDC_KP = 1.0
"""Default K_p of the HPDC decay rate (module docstring: why 1)."""


class Bodies(NamedTuple):
    velocity_divergence: object
    position_divergence: object
    inner_from_surface: object
    vem_pressure: object
    vem_acceleration: object
    hpdc_rate: object
    hpdc_acceleration: object
    velocity_position_divergence: object
    vem_hpdc_acceleration: object
    vem_hpdc_pair: object


def build(jit, w_kernel, f_kernel):
    """Compile the per-particle bodies with ``jit`` (CPU: ``CPU_JIT``; CUDA: device functions).

    ``w_kernel`` is taken for the same call shape as the other physics modules; the bodies here
    need only F = (dW/dr)/r (``f_kernel``).
    """

    # The passes are bound by the neighbour traversal, not by arithmetic (each costs about as much
    # as the whole fluid-rates loop), so each pair of sums that the simulation needs together is
    # one loop: velocity_position_divergence_one (div u, div r) and vem_hpdc_acceleration_one
    # (a^VEM, a^HPDC), with flags for the parts wanted. The single-quantity bodies call them: one
    # loop body per concern, and a sum has the same bits whichever caller made it.
    @jit
    def velocity_position_divergence_one(i, x, v, rho, m, start, nbr, h, a_d, want_u, out):
        """out_i = (div u)_i = -sum_j (u_ij . r_ij) F_ij V_j when want_u (the products and order of
        the continuity sum in wcsph, so -rho_i (div u)_i equals its rate bit for bit); returns
        (div r)_i = -sum_j |r_ij|^2 F_ij V_j. Both over all neighbours."""
        three = x.shape[1] == 3
        r2max = 4.0 * h * h
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2] if three else 0.0
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2] if three else 0.0
        s = 0.0
        sr = 0.0
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):  # unsigned: backend.py
            j = np.uint64(nbr[k])
            dx = xi0 - x[j, 0]
            dy = xi1 - x[j, 1]
            dz = (xi2 - x[j, 2]) if three else 0.0
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= r2max:
                continue
            fij = f_kernel(np.sqrt(r2), h, a_d)
            vj = m[j] / rho[j]
            if want_u:
                du0 = vi0 - v[j, 0]
                du1 = vi1 - v[j, 1]
                du2 = (vi2 - v[j, 2]) if three else 0.0
                udr = du0 * dx + du1 * dy + du2 * dz
                s += udr * fij * vj
            sr += r2 * fij * vj
        if want_u:
            out[i] = -s
        return -sr

    @jit
    def velocity_divergence_one(i, x, v, rho, m, start, nbr, h, a_d, out):
        """out_i = (div u)_i (velocity_position_divergence_one)."""
        velocity_position_divergence_one(i, x, v, rho, m, start, nbr, h, a_d, True, out)

    @jit
    def position_divergence_one(i, x, rho, m, start, nbr, h, a_d):
        """(div r)_i (returned; velocity_position_divergence_one without the velocity)."""
        return velocity_position_divergence_one(i, x, x, rho, m, start, nbr, h, a_d, False, rho)

    @jit
    def inner_from_surface_one(i, x, ptype, surface, start, nbr, h):
        """1 when neither i nor any fluid neighbour within 2h is a surface particle (returned)."""
        if surface[i] != 0:
            return 0
        three = x.shape[1] == 3
        r2max = 4.0 * h * h
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2] if three else 0.0
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):  # unsigned: backend.py
            j = np.uint64(nbr[k])
            if ptype[j] != FLUID or surface[j] == 0:
                continue
            dx = xi0 - x[j, 0]
            dy = xi1 - x[j, 1]
            dz = (xi2 - x[j, 2]) if three else 0.0
            if dx * dx + dy * dy + dz * dz < r2max:
                return 0
        return 1

    @jit
    def vem_pressure_one(i, rho, div_prev, c, dt, out):
        """p_i^VEM = -rho_i c^2 dt <div u>_i^(k-1)."""
        out[i] = -rho[i] * c * c * dt * div_prev[i]

    @jit
    def hpdc_rate_one(i, psi, div, p, rho, c_h, K_p, h, out):
        """d psi_i/dt = -c_h^2 (div u)_i - psi_i max(c_h, K_p sqrt(|p_i|/rho_i)) / h."""
        cp = K_p * np.sqrt(abs(p[i]) / rho[i])
        rate = (c_h if c_h > cp else cp) / h
        out[i] = -c_h * c_h * div[i] - psi[i] * rate

    @jit
    def vem_hpdc_pair(j, fluid, fij, mj, rhoj, p_vem, pi, sgn, psi, psii, want_vem, want_hpdc):
        """The pair (i, j) coefficients (c_VEM, c_HPDC) of the wanted accelerations, each times r_ij:
        a_i^VEM = -(1/rho_i) sum_j c_VEM r_ij, c_VEM = F(p_i, p_j) F_ij m_j/rho_j (F = p_j + sgn p_i,
        boundary p_j = p_i); a_i^HPDC = sum_j c_HPDC r_ij, c_HPDC = -m_j (psi_i + psi_j)/rho_j F_ij
        (psi_j = 0 on boundary j). ``fluid``: j is a fluid particle. One source for the loop below
        and the fluid-rates loop (fluid.wcsph), which sums them too."""
        ce = 0.0
        ch = 0.0
        if want_vem:
            pj = p_vem[j] if fluid else pi
            ce = (pj + sgn * pi) * fij * (mj / rhoj)
        if want_hpdc:
            s = psii + psi[j] if fluid else psii
            ch = -mj * s / rhoj * fij
        return ce, ch

    @jit
    def vem_hpdc_acceleration_one(i, x, rho, m, ptype, p_vem, inner, psi, start, nbr, h, a_d, want_vem, want_hpdc,
                                  out_vem, out_hpdc):
        """One loop for the wanted ones of
            out_vem_i  = a_i^VEM  = -(1/rho_i) sum_j F(p_i, p_j) F_ij r_ij V_j, boundary p_j = p_i (mirror),
            out_hpdc_i = a_i^HPDC = -sum_j m_j (psi_i + psi_j)/rho_j F_ij r_ij, psi_j = 0 on boundary j."""
        three = x.shape[1] == 3
        r2max = 4.0 * h * h
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2] if three else 0.0
        pi = p_vem[i] if want_vem else 0.0
        sgn = -1.0 if (pi < 0.0 and inner[i] != 0) else 1.0  # F = p_j + sgn p_i
        psii = psi[i] if want_hpdc else 0.0
        ax = 0.0
        ay = 0.0
        az = 0.0
        bx = 0.0
        by = 0.0
        bz = 0.0
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):  # unsigned: backend.py
            j = np.uint64(nbr[k])
            dx = xi0 - x[j, 0]
            dy = xi1 - x[j, 1]
            dz = (xi2 - x[j, 2]) if three else 0.0
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= r2max:
                continue
            fij = f_kernel(np.sqrt(r2), h, a_d)
            ce, ch = vem_hpdc_pair(j, ptype[j] == FLUID, fij, m[j], rho[j], p_vem, pi, sgn, psi, psii, want_vem,
                                   want_hpdc)
            if want_vem:
                ax += ce * dx
                ay += ce * dy
                az += ce * dz
            if want_hpdc:
                bx += ch * dx
                by += ch * dy
                bz += ch * dz
        if want_vem:
            ri = 1.0 / rho[i]
            out_vem[i, 0] = -ri * ax
            out_vem[i, 1] = -ri * ay
            if three:
                out_vem[i, 2] = -ri * az
        if want_hpdc:
            out_hpdc[i, 0] = bx
            out_hpdc[i, 1] = by
            if three:
                out_hpdc[i, 2] = bz

    @jit
    def vem_acceleration_one(i, x, rho, m, ptype, p_vem, inner, start, nbr, h, a_d, out):
        """out_i = a_i^VEM (vem_hpdc_acceleration_one)."""
        vem_hpdc_acceleration_one(i, x, rho, m, ptype, p_vem, inner, p_vem, start, nbr, h, a_d, True, False, out,
                                  out)

    @jit
    def hpdc_acceleration_one(i, x, rho, m, ptype, psi, start, nbr, h, a_d, out):
        """out_i = a_i^HPDC (vem_hpdc_acceleration_one)."""
        vem_hpdc_acceleration_one(i, x, rho, m, ptype, psi, ptype, psi, start, nbr, h, a_d, False, True, out, out)

    return Bodies(velocity_divergence_one, position_divergence_one, inner_from_surface_one,
                  vem_pressure_one, vem_acceleration_one, hpdc_rate_one, hpdc_acceleration_one,
                  velocity_position_divergence_one, vem_hpdc_acceleration_one, vem_hpdc_pair)


_b = build(CPU_JIT, smoothing.w, smoothing.f)
_velocity_divergence_one = _b.velocity_divergence
_position_divergence_one = _b.position_divergence
_inner_from_surface_one = _b.inner_from_surface
_vem_pressure_one = _b.vem_pressure
_vem_acceleration_one = _b.vem_acceleration
_hpdc_rate_one = _b.hpdc_rate
_hpdc_acceleration_one = _b.hpdc_acceleration
_velocity_position_divergence_one = _b.velocity_position_divergence
_vem_hpdc_acceleration_one = _b.vem_hpdc_acceleration
_vem_hpdc_pair = _b.vem_hpdc_pair


# ------------------------------------------------------------------------------- drivers
@PARALLEL_JIT
def velocity_divergence(x, v, rho, m, ptype, start, nbr, n, h, a_d, out):
    """out_i = (div u)_i for every owned fluid particle (module docstring); others untouched."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            _velocity_divergence_one(i, x, v, rho, m, start, nbr, h, a_d, out)


@PARALLEL_JIT
def position_divergence(x, rho, m, ptype, start, nbr, n, h, a_d, out):
    """out_i = (div r)_i for every owned fluid particle; others untouched."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            out[i] = _position_divergence_one(i, x, rho, m, start, nbr, h, a_d)


@PARALLEL_JIT
def free_surface(x, rho, m, ptype, start, nbr, n, h, a_d, threshold, out_surface):
    """Pass 1: out_surface_i = 1 if fluid i has (div r)_i < threshold, else 0 (0 for boundary
    particles, which are never surface particles)."""
    for i in numba.prange(n):
        s = 0
        if ptype[i] == FLUID:
            if _position_divergence_one(i, x, rho, m, start, nbr, h, a_d) < threshold:
                s = 1
        out_surface[i] = s


@PARALLEL_JIT
def inner_from_surface(x, ptype, surface, start, nbr, n, h, out_inner):
    """Pass 2: out_inner_i = 1 for fluid i in Omega_IN (no surface particle, itself included,
    within 2h), else 0 (also for boundary particles). ``surface`` must be valid on ghosts."""
    for i in numba.prange(n):
        s = 0
        if ptype[i] == FLUID:
            s = _inner_from_surface_one(i, x, ptype, surface, start, nbr, h)
        out_inner[i] = s


def inner_set(x, rho, m, ptype, start, nbr, n, h, a_d, dim, out_inner, threshold=None, exchange=None,
              surface=None, v=None, out_div=None):
    """Omega_IN as int8 flags of the owned particles (1 = inner fluid), both passes.

    ``threshold`` defaults to ``DIV_R_THRESHOLD[dim]``. The ghosts' surface flags are needed
    between the passes: ``exchange(surface)``, when given, is called on every rank, with or
    without ghosts (it may be collective), and must fill ``surface[n:]`` (a halo refresh of the
    flags); with ghosts (len(x) > n) and no ``exchange`` a ValueError is raised rather than
    reading unset flags. ``surface`` (int8, len(x)) may be given to receive the pass-1 flags.
    With ``v`` and ``out_div`` pass 1 also writes (div u) into ``out_div`` (one loop,
    ``divergence_and_surface``). Returns ``surface``.
    """
    if threshold is None:
        threshold = DIV_R_THRESHOLD[int(dim)]
    ntot = x.shape[0]
    if surface is None:
        surface = np.zeros(ntot, dtype=np.int8)
    if out_div is not None:
        divergence_and_surface(x, v, rho, m, ptype, start, nbr, n, h, a_d, float(threshold), out_div, surface)
    else:
        free_surface(x, rho, m, ptype, start, nbr, n, h, a_d, float(threshold), surface)
    if exchange is not None:
        # always, not only when this rank has ghosts: in a parallel run the refresh is collective,
        # and a rank without ghosts that skipped it would leave its neighbours waiting
        exchange(surface)
    elif ntot > n:
        raise ValueError(f"inner_set: {ntot - n} ghost particles need their surface flags: pass exchange=")
    inner_from_surface(x, ptype, surface, start, nbr, n, h, out_inner)
    return surface


@PARALLEL_JIT
def vem_pressure(rho, div_prev, c, dt, ptype, n, out):
    """out_i = p_i^VEM = -rho_i c^2 dt <div u>_i^(k-1) for owned fluid particles."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            _vem_pressure_one(i, rho, div_prev, c, dt, out)


@PARALLEL_JIT
def vem_acceleration(x, rho, m, ptype, p_vem, inner, start, nbr, n, h, a_d, out):
    """out_i = a_i^VEM (written, not added) for owned fluid particles (module docstring)."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            _vem_acceleration_one(i, x, rho, m, ptype, p_vem, inner, start, nbr, h, a_d, out)


@PARALLEL_JIT
def hpdc_rate(psi, div, p, rho, ptype, n, c_h, K_p, h, out):
    """out_i = d psi_i/dt for owned fluid particles (module docstring)."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            _hpdc_rate_one(i, psi, div, p, rho, c_h, K_p, h, out)


@PARALLEL_JIT
def hpdc_acceleration(x, rho, m, ptype, psi, start, nbr, n, h, a_d, out):
    """out_i = a_i^HPDC (written, not added) for owned fluid particles (module docstring)."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            _hpdc_acceleration_one(i, x, rho, m, ptype, psi, start, nbr, h, a_d, out)


@PARALLEL_JIT
def divergence_and_surface(x, v, rho, m, ptype, start, nbr, n, h, a_d, threshold, out_div, out_surface):
    """velocity_divergence and free_surface (pass 1 of the inner set) in one neighbour loop:
    the same values, bit for bit."""
    for i in numba.prange(n):
        s = 0
        if ptype[i] == FLUID:
            if _velocity_position_divergence_one(i, x, v, rho, m, start, nbr, h, a_d, True, out_div) < threshold:
                s = 1
        out_surface[i] = s


@PARALLEL_JIT
def vem_hpdc_acceleration(x, rho, m, ptype, p_vem, inner, psi, start, nbr, n, h, a_d, out_vem, out_hpdc):
    """vem_acceleration and hpdc_acceleration in one neighbour loop (the same values, bit for
    bit); both written, not added, for owned fluid particles."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            _vem_hpdc_acceleration_one(i, x, rho, m, ptype, p_vem, inner, psi, start, nbr, h, a_d, True, True,
                                       out_vem, out_hpdc)


@PARALLEL_JIT
def _max_pressure_speed2(p, rho, ptype, n):
    s = np.zeros(n)
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            s[i] = abs(p[i]) / rho[i]
    if n == 0:
        return 0.0
    return s.max()


def hpdc_time_step(p, rho, ptype, n, h, K_p) -> float:
    """h / max_i (K_p sqrt(|p_i|/rho_i)) over owned fluid particles; inf when that is zero.

    The caller multiplies by its CFL factor and takes the minimum over ranks, as for the
    acoustic limit (stepping.timestep)."""
    smax = K_p * math.sqrt(_max_pressure_speed2(p, rho, ptype, n))
    return h / smax if smax > 0.0 else math.inf


def rms_divergence(div, inner, comm=None) -> float:
    """sqrt(mean (div u)_i^2) over the particles with inner_i = 1 (nan when there are none).

    ``div`` and ``inner`` cover the owned particles (len(inner) of them are read). With ``comm``
    (parallel.comm) the sum and count are reduced over ranks."""
    sel = np.asarray(inner) != 0
    d = np.asarray(div)[: len(sel)][sel]
    s2 = float(np.dot(d, d))
    cnt = int(sel.sum())
    if comm is not None:
        s2 = comm.allreduce_sum(s2)
        cnt = comm.allreduce_sum(cnt)
    return math.sqrt(s2 / cnt) if cnt > 0 else math.nan
