"""Fluid-structure coupling: structure particles are moving wall particles for the fluid, and
the structure receives the exact opposite of every fluid-structure pair force.

For the fluid a structure particle s is a boundary particle like a wall (Adami, Hu & Adams 2012):
its pressure and density are extrapolated from the fluid (boundary.walls; the (g - a_s) term
uses a_s = 0 unless fsi.structure_acceleration, because the structure's acceleration is only
known from the previous step and that lagged feedback drives light plates unstable), its
velocity enters the continuity equation and,
through the no-slip ghost velocity vw_s = 2 v_s - <v_f>, the viscous term. The volume it stands
for is its reference volume V0_s: the fluid kernels see the mass mf_s = rho0_fluid V0_s, so
V_s = mf_s / rho_s ~ V0_s whatever the structure's density.

Force on the structure (Zhan, Luo & Khayyer 2025; Khayyer et al. 2021 JCP):

    f_s = - sum_{f fluid} m_f a_{f<-s},      a_s^FSI = f_s / m_s

where a_{f<-s} is the acceleration of fluid particle f due to s, evaluated by the one definition
of the fluid-boundary pair force, fluid.wcsph.boundary_pair (pressure with the VEM pressure
switch, laminar viscosity or artificial viscosity), plus the boundary pairs of VEM (mirrored
p_VEM) and HPDC (psi = 0 on the boundary) of fluid.divergence. Each pair therefore contributes m_f a_{f<-s} to the fluid and exactly
the negative to the structure: sum_f m_f a_f^(from structures) + sum_s f_s = 0 to round-off
(tests/unit/test_fsi.py). Gravity is not part of a_{f<-s}. A thin-plate particle (parsph.fsi.thin)
also receives the opposite of the forces of its copies (fluid.wcsph docstring), evaluated by the
same function (wcsph thin_boundary) on the same numbers.

The body runs over owned structure particles and sums over their fluid neighbours (the
neighbour list of a non-fluid particle lists fluid neighbours only), in list order, so it is
the same on any rank count; fluid ghosts must carry current x, v, rho, p.
"""
from __future__ import annotations

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.fluid import wcsph
from parsph.particles.fields import FLUID, SOLID
from parsph.sph import smoothing


def build(jit, f_kernel, pair_suction, boundary_pair, thin_boundary):
    @jit
    def structure_force_one(j, x, v, vw, rho, p, mf, m, ptype, start, nbr, h, a_d, c0, viscosity, nu,
                            alpha_av, no_slip, inner, tic, pvem, vem, psi, hpdc, out, rho0, gvec, plates):
        """out_j = -(1/m_j) sum_f m_f a_{f<-j} (module docstring)."""
        tT = plates[3]  # one tuple: see fluid.wcsph.fluid_rates_one
        suction = pair_suction(plates[7], True)  # walls.suction for a structure particle
        three = x.shape[1] == 3
        eta2 = 0.01 * h * h
        r2max = 4.0 * h * h
        fx = 0.0
        fy = 0.0
        fz = 0.0
        xj0 = x[j, 0]
        xj1 = x[j, 1]
        xj2 = x[j, 2] if three else 0.0
        rhoj = rho[j]
        pj = p[j]
        mj = mf[j]
        thin = tT[j] > 0.0
        for k in range(np.uint64(start[j]), np.uint64(start[j + 1])):  # unsigned: backend.py
            i = np.uint64(nbr[k])
            if ptype[i] != FLUID:
                continue
            # the pair exactly as the fluid particle i evaluates it (fluid.wcsph.fluid_rates_one)
            dx = x[i, 0] - xj0
            dy = x[i, 1] - xj1
            dz = (x[i, 2] - xj2) if three else 0.0
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= r2max:
                continue
            fij = f_kernel(np.sqrt(r2), h, a_d)
            du0 = v[i, 0] - v[j, 0]
            du1 = v[i, 1] - v[j, 1]
            du2 = (v[i, 2] - v[j, 2]) if three else 0.0
            udr = du0 * dx + du1 * dy + du2 * dz
            w0 = v[i, 0] - vw[j, 0]
            w1 = v[i, 1] - vw[j, 1]
            w2 = (v[i, 2] - vw[j, 2]) if three else 0.0
            pi = p[i]
            if tic and pi < 0.0 and inner[i] != 0:
                pi = -pi
            if thin:
                # this side's pressure and ghost velocity, the particle and its copies (fluid.wcsph)
                t0, t1, t2, _ = thin_boundary(x[i, 0], x[i, 1], x[i, 2] if three else 0.0, v[i, 0], v[i, 1],
                                              v[i, 2] if three else 0.0, v, j, dx, dy, dz, three, rho[i], pi, mj, h,
                                              a_d, c0, rho0, gvec, eta2, viscosity, nu, alpha_av, no_slip, plates)
            else:
                t0, t1, t2 = boundary_pair(dx, dy, dz, r2, fij, w0, w1, w2, udr, rho[i], rhoj, pi, pj, mj, h,
                                           c0, eta2, viscosity, nu, alpha_av, no_slip, suction)
            # divergence control (fluid.divergence): VEM with the mirrored p_VEM of a boundary
            # neighbour, HPDC with psi = 0 on it
            c = 0.0
            if vem:
                pv = pvem[i]
                sg = -1.0 if (pv < 0.0 and inner[i] != 0) else 1.0
                c -= (pv + sg * pv) * fij * (mj / rhoj) / rho[i]
            if hpdc:
                c -= mj * psi[i] / rhoj * fij
            mi = mf[i]
            fx -= mi * (t0 + c * dx)
            fy -= mi * (t1 + c * dy)
            fz -= mi * (t2 + c * dz)
        inv = 1.0 / m[j]
        out[j, 0] = fx * inv
        out[j, 1] = fy * inv
        if three:
            out[j, 2] = fz * inv

    return structure_force_one


