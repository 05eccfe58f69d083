"""Thin plates: structures thinner than the kernel support (VALIDATION.md "Thin plates").

A plate of thickness T < 2h (cases 3 and 5: 4 mm at dp = 0.002 is two particles thick) has two
problems as a plain moving wall: fluid particles on opposite faces are within 2h of each other
and would interact through it, and a fluid particle sees only T/dp boundary layers where the
kernel support needs about 2h/dp. The treatment here:

1. Mid-surface and normal (``plate_geometry``). Each thin body has a reference normal axis N0
   (the axis of its block's smallest extent) and reference mid-plane X_mid. Structure particle k,
   at reference offset d0_k = (X_k - X_mid).N0 from it, carries the current normal and mid-surface
   point of its thickness column

       n_k = F_k^-T N0 / |F_k^-T N0|          (Nanson: the normal of the deformed mid-surface)
       m_k = x_k - d0_k n_k                    (the thickness column stays normal and keeps its length)

   cof(F) N0 = (F T1) x (F T2) (3D; rot(F T) in 2D) uses only F's in-plane columns, which the
   many neighbours along the plate determine well; F's through-thickness column, from only
   T/dp layers, is noisy (an elastic 2-layer plate went unstable with m_k = x_k - d0_k F_k N0).

2. Culling (``cull``). A pair (i, j) of non-thin particles (fluid-fluid, fluid-wall) is dropped
   when its segment crosses the mid-surface patch of a thin particle k: d_i = (x_i - m_k).n_k and
   d_j have opposite signs, and the crossing point p = x_a + d_a/(d_a - d_b) (x_b - x_a) lies within
   R of m_k tangentially (R = 0.6 dp in 2D, 0.75 dp in 3D: half the spacing of the columns with a
   margin, the half-diagonal of a square patch in 3D). The candidates k are the thin particles
   within 2h of both x_i and x_j: every such k is within the cell search of i and of j and present
   (owned or ghost) on any rank that owns i or j, and the pair is ordered by gid (a = lower gid),
   so the decision is the same for (i, j) and (j, i) and on any rank count (bitwise 1 = N ranks).
   They are found through the cell list of the last build, so wall rows (whose lists hold fluid
   only) cull their fluid neighbours across a plate too (a floor under a plate root).
   Only pairs closer than 2h matter; pairs in the list skin are kept untested.
3. One-sided boundary (boundary.walls, fluid.wcsph, fsi.coupling). A thin particle's Adami
   pressure and ghost velocity are extrapolated per side from that side's fluid, and a fluid
   particle sees it, with its side's values, plus ceil(2h/T) - 1 copies displaced away from it by
   multiples of T n_k: a boundary 2h thick on each face.

Known limits: near the free end (tip) the patch tolerance R culls pairs up to R - dp/2 beyond it,
and the copies make the tip look up to 2h thick to fluid flowing over it; the divergence kernels
(VEM, HPDC, surface detection) see the culled lists but not the copies.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.particles.fields import SOLID
from parsph.sph.cells import neighbour_cell


def thin_bodies(case, h: float) -> list[tuple[int, int, float, float]]:
    """(body index, normal axis, thickness T, mid-plane coordinate) of every thin structure."""
    out = []
    for b, st in enumerate(case.structures):
        ext = [hi - lo for lo, hi in zip(st.lo, st.hi)]
        axis = int(np.argmin(ext))
        T = float(ext[axis])
        # a block of n layers has extent n dp (up to round-off): 4 layers at h = 2 dp are not thin
        thin = st.thin if st.thin is not None else T < 2.0 * h * (1.0 - 1e-9)
        if thin:
            out.append((b, axis, T, 0.5 * (st.lo[axis] + st.hi[axis])))
    return out


def reference_fields(ptype, body, X, bodies: list[tuple[int, int, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """(tT, td0) per particle from the body table: thickness (0 off thin plates) and reference
    offset from the mid-plane (derived data: computed at start and restart, not checkpointed)."""
    tT = np.zeros(len(ptype))
    td0 = np.zeros(len(ptype))
    for b, axis, T, mid in bodies:
        rows = np.flatnonzero((ptype == SOLID) & (body == b))
        tT[rows] = T
        td0[rows] = X[rows, axis] - mid
    return tT, td0


def axes_array(bodies, nbody: int) -> np.ndarray:
    """Normal axis per body index (-1: not thin)."""
    a = np.full(max(nbody, 1), -1, np.int64)
    for b, axis, _, _ in bodies:
        a[b] = axis
    return a


def build(jit, cell_key):
    """The per-particle bodies of the plate geometry and of the culling (module docstring), for
    the CPU (``CPU_JIT``, the drivers below) and the GPU (parsph.cuda.kernels); ``cell_key`` is
    sph.cells.neighbour_cell compiled for the same target. Returns (is_thin, plate_one,
    thin_cell_key, candidates, cull_row)."""

    @jit
    def is_thin(ptype, tT, k):
        return ptype[k] == SOLID and tT[k] > 0.0

    @jit
    def f_or_identity(F, f, r, c, ok):
        """F[f, r, c], or the identity's entry where F is not a deformation gradient (det <= 0)."""
        if ok:
            return F[f, r, c]
        return 1.0 if r == c else 0.0

    @jit
    def plate_one(k, f, a, x, F, td0, tn, tm):
        """n_k and m_k of thin-plate particle k (store row) of a body with normal axis a, from its
        deformation gradient F[f] (f: k's row in F): n_k = cof(F) N0 / |cof(F) N0|, proportional
        to F^-T N0 for det F > 0 (Nanson), m_k = x_k - d0_k n_k. cof(F) N0 applies F to the
        in-plane directions only; F's through-thickness column (poorly resolved by 2 layers) is not
        used. A particle whose F is not yet computed (det F <= 0) takes F = I."""
        if x.shape[1] == 2:
            f00 = F[f, 0, 0]
            f01 = F[f, 0, 1]
            f10 = F[f, 1, 0]
            f11 = F[f, 1, 1]
            if f00 * f11 - f01 * f10 <= 0.0:
                f00 = 1.0
                f01 = 0.0
                f10 = 0.0
                f11 = 1.0
            # 2D: cof(F) N0 is F's in-plane column rotated by -90 degrees
            if a == 0:
                c0 = f11
                c1 = -f01
            else:
                c0 = -f10
                c1 = f00
            nn = math.sqrt(c0 * c0 + c1 * c1)
            tn[k, 0] = c0 / nn
            tn[k, 1] = c1 / nn
            tm[k, 0] = x[k, 0] - td0[k] * tn[k, 0]
            tm[k, 1] = x[k, 1] - td0[k] * tn[k, 1]
        else:
            det = (F[f, 0, 0] * (F[f, 1, 1] * F[f, 2, 2] - F[f, 1, 2] * F[f, 2, 1])
                   - F[f, 0, 1] * (F[f, 1, 0] * F[f, 2, 2] - F[f, 1, 2] * F[f, 2, 0])
                   + F[f, 0, 2] * (F[f, 1, 0] * F[f, 2, 1] - F[f, 1, 1] * F[f, 2, 0]))
            ok = det > 0.0
            a1 = (a + 1) % 3
            a2 = (a + 2) % 3
            # cofactor column a: cof(F)_{r a} = F_{r1 a1} F_{r2 a2} - F_{r1 a2} F_{r2 a1}, (r, r1, r2) cyclic
            n0 = (f_or_identity(F, f, 1, a1, ok) * f_or_identity(F, f, 2, a2, ok)
                  - f_or_identity(F, f, 1, a2, ok) * f_or_identity(F, f, 2, a1, ok))
            n1 = (f_or_identity(F, f, 2, a1, ok) * f_or_identity(F, f, 0, a2, ok)
                  - f_or_identity(F, f, 2, a2, ok) * f_or_identity(F, f, 0, a1, ok))
            n2 = (f_or_identity(F, f, 0, a1, ok) * f_or_identity(F, f, 1, a2, ok)
                  - f_or_identity(F, f, 0, a2, ok) * f_or_identity(F, f, 1, a1, ok))
            nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            tn[k, 0] = n0 / nn
            tn[k, 1] = n1 / nn
            tn[k, 2] = n2 / nn
            for r in range(3):
                tm[k, r] = x[k, r] - td0[k] * tn[k, r]

    @jit
    def dist2(x, i, j):
        r2 = 0.0
        for d in range(x.shape[1]):
            t = x[i, d] - x[j, d]
            r2 += t * t
        return r2

    @jit
    def crosses(x, gid, tn, tm, i, j, k, r2tan):
        """True if segment x_i x_j crosses thin particle k's mid-surface patch (module docstring);
        the same answer for (i, j) and (j, i): the segment starts at the lower gid."""
        dim = x.shape[1]
        a = i
        b = j
        if gid[j] < gid[i]:
            a = j
            b = i
        da = 0.0
        db = 0.0
        for d in range(dim):
            da += (x[a, d] - tm[k, d]) * tn[k, d]
            db += (x[b, d] - tm[k, d]) * tn[k, d]
        if not ((da < 0.0 and db > 0.0) or (da > 0.0 and db < 0.0)):
            return False
        t = da / (da - db)
        qn = 0.0
        q2 = 0.0
        for d in range(dim):
            q = x[a, d] + t * (x[b, d] - x[a, d]) - tm[k, d]
            q2 += q * q
            qn += q * tn[k, d]
        return q2 - qn * qn <= r2tan

    @jit
    def thin_cell_key(k, coords, ptype, tT, cmin, ncell):
        """The linear key of thin-plate particle k's cell in the rank's window; -1 off thin plates."""
        if not is_thin(ptype, tT, k):
            return -1
        three = coords.shape[1] == 3
        return cell_key(coords, k, 13 if three else 4, cmin, ncell, three)  # offset (0, 0[, 0]): its own cell

    @jit
    def candidates(i, j, x, gid, ptype, tT, tn, tm, coords, order, cell_start, cmin, ncell, cflag, r2max, r2tan, buf,
                   cap):
        """The thin-plate particles k within 2h of x_i, found in the 3^dim cells around i's cell (the
        cell list of the last build: as for the neighbour list, every particle within 2h now is
        there). j < 0: returns their number and writes the first ``cap`` of them to buf. j >= 0:
        returns 1 if the pair (i, j) crosses the patch of one of them within 2h of x_j too (the
        search stops there), else 0 (``culled``'s search-again branch)."""
        three = x.shape[1] == 3
        noff = 27 if three else 9
        cnt = 0
        for o in range(noff):
            key = cell_key(coords, i, o, cmin, ncell, three)
            if key < 0 or cflag[key] == 0:
                continue
            for q in range(cell_start[key], cell_start[key + 1]):
                k = order[q]
                if is_thin(ptype, tT, k) and dist2(x, i, k) < r2max:
                    if j >= 0:
                        if dist2(x, j, k) < r2max and crosses(x, gid, tn, tm, i, j, k, r2tan):
                            return 1
                    else:
                        if cnt < cap:
                            buf[cnt] = k
                        cnt += 1
        return cnt

    @jit
    def culled(i, j, nk, buf, cap, x, gid, ptype, tT, tn, tm, r2max, r2tan, coords, order, cell_start, cmin, ncell,
               cflag):
        """True if the pair (i, j) crosses the patch of one of i's nk candidates: from buf when
        they all fit (nk <= cap), else by searching i's cells again (the same set: the answer, an
        "any", does not depend on the order the candidates are tried in)."""
        if nk <= cap:
            for c in range(nk):
                k = buf[c]
                if dist2(x, j, k) < r2max and crosses(x, gid, tn, tm, i, j, k, r2tan):
                    return True
            return False
        return candidates(i, j, x, gid, ptype, tT, tn, tm, coords, order, cell_start, cmin, ncell, cflag, r2max, r2tan,
                          buf, 0) > 0

    @jit
    def cull_row(i, nk, buf, cap, x, gid, ptype, tT, tn, tm, start, nbr, r2max, r2tan, coords, order, cell_start,
                 cmin, ncell, cflag, cstart, out, fill, keep, koff):
        """Row i of the culled list: its neighbours j, in list order, less the non-thin j within 2h
        whose pair crosses a candidate's patch; counted (fill = False, into cstart[i + 1]) or
        written from out[cstart[i]] on (fill = True). nk, buf, cap: i's candidates (``candidates``;
        nk = 0 for a thin-plate particle, whose pairs are all kept). With koff >= 0 the count also
        records each entry's decision, keep[koff + q - start[i]] = 1 (kept) or 0, so that a fill
        can copy the kept entries without testing again (the CPU's ``cull``; the device has no
        memory to spare for a byte per list entry and tests again: koff = -1)."""
        base = cstart[i] if fill else 0
        record = koff >= 0 and not fill
        if nk == 0:  # most rows: nothing to cull, the row as it is
            if fill:
                for q in range(start[i], start[i + 1]):
                    out[base + q - start[i]] = nbr[q]
            else:
                cstart[i + 1] = start[i + 1] - start[i]
                if record:
                    for q in range(start[i], start[i + 1]):
                        keep[koff + q - start[i]] = 1
            return
        cnt = 0
        for q in range(start[i], start[i + 1]):
            j = nbr[q]
            kept = True
            if not is_thin(ptype, tT, j) and dist2(x, i, j) < r2max:
                kept = not culled(i, j, nk, buf, cap, x, gid, ptype, tT, tn, tm, r2max, r2tan, coords, order,
                                  cell_start, cmin, ncell, cflag)
            if record:
                keep[koff + q - start[i]] = 1 if kept else 0
            if kept:
                if fill:
                    out[base + cnt] = j
                cnt += 1
        if not fill:
            cstart[i + 1] = cnt

    return is_thin, plate_one, thin_cell_key, candidates, cull_row


