"""Cell lists on one global grid.

The grid has its origin at the domain's lower corner and a cell size ``cs >= 2h`` (the kernel
support plus a skin), so every neighbour of a particle lies in its own cell or one of the
3^dim cells around it. The grid is global: a particle's integer cell coordinates do not depend on
which rank holds it. Particles are sorted by cell and, inside a cell, by global id; neighbour
loops then visit cells in a fixed offset order and each cell in gid order, so the summation order
of every particle is the same on any rank count (DESIGN.md, habit 3).
"""
from __future__ import annotations

import numpy as np
import numba

from parsph.backend import CPU_JIT, SERIAL_JIT, PARALLEL_JIT


@CPU_JIT
def neighbour_cell(coords, i, o, cmin, ncell, three):
    """Linear key of the o-th cell around particle i's cell (o in 0..3^dim-1 -> offsets (dx, dy[,
    dz]) in {-1, 0, 1}^dim, x fastest: the fixed visiting order of every neighbour loop), or -1
    when that cell lies outside the rank's window of the grid."""
    c0 = coords[i, 0] + o % 3 - 1 - cmin[0]
    c1 = coords[i, 1] + (o // 3) % 3 - 1 - cmin[1]
    if c0 < 0 or c0 >= ncell[0] or c1 < 0 or c1 >= ncell[1]:
        return -1
    key = c0 + ncell[0] * c1
    if three:
        c2 = coords[i, 2] + o // 9 - 1 - cmin[2]
        if c2 < 0 or c2 >= ncell[2]:
            return -1
        key += ncell[0] * ncell[1] * c2
    return key


@SERIAL_JIT
def _cell_coords(x, origin, cs):
    n, dim = x.shape
    c = np.empty((n, dim), dtype=np.int64)
    for i in range(n):
        for d in range(dim):
            c[i, d] = np.int64(np.floor((x[i, d] - origin[d]) / cs))
    return c


@SERIAL_JIT
def _sort_by_cell(c, gid):
    """Stable counting sort by linear cell key, then insertion sort by gid inside each cell.

    Returns (order, cell_start, cmin, ncell) where ``order`` is the permutation that puts the
    particles in (cell, gid) order and ``cell_start[k]:cell_start[k+1]`` the range of cell k.
    Insertion sort is nearly linear here because the previous order is usually almost right.
    """
    n, dim = c.shape
    cmin = np.empty(dim, dtype=np.int64)
    ncell = np.empty(dim, dtype=np.int64)
    for d in range(dim):
        lo = c[0, d] if n > 0 else 0
        hi = lo
        for i in range(n):
            v = c[i, d]
            if v < lo:
                lo = v
            if v > hi:
                hi = v
        cmin[d] = lo
        ncell[d] = hi - lo + 1
    ntot = 1
    for d in range(dim):
        ntot *= ncell[d]
    key = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = 0
        for d in range(dim - 1, -1, -1):
            k = k * ncell[d] + (c[i, d] - cmin[d])
        key[i] = k
    cell_start = np.zeros(ntot + 1, dtype=np.int64)
    for i in range(n):
        cell_start[key[i] + 1] += 1
    for k in range(ntot):
        cell_start[k + 1] += cell_start[k]
    fill = cell_start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = key[i]
        order[fill[k]] = i
        fill[k] += 1
    for k in range(ntot):
        a, b = cell_start[k], cell_start[k + 1]
        for s in range(a + 1, b):
            o = order[s]
            g = gid[o]
            t = s - 1
            while t >= a and gid[order[t]] > g:
                order[t + 1] = order[t]
                t -= 1
            order[t + 1] = o
    return order, cell_start, cmin, ncell


class CellList:
    """Cell list of the particles of one rank (owned and ghosts), after ``sort``.

    Attributes: ``order`` (particle indices in (cell, gid) order), ``cell_start`` (CSR over
    linear cells into ``order``), ``cmin``/``ncell`` (the rank's window of the global grid),
    ``coords`` (each particle's integer cell coordinates, in memory order). The particles'
    memory order is left alone: results do not depend on it.
    """

    def __init__(self, origin, cs: float):
        self.origin = np.asarray(origin, dtype=np.float64)
        self.cs = float(cs)

    def sort(self, x: np.ndarray, gid: np.ndarray) -> np.ndarray:
        """Compute cells of positions ``x``; return the (cell, gid) ordering permutation."""
        self.coords = _cell_coords(x, self.origin, self.cs)
        self.order, self.cell_start, self.cmin, self.ncell = _sort_by_cell(self.coords, gid)
        return self.order

    def permuted(self, order: np.ndarray) -> None:
        """The particles were reordered by ``order`` (the one ``sort`` returned): memory order
        is now (cell, gid) order."""
        self.coords = self.coords[order]
        self.order = np.arange(len(order), dtype=np.int64)