_structure_force_one = build(CPU_JIT, smoothing.f, wcsph._pair_suction, wcsph._boundary_pair, wcsph._thin_boundary)


@PARALLEL_JIT
def structure_force(x, v, vw, rho, p, mf, m, ptype, start, nbr, n, h, a_d, c0, viscosity, nu, alpha_av, no_slip,
                    inner, tic, pvem, vem, psi, hpdc, out, rho0, gvec, plates):
    """a^FSI of every owned structure particle (module docstring); other rows are left alone."""
    for j in numba.prange(n):
        if ptype[j] == SOLID:
            _structure_force_one(j, x, v, vw, rho, p, mf, m, ptype, start, nbr, h, a_d, c0, viscosity, nu,
                                 alpha_av, no_slip, inner, tic, pvem, vem, psi, hpdc, out, rho0, gvec, plates)


@numba.njit(cache=True)
def closest_fluid_pair(x, ptype, gid, start, nbr, n):
    """The closest pair of an owned structure particle j and a fluid particle i of its list: the
    penetration diagnostic of VALIDATION.md case 3. Returns (squared distance, i, j); (inf, -1, -1)
    when no fluid particle is within the list radius. Ties go to the lower (fluid gid, structure
    gid), so the choice does not depend on the order of the lists or on the rank count."""
    best = np.inf
    bi = -1
    bj = -1
    dim = x.shape[1]
    for j in range(n):
        if ptype[j] != SOLID:
            continue
        for k in range(start[j], start[j + 1]):
            i = nbr[k]
            if ptype[i] != FLUID:
                continue
            r2 = 0.0
            for d in range(dim):
                t = x[i, d] - x[j, d]
                r2 += t * t
            if r2 < best or (r2 == best and (gid[i] < gid[bi] or (gid[i] == gid[bi] and gid[j] < gid[bj]))):
                best = r2
                bi = i
                bj = j
    return best, bi, bj


def closest_fluid(x, ptype, gid, start, nbr, n, comm):
    """(distance, position of the fluid particle) of the closest fluid-structure pair over all
    ranks ((inf, NaNs) when there is none): the minimum distance, then the lowest fluid gid and
    structure gid among the pairs at that distance (collective)."""
    r2, i, j = closest_fluid_pair(x, ptype, gid, start, nbr, n)
    mine_d = float(np.sqrt(r2))
    d = comm.allreduce_min(mine_d)
    big = np.iinfo(np.int64).max
    mine = i >= 0 and mine_d == d
    gi = comm.allreduce_min(int(gid[i]) if mine else big)
    mine = mine and int(gid[i]) == gi
    gj = comm.allreduce_min(int(gid[j]) if mine else big)
    mine = mine and int(gid[j]) == gj
    pos = comm.allreduce_sum(x[i].copy() if mine else np.zeros(x.shape[1]))
    if not np.isfinite(d):
        pos = np.full(x.shape[1], np.nan)
    return d, np.asarray(pos)