_is_thin, _plate_one, _thin_cell_key, _candidates, _cull_row = build(CPU_JIT, neighbour_cell)


@PARALLEL_JIT
def plate_geometry(x, F, body, ptype, tT, td0, axes, n, tn, tm):
    """n_k and m_k (module docstring) of the owned thin-plate particles (F: the store's)."""
    for kk in numba.prange(n):
        k = np.int64(kk)
        if _is_thin(ptype, tT, k):
            _plate_one(k, k, axes[body[k]], x, F, td0, tn, tm)


@numba.njit(cache=True)
def _thin_cells(coords, ptype, tT, cmin, ncell, ntot):
    """1 for every cell (of the rank's window) holding a thin-plate particle."""
    flag = np.zeros(ntot, np.int8)
    for k in range(coords.shape[0]):
        key = _thin_cell_key(k, coords, ptype, tT, cmin, ncell)
        if key >= 0:
            flag[key] = 1
    return flag


@PARALLEL_JIT
def _near_rows(xb, gid, ptype, tT, tn, tm, n, r2list, r2tan, coords, order, cell_start, cmin, ncell, cflag):
    """1 for every owned non-thin row with a thin-plate particle within r_list at the build
    positions xb (cull_plan), else 0."""
    near = np.zeros(n, np.int8)
    empty = np.empty(0, np.int64)
    for ii in numba.prange(n):
        i = np.int64(ii)
        if not _is_thin(ptype, tT, i):
            if _candidates(i, -1, xb, gid, ptype, tT, tn, tm, coords, order, cell_start, cmin, ncell, cflag, r2list,
                           r2tan, empty, 0) > 0:
                near[i] = 1
    return near


