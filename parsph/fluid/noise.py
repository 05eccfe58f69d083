"""Pressure noise: the deviation of the pressure from its SPH-smoothed value (VALIDATION.md case 5:
"visibly smoother pressure (report the RMS of pressure minus its SPH-smoothed value)").

For a fluid particle i, the Shepard-smoothed pressure over its neighbours (itself included):

    <p>_i = sum_j p_j W_ij V_j / sum_j W_ij V_j,   V_j = m_j / rho_j,  |r_ij| < 2h

Wall and structure neighbours enter with their extrapolated (Adami) pressure, so the mean of a
hydrostatic field stays centred next to a wall (with fluid neighbours only it would be one-sided
there and read rho g h as noise); a thin plate's particles enter with their two-sided value.

and the noise is p_i - <p>_i. A smooth pressure field (hydrostatic, or any linear field away from
the surface) gives noise of order h^2 |grad^2 p|; particle-scale checkerboard pressure, the
signature of the velocity-divergence error VEM and HPDC remove, gives noise of the order of the
oscillation itself. The diagnostics report its RMS over Omega_IN (fluid.divergence.inner_set),
where the kernel support is full (column p_noise_rms).
"""
from __future__ import annotations

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.particles.fields import FLUID
from parsph.sph import smoothing


def build(jit, w_kernel):
    @jit
    def pressure_noise_one(i, x, p, rho, m, ptype, start, nbr, h, a_d):
        """p_i - <p>_i (module docstring)."""
        three = x.shape[1] == 3
        r2max = 4.0 * h * h
        w0 = w_kernel(0.0, h, a_d) * m[i] / rho[i]
        sw = w0
        sp = p[i] * w0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = (x[i, 2] - x[j, 2]) if three else 0.0
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= r2max:
                continue
            wv = w_kernel(np.sqrt(r2), h, a_d) * m[j] / rho[j]
            sw += wv
            sp += p[j] * wv
        return p[i] - sp / sw

    return pressure_noise_one


_pressure_noise_one = build(CPU_JIT, smoothing.w)


@PARALLEL_JIT
def pressure_noise(x, p, rho, m, ptype, start, nbr, n, h, a_d, out):
    """out_i = p_i - <p>_i for every owned fluid particle; others untouched."""
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            out[i] = _pressure_noise_one(i, x, p, rho, m, ptype, start, nbr, h, a_d)
