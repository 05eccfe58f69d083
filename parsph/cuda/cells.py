"""Cell lists and CSR Verlet lists built on the device, in the CPU's deterministic order.

The CPU (sph.cells, sph.neighbours) puts particles in (cell, gid) order on one global grid and
lists each particle's neighbours by cell offset (x fastest), then gid inside each cell. The
device does the same with integer-only steps, so the resulting permutation, ``start`` and ``nbr``
are the CPU's arrays exactly (tested), and every body sums its neighbours in the same order:

  1. cell coordinates c_i = floor((x_i - origin) / cs)                       (one thread per particle)
  2. the window cmin..cmax of the grid: exact integer min/max reductions (strided, then host)
  3. linear keys, per-cell counts (integer atomics: the counts do not depend on their order),
     inclusive scan -> cell_start
  4. placement by an atomic cursor per cell (order inside a cell arbitrary at this point), then an
     insertion sort of each cell by gid (one thread per cell): a cell's content is then fixed by
     gid alone, whatever the atomics did
  5. the flags of the cells holding fluid (sph.neighbours.fluid_cells: non-fluid particles skip
     the others), neighbour counts per particle (27 or 9 cells in the fixed offset order),
     inclusive scan -> start, then the fill pass: the body of sph.neighbours._count_or_fill.

The scans are chunked (each thread scans ``SCAN_CHUNK`` entries serially, the chunk totals are
scanned recursively, offsets added): integer sums, so exact. Only scalars (the grid window, the
number of list entries) cross to the host.
"""
from __future__ import annotations

import math

import numpy as np
from numba import cuda

from parsph.cuda.kernels import DEVICE_JIT, KERNEL_JIT, cell_key, k_strided_minmax_i8, launch
from parsph.sph import neighbours


SCAN_CHUNK = 256
REDUCE_STRIDE = 4096


@KERNEL_JIT
def k_cell_coords(x, origin, cs, c, n):
    i = cuda.grid(1)
    if i < n:
        for d in range(x.shape[1]):
            c[i, d] = math.floor((x[i, d] - origin[d]) / cs)


@KERNEL_JIT
def k_cell_keys(c, cmin, ncell, key, counts, n):
    i = cuda.grid(1)
    if i < n:
        dim = c.shape[1]
        k = 0
        for e in range(dim):
            d = dim - 1 - e
            k = k * ncell[d] + (c[i, d] - cmin[d])
        key[i] = k
        cuda.atomic.add(counts, k + 1, 1)


@KERNEL_JIT
def k_place(key, fill, order, n):
    i = cuda.grid(1)
    if i < n:
        slot = cuda.atomic.add(fill, key[i], 1)
        order[slot] = i


@KERNEL_JIT
def k_sort_cells(order, cell_start, gid, ncells):
    """Insertion sort of each cell's slice of ``order`` by gid (as sph.cells._sort_by_cell)."""
    k = cuda.grid(1)
    if k < ncells:
        a = cell_start[k]
        b = cell_start[k + 1]
        for s in range(a + 1, b):
            o = order[s]
            g = gid[o]
            t = s - 1
            while t >= a and gid[order[t]] > g:
                order[t + 1] = order[t]
                t -= 1
            order[t + 1] = o


@KERNEL_JIT
def k_scan_chunks(a, m, chunk, totals):
    t = cuda.grid(1)
    lo = t * chunk
    if lo < m:
        hi = lo + chunk
        if hi > m:
            hi = m
        s = 0
        for k in range(lo, hi):
            s += a[k]
            a[k] = s
        totals[t] = s


@KERNEL_JIT
def k_add_offsets(a, m, chunk, totals):
    t = cuda.grid(1)
    lo = t * chunk
    if t > 0 and lo < m:
        hi = lo + chunk
        if hi > m:
            hi = m
        off = totals[t - 1]
        for k in range(lo, hi):
            a[k] += off


def inclusive_scan(a, m: int | None = None) -> None:
    """In-place inclusive prefix sum of the first m entries of the int64 device array a."""
    m = a.shape[0] if m is None else int(m)
    if m <= 1:
        return
    nchunks = (m + SCAN_CHUNK - 1) // SCAN_CHUNK
    totals = cuda.device_array(nchunks, dtype=np.int64)
    launch(k_scan_chunks, nchunks, a, m, SCAN_CHUNK, totals)
    if nchunks > 1:
        inclusive_scan(totals, nchunks)
        launch(k_add_offsets, nchunks, a, m, SCAN_CHUNK, totals)


@KERNEL_JIT
def k_copy(src, dst, n):
    i = cuda.grid(1)
    if i < n:
        dst[i] = src[i]


@KERNEL_JIT
def k_iota(a, n):
    i = cuda.grid(1)
    if i < n:
        a[i] = i


# the CPU's per-particle list body (sph.neighbours.build) and cell-key function, compiled for the device
_fluid_cell_key, _list_one = neighbours.build(DEVICE_JIT, cell_key)


@KERNEL_JIT
def k_fluid_cells(coords, ptype, cmin, ncell, flag, n):
    """as sph.neighbours.fluid_cells: flag[key] = 1 for every cell holding a fluid particle (every
    writer writes the same 1, so the race is harmless); flag zeroed beforehand."""
    k = cuda.grid(1)
    if k < n:
        key = _fluid_cell_key(k, coords, ptype, cmin, ncell)
        if key >= 0:
            flag[key] = 1


@KERNEL_JIT
def k_nbr(x, ptype, coords, order, cell_start, cmin, ncell, cfluid, n_owned, r2list, start, out, fill):
    """One particle of sph.neighbours._count_or_fill: count (fill = False, into start[i + 1]) or
    write its neighbours from out[start[i]] on (fill = True)."""
    i = cuda.grid(1)
    if i < n_owned:
        _list_one(i, x, ptype, coords, order, cell_start, cmin, ncell, cfluid, r2list, start, out, fill)


