"""Stabilisation of the TLSPH structure: hourglass control (constant and dynamic, DHGC) and
Riemann stabilisation (RS).

Notation as in tlsph.py: X_ij = X_i − X_j, x_ij = x_i − x_j, e_ij = x_ij/|x_ij| (points from j
to i), u_ij = v_i − v_j, W0_ij = W(|X_ij|), ∇0W_ij = F_ij X_ij, m_i = rho0_i V0_i.

Hourglass control (Ganzenmüller 2015, CMAME 286; the talk of Zhan, Luo & Khayyer 2025)
    eps_ij^i = F_i X_ij − x_ij                  (separation predicted by F_i minus the actual one)
    delta_ij^i = eps_ij^i · e_ij,  delta_ji^j = eps_ji^j · x_ji/|x_ij| = (F_j X_ij − x_ij) · e_ij
    f_i = +½ Σ_j alpha_ij (V0_i V0_j W0_ij / |X_ij|²) (E_i delta_ij^i + E_j delta_ji^j) e_ij
    a_i = f_i / m_i,   E = Young's modulus.
Sign: delta > 0 means i and j are closer than F predicts, so the force pushes them apart
(along +e_ij for i). Ganzenmüller writes −½ Σ ... x_ij/|x_ij| with x_ij = x_j − x_i; with this
project's x_ij = x_i − x_j the same force reads +½. Tested: f · (zig-zag displacement) < 0.
The pair term is symmetric in (i, j) times e_ij, so Σ_i f_i = 0 exactly; eps vanishes for every
affine map (F is exact there), so the force does too. With F2nd it also vanishes for every
quadratic map: x_ij = F_i X_ij − ½ H:X_ij X_ij = F_j X_ij + ½ H:X_ij X_ij, so
delta_ij^i + delta_ji^j = 0 and bending that F2nd resolves is not resisted (tested), although
each |eps_ij^i| = ½|H:X_ij X_ij| — and hence the error norm below — sees the curvature.

DHGC (dynamic hourglass control; Zhan, Luo & Khayyer 2025): per-particle coefficient from the
history of the particle's own hourglass error, alpha_ij = ½ (alpha_i + alpha_j),
    alpha_i^k = clip( e_i^k / max(e_i^(k−N), e_floor), alpha_min, alpha_max )
The paper's constants are not public; the choices and why:
  * error norm e_i: the Shepard-weighted (V0_j W0_ij) mean of |F_i X_ij − x_ij| / |X_ij| over the
    reference neighbours (tlsph.hourglass_error) — dimensionless (a strain-like measure), so
    alpha is independent of units and dp, and it is the hourglass error that VALIDATION.md case 1
    judges, so the controller acts on the quantity that is tested.
  * N = 10 steps (DHGC_N): at the default CFL 0.2, N dt = 10 · 0.2 h / c_p = 2h / c_p, one
    p-wave crossing of the kernel support, the shortest time on which a zig-zag mode (wavelength
    2 dp) can grow coherently. Shorter windows make the ratio follow step-to-step jitter of a
    single mode's oscillation; much longer ones react after the mode has grown.
  * bounds [alpha_min, alpha_max] = [0.1, 10] (DHGC_ALPHA_MIN/MAX): the ratio is 1 for a steady
    error, > 1 for a growing one, < 1 for a decaying one. The floor 0.1 (1/50 of the talk's
    constant alpha = 5, which over-stiffens the cantilever) keeps a weak penalty on zero-energy
    modes while they decay, without measurable stiffening. The cap 10 (2× the constant value)
    bounds the hourglass stiffness ∝ alpha E: tests/unit/test_solid_stabilisation.py checks
    that the largest frequency of the linearised structure with alpha = 10 stays inside the
    stability limit of the default time step dt = 0.2 h / c_p (the eigenvalues' size; see below
    for their imaginary parts).
  * 0/0 guard and noise floor e_floor = 1e-6 (DHGC_E_FLOOR): the denominator is max(e^(k−N),
    e_floor). An affine (or rigid) motion has e ~ 1e-16..1e-12 from round-off, whose ratios are
    meaningless: they give alpha ≈ 0 → alpha_min. An error appearing from (near) zero gives a
    large ratio → alpha_max. 1e-6 is far above round-off for x/dp up to 1e5 and far below the
    strains of interest (≥ 1e-4) and the 0.05 pass bar.
  * start-up (k < N): the ring buffer is filled with the first error e^0 at k = 0, so for k < N
    the ratio is taken to the first measurement, e^k / e^0 (over the k steps available): alpha
    starts at 1 (or alpha_min from an undeformed start) and follows the growth from step one.
  * state: the history is a ring buffer ``hist`` (N, Nparticles) plus the update counter k,
    checkpointable as is; column i is a per-particle field (it travels with particle i).

What DHGC amounts to (measured 2026-12-15): the ratio is 1 whenever the error is steady or changes
slowly over N steps (N dt = 2h / c_p, far below any structural period), so on smooth motion DHGC is
constant alpha = 1; it departs from 1 only where an error grows or decays within ~N steps (a zig-zag
mode starting, an impact); in case 4's CI tier every plate particle has alpha = 1.000 +- 0.005 from
t = 0.02 s on (snapshots; 0.1 before the first error), in case 2's CI run 0.96-1.17 (the particles'
mean 0.98-1.05) over the first 0.3 s. Case 2's cantilever at H/dp = 10 (face clamp): DHGC + RS in
time 0.25782 s, the linearised plate at constant alpha = 1 0.25784 s
(cases/reference/cantilever_sph_modal.py --clamp face --alpha 0 1 5: 0.25943 / 0.25784 / 0.25621 s;
constant alpha = 5 + RS in time 0.25619 s). Case 4's CI-tier FSI deflection (+13.4 % against the
thin plate) is the static alpha = 1 value (+13.2 %; alpha 0: +16.0 %). So VALIDATION.md's "DHGC's
period error smaller than constant alpha = 5's" needs an elastic plate already within ~0.5 % of the
continuum: alpha = 1 and 5 shorten the H/dp = 10 period by 0.63 and 1.27 %, so DHGC wins only if the
unstabilised period is less than ~0.95 % above the thin-plate value; it is 2.10 % above (1.68 %
above the continuum: the plate's bulk about 0.7 %, second order in dp,
cases/reference/plate_free_free_modal.py; the clamp about 1.0 %, converging more slowly).

Call ``DHGC.update`` once per time step (a predictor–corrector can update in one stage and reuse
alpha, or use ``peek``).

Hourglass control is not conservative (measured, 2026-12-14). The force above is not the
gradient of an energy (it uses eps · e_ij of each pair with F_i, F_j held), so the linearised
stiffness of elastic + hourglass terms is non-symmetric: on case 2's cantilever (H/dp = 10,
clamped) |K − Kᵀ|/|K| = 0.9 % at alpha = 1, 4.1 % at 5, 7.2 % at 10, against 3e-8 (finite-difference
noise) for the elastic F2nd term alone, which is variational. Its eigenvalues then come in
complex pairs: modes that grow at Im sqrt(lambda) whatever the time step, 1 /s at alpha = 1,
185 /s at 5 and 250 /s at 10 (H/dp = 10; 130 and 160 /s at H/dp = 5). In the time domain,
without RS, the cantilever's energy jumps from 0.16 to 70-90 J/m by t = 0.018 s (DHGC) and
0.07 s (constant alpha = 5); with RS both stay within 1.4 % over 0.6 s. RS's dissipation of
approaching pairs is what holds these modes down, so hourglass control needs RS:
``Case.advisories`` warns about the combination (tests/unit/test_solid_stabilisation.py::
test_elastic_stiffness_is_symmetric_but_hourglass_control_makes_it_flutter). A variational
hourglass penalty (the gradient of ½ Σ alpha E |eps|², with ∂F/∂x) would be symmetric; it is
not the talk's force, so it is not used.

RS (Riemann stabilisation; Khayyer et al. 2024 CPM, the talk), VALIDATION.md:
    Pi_i = Σ_j P_ij^RS ∇0W_ij V0_j,  P_ij^RS = det(F_i) Pi_ij F_i⁻ᵀ,
    Pi_ij = beta (c0/rho_i) ((rho_i + rho_j)/2) (u_ij · x_ij)/|x_ij|,  rho_i = rho0_i / det F_i,
    beta = max(0, (u_L − u_R)/|u_L − u_R|),  u_L = u_i · e^R_ij,  u_R = u_j · e^R_ij.
Pi_i is an acceleration (du_i/dt += Pi_i, the talk's form: Pi_ij has units of stress/density).
Sign conventions: e^R_ij = (x_j − x_i)/|x_ij| is the Riemann-SPH direction from i to j (Zhang,
Hu & Adams 2017), so u_L > u_R, i.e. beta = 1, exactly when the pair approaches (u_ij · x_ij < 0);
u_L = u_R gives beta = 0 (and Pi_ij = 0 anyway). With x_ij = x_i − x_j in Pi_ij and ∇0W_ij =
∇_{X_i}W the term then decelerates approaching pairs (checked: d(KE)/dt ≤ 0).
Two forms:
  * ``symmetric=True`` (default): writing Pi_ij = p_ij / rho_i with the pair pressure
    p_ij = beta c0 ½(rho_i + rho_j) u_ij·e_ij (symmetric in i, j), the literal term is
    m_i Pi_i = Σ_j V0_i V0_j p_ij B_i ∇0W_ij with B_i = det(F_i)² F_i⁻ᵀ (from m_i J_i / rho_i =
    V0_i J_i²). The default uses ½(B_i + B_j) in place of B_i, so each pair force is antisymmetric
    and Σ_i m_i Pi_i = 0 to round-off (VALIDATION.md case 1 needs linear momentum at round-off).
    Identical to the literal form whenever F_i = F_j (undeformed, uniform, rigid motions).
  * ``symmetric=False``: exactly the formula above, B_i alone; it conserves momentum only where
    F is uniform (tested).
c0: a wave speed of the structure; this module takes it as an argument. Use the bulk speed
c_K = sqrt(K/rho0) (materials.c_K; the reference sound speed SPHinXsys uses for solids and the
acoustic impedance rho c of the volumetric Riemann problem).
Zero for rigid translation (u_ij = 0) and rigid rotation (u_ij ⊥ x_ij).

Each body writes only particle i; neighbours may be ghosts (F, alpha, v, x of ghosts must be
current).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.solid import tlsph
from parsph.solid.materials import per_particle
from parsph.sph import smoothing

DHGC_N = 10
DHGC_ALPHA_MIN = 0.1
DHGC_ALPHA_MAX = 10.0
DHGC_E_FLOOR = 1.0e-6


def build(jit, w_kernel, f_kernel):
    """Per-particle bodies (hourglass_one, dhgc_one, rs_prepare_one, rs_one)."""

    @jit
    def hourglass_one(i, x, X, V0, rho0, start, nbr, h, a_d, F, alpha, Ey, fixed, acc):
        """a_i = (1/(2 rho0_i)) Σ_j alpha_ij V0_j W0_ij/|X_ij|² (E_i d_i + E_j d_j) e_ij."""
        dim = X.shape[1]
        three = dim == 3
        if fixed[i]:
            for a in range(dim):
                acc[i, a] = 0.0
            return
        r2max = 4.0 * h * h
        ax = 0.0
        ay = 0.0
        az = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            q0 = X[i, 0] - X[j, 0]
            q1 = X[i, 1] - X[j, 1]
            q2 = (X[i, 2] - X[j, 2]) if three else 0.0
            R2 = q0 * q0 + q1 * q1 + q2 * q2
            if R2 >= r2max or R2 == 0.0:
                continue
            d0x = x[i, 0] - x[j, 0]
            d1x = x[i, 1] - x[j, 1]
            d2x = (x[i, 2] - x[j, 2]) if three else 0.0
            rr = math.sqrt(d0x * d0x + d1x * d1x + d2x * d2x)
            if rr == 0.0:
                continue
            e0 = d0x / rr
            e1 = d1x / rr
            e2 = d2x / rr
            # (F_i X_ij − x_ij)·e and (F_j X_ij − x_ij)·e
            pi0 = F[i, 0, 0] * q0 + F[i, 0, 1] * q1
            pi1 = F[i, 1, 0] * q0 + F[i, 1, 1] * q1
            pj0 = F[j, 0, 0] * q0 + F[j, 0, 1] * q1
            pj1 = F[j, 1, 0] * q0 + F[j, 1, 1] * q1
            pi2 = 0.0
            pj2 = 0.0
            if three:
                pi0 += F[i, 0, 2] * q2
                pi1 += F[i, 1, 2] * q2
                pi2 = F[i, 2, 0] * q0 + F[i, 2, 1] * q1 + F[i, 2, 2] * q2
                pj0 += F[j, 0, 2] * q2
                pj1 += F[j, 1, 2] * q2
                pj2 = F[j, 2, 0] * q0 + F[j, 2, 1] * q1 + F[j, 2, 2] * q2
            di = (pi0 - d0x) * e0 + (pi1 - d1x) * e1 + (pi2 - d2x) * e2
            dj = (pj0 - d0x) * e0 + (pj1 - d1x) * e1 + (pj2 - d2x) * e2
            c = (0.5 * (alpha[i] + alpha[j]) * V0[j] * w_kernel(math.sqrt(R2), h, a_d) / R2
                 * (Ey[i] * di + Ey[j] * dj))
            ax += c * e0
            ay += c * e1
            az += c * e2
        s = 0.5 / rho0[i]
        acc[i, 0] = ax * s
        acc[i, 1] = ay * s
        if three:
            acc[i, 2] = az * s

    @jit
    def dhgc_one(i, r, err, hist, k, alpha_min, alpha_max, e_floor, push, alpha):
        """alpha_i = clip(e_i^k / max(e_i^(k−N), e_floor)); ring slot k mod N holds e^(k−N).

        Particle i's history is column r of hist (n_hist, ·): r = i for a compact history, the
        particle's store row for the store's history seen through ``store.hghist.T``."""
        nh = hist.shape[0]
        e = err[i]
        if k == 0:
            old = e
            if push:
                for s in range(nh):
                    hist[s, r] = e
        else:
            old = hist[k % nh, r]
        ratio = e / max(old, e_floor)
        if ratio < alpha_min:
            ratio = alpha_min
        elif ratio > alpha_max:
            ratio = alpha_max
        alpha[i] = ratio
        if push:
            hist[k % nh, r] = e

    @jit
    def rs_prepare_one(i, F, rho0, B, rho):
        """B_i = det(F_i)² F_i⁻ᵀ and rho_i = rho0_i / det(F_i)."""
        dim = F.shape[1]
        if dim == 3:
            f00 = F[i, 0, 0]
            f01 = F[i, 0, 1]
            f02 = F[i, 0, 2]
            f10 = F[i, 1, 0]
            f11 = F[i, 1, 1]
            f12 = F[i, 1, 2]
            f20 = F[i, 2, 0]
            f21 = F[i, 2, 1]
            f22 = F[i, 2, 2]
            # cofactor matrix cof(F) = J F⁻ᵀ
            c00 = f11 * f22 - f12 * f21
            c01 = f12 * f20 - f10 * f22
            c02 = f10 * f21 - f11 * f20
            c10 = f02 * f21 - f01 * f22
            c11 = f00 * f22 - f02 * f20
            c12 = f01 * f20 - f00 * f21
            c20 = f01 * f12 - f02 * f11
            c21 = f02 * f10 - f00 * f12
            c22 = f00 * f11 - f01 * f10
            J = f00 * c00 + f01 * c01 + f02 * c02
            B[i, 0, 0] = J * c00
            B[i, 0, 1] = J * c01
            B[i, 0, 2] = J * c02
            B[i, 1, 0] = J * c10
            B[i, 1, 1] = J * c11
            B[i, 1, 2] = J * c12
            B[i, 2, 0] = J * c20
            B[i, 2, 1] = J * c21
            B[i, 2, 2] = J * c22
        else:
            f00 = F[i, 0, 0]
            f01 = F[i, 0, 1]
            f10 = F[i, 1, 0]
            f11 = F[i, 1, 1]
            J = f00 * f11 - f01 * f10
            B[i, 0, 0] = J * f11
            B[i, 0, 1] = -J * f10
            B[i, 1, 0] = -J * f01
            B[i, 1, 1] = J * f00
        rho[i] = rho0[i] / J

    @jit
    def rs_one(i, x, v, X, V0, rho0, start, nbr, h, a_d, B, rho, c0, symmetric, fixed, acc):
        """Pi_i = (1/rho0_i) Σ_j V0_j p_ij B_ij ∇0W_ij, B_ij = B_i or ½(B_i + B_j)."""
        dim = X.shape[1]
        three = dim == 3
        if fixed[i]:
            for a in range(dim):
                acc[i, a] = 0.0
            return
        r2max = 4.0 * h * h
        ax = 0.0
        ay = 0.0
        az = 0.0
        rhoi = rho[i]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            q0 = X[i, 0] - X[j, 0]
            q1 = X[i, 1] - X[j, 1]
            q2 = (X[i, 2] - X[j, 2]) if three else 0.0
            R2 = q0 * q0 + q1 * q1 + q2 * q2
            if R2 >= r2max or R2 == 0.0:
                continue
            d0x = x[i, 0] - x[j, 0]
            d1x = x[i, 1] - x[j, 1]
            d2x = (x[i, 2] - x[j, 2]) if three else 0.0
            rr = math.sqrt(d0x * d0x + d1x * d1x + d2x * d2x)
            if rr == 0.0:
                continue
            un = (v[i, 0] - v[j, 0]) * d0x + (v[i, 1] - v[j, 1]) * d1x
            if three:
                un += (v[i, 2] - v[j, 2]) * d2x
            un /= rr  # u_ij·e_ij = −(u_L − u_R)
            if not un < 0.0:  # beta = 0: separating or u_L = u_R (also NaN-safe)
                continue
            p = c0 * 0.5 * (rhoi + rho[j]) * un  # beta = 1
            fw = f_kernel(math.sqrt(R2), h, a_d) * V0[j] * p
            g0 = fw * q0
            g1 = fw * q1
            g2 = fw * q2
            for a in range(dim):
                if symmetric:
                    b0 = 0.5 * (B[i, a, 0] + B[j, a, 0])
                    b1 = 0.5 * (B[i, a, 1] + B[j, a, 1])
                    b2 = 0.5 * (B[i, a, 2] + B[j, a, 2]) if three else 0.0
                else:
                    b0 = B[i, a, 0]
                    b1 = B[i, a, 1]
                    b2 = B[i, a, 2] if three else 0.0
                t = b0 * g0 + b1 * g1 + b2 * g2
                if a == 0:
                    ax += t
                elif a == 1:
                    ay += t
                else:
                    az += t
        inv = 1.0 / rho0[i]
        acc[i, 0] = ax * inv
        acc[i, 1] = ay * inv
        if three:
            acc[i, 2] = az * inv

    return hourglass_one, dhgc_one, rs_prepare_one, rs_one


_hourglass_one, _dhgc_one, _rs_prepare_one, _rs_one = build(CPU_JIT, smoothing.w, smoothing.f)


@PARALLEL_JIT
def _hourglass_all(x, X, V0, rho0, start, nbr, h, a_d, F, alpha, Ey, fixed, acc):
    for i in numba.prange(start.shape[0] - 1):
        _hourglass_one(i, x, X, V0, rho0, start, nbr, h, a_d, F, alpha, Ey, fixed, acc)


@PARALLEL_JIT
def _dhgc_all(err, hist, k, alpha_min, alpha_max, e_floor, push, alpha):
    for i in numba.prange(err.shape[0]):
        _dhgc_one(i, i, err, hist, k, alpha_min, alpha_max, e_floor, push, alpha)


@PARALLEL_JIT
def _dhgc_rows(err, hist, rows, k, alpha_min, alpha_max, e_floor, push, alpha):
    """DHGC of particles whose histories are columns rows[i] of hist: the run's store history in
    place (``store.hghist.T``), so a step touches one slot per particle instead of gathering,
    transposing and scattering all N."""
    for i in numba.prange(err.shape[0]):
        _dhgc_one(i, rows[i], err, hist, k, alpha_min, alpha_max, e_floor, push, alpha)



@PARALLEL_JIT
def _rs_prepare_all(F, rho0, B, rho):
    for i in numba.prange(F.shape[0]):
        _rs_prepare_one(i, F, rho0, B, rho)


@PARALLEL_JIT
def _rs_all(x, v, X, V0, rho0, start, nbr, h, a_d, B, rho, c0, symmetric, fixed, acc):
    for i in numba.prange(start.shape[0] - 1):
        _rs_one(i, x, v, X, V0, rho0, start, nbr, h, a_d, B, rho, c0, symmetric, fixed, acc)


def _fixed(fixed, n):
    if fixed is None:
        return np.zeros(n, dtype=np.bool_)
    return np.ascontiguousarray(fixed, dtype=np.bool_)


hourglass_error = tlsph.hourglass_error


def hourglass_acceleration(x, F, ref: tlsph.Reference, alpha, E, rho0, fixed=None, a=None):
    """Hourglass-control acceleration a_i = f_i^HG / m_i (n, dim) (module docstring).

    x (N, dim) current positions, F (N, dim, dim) (ghosts' F included when there are ghosts),
    alpha scalar (constant control) or (N,) per particle (DHGC), E Young's modulus and rho0
    scalar or (N,)."""
    n_all = ref.X.shape[0]
    if a is None:
        a = np.empty((ref.n, ref.dim))
    _hourglass_all(np.ascontiguousarray(x, dtype=np.float64), ref.X, ref.V0,
                   per_particle(rho0, n_all), ref.start, ref.nbr, ref.h, ref.a_d,
                   np.ascontiguousarray(F), per_particle(alpha, n_all), per_particle(E, n_all),
                   _fixed(fixed, n_all), a)
    return a


class DHGC:
    """Dynamic hourglass-control coefficients with their error history (module docstring).

    ``hist`` (n_hist, n) ring buffer of past errors and ``k`` (steps recorded) are the whole
    state: ``state()`` / ``from_state()`` checkpoint it."""

    def __init__(self, n: int, n_hist: int = DHGC_N, alpha_min: float = DHGC_ALPHA_MIN,
                 alpha_max: float = DHGC_ALPHA_MAX, e_floor: float = DHGC_E_FLOOR):
        if n_hist < 1:
            raise ValueError("n_hist must be >= 1")
        if not (0.0 <= alpha_min <= alpha_max):
            raise ValueError("need 0 <= alpha_min <= alpha_max")
        if not e_floor > 0.0:
            raise ValueError("e_floor must be > 0")
        self.hist = np.zeros((int(n_hist), int(n)))
        self.k = 0
        self.alpha_min = float(alpha_min)
        self.alpha_max = float(alpha_max)
        self.e_floor = float(e_floor)

    def _run(self, err, push, out):
        err = np.ascontiguousarray(err, dtype=np.float64)
        if err.shape != (self.hist.shape[1],):
            raise ValueError(f"err must have shape ({self.hist.shape[1]},), got {err.shape}")
        if out is None:
            out = np.empty(err.shape[0])
        _dhgc_all(err, self.hist, self.k, self.alpha_min, self.alpha_max, self.e_floor, push, out)
        if push:
            self.k += 1
        return out

    def update(self, err, out=None) -> np.ndarray:
        """alpha^k (n,) from the current errors e^k (n,), then record e^k and advance k."""
        return self._run(err, True, out)

    def peek(self, err, out=None) -> np.ndarray:
        """alpha from e^k without recording it (for extra stages of one step)."""
        return self._run(err, False, out)

    def state(self) -> dict:
        return {"hist": self.hist.copy(), "k": self.k, "alpha_min": self.alpha_min,
                "alpha_max": self.alpha_max, "e_floor": self.e_floor}

    @classmethod
    def from_state(cls, st: dict) -> "DHGC":
        obj = cls(st["hist"].shape[1], st["hist"].shape[0], st["alpha_min"], st["alpha_max"],
                  st["e_floor"])
        obj.hist[...] = st["hist"]
        obj.k = int(st["k"])
        return obj


def rs_prepare(F, rho0, B=None, rho=None):
    """B_i = det(F_i)² F_i⁻ᵀ (N, dim, dim) and current density rho_i = rho0_i / det F_i (N,)."""
    F = np.ascontiguousarray(F, dtype=np.float64)
    n = F.shape[0]
    if B is None:
        B = np.empty_like(F)
    if rho is None:
        rho = np.empty(n)
    _rs_prepare_all(F, per_particle(rho0, n), B, rho)
    return B, rho


def rs_acceleration(x, v, F, ref: tlsph.Reference, rho0, c0: float, symmetric: bool = True,
                    fixed=None, a=None, B=None, rho=None):
    """Riemann-stabilisation acceleration Pi_i (n, dim) (module docstring). F (N, dim, dim) for
    all particles the neighbour lists reach; B, rho from ``rs_prepare`` may be passed in."""
    n_all = ref.X.shape[0]
    rho0a = per_particle(rho0, n_all)
    if B is None or rho is None:
        B, rho = rs_prepare(F, rho0a)
    if a is None:
        a = np.empty((ref.n, ref.dim))
    _rs_all(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(v, dtype=np.float64),
            ref.X, ref.V0, rho0a, ref.start, ref.nbr, ref.h, ref.a_d, B, rho, float(c0),
            bool(symmetric), _fixed(fixed, n_all), a)
    return a
