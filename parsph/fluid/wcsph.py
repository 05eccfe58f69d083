"""Weakly compressible delta-SPH rates for fluid particles (VALIDATION.md, "Scheme formulas").

With F_ij = (dW/dr)/r (so grad_i W_ij = F_ij r_ij), V_j = m_j / rho_j, u_ij = v_i - v_j:

Continuity with density diffusion (delta-SPH; Molteni & Colagrossi 2009, Fourtakas et al. 2019):
    drho_i/dt = rho_i sum_j u_ij . grad_i W_ij V_j + D_i
    (= -rho_i (div u)_i. VALIDATION.md and the talk print a minus sign with u_ij = u_i - u_j: that
    matches grad_j W_ij = -grad_i W_ij; with grad_i the sign is +, which compresses approaching
    particles; the physics test of the continuity rate checks this.)
    D_i = 2 delta h c_f sum_{j fluid} psi_ij (r_ji . grad_i W_ij)/|r_ij|^2 V_j
        = -2 delta h c_f sum_{j fluid} psi_ij F_ij V_j
    Molteni-Colagrossi: psi_ij = rho_j - rho_i
    Fourtakas (default): psi_ij = (rho_j - rho_i) - (rho_j^H - rho_i^H),
        rho_j^H - rho_i^H = rho_0 g.(x_j - x_i)/c_f^2 = -rho_0 g.r_ij / c_f^2
        (the hydrostatic part, which diffusion must not smear out); only fluid-fluid pairs.

Momentum (Monaghan 1992 symmetric pressure term; Morris et al. 1997 laminar viscosity, the form
of Lo & Shao 2002 used by DualSPHysics):
    du_i/dt = -sum_j m_j (p_i + p_j)/(rho_i rho_j) grad_i W_ij
              + sum_j m_j 4 nu (r_ij . grad_i W_ij) u~_ij / ((rho_i + rho_j)(|r_ij|^2 + eta^2)) + g
    eta = 0.1 h; u~_ij = v_i - vw_j, with vw_j the wall's ghost velocity (no-slip) and walls
    skipped in the viscous sum for free-slip.
  or Monaghan (1992) artificial viscosity in place of the laminar term:
    Pi_ij = -alpha c_f mu_ij / rho_bar_ij for u_ij.r_ij < 0, mu_ij = h u_ij.r_ij/(|r_ij|^2+eta^2),
    du_i/dt += -sum_j m_j Pi_ij grad_i W_ij.

Pressure switch (with VEM; Khayyer et al. 2023, VALIDATION.md): for an inner particle (Omega_IN,
fluid.divergence.inner_set) with p_i < 0 the pair uses p_j - p_i in place of p_i + p_j
(``tic``), which removes the tensile instability of the symmetric form inside the fluid; boundary
pairs (walls, structures) use the same switched p_i.

Boundary particles (walls and structures) enter through one pair function, ``boundary_pair``,
which the FSI coupling also evaluates (parsph.fsi.coupling), so the fluid-structure forces are
equal and opposite pair by pair.

Each body reads neighbours and writes only particle i (no atomics), so the same body runs under
numba.prange and as one CUDA thread per particle.
"""
from __future__ import annotations

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.particles.fields import FLUID
from parsph.sph import smoothing

DIFFUSION = {"none": 0, "molteni": 1, "fourtakas": 2}
VISCOSITY = {"none": 0, "laminar": 1, "artificial": 2}