@PARALLEL_JIT
def _cull_count(x, gid, ptype, tT, tn, tm, start, nbr, rows, roff, r2max, r2tan, coords, order, cell_start, cmin,
                ncell, cflag, cstart, keep):
    """The count pass of the rows ``rows`` (cull_row with its decisions recorded in keep, row r's
    entries from roff[r] on)."""
    empty = np.empty(0, np.int64)
    dummy = np.empty(0, nbr.dtype)
    for r in numba.prange(rows.shape[0]):
        i = rows[r]
        nk = 0
        cand = empty
        if not _is_thin(ptype, tT, i):
            nk = _candidates(i, -1, x, gid, ptype, tT, tn, tm, coords, order, cell_start, cmin, ncell, cflag, r2max,
                             r2tan, empty, 0)
            if nk > 0:
                cand = np.empty(nk, np.int64)
                _candidates(i, -1, x, gid, ptype, tT, tn, tm, coords, order, cell_start, cmin, ncell, cflag, r2max,
                            r2tan, cand, nk)
        _cull_row(i, nk, cand, nk, x, gid, ptype, tT, tn, tm, start, nbr, r2max, r2tan, coords, order, cell_start,
                  cmin, ncell, cflag, cstart, dummy, False, keep, roff[r])


@PARALLEL_JIT
def _cull_fill(start, nbr, n, rowpos, roff, keep, cstart, out):
    """The fill pass: row i copied as it is (rowpos[i] < 0) or its kept entries (keep from
    roff[rowpos[i]] on), from out[cstart[i]] on."""
    for i in numba.prange(n):
        # unsigned offsets (parsph/backend.py): this copy of the whole list ran 5x slower with the
        # signed indices' wraparound (case 3's list at t = 0: 0.85 -> 0.15 ms)
        base = np.uint64(cstart[i])
        s = np.uint64(start[i])
        e = np.uint64(start[i + 1])
        r = rowpos[i]
        if r < 0:
            for q in range(s, e):
                out[base + (q - s)] = nbr[q]
        else:
            ko = np.uint64(roff[r])
            cnt = np.uint64(0)
            for q in range(s, e):
                if keep[ko + (q - s)] != 0:
                    out[base + cnt] = nbr[q]
                    cnt += np.uint64(1)


