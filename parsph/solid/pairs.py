"""Per-pair reference table of a structure and the two fused per-step TLSPH kernels.

The TLSPH reference configuration never changes, so everything in the rates that depends only
on X (kernel values, the corrected gradients of F1st/F2nd, bond vectors) is evaluated once per
reference build into a table indexed like the reference CSR list (pair k = (i, j),
j = nbr[k]):

    gi[k] = V0_j ĝ_ij         ĝ_ij = L_i ∇0W_ij (F1st)  or  (ω_ij/|X_ij|) G_i M_ij (F2nd)
    gj[k] = V0_j ĝ_ji         the same from j's side (j's own scheme, L_j or G_j, and M_ji)
    q[k]  = X_ij              reference bond
    wh[k] = V0_j W0_ij / |X_ij|²   hourglass weight
    we[k] = V0_j W0_ij / |X_ij|    hourglass-error weight, with den_i = Σ_j V0_j W0_ij
    fr[k] = V0_j F_ij         so V0_j ∇0W_ij = fr[k] q[k]   (RS)

ĝ and the equations are those of tlsph.py (deformation gradient, PK1 momentum) and
stabilisation.py (hourglass control, DHGC error norm, RS); this module only reorganises the
arithmetic:

  pass 1, one loop per particle i (``first_all``):
      F_i = Σ_k (x_j − x_i) ⊗ gi[k]
      e_i = Σ_k we[k] |F_i q_k − x_ij| / den_i                 (hourglass error)
      P_i = F_i S(F_i),  B_i = det(F_i)² F_i⁻ᵀ,  rho_i = rho0 / det F_i
  pass 2, one loop per particle i (``second_all``), after the ghosts received F, P, alpha, B, rho:
      rho0 a_i = Σ_k (P_i gi[k] − P_j gj[k])                                   (PK1)
               + ½ Σ_k ½(alpha_i + alpha_j) wh[k] E (delta_i + delta_j) e_ij     (hourglass)
               + Σ_k fr[k] p_ij ½(B_i + B_j) q_k,  p_ij = c0 ½(rho_i + rho_j) min(0, u_ij·e_ij)   (RS)

Per pair the step then costs a few multiply-adds instead of re-evaluating the kernel, the F2nd
basis and its 5 (9) term products in three separate neighbour loops. The results equal the
separate kernels of tlsph/stabilisation to round-off (tests/unit/test_solid_pairs.py); all sums
run over the gid-sorted reference rows, so they are identical on any rank count.

The table needs L, G and use2 of the ghost neighbours too (gj): the owner's values arrive by
halo refresh at every reference build (bodies.Bodies.rebuild).
The per-row bodies of both passes come from ``build(jit, stress_one, rs_prepare_one)``, so the
CUDA backend (parsph.cuda.kernels) compiles the same source as one thread per row; ``first_all``
and ``second_all`` are the CPU drivers (prange over rows).
Memory: (3 dim + 3) doubles per reference pair (2D: 72 B, ~3.2 kB per particle at 44 pairs).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT, SERIAL_JIT
from parsph.solid import materials, stabilisation, tlsph
from parsph.sph import smoothing

_basis = tlsph._basis
_w = smoothing.w
_f = smoothing.f


@dataclass
class PairTable:
    gi: np.ndarray  # (M, dim)
    gj: np.ndarray  # (M, dim)
    q: np.ndarray  # (M, dim)
    wh: np.ndarray  # (M,)
    we: np.ndarray  # (M,)
    fr: np.ndarray  # (M,)
    den: np.ndarray  # (n,)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.gi, self.gj, self.q, self.wh, self.we, self.fr, self.den))


@PARALLEL_JIT
def _table_all(X, V0, start, nbr, h, a_d, d0, kw, use2, L, G, gi, gj, q, wh, we, fr, den):
    dim = X.shape[1]
    three = dim == 3
    nb = G.shape[2]
    for i in numba.prange(start.shape[0] - 1):
        s = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            d0x = X[i, 0] - X[j, 0]
            d1x = X[i, 1] - X[j, 1]
            d2x = (X[i, 2] - X[j, 2]) if three else 0.0
            r2 = d0x * d0x + d1x * d1x + d2x * d2x
            for a in range(dim):
                gi[k, a] = 0.0
                gj[k, a] = 0.0
            q[k, 0] = d0x
            q[k, 1] = d1x
            if three:
                q[k, 2] = d2x
            wh[k] = 0.0
            we[k] = 0.0
            fr[k] = 0.0
            if r2 >= 4.0 * h * h or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            fij = _f(r, h, a_d)
            wij = _w(r, h, a_d)
            vj = V0[j]
            wh[k] = vj * wij / r2
            we[k] = vj * wij / r
            fr[k] = vj * fij
            s += vj * wij
            if use2[i] or use2[j]:
                m = _basis(-d0x, -d1x, -d2x, r, d0, three)  # M_ij (q = X_j − X_i)
                om = fij * r if kw == 0 else wij
                c2 = vj * om / r
            # i's side
            if use2[i]:
                for a in range(dim):
                    t = 0.0
                    for p in range(nb):
                        t += G[i, a, p] * m[p]
                    gi[k, a] = c2 * t
            else:
                for a in range(dim):
                    t = L[i, a, 0] * d0x + L[i, a, 1] * d1x
                    if three:
                        t += L[i, a, 2] * d2x
                    gi[k, a] = vj * fij * t
            # j's side: M_ji has the linear terms of M_ij negated; ∇0W_ji = −∇0W_ij
            if use2[j]:
                for a in range(dim):
                    t = 0.0
                    for p in range(nb):
                        mp = -m[p] if p < dim else m[p]
                        t += G[j, a, p] * mp
                    gj[k, a] = c2 * t
            else:
                for a in range(dim):
                    t = L[j, a, 0] * d0x + L[j, a, 1] * d1x
                    if three:
                        t += L[j, a, 2] * d2x
                    gj[k, a] = -vj * fij * t
        den[i] = s


def build_table(ref: tlsph.Reference) -> PairTable:
    """The pair table of ``ref`` (L, G, use2 must be valid for every row the lists reach)."""
    m, dim = ref.nbr.shape[0], ref.dim
    G = ref.G if ref.G.shape[2] else np.zeros((ref.X.shape[0], dim, tlsph.n_basis(dim)))
    t = PairTable(gi=np.empty((m, dim)), gj=np.empty((m, dim)), q=np.empty((m, dim)), wh=np.empty(m),
                  we=np.empty(m), fr=np.empty(m), den=np.empty(ref.n))
    _table_all(ref.X, ref.V0, ref.start, ref.nbr, ref.h, ref.a_d, ref.d0, ref.weight, ref.use2, ref.L, G,
               t.gi, t.gj, t.q, t.wh, t.we, t.fr, t.den)
    return t


def build(jit, stress_one, rs_prepare_one):
    """Compile the per-particle bodies of the two fused passes with ``jit`` (CPU: ``CPU_JIT``;
    CUDA: device functions, parsph.cuda.kernels). ``stress_one`` and ``rs_prepare_one`` are the
    bodies of materials and stabilisation compiled with the same ``jit``. Returns
    (first_one, second_one); each writes only row i."""

    @jit
    def first_one(i, x, start, nbr, gi, q, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho):
        """Pass 1 of the module docstring for row i: F, hourglass error, S and P, RS B and rho."""
        dim = x.shape[1]
        three = dim == 3
        f00 = 0.0
        f01 = 0.0
        f02 = 0.0
        f10 = 0.0
        f11 = 0.0
        f12 = 0.0
        f20 = 0.0
        f21 = 0.0
        f22 = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = x[j, 0] - x[i, 0]
            dy = x[j, 1] - x[i, 1]
            g0 = gi[k, 0]
            g1 = gi[k, 1]
            f00 += dx * g0
            f01 += dx * g1
            f10 += dy * g0
            f11 += dy * g1
            if three:
                dz = x[j, 2] - x[i, 2]
                g2 = gi[k, 2]
                f02 += dx * g2
                f12 += dy * g2
                f20 += dz * g0
                f21 += dz * g1
                f22 += dz * g2
        F[i, 0, 0] = f00
        F[i, 0, 1] = f01
        F[i, 1, 0] = f10
        F[i, 1, 1] = f11
        if three:
            F[i, 0, 2] = f02
            F[i, 1, 2] = f12
            F[i, 2, 0] = f20
            F[i, 2, 1] = f21
            F[i, 2, 2] = f22
        num = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            q0 = q[k, 0]
            q1 = q[k, 1]
            if three:
                q2 = q[k, 2]
                e0 = f00 * q0 + f01 * q1 + f02 * q2 - (x[i, 0] - x[j, 0])
                e1 = f10 * q0 + f11 * q1 + f12 * q2 - (x[i, 1] - x[j, 1])
                e2 = f20 * q0 + f21 * q1 + f22 * q2 - (x[i, 2] - x[j, 2])
            else:
                e0 = f00 * q0 + f01 * q1 - (x[i, 0] - x[j, 0])
                e1 = f10 * q0 + f11 * q1 - (x[i, 1] - x[j, 1])
                e2 = 0.0
            num += we[k] * math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        herr[i] = num / den[i] if den[i] > 0.0 else 0.0
        stress_one(i, F, lam, mu, model, S, P)
        rs_prepare_one(i, F, rho0, B, rho)

    @jit
    def second_one(i, x, v, start, nbr, gi, gj, q, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc):
        """Pass 2 of the module docstring for row i: its acceleration (0 where fixed; no gravity)."""
        dim = x.shape[1]
        three = dim == 3
        if fixed[i]:
            for a in range(dim):
                acc[i, a] = 0.0
            return
        pk0 = 0.0
        pk1 = 0.0
        pk2 = 0.0
        hx = 0.0
        hy = 0.0
        hz = 0.0
        rx = 0.0
        ry = 0.0
        rz = 0.0
        rhoi = rho[i]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            a0 = gi[k, 0]
            a1 = gi[k, 1]
            b0 = gj[k, 0]
            b1 = gj[k, 1]
            if three:
                a2 = gi[k, 2]
                b2 = gj[k, 2]
                pk0 += (P[i, 0, 0] * a0 + P[i, 0, 1] * a1 + P[i, 0, 2] * a2
                        - P[j, 0, 0] * b0 - P[j, 0, 1] * b1 - P[j, 0, 2] * b2)
                pk1 += (P[i, 1, 0] * a0 + P[i, 1, 1] * a1 + P[i, 1, 2] * a2
                        - P[j, 1, 0] * b0 - P[j, 1, 1] * b1 - P[j, 1, 2] * b2)
                pk2 += (P[i, 2, 0] * a0 + P[i, 2, 1] * a1 + P[i, 2, 2] * a2
                        - P[j, 2, 0] * b0 - P[j, 2, 1] * b1 - P[j, 2, 2] * b2)
            else:
                pk0 += P[i, 0, 0] * a0 + P[i, 0, 1] * a1 - P[j, 0, 0] * b0 - P[j, 0, 1] * b1
                pk1 += P[i, 1, 0] * a0 + P[i, 1, 1] * a1 - P[j, 1, 0] * b0 - P[j, 1, 1] * b1
            if not (hg or rs):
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
            q0 = q[k, 0]
            q1 = q[k, 1]
            q2 = q[k, 2] if three else 0.0
            if hg:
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
                c = 0.5 * (alpha[i] + alpha[j]) * wh[k] * Ey * (di + dj)
                hx += c * e0
                hy += c * e1
                hz += c * e2
            if rs:
                un = (v[i, 0] - v[j, 0]) * d0x + (v[i, 1] - v[j, 1]) * d1x
                if three:
                    un += (v[i, 2] - v[j, 2]) * d2x
                un /= rr
                if un < 0.0:  # approaching pair: beta = 1 (NaN-safe: NaN < 0 is False)
                    fw = fr[k] * c0 * 0.5 * (rhoi + rho[j]) * un
                    g0 = fw * q0
                    g1 = fw * q1
                    g2 = fw * q2
                    if three:
                        rx += 0.5 * ((B[i, 0, 0] + B[j, 0, 0]) * g0 + (B[i, 0, 1] + B[j, 0, 1]) * g1
                                     + (B[i, 0, 2] + B[j, 0, 2]) * g2)
                        ry += 0.5 * ((B[i, 1, 0] + B[j, 1, 0]) * g0 + (B[i, 1, 1] + B[j, 1, 1]) * g1
                                     + (B[i, 1, 2] + B[j, 1, 2]) * g2)
                        rz += 0.5 * ((B[i, 2, 0] + B[j, 2, 0]) * g0 + (B[i, 2, 1] + B[j, 2, 1]) * g1
                                     + (B[i, 2, 2] + B[j, 2, 2]) * g2)
                    else:
                        rx += 0.5 * ((B[i, 0, 0] + B[j, 0, 0]) * g0 + (B[i, 0, 1] + B[j, 0, 1]) * g1)
                        ry += 0.5 * ((B[i, 1, 0] + B[j, 1, 0]) * g0 + (B[i, 1, 1] + B[j, 1, 1]) * g1)
        inv = 1.0 / rho0
        acc[i, 0] = (pk0 + 0.5 * hx + rx) * inv
        acc[i, 1] = (pk1 + 0.5 * hy + ry) * inv
        if three:
            acc[i, 2] = (pk2 + 0.5 * hz + rz) * inv

    return first_one, second_one


_first_one, _second_one = build(CPU_JIT, materials._stress_one, stabilisation._rs_prepare_one)


@PARALLEL_JIT
def first_all(x, start, nbr, gi, q, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho):
    """Pass 1 of the module docstring for rows 0..n−1: F, hourglass error, S and P, RS B and rho."""
    for i in numba.prange(start.shape[0] - 1):
        _first_one(i, x, start, nbr, gi, q, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho)


@PARALLEL_JIT
def second_all(x, v, start, nbr, gi, gj, q, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc):
    """Pass 2 of the module docstring: acceleration of rows 0..n−1 (0 where fixed; no gravity)."""
    for i in numba.prange(start.shape[0] - 1):
        _second_one(i, x, v, start, nbr, gi, gj, q, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc)


# One thread for small bodies (a structure sub-step of a few hundred particles costs less than
# waking the thread pool); the same per-particle arithmetic, so the results are identical.
first_all_serial = SERIAL_JIT(first_all.py_func)
second_all_serial = SERIAL_JIT(second_all.py_func)
SERIAL_BELOW = 4000  # owned particles of a body below which the serial variants run
