"""Verlet neighbour lists (CSR) built from the global-grid cell list.

A list holds, for each owned particle i, every particle j != i with |x_i - x_j| < r_list at
build time, where r_list = cell size = 2h (1 + skin). Kernels test |r_ij| < 2h themselves at the
current positions, so the list stays valid while no particle has moved more than skin*h since the
build (half the skin margin each; the integrator checks this globally). Pairs that can never
interact are left out: a wall particle lists only fluid neighbours, and it skips the cells that
hold no fluid particle (``fluid_cells``: most wall particles of a tank lie several cells from any
fluid, and their 3^dim cells were most of the build's work; the list is the same).

Neighbour order: cell offsets in a fixed order, then gid order within each cell (see cells.py),
so a particle's list is the same sequence of global ids on any rank count.
"""
from __future__ import annotations

import numpy as np
import numba

from parsph.backend import CPU_JIT, PARALLEL_JIT, SERIAL_JIT
from parsph.particles.fields import FLUID
from parsph.sph.cells import neighbour_cell


def build(jit, cell_key):
    @jit
    def fluid_cell_key(k, coords, ptype, cmin, ncell):
        """The linear key of fluid particle k's cell in the rank's window; -1 for other particles."""
        if ptype[k] != FLUID:
            return -1
        three = coords.shape[1] == 3
        return cell_key(coords, k, 13 if three else 4, cmin, ncell, three)  # offset (0, 0[, 0]): its own cell

    @jit
    def list_one(i, x, ptype, coords, order, cell_start, cmin, ncell, cfluid, r2list, start, out, fill):
        """Particle i's neighbours within r_list: counted (fill = False, into start[i + 1]) or
        written from out[start[i]] on (fill = True); a non-fluid particle lists fluid only, and
        visits only the cells with cfluid[key] != 0 (the cells holding a fluid particle)."""
        three = x.shape[1] == 3
        noff = 27 if three else 9
        cnt = 0
        base = start[i] if fill else 0
        ifluid = ptype[i] == FLUID
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2] if three else 0.0
        for o in range(noff):
            key = cell_key(coords, i, o, cmin, ncell, three)
            if key < 0 or not (ifluid or cfluid[key] != 0):
                continue
            for s in range(np.uint64(cell_start[key]), np.uint64(cell_start[key + 1])):  # unsigned: backend.py
                j = order[s]
                if j == i:  # the signed j for this test and for the list, u for indexing
                    continue
                u = np.uint64(j)
                if not (ifluid or ptype[u] == FLUID):
                    continue
                dx = xi0 - x[u, 0]
                dy = xi1 - x[u, 1]
                dz = (xi2 - x[u, 2]) if three else 0.0
                if dx * dx + dy * dy + dz * dz < r2list:
                    if fill:
                        out[base + cnt] = j
                    cnt += 1
        if not fill:
            start[i + 1] = cnt

    return fluid_cell_key, list_one


_fluid_cell_key, _list_one = build(CPU_JIT, neighbour_cell)


@SERIAL_JIT
def fluid_cells(coords, ptype, cmin, ncell):
    """int8 flags over the rank's window of cells: 1 where a cell holds a fluid particle."""
    ntot = 1
    for d in range(ncell.shape[0]):
        ntot *= ncell[d]
    flag = np.zeros(ntot, np.int8)
    for k in range(coords.shape[0]):
        key = _fluid_cell_key(k, coords, ptype, cmin, ncell)
        if key >= 0:
            flag[key] = 1
    return flag


@PARALLEL_JIT
def _count_or_fill(x, ptype, coords, order, cell_start, cmin, ncell, cfluid, n_owned, r2list, start, out, fill):
    for i in numba.prange(n_owned):
        _list_one(i, x, ptype, coords, order, cell_start, cmin, ncell, cfluid, r2list, start, out, fill)


class NeighbourList:
    """CSR neighbour list: neighbours of owned particle i are ``nbr[start[i]:start[i+1]]``."""

    def __init__(self, r_list: float):
        self.r_list = float(r_list)

    def build(self, x, ptype, cells, n_owned: int) -> None:
        start = np.zeros(n_owned + 1, dtype=np.int64)
        dummy = np.empty(0, dtype=np.int32)
        r2 = self.r_list * self.r_list
        cfluid = fluid_cells(cells.coords, ptype, cells.cmin, cells.ncell)
        args = (x, ptype, cells.coords, cells.order, cells.cell_start, cells.cmin, cells.ncell, cfluid, n_owned, r2,
                start)
        _count_or_fill(*args, dummy, False)
        np.cumsum(start, out=start)
        nbr = np.empty(start[-1], dtype=np.int32)
        _count_or_fill(*args, nbr, True)
        self.start, self.nbr = start, nbr

    def nbytes(self) -> int:
        return self.start.nbytes + self.nbr.nbytes