def cull_radii(h: float, dp: float, dim: int) -> tuple[float, float]:
    """(r2max, r2tan) of the culling: the squared support 4 h^2 and the squared patch tolerance R^2."""
    R = (0.6 if dim == 2 else 0.75) * dp
    return 4.0 * h * h, R * R


class CullPlan(NamedTuple):
    """What ``cull`` can compute once per neighbour build instead of at every rate evaluation."""
    cflag: np.ndarray
    """int8 per cell of the build's cell list: 1 where a cell holds a thin-plate particle."""
    rows: np.ndarray
    """int64: the owned rows with a thin-plate particle within r_list at the build (ascending)."""
    roff: np.ndarray
    """int64 (len(rows) + 1): where each of those rows' entries start in the decisions array."""
    rowpos: np.ndarray
    """int64 per owned row: its index in ``rows``, or -1 (the row is copied as it is)."""


def _plan(cflag, rows, start, n: int) -> CullPlan:
    lengths = start[rows + 1] - start[rows]
    roff = np.zeros(len(rows) + 1, np.int64)
    np.cumsum(lengths, out=roff[1:])
    rowpos = np.full(n, -1, np.int64)
    rowpos[rows] = np.arange(len(rows))
    return CullPlan(cflag, rows, roff, rowpos)


