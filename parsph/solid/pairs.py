"""Per-pair reference table of a structure and the two fused per-step TLSPH kernels.

The TLSPH reference configuration never changes, so everything in the rates that depends only
on X (kernel values, the corrected gradients of F1st/F2nd, bond vectors) is evaluated once per
reference build into a table indexed like the reference CSR list (pair k = (i, j),
j = nbr[k]):

    gi[k] = V0_j ĝ_ij         ĝ_ij = L_i ∇0W_ij (F1st)  or  (ω_ij/|X_ij|) G_i M_ij (F2nd)
    gj[k] = V0_j ĝ_ji         the same from j's side (j's own scheme, L_j or G_j, and M_ji)
    wh[k] = V0_j W0_ij / |X_ij|²   hourglass weight
    we[k] = V0_j W0_ij / |X_ij|    hourglass-error weight, with den_i = Σ_j V0_j W0_ij
    fr[k] = V0_j F_ij         so V0_j ∇0W_ij = fr[k] q_k   (RS)
    ga[i] = Σ_k gi[k]         per row: pass 2 takes P_i out of its pair sum (P_i ga_i)
The reference bond q_k = X_ij = X_i − X_j is not stored: the kernels subtract the reference
positions (the same subtraction, so the same bits). That saves dim doubles per pair (2D: 710 B
per particle at 44 pairs, 3D: 3 kB at 125), at no measured cost in time (the X_j read is a
cache hit next to x_j's; 2026-12-15, 2D and 3D).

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
Memory: (2 dim + 3) doubles per reference pair (2D: 56 B, ~2.5 kB per particle at 44 pairs;
3D: 72 B, ~9 kB at 125 pairs), and dim + 1 per row (den, ga).
Time (benchmarks/README.md, 2026-12-15): pass 2 of the enhanced model on the 10 000-particle
square, 1 thread, 5.6 -> 4.3 ms per call isolated (6.6-8.7 -> 5.3-7.3 ms inside the run) with
the hourglass and RS sums of second_one written without the unit vector; the original model's
pass 2 (PK1 only) 1.5 ms isolated. The passes are not memory-bound (the table streams in 0.8 ms).
2026-12-15 (session 17): the CPU bodies compiled per dimension (``build(..., dim)``: the 3D
branches fold away) and the row's own P_i and B_i taken out of the pair sums: pass 2 inside the
running square 1.44 -> 1.08 ms (original model) and 4.5 -> 3.8 ms (enhanced), pass 1 unchanged
at 2.6 ms (benchmarks/README.md).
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
    wh: np.ndarray  # (M,)
    we: np.ndarray  # (M,)
    fr: np.ndarray  # (M,)
    den: np.ndarray  # (n,)
    ga: np.ndarray  # (n, dim): Σ_k gi[k] over row i (pass 2's P_i term)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.gi, self.gj, self.wh, self.we, self.fr, self.den, self.ga))


@PARALLEL_JIT
def _table_all(X, V0, start, nbr, h, a_d, d0, kw, use2, L, G, gi, gj, wh, we, fr, den, ga):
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
        for a in range(dim):
            t = 0.0
            for k in range(start[i], start[i + 1]):
                t += gi[k, a]
            ga[i, a] = t


def build_table(ref: tlsph.Reference) -> PairTable:
    """The pair table of ``ref`` (L, G, use2 must be valid for every row the lists reach)."""
    m, dim = ref.nbr.shape[0], ref.dim
    G = ref.G if ref.G.shape[2] else np.zeros((ref.X.shape[0], dim, tlsph.n_basis(dim)))
    t = PairTable(gi=np.empty((m, dim)), gj=np.empty((m, dim)), wh=np.empty(m),
                  we=np.empty(m), fr=np.empty(m), den=np.empty(ref.n), ga=np.empty((ref.n, dim)))
    _table_all(ref.X, ref.V0, ref.start, ref.nbr, ref.h, ref.a_d, ref.d0, ref.weight, ref.use2, ref.L, G,
               t.gi, t.gj, t.wh, t.we, t.fr, t.den, t.ga)
    return t


def build(jit, stress_one, rs_prepare_one, dim=0):
    """Compile the per-particle bodies of the two fused passes with ``jit`` (CPU: ``CPU_JIT``;
    CUDA: device functions, parsph.cuda.kernels). ``stress_one`` and ``rs_prepare_one`` are the
    bodies of materials and stabilisation compiled with the same ``jit``. ``dim`` = 2 or 3
    compiles the bodies for that dimension only (the 3D branches fold away at compile time: the
    CPU drivers hold one pair per dimension); 0 reads it from x at run time (one CUDA kernel for
    both). Returns (first_one, second_one); each writes only row i."""
    fixed_dim = dim

    @jit
    def is_three(x):
        """3D? A compile-time constant where the bodies were built for one dimension."""
        if fixed_dim == 0:
            return x.shape[1] == 3
        return fixed_dim == 3

    @jit
    def row3(a, i, three):
        """Row i of an (N, dim) array as three numbers (the third 0 in 2D)."""
        return a[i, 0], a[i, 1], (a[i, 2] if three else 0.0)

    @jit
    def first_one(i, x, X, start, nbr, gi, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho):
        """Pass 1 of the module docstring for row i: F, hourglass error, S and P, RS B and rho."""
        three = is_three(x)
        f00 = 0.0
        f01 = 0.0
        f02 = 0.0
        f10 = 0.0
        f11 = 0.0
        f12 = 0.0
        f20 = 0.0
        f21 = 0.0
        f22 = 0.0
        xi0, xi1, xi2 = row3(x, i, three)
        Xi0, Xi1, Xi2 = row3(X, i, three)
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):  # unsigned: backend.py
            j = np.uint64(nbr[k])
            dx = x[j, 0] - xi0
            dy = x[j, 1] - xi1
            g0 = gi[k, 0]
            g1 = gi[k, 1]
            f00 += dx * g0
            f01 += dx * g1
            f10 += dy * g0
            f11 += dy * g1
            if three:
                dz = x[j, 2] - xi2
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
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):  # unsigned: backend.py
            j = np.uint64(nbr[k])
            q0 = Xi0 - X[j, 0]  # the reference bond X_ij (bitwise the table's former q[k])
            q1 = Xi1 - X[j, 1]
            if three:
                q2 = Xi2 - X[j, 2]
                e0 = f00 * q0 + f01 * q1 + f02 * q2 - (xi0 - x[j, 0])
                e1 = f10 * q0 + f11 * q1 + f12 * q2 - (xi1 - x[j, 1])
                e2 = f20 * q0 + f21 * q1 + f22 * q2 - (xi2 - x[j, 2])
            else:
                e0 = f00 * q0 + f01 * q1 - (xi0 - x[j, 0])
                e1 = f10 * q0 + f11 * q1 - (xi1 - x[j, 1])
                e2 = 0.0
            num += we[k] * math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        herr[i] = num / den[i] if den[i] > 0.0 else 0.0
        stress_one(i, F, lam, mu, model, S, P)
        rs_prepare_one(i, F, rho0, B, rho)

    @jit
    def second_one(i, x, v, X, start, nbr, ga, gj, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc):
        """Pass 2 of the module docstring for row i: its acceleration (0 where fixed; no gravity).

        Factors of row i leave the pair sums (the same sums, fewer products per pair):
          Σ_k (P_i gi[k] − P_j gj[k]) = P_i ga_i − Σ_k P_j gj[k]      (ga_i = Σ_k gi[k], in the table)
          Σ_k (B_i + B_j) g_k = B_i Σ_k g_k + Σ_k B_j g_k              (RS, g_k = fr[k] p_ij q_k)
        The hourglass and RS sums are evaluated without the unit vector e = x_ij/r (one sqrt and
        three divisions per pair otherwise): with s = (F_i + F_j) q,
            ½(alpha_i + alpha_j) wh E (delta_i + delta_j) e = ½(alpha_i + alpha_j) wh E (s·x_ij/r² − 2) x_ij,
        and the RS pair term, nonzero only for u_ij·x_ij < 0, needs r only there
        (u_ij·e = u_ij·x_ij / r). The constant factors ½ E ½ and c0 ½ ½ are applied to the sums."""
        three = is_three(x)
        dim = 3 if three else 2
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
        rx = 0.0  # Σ B_j g_k
        ry = 0.0
        rz = 0.0
        gs0 = 0.0  # Σ g_k
        gs1 = 0.0
        gs2 = 0.0
        rhoi = rho[i]
        alphai = alpha[i]
        xi0, xi1, xi2 = row3(x, i, three)
        Xi0, Xi1, Xi2 = row3(X, i, three)
        vi0, vi1, vi2 = row3(v, i, three)
        fi00 = F[i, 0, 0]
        fi01 = F[i, 0, 1]
        fi10 = F[i, 1, 0]
        fi11 = F[i, 1, 1]
        fi02 = F[i, 0, 2] if three else 0.0
        fi12 = F[i, 1, 2] if three else 0.0
        fi20 = F[i, 2, 0] if three else 0.0
        fi21 = F[i, 2, 1] if three else 0.0
        fi22 = F[i, 2, 2] if three else 0.0
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):  # unsigned: backend.py
            j = np.uint64(nbr[k])
            b0 = gj[k, 0]
            b1 = gj[k, 1]
            if three:
                b2 = gj[k, 2]
                pk0 += P[j, 0, 0] * b0 + P[j, 0, 1] * b1 + P[j, 0, 2] * b2
                pk1 += P[j, 1, 0] * b0 + P[j, 1, 1] * b1 + P[j, 1, 2] * b2
                pk2 += P[j, 2, 0] * b0 + P[j, 2, 1] * b1 + P[j, 2, 2] * b2
            else:
                pk0 += P[j, 0, 0] * b0 + P[j, 0, 1] * b1
                pk1 += P[j, 1, 0] * b0 + P[j, 1, 1] * b1
            if not (hg or rs):
                continue
            d0x = xi0 - x[j, 0]
            d1x = xi1 - x[j, 1]
            d2x = (xi2 - x[j, 2]) if three else 0.0
            r2 = d0x * d0x + d1x * d1x + d2x * d2x
            if r2 == 0.0:
                continue
            q0 = Xi0 - X[j, 0]
            q1 = Xi1 - X[j, 1]
            q2 = (Xi2 - X[j, 2]) if three else 0.0
            if hg:
                s0 = (fi00 + F[j, 0, 0]) * q0 + (fi01 + F[j, 0, 1]) * q1
                s1 = (fi10 + F[j, 1, 0]) * q0 + (fi11 + F[j, 1, 1]) * q1
                s2 = 0.0
                if three:
                    s0 += (fi02 + F[j, 0, 2]) * q2
                    s1 += (fi12 + F[j, 1, 2]) * q2
                    s2 = (fi20 + F[j, 2, 0]) * q0 + (fi21 + F[j, 2, 1]) * q1 + (fi22 + F[j, 2, 2]) * q2
                c = (alphai + alpha[j]) * wh[k] * ((s0 * d0x + s1 * d1x + s2 * d2x) / r2 - 2.0)
                hx += c * d0x
                hy += c * d1x
                hz += c * d2x
            if rs:
                ux = (vi0 - v[j, 0]) * d0x + (vi1 - v[j, 1]) * d1x
                if three:
                    ux += (vi2 - v[j, 2]) * d2x
                if ux < 0.0:  # approaching pair: beta = 1 (NaN-safe: NaN < 0 is False)
                    fw = fr[k] * (rhoi + rho[j]) * (ux / math.sqrt(r2))
                    g0 = fw * q0
                    g1 = fw * q1
                    gs0 += g0
                    gs1 += g1
                    if three:
                        g2 = fw * q2
                        gs2 += g2
                        rx += B[j, 0, 0] * g0 + B[j, 0, 1] * g1 + B[j, 0, 2] * g2
                        ry += B[j, 1, 0] * g0 + B[j, 1, 1] * g1 + B[j, 1, 2] * g2
                        rz += B[j, 2, 0] * g0 + B[j, 2, 1] * g1 + B[j, 2, 2] * g2
                    else:
                        rx += B[j, 0, 0] * g0 + B[j, 0, 1] * g1
                        ry += B[j, 1, 0] * g0 + B[j, 1, 1] * g1
        a0 = ga[i, 0]
        a1 = ga[i, 1]
        a2 = ga[i, 2] if three else 0.0
        if three:
            pk0 = P[i, 0, 0] * a0 + P[i, 0, 1] * a1 + P[i, 0, 2] * a2 - pk0
            pk1 = P[i, 1, 0] * a0 + P[i, 1, 1] * a1 + P[i, 1, 2] * a2 - pk1
            pk2 = P[i, 2, 0] * a0 + P[i, 2, 1] * a1 + P[i, 2, 2] * a2 - pk2
            rx += B[i, 0, 0] * gs0 + B[i, 0, 1] * gs1 + B[i, 0, 2] * gs2
            ry += B[i, 1, 0] * gs0 + B[i, 1, 1] * gs1 + B[i, 1, 2] * gs2
            rz += B[i, 2, 0] * gs0 + B[i, 2, 1] * gs1 + B[i, 2, 2] * gs2
        else:
            pk0 = P[i, 0, 0] * a0 + P[i, 0, 1] * a1 - pk0
            pk1 = P[i, 1, 0] * a0 + P[i, 1, 1] * a1 - pk1
            rx += B[i, 0, 0] * gs0 + B[i, 0, 1] * gs1
            ry += B[i, 1, 0] * gs0 + B[i, 1, 1] * gs1
        inv = 1.0 / rho0
        ch = 0.25 * Ey
        cr = 0.25 * c0
        acc[i, 0] = (pk0 + ch * hx + cr * rx) * inv
        acc[i, 1] = (pk1 + ch * hy + cr * ry) * inv
        if three:
            acc[i, 2] = (pk2 + ch * hz + cr * rz) * inv

    return first_one, second_one


_first_one2, _second_one2 = build(CPU_JIT, materials._stress_one, stabilisation._rs_prepare_one, 2)
_first_one3, _second_one3 = build(CPU_JIT, materials._stress_one, stabilisation._rs_prepare_one, 3)


@PARALLEL_JIT
def first_all(x, X, start, nbr, gi, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho):
    """Pass 1 of the module docstring for rows 0..n−1: F, hourglass error, S and P, RS B and rho."""
    if x.shape[1] == 3:
        for i in numba.prange(start.shape[0] - 1):
            _first_one3(i, x, X, start, nbr, gi, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho)
    else:
        for i in numba.prange(start.shape[0] - 1):
            _first_one2(i, x, X, start, nbr, gi, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho)


@PARALLEL_JIT
def second_all(x, v, X, start, nbr, ga, gj, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc):
    """Pass 2 of the module docstring: acceleration of rows 0..n−1 (0 where fixed; no gravity)."""
    if x.shape[1] == 3:
        for i in numba.prange(start.shape[0] - 1):
            _second_one3(i, x, v, X, start, nbr, ga, gj, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc)
    else:
        for i in numba.prange(start.shape[0] - 1):
            _second_one2(i, x, v, X, start, nbr, ga, gj, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc)



def build_mirror(jit):
    """The per-row bodies of the mirror clamp (bodies.Bodies), compiled with ``jit`` (CPU: CPU_JIT;
    the CUDA backend: its device jit), over a body's compact rows:

      mirror_one(r, ...):  x[idx[g]] = X[g] − (x[idx[m]] − X[m]),  v[idx[g]] = −v[idx[m]]
                           for g = mg[r], m = mm[r] (store rows idx, compact reference X)
      neighbour_stress_one(r, ...):  acc[r] = −(1/rho0) Σ_k P_j gj[k] over the pairs k = (i, j)
                           of row i = mg[r]: pass 2's PK1 term of a particle whose own stress is
                           zero (P_i = 0 takes P_i ga_i out), the force −∂U/∂x_g its mirror gets
      transfer_all(mm, ag, acc):  acc[mm[r]] −= ag[r] for every row, in order (serial)."""

    @jit
    def mirror_one(r, mg, mm, idx, X, x, v):
        g = mg[r]
        m = mm[r]
        ig = idx[g]
        im = idx[m]
        for d in range(x.shape[1]):
            x[ig, d] = X[g, d] - (x[im, d] - X[m, d])
            v[ig, d] = -v[im, d]

    @jit
    def neighbour_stress_one(r, mg, start, nbr, gj, P, rho0, acc):
        i = mg[r]
        dim = acc.shape[1]
        for a in range(dim):
            s = 0.0
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                for b in range(dim):
                    s += P[j, a, b] * gj[k, b]
            acc[r, a] = -s / rho0

    @jit
    def transfer_all(mm, ag, acc):
        # in row order, one thread (a mirror receives from two images on a short plate)
        for r in range(mm.shape[0]):
            for d in range(acc.shape[1]):
                acc[mm[r], d] -= ag[r, d]

    return mirror_one, neighbour_stress_one, transfer_all


_mirror_one, _neighbour_stress_one, _transfer_all = build_mirror(CPU_JIT)


@SERIAL_JIT
def mirror_rows(mg, mm, idx, X, x, v):
    """Every mirror row (build_mirror); few rows: serial."""
    for r in range(mg.shape[0]):
        _mirror_one(r, mg, mm, idx, X, x, v)


@SERIAL_JIT
def neighbour_stress_rows(mg, start, nbr, gj, P, rho0, acc):
    """acc[r] for every mirror row (build_mirror); few rows: serial."""
    for r in range(mg.shape[0]):
        _neighbour_stress_one(r, mg, start, nbr, gj, P, rho0, acc)


@SERIAL_JIT
def mirror_transfer(mm, ag, acc):
    """acc[mm[r]] −= ag[r] in row order (build_mirror's transfer_all; the same order on every backend)."""
    _transfer_all(mm, ag, acc)