def grid_window(coords, n: int, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(cmin, ncell) of the particles' cell coordinates: exact min/max, strided on the device,
    the last REDUCE_STRIDE partials on the host."""
    stride = min(REDUCE_STRIDE, n)
    lo = cuda.device_array(stride, dtype=np.int64)
    hi = cuda.device_array(stride, dtype=np.int64)
    cmin = np.empty(dim, np.int64)
    cmax = np.empty(dim, np.int64)
    for d in range(dim):
        launch(k_strided_minmax_i8, stride, coords, d, n, stride, lo, hi)
        cmin[d] = lo.copy_to_host().min()
        cmax[d] = hi.copy_to_host().max()
    return cmin, cmax - cmin + 1



class DeviceCells:
    """The device counterpart of sph.cells.CellList (+ the neighbour list of sph.neighbours)."""

    def __init__(self, origin, cs: float, r_list: float, dim: int):
        self.origin_h = np.asarray(origin, np.float64)
        self.origin = cuda.to_device(self.origin_h)
        self.cs = float(cs)
        self.r2list = float(r_list) * float(r_list)
        self.dim = dim
        self.start = self.nbr = self.cell_start = self.coords = self.order = None
        self.capacity = 0

    def sort(self, x, gid, n: int):
        """Cell coordinates of x and the (cell, gid) ordering permutation (a device int64 array)."""
        dim = self.dim
        self.coords = cuda.device_array((n, dim), dtype=np.int64)
        launch(k_cell_coords, n, x, self.origin, self.cs, self.coords, n)
        cmin, ncell = grid_window(self.coords, n, dim)
        self.cmin_h, self.ncell_h = cmin, ncell
        self.cmin = cuda.to_device(cmin)
        self.ncell = cuda.to_device(ncell)
        ntot = int(np.prod(ncell))
        self.ntot = ntot
        key = cuda.device_array(n, dtype=np.int64)
        cs = cuda.to_device(np.zeros(ntot + 1, np.int64))
        launch(k_cell_keys, n, self.coords, self.cmin, self.ncell, key, cs, n)
        inclusive_scan(cs)
        fill = cuda.device_array(ntot, dtype=np.int64)
        launch(k_copy, ntot, cs, fill, ntot)
        order = cuda.device_array(n, dtype=np.int64)
        launch(k_place, n, key, fill, order, n)
        launch(k_sort_cells, ntot, order, cs, gid, ntot)
        self.cell_start = cs
        self.order = order
        return order

    def permuted(self, coords_permuted, n: int) -> None:
        """The particles were put in (cell, gid) order: memory order is now the cell order."""
        self.coords = coords_permuted
        self.order = cuda.device_array(n, dtype=np.int64)
        launch(k_iota, n, self.order, n)

    def build_list(self, x, ptype, n_owned: int) -> None:
        """CSR neighbour list of the owned particles (sph.neighbours.NeighbourList.build)."""
        start = cuda.to_device(np.zeros(n_owned + 1, np.int64))
        dummy = cuda.device_array(1, dtype=np.int32)
        n_all = self.coords.shape[0]  # owned and ghosts: the cells hold both
        cfluid = cuda.to_device(np.zeros(self.ntot, np.int8))
        launch(k_fluid_cells, n_all, self.coords, ptype, self.cmin, self.ncell, cfluid, n_all)
        launch(k_nbr, n_owned, x, ptype, self.coords, self.order, self.cell_start, self.cmin, self.ncell, cfluid,
               n_owned, self.r2list, start, dummy, False)
        inclusive_scan(start)
        total = int(start[n_owned:n_owned + 1].copy_to_host()[0])
        if self.nbr is None or total > self.capacity:
            self.capacity = max(1, int(total * 1.2))  # slack: rebuilds rarely need a new buffer
            self.nbr = cuda.device_array(self.capacity, dtype=np.int32)
        launch(k_nbr, n_owned, x, ptype, self.coords, self.order, self.cell_start, self.cmin, self.ncell, cfluid,
               n_owned, self.r2list, start, self.nbr, True)
        self.start = start
        self.n_entries = total

    def load_list(self, start, nbr) -> None:
        """Take a CSR list built on the host (several ranks: sph.neighbours over owned rows and
        ghosts, built by Simulation.build_neighbours); the cell arrays stay unset."""
        self.start = cuda.to_device(np.ascontiguousarray(start, dtype=np.int64))
        self.n_entries = len(nbr)
        self.capacity = max(1, len(nbr))
        self.nbr = cuda.to_device(np.ascontiguousarray(nbr, dtype=np.int32)) if len(nbr) else \
            cuda.device_array(1, dtype=np.int32)

    def load_cells(self, cells) -> None:
        """Take the host's cell list (sph.cells.CellList of the last build, over owned rows and
        ghosts): the thin-plate culling (fsi.thin) searches it on several ranks."""
        up = lambda a: cuda.to_device(np.ascontiguousarray(a, dtype=np.int64))  # noqa: E731
        self.coords, self.order, self.cell_start = up(cells.coords), up(cells.order), up(cells.cell_start)
        self.cmin_h, self.ncell_h = np.asarray(cells.cmin, np.int64), np.asarray(cells.ncell, np.int64)
        self.cmin, self.ncell = up(self.cmin_h), up(self.ncell_h)
        self.ntot = int(np.prod(self.ncell_h))

    def nbytes(self) -> int:
        arrs = (self.start, self.nbr, self.cell_start, self.coords, self.order)
        return int(sum(a.nbytes for a in arrs if a is not None))