def cull_plan(xb, gid, ptype, tT, n: int, h: float, dp: float, cells, start) -> CullPlan:
    """The CullPlan of a neighbour build (positions ``xb``, ``cells`` its cell list, whose cell size
    is r_list, ``start`` the row offsets of its neighbour list). Until the next build every
    thin-plate particle within 2h of x_i is one that was within r_list of xb_i (the skin rule of
    parsph.sph.neighbours: each moved less than half the margin), so only the rows marked near can
    have candidates: the others, most of the list, are copied as they are. Measured on the 3D dam
    break's coarse tier (dp = 0.02, 19 456 particles, 970 rows near the plate at t = 0.18 s, 1
    thread): 8.9 ms per rate evaluation before (most of it the 27-cell search of every row,
    twice), 2.6 ms with the plan and the recorded decisions, plus 3.2 ms for the plan at each
    build (every 4-5 steps there)."""
    ntot = int(np.prod(cells.ncell))
    cflag = _thin_cells(cells.coords, ptype, tT, cells.cmin, cells.ncell, ntot)
    _, r2tan = cull_radii(h, dp, xb.shape[1])
    nowhere = np.zeros((1, xb.shape[1]))  # tn, tm: not read by the candidate count
    near = _near_rows(xb, gid, ptype, tT, nowhere, nowhere, n, cells.cs * cells.cs, r2tan, cells.coords, cells.order,
                      cells.cell_start, cells.cmin, cells.ncell, cflag)
    return _plan(cflag, np.flatnonzero(near).astype(np.int64), start, n)


def cull(x, gid, ptype, tT, tn, tm, start, nbr, n: int, h: float, dp: float, cells, plan: CullPlan | None = None):
    """The neighbour list (start, nbr) without the pairs that cross a thin plate (module docstring).
    ``cells``: the cell list of the last neighbour build (parsph.sph.cells.CellList); ``plan``: that
    build's ``cull_plan``, made with this ``start`` (without it every row is searched: the same
    result, slower). Returns a new CSR (cstart, cnbr); the order of the kept neighbours is unchanged.

    Two passes: the rows that can lose pairs are decided (one byte per entry of theirs), then every
    row is copied, whole or its kept entries."""
    r2max, r2tan = cull_radii(h, dp, x.shape[1])
    if plan is None:
        ntot = int(np.prod(cells.ncell))
        flags = _thin_cells(cells.coords, ptype, tT, cells.cmin, cells.ncell, ntot)
        plan = _plan(flags, np.arange(n, dtype=np.int64), start, n)
    keep = np.empty(plan.roff[-1], np.int8)
    cstart = np.zeros(n + 1, dtype=np.int64)
    cstart[1:] = start[1:n + 1] - start[:n]
    _cull_count(x, gid, ptype, tT, tn, tm, start, nbr, plan.rows, plan.roff, r2max, r2tan, cells.coords, cells.order,
                cells.cell_start, cells.cmin, cells.ncell, plan.cflag, cstart, keep)
    np.cumsum(cstart, out=cstart)
    out = np.empty(cstart[-1], dtype=nbr.dtype)
    _cull_fill(start, nbr, n, plan.rowpos, plan.roff, keep, cstart, out)
    return cstart, out
