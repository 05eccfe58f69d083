"""Predictor-corrector time integration of the fluid (midpoint form; Monaghan 1989).

With rates R = (a, drho/dt) evaluated by ``Simulation.rates`` and dt from ``timestep``:

    predictor:  v* = v^n + dt/2 a^n,   rho* = rho^n + dt/2 (drho/dt)^n,   x* = x^n + dt/2 v^n
    corrector:  v^{n+1} = v^n + dt a*,   rho^{n+1} = rho^n + dt (drho/dt)*,
                x^{n+1} = x^n + dt/2 (v^n + v^{n+1})

with a*, (drho/dt)* evaluated at the predicted state. Two rate evaluations per step, second
order in time; the state at a step boundary (x, v, rho) is all a restart needs.
Fluid particles and free structure particles are integrated (structures: x and v only; their
density follows from F); walls and clamped structure particles keep their prescribed state.
``which`` selects the particles: BOTH (single-rate), FLUID_ONLY or SOLID_ONLY (the two phases of
multi-rate stepping, where the structure sub-cycles inside the fluid step).
"""
from __future__ import annotations

import numba

from parsph.backend import PARALLEL_JIT, SERIAL_JIT
from parsph.particles.fields import FLUID, SOLID

BOTH, FLUID_ONLY, SOLID_ONLY = 0, 1, 2


@numba.njit(inline="always", cache=True)
def _moves(t, fixed, which):
    if t == FLUID:
        return which != SOLID_ONLY
    return t == SOLID and fixed == 0 and which != FLUID_ONLY


@PARALLEL_JIT
def save_start(x, v, rho, x0, v0, rho0, n, ptype, fixed, which=BOTH):
    dim = x.shape[1]
    for i in numba.prange(n):
        if which != BOTH and not _moves(ptype[i], fixed[i], which):
            continue
        rho0[i] = rho[i]
        for d in range(dim):
            x0[i, d] = x[i, d]
            v0[i, d] = v[i, d]


@PARALLEL_JIT
def predict(x, v, rho, x0, v0, rho0, a, drho, ptype, fixed, n, dt, which=BOTH):
    dim = x.shape[1]
    hdt = 0.5 * dt
    for i in numba.prange(n):
        t = ptype[i]
        if _moves(t, fixed[i], which):
            if t == FLUID:
                rho[i] = rho0[i] + hdt * drho[i]
            for d in range(dim):
                v[i, d] = v0[i, d] + hdt * a[i, d]
                x[i, d] = x0[i, d] + hdt * v0[i, d]


@PARALLEL_JIT
def correct(x, v, rho, x0, v0, rho0, a, drho, ptype, fixed, n, dt, which=BOTH):
    dim = x.shape[1]
    hdt = 0.5 * dt
    for i in numba.prange(n):
        t = ptype[i]
        if _moves(t, fixed[i], which):
            if t == FLUID:
                rho[i] = rho0[i] + dt * drho[i]
            for d in range(dim):
                vn = v0[i, d] + dt * a[i, d]
                v[i, d] = vn
                x[i, d] = x0[i, d] + hdt * (v0[i, d] + vn)


@SERIAL_JIT
def max_displacement(x, xb, n):
    dim = x.shape[1]
    best = 0.0
    for i in range(n):
        s = 0.0
        for d in range(dim):
            t = x[i, d] - xb[i, d]
            s += t * t
        if s > best:
            best = s
    return best ** 0.5


# Structure sub-steps of multi-rate stepping touch only the (few) structure particles: these
# variants loop over a row list, serially (a parallel region per sub-step costs more than the
# work); the arithmetic per particle is that of predict / correct.
@SERIAL_JIT
def save_rows(x, v, x0, v0, rows):
    dim = x.shape[1]
    for r in range(rows.shape[0]):
        i = rows[r]
        for d in range(dim):
            x0[i, d] = x[i, d]
            v0[i, d] = v[i, d]


@SERIAL_JIT
def drift_rows(x, x0, v0, fixed, rows, dt):
    """The structure sub-step's predictor: x* = x^n + dt/2 v^n (v* = v^n, which save_rows left in
    v). That is predict's position without predict's half kick v^n + dt/2 a^n: see
    Simulation._advance_multirate for why the sub-step needs no rate evaluation at its start."""
    dim = x.shape[1]
    hdt = 0.5 * dt
    for r in range(rows.shape[0]):
        i = rows[r]
        if fixed[i] == 0:
            for d in range(dim):
                x[i, d] = x0[i, d] + hdt * v0[i, d]


@SERIAL_JIT
def correct_rows(x, v, x0, v0, a, fixed, rows, dt):
    dim = x.shape[1]
    hdt = 0.5 * dt
    for r in range(rows.shape[0]):
        i = rows[r]
        if fixed[i] == 0:
            for d in range(dim):
                vn = v0[i, d] + dt * a[i, d]
                v[i, d] = vn
                x[i, d] = x0[i, d] + hdt * (v0[i, d] + vn)