def build(jit, f_kernel):
    @jit
    def boundary_pair(dx, dy, dz, r2, fij, du0, du1, du2, udr, rhoi, rhoj, pi, pj, mj, h, c0, eta2,
                      viscosity, nu, alpha_av, no_slip):
        """Acceleration of fluid particle i due to boundary (wall or structure) particle j.

        The single definition of the fluid-boundary pair force: the fluid rates add it to a_i and
        the FSI coupling (parsph.fsi.coupling) gives the structure particle j exactly -m_i times
        it, so the coupling forces cancel pair by pair. du = v_i - vw_j (the wall's ghost
        velocity) is used by the viscous term, udr = (v_i - v_j).r_ij by the artificial viscosity."""
        coef = -mj * (pi + pj) / (rhoi * rhoj)
        if viscosity == 2 and udr < 0.0:
            coef += mj * alpha_av * c0 * h * udr / ((r2 + eta2) * 0.5 * (rhoi + rhoj))
        coef *= fij
        ax = coef * dx
        ay = coef * dy
        az = coef * dz
        if viscosity == 1 and no_slip:
            cv = mj * 4.0 * nu * fij * r2 / ((rhoi + rhoj) * (r2 + eta2))
            ax += cv * du0
            ay += cv * du1
            az += cv * du2
        return ax, ay, az

    @jit
    def fluid_rates_one(i, x, v, vw, rho, p, m, ptype, start, nbr, h, a_d, gvec, c0, rho0,
                        diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic):
        # Vectors are carried as three scalars (z = 0 in 2D): LLVM keeps them in registers,
        # which it cannot do for a[i, d] (a may alias x or v). The dim test is loop invariant.
        three = x.shape[1] == 3
        eta2 = 0.01 * h * h
        r2max = 4.0 * h * h
        hc2 = rho0 / (c0 * c0)
        g0 = gvec[0]
        g1 = gvec[1]
        g2 = gvec[2] if three else 0.0
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2] if three else 0.0
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2] if three else 0.0
        rhoi = rho[i]
        pi = p[i]
        if tic and pi < 0.0 and inner[i] != 0:
            pi = -pi  # the F switch (VEM, Khayyer et al. 2023): p_j - p_i for inner particles under tension
        dri = 0.0
        diff = 0.0
        ax = 0.0
        ay = 0.0
        az = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = xi0 - x[j, 0]
            dy = xi1 - x[j, 1]
            dz = (xi2 - x[j, 2]) if three else 0.0
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= r2max:
                continue
            fij = f_kernel(np.sqrt(r2), h, a_d)
            rhoj = rho[j]
            mj = m[j]
            vj = mj / rhoj
            jfluid = ptype[j] == FLUID
            du0 = vi0 - v[j, 0]
            du1 = vi1 - v[j, 1]
            du2 = (vi2 - v[j, 2]) if three else 0.0
            udr = du0 * dx + du1 * dy + du2 * dz
            dri += udr * fij * vj
            if not jfluid:
                # walls and structures: the wall's ghost velocity (Adami no-slip) replaces v_j
                w0 = vi0 - vw[j, 0]
                w1 = vi1 - vw[j, 1]
                w2 = (vi2 - vw[j, 2]) if three else 0.0
                t0, t1, t2 = boundary_pair(dx, dy, dz, r2, fij, w0, w1, w2, udr, rhoi, rhoj, pi, p[j], mj, h,
                                           c0, eta2, viscosity, nu, alpha_av, no_slip)
                ax += t0
                ay += t1
                az += t2
                continue
            if diffusion != 0:
                psi = rhoj - rhoi
                if diffusion == 2:
                    psi += hc2 * (g0 * dx + g1 * dy + g2 * dz)
                diff += psi * fij * vj
            # pressure, and the artificial viscosity which shares its direction r_ij
            coef = -mj * (pi + p[j]) / (rhoi * rhoj)
            if viscosity == 2 and udr < 0.0:
                coef += mj * alpha_av * c0 * h * udr / ((r2 + eta2) * 0.5 * (rhoi + rhoj))
            coef *= fij
            ax += coef * dx
            ay += coef * dy
            az += coef * dz
            if viscosity == 1:
                cv = mj * 4.0 * nu * fij * r2 / ((rhoi + rhoj) * (r2 + eta2))
                ax += cv * du0
                ay += cv * du1
                az += cv * du2
        a[i, 0] = ax + g0
        a[i, 1] = ay + g1
        if three:
            a[i, 2] = az + g2
        drho[i] = rhoi * dri - 2.0 * delta * h * c0 * diff

    return boundary_pair, fluid_rates_one


_boundary_pair, _fluid_rates_one = build(CPU_JIT, smoothing.f)


@PARALLEL_JIT
def fluid_rates(x, v, vw, rho, p, m, ptype, start, nbr, n, h, a_d, gvec, c0, rho0,
                diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic):
    """a_i and drho_i/dt of every owned fluid particle (module docstring)."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            _fluid_rates_one(i, x, v, vw, rho, p, m, ptype, start, nbr, h, a_d, gvec, c0, rho0,
                             diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic)
