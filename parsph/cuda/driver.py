"""Device-resident stepping: the particle store lives on the GPU between ``upload`` and ``download``.

``DeviceStepper.from_simulation(sim)`` takes an initialised CPU ``Simulation`` (one rank, or one
rank of several with one GPU each: "Several ranks" below), copies its store to the device and
then runs ``advance()`` steps that are, call for call, the CPU's
``Simulation.advance`` (single-rate) or ``Simulation._advance_multirate`` (sub-cycled FSI):

  * neighbour lists: displacement check since the last build (a device max reduction), cell list
    and CSR list built on the device in (cell, gid) order (parsph.cuda.cells), particles
    permuted into that order in device memory like the CPU permutes its store, so memory order,
    ``start`` and ``nbr`` equal the CPU's (one rank; several ranks build on the host);
  * fluid rates (Simulation.fluid_rates): EOS, Adami wall/structure extrapolation, velocity
    divergence, inner set, delta-SPH rates, VEM, HPDC, the coupling force on the structures;
  * structure rates (Simulation.structure_rates / bodies.Bodies): the fused TLSPH passes of
    solid.pairs over compact per-body arrays, constant or dynamic (DHGC) hourglass control, RS,
    + gravity + the held coupling force; clamped rows get a = 0;
  * time step: fluid CFL, force and viscous limits, HPDC limit, the structures' CFL (device max
    reductions; the formulas run on the host with the reduced scalars), time.dt_fixed and the
    end time through ``Simulation._clip_dt``;
  * predictor-corrector (stepping.integrator) and, when sub-cycling, the structure sub-steps with
    vbar and aw at the end of the fluid step.
On one rank only scalars cross to the host during a step (reduced maxima, the neighbour-list
length at a rebuild), and only scalars to the device (a moving wall group's frame), except at the
removal of a wall group (below); several ranks also stage the halo buffers through the host.
``download(sim)`` writes the state back into ``sim`` (store, clock, neighbour and cell lists,
structure data), after which the CPU can write output, check health or go on stepping.

The pair reference table of the structures (solid.pairs.build_table) is built on the host by the
Simulation and uploaded once: on one rank it never changes (the gid set of a body is constant);
on several it is uploaded again with every list build.

Prescribed wall motion (walls.motions) runs on the device at the CPU's points and times
(Simulation._apply_motions): after the predictor at t + dt/2, after the corrector at t + dt, and
after every neighbour-list build at the time of the pose last applied (t + dt/2 for a build
between predictor and corrector), as on the CPU. The laws (formulas,
CSV series) are evaluated on the host as one frame per group (``Motion.frame``: centre, R, omega,
alpha, d, d', d'' at that time) and passed to ``kernels.k_rigid_motion`` as scalars, which sets
x, v, aw of the rows whose gid is in the group's range from the reference positions X (uploaded
with the store when motions exist) with the per-row body the CPU's ``Motion.apply`` runs.
Removal of an expired group (``until``, a lifted gate) is a rare event and goes through the host:
at the start of the step where the CPU removes it, ``download``, the CPU's
``Simulation.ensure_neighbours(step_start=True)`` (removal, list build, motions at t), then
``upload``, which builds the device list from the new xb (no displacement check).

Clamps carried by a moving wall group (structures[k].clamped_to) move by ``k_rigid_mounted`` at the
CPU's times (Simulation._apply_mounted), selected by a per-row tag ``mnt`` (the entry of
Simulation.mounted + 1, 0 elsewhere) that follows the device's row order.

Thin plates (parsph.fsi.thin) run on the device at the CPU's points of Simulation.fluid_rates:
the structures' pass 1 (F), the plate geometry (``kernels.k_plate``, per body over its compact
rows: n_k, m_k from the body's compact F), the ghosts' tn, tm, then the culled list: the cells
holding thin-plate particles (``k_thin_cells``), the kept-pair counts per row, their scan and the
fill (``k_cull``, two passes, as the CPU's count and fill; ``cull_list``) into a buffer of the
full list's capacity. Every fluid kernel of the evaluation then reads the culled list, and the per-side
boundary values (psd, vwsd) go with the structures' halo refresh. A row keeps up to
``kernels.CULL_CAP`` candidate plate particles in local memory; a row with more (h/dp well above
2 in 3D) searches its cells again per pair, with the same result. On several ranks
the culling reads the host's cell list of the last build (``DeviceCells.load_cells``). The
tested result is the CPU's bitwise: the same kept pairs in the same order.

Not on the device: diagnostics/health/snapshots, which the caller does on the CPU after
``download``.

Several ranks (one GPU per rank, ``select_gpu``: the rank's index on its node modulo the visible
GPUs; parallel.exchange for the CPU's halo). Each rank's device holds
its store as the host has it after a list build: owned rows 0..n-1, then the ghosts n..n_all-1
from both neighbours. The rates and the integrator run over the owned rows and read ghosts as
neighbours; EOS, the sub-cycling velocity and the wall motions run over all rows, as on the CPU.
  * List builds are rare and go through the host: the displacement check is a device max,
    allreduced (the decision is collective, as Simulation.ensure_neighbours); when it calls for a
    build, ``download``, the CPU's own ``Simulation.ensure_neighbours`` (rebalance, migration,
    reorder, ghosts, cell and neighbour lists, bodies.rebuild, motions), then ``upload`` of the
    store with its ghosts, the host's CSR list and the halo's send lists. The device keeps the
    host's row order, so ``download`` copies rows back as they are (ghosts included) and leaves
    the host's lists and reference data alone.
  * Halo refreshes are hot (every rate evaluation) and stay on the device except for one host copy
    each way: ``DeviceHalo`` does, at every point where the CPU calls Halo.refresh(store, names,
    ptype) (x, v, rho of the fluid and x, v (, vbar) of the structures before the fluid pass; p,
    rho, vw of walls and structures after the extrapolation; surface flags between the inner-set
    passes and inner after them; pvem, psi; x, v of the structures, and F, pk1, alpha, rsB, rhos
    of their compact arrays between the structure passes), a pack of the typed send rows into one
    float64 device buffer per neighbour with exchange._pack's column layout (``kernels.k_pack``),
    a copy to the host, the Halo's own Sendrecv pair (Halo._swap), an upload and a scatter into
    the ghost rows (``kernels.k_unpack``). The traffic is the CPU's to the byte (tested).
  * Reductions are those of the CPU: the fluid step is allreduced (min), the structures' max |v|
    per body (max, on every rank, with or without owned rows of the body), the wetted test is a
    collective ``any``; the sub-steps run on every rank, since they exchange halos.
On one rank none of this runs: no ghosts, no host copies beyond the scalars above. The staging
buffers are ordinary host arrays (not pinned) and the exchange is host MPI; CUDA-aware MPI
could pass the device buffers directly.
"""
from __future__ import annotations

import math

import numpy as np
from numba import cuda

from parsph.boundary import walls
from parsph.cuda import kernels as K
from parsph.cuda.cells import DeviceCells, REDUCE_STRIDE, inclusive_scan
from parsph.fluid import divergence, wcsph
from parsph.fsi import thin
from parsph.parallel.exchange import _cols
from parsph.particles.fields import FLUID, SOLID, WALL
from parsph.solid import stabilisation
from parsph.solid.bodies import SOLID_HALO_FIELDS
from parsph.stepping import timestep

# store fields kept on the device (everything the step reads or writes)
BASE_FIELDS = ("gid", "ptype", "x", "v", "rho", "p", "vw", "a", "drho", "m", "mf", "aw", "fixed", "xb",
               "x0", "v0", "rho0", "inner")
FSI_FIELDS = ("afsi", "vbar")
DIV_FIELDS = ("divu", "psi", "psi0", "dpsi", "pvem", "surface")
MOTION_FIELDS = ("X",)  # the moving walls' reference positions
THIN_FIELDS = ("tT", "td0", "tn", "tm", "psd", "vwsd")  # thin plates (parsph.fsi.thin)
FACE_FIELDS = ("wn", "vc")  # impermeable tank faces (boundary.walls, walls.continuity)


@K.KERNEL_JIT
def k_gather_rows(src, order, dst, n):
    """dst[k, :] = src[order[k], :] (fields viewed as (N, k))."""
    k = cuda.grid(1)
    if k < n:
        j = order[k]
        for c in range(src.shape[1]):
            dst[k, c] = src[j, c]


@K.KERNEL_JIT
def k_rows_absmax(a, rows, out, n):
    """out[r] = max_d |a[rows[r], d]|."""
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        m = 0.0
        for c in range(a.shape[1]):
            v = abs(a[i, c])
            if v > m:
                m = v
        out[r] = m


@K.KERNEL_JIT
def k_inverse(order, inv, n):
    k = cuda.grid(1)
    if k < n:
        inv[order[k]] = k


@K.KERNEL_JIT
def k_remap(idx, inv, n):
    r = cuda.grid(1)
    if r < n:
        idx[r] = inv[idx[r]]


@K.KERNEL_JIT
def k_copy_vec(src, dst, n):
    i = cuda.grid(1)
    if i < n:
        for d in range(src.shape[1]):
            dst[i, d] = src[i, d]


def _as2d(a):
    n = a.shape[0]
    k = int(np.prod(a.shape[1:])) if a.ndim > 1 else 1
    return a.reshape(n, k)


def device_max(values, n: int) -> float:
    """max(values[:n]) of non-negative float64 device values (0 for n = 0): a strided device
    pass, then the REDUCE_STRIDE partials on the host. Exact (a maximum)."""
    if n == 0:
        return 0.0
    stride = min(REDUCE_STRIDE, n)
    part = cuda.device_array(stride, dtype=np.float64)
    K.launch(K.k_strided_max, stride, values, n, stride, part)
    return float(part.copy_to_host().max())


class DeviceBody:
    """One structure's compact device arrays: the rows b.idx of bodies.Body, its owned rows in gid
    order, then (several ranks) its ghosts in gid order. The passes run over the n owned rows;
    positions, velocities and the fields pass 2 reads from neighbours (F, P, alpha, B, rho) span
    all nc rows, the ghosts' filled by the halo refresh (DeviceHalo)."""

    def __init__(self, b, store, dim):
        self.b = b
        n = b.n_own
        self.n = n
        self.nc = nc = len(b.idx)
        own = b.idx[:n]
        t, ref = b.pairs, b.ref
        up = cuda.to_device
        self.idx = up(np.ascontiguousarray(b.idx.astype(np.int64)))
        self.start = up(ref.start)
        self.nbr = up(ref.nbr)
        self.gi, self.gj, self.ga, self.X = up(t.gi), up(t.gj), up(t.ga), up(ref.X)
        self.wh, self.we, self.fr, self.den = up(t.wh), up(t.we), up(t.fr), up(t.den)
        self.lam, self.mu, self.rho0a = up(b.lama[:n]), up(b.mua[:n]), up(b.rho0a[:n])
        self.fixed = up(store.fixed[own].astype(np.bool_))
        self.hist = up(np.ascontiguousarray(store.hghist[own].T))
        # the store's pass-1 fields (a download before the first device evaluation returns them)
        rows = lambda name: up(np.ascontiguousarray(store.arrays[name][b.idx]))  # noqa: E731
        self.F, self.P, self.B = rows("F"), rows("pk1"), rows("rsB")
        self.rho, self.alpha = rows("rhos"), rows("alpha")
        self.S = cuda.device_array((n, dim, dim))
        self.herr = up(np.ascontiguousarray(store.herr[own]))
        self.acc = cuda.device_array((n, dim))
        self.xc = cuda.device_array((nc, dim))
        self.vc = cuda.device_array((nc, dim))
        self.xs0 = cuda.device_array((n, dim))
        self.vs0 = cuda.device_array((n, dim))
        self.speed2 = cuda.device_array(max(n, 1))
        # mirror clamp (bodies.Bodies): images and their mirrors, compact owned rows
        self.n_mir = len(b.mir_g)
        if self.n_mir:
            self.mir_g, self.mir_m = up(b.mir_g.astype(np.int64)), up(b.mir_m.astype(np.int64))
            self.ag = cuda.device_array((self.n_mir, dim))
        self.n_mir_fixed = len(b.mir_fixed)
        if self.n_mir_fixed:
            self.mir_fixed = up(b.mir_fixed.astype(np.int64))

    def arrays(self):
        return [a for a in vars(self).values() if hasattr(a, "copy_to_host")]

    def halo_arrays(self):
        """The device arrays of SOLID_HALO_FIELDS (bodies.Bodies refreshes these between the passes),
        viewed as (nc, k), in that order."""
        return [_as2d(a) for a in (self.F, self.P, self.alpha, self.B, self.rho)]


assert SOLID_HALO_FIELDS == ("F", "pk1", "alpha", "rsB", "rhos")  # DeviceBody.halo_arrays, in this order


def _index(a):
    """An index array on the device (None when empty: no kernel is launched over it)."""
    return cuda.to_device(np.ascontiguousarray(a, dtype=np.int64)) if len(a) else None


class DeviceHalo:
    """Halo.refresh (parallel.exchange) on device arrays, staged through host buffers.

    Per particle type, the CPU Halo's typed lists (send left, send right, ghosts from the left,
    ghosts from the right) are uploaded once per list build as device index arrays, each with the
    rows' places in its buffer (0..m-1 here; the structures' compact arrays use a subset). A
    refresh packs the named fields of each send list into one (m, k) float64 device buffer
    (kernels.k_pack, the columns of exchange._pack: the fields side by side, each viewed as
    (N, k_i)), copies it to the host, swaps the buffers with both neighbours through the Halo's own
    point-to-point exchange (Halo._swap, which also counts the bytes), uploads what arrived and
    scatters it into the ghost rows (kernels.k_unpack)."""

    def __init__(self, halo, store, bodies):
        self.halo = halo
        e = np.zeros(0, np.int64)
        self.empty = (e, e, e, e)
        self.typed = {code: [(_index(r), _index(np.arange(len(r))), len(r)) for r in lists]
                      for code, lists in halo.typed.items()}
        # the structures' compact arrays: per body, which places of the SOLID lists are its rows,
        # and their compact indices (bodies.Body.idx: owned, then ghosts)
        solid = halo.typed.get(SOLID, self.empty)
        self.solid_rows = [len(r) for r in solid]
        self.solid_columns = sum(_cols(store, name) for name in SOLID_HALO_FIELDS)
        self.bodies = []
        for db in bodies:
            comp = np.full(store.n, -1, np.int64)
            comp[db.b.idx] = np.arange(db.nc)
            sides = []
            for rows in solid:
                pos = np.flatnonzero(store.body[rows] == db.b.index)
                sides.append((_index(comp[rows[pos]]), _index(pos), len(pos)))
            self.bodies.append((db, sides))

    def refresh(self, arrays, ptype: int) -> None:
        """Halo.refresh(store, names, ptype) for the device arrays of ``names``."""
        lists = self.typed.get(int(ptype), [(None, None, 0)] * 4)  # no particle of the type here
        arrays = [_as2d(a) for a in arrays]
        self._exchange([(arrays, lists)], [m for _, _, m in lists], sum(a.shape[1] for a in arrays))

    def refresh_bodies(self) -> None:
        """Halo.refresh(store, SOLID_HALO_FIELDS, SOLID) for the structures' compact arrays (a rank
        without owned structure rows still swaps its empty buffers; ghost rows of a body it
        does not own are not needed there and stay unset, as the CPU never reads them)."""
        self._exchange([(db.halo_arrays(), sides) for db, sides in self.bodies], self.solid_rows,
                       self.solid_columns)

    def _exchange(self, groups, counts, k: int) -> None:
        """groups: [(arrays viewed (N, k_i), four (rows, places, count) of the send left, send right,
        ghost left, ghost right lists)], each group's columns adding up to k; counts: the rows of
        the four buffers."""

        def parts(side):
            for arrays, lists in groups:
                rows, pos, m = lists[side]
                col = 0
                for a in arrays:
                    yield a, rows, pos, m, col
                    col += a.shape[1]

        def pack(side):
            if counts[side] == 0:
                return np.zeros((0, k))
            buf = cuda.device_array((counts[side], k), dtype=np.float64)
            for a, rows, pos, m, col in parts(side):
                K.launch(K.k_pack, m, a, rows, buf, pos, col, m)
            return buf.copy_to_host()

        def unpack(side, host):
            if counts[side] == 0:
                return
            buf = cuda.to_device(host)
            for a, rows, pos, m, col in parts(side):
                K.launch(K.k_unpack, m, buf, pos, col, a, rows, m)

        fl, fr = self.halo._swap(pack(0), pack(1), counts[2], counts[3], "refresh")
        unpack(2, fl)
        unpack(3, fr)


def cull_list(x, gid, ptype, tT, tn, tm, cells, n: int, h: float, dp: float, out, cap: int = K.CULL_CAP):
    """fsi.thin.cull on the device over the list of ``cells`` (DeviceCells: start, nbr, cell list):
    the flags of the cells holding thin-plate particles (``k_thin_cells``), the kept-pair counts
    of rows 0..n-1, their inclusive scan and the fill into ``out`` (``k_cull``, two passes as the
    CPU's count and fill). Returns (start, total entries). ``cap``: the candidates a row keeps in
    local memory (below kernels.CULL_CAP only to test the search-again branch)."""
    r2max, r2tan = thin.cull_radii(h, dp, x.shape[1])
    flag = cuda.device_array(cells.ntot, dtype=np.int8)
    K.launch(K.k_fill, cells.ntot, flag, 0, cells.ntot)
    rows = cells.coords.shape[0]
    K.launch(K.k_thin_cells, rows, cells.coords, ptype, tT, cells.cmin, cells.ncell, flag, rows)
    start = cuda.device_array(n + 1, dtype=np.int64)
    K.launch(K.k_fill, 1, start, 0, 1)  # start[0] = 0; the count pass writes the rest
    args = (x, gid, ptype, tT, tn, tm, cells.start, cells.nbr, n, r2max, r2tan, cells.coords, cells.order,
            cells.cell_start, cells.cmin, cells.ncell, flag, start)
    K.launch(K.k_cull, n, *args, out, False, cap)
    inclusive_scan(start)
    total = int(start[n:n + 1].copy_to_host()[0])
    K.launch(K.k_cull, n, *args, out, True, cap)
    return start, total


def select_gpu(comm) -> int:
    """One GPU per rank: the rank's index among the ranks on its node, modulo the GPUs it sees.
    With one visible GPU (Slurm's --gpus-per-task=1, or CUDA_VISIBLE_DEVICES set per rank) that
    is device 0; with several (--gpus-per-node, or a workstation) the node's ranks spread over
    them in rank order. Returns the device index chosen."""
    try:
        ndev = len(cuda.gpus)
    except Exception:  # the simulator or a driver without a device list: nothing to choose
        ndev = 1
    k = comm.node_rank() % ndev if ndev > 1 else 0
    if ndev > 1:
        cuda.select_device(k)
    return k


class DeviceStepper:
    """The CPU Simulation's step on the device, on one rank or on each of several (module
    docstring)."""

    def __init__(self, sim, reorder: bool = True):
        self.sim = sim
        self.reorder = reorder
        self.dim = sim.dim
        self.gpu = select_gpu(sim.comm)
        self.multi = sim.comm.size > 1  # several ranks: lists built on the host, halo refreshes (module docstring)
        self.builds = 0
        self.upload()

    @classmethod
    def from_simulation(cls, sim, reorder: bool = True) -> "DeviceStepper":
        return cls(sim, reorder)

    # ------------------------------------------------------------------ state transfer
    def _field_names(self):
        sim = self.sim
        names = list(BASE_FIELDS)
        if sim.bodies:
            names += FSI_FIELDS
        if sim.case.fluid.vem or sim.case.fluid.hpdc:
            names += DIV_FIELDS
        if sim.motions:
            names += MOTION_FIELDS
        if sim.thin:
            names += THIN_FIELDS
        if sim.wall_normals:
            names += FACE_FIELDS
        return names

    def upload(self) -> None:
        """Copy the host store (owned rows, then the ghosts on several ranks) and the structures'
        data to the device; the neighbour list: rebuilt on the device from the same xb on one
        rank, the host's own list (with its ghosts and halo lists) on several."""
        sim, s = self.sim, self.sim.store
        self.n = s.n_owned  # the rows the rates and the integrator update
        self.n_all = s.n  # with the ghosts, which neighbours read
        n, dim = self.n_all, self.dim
        self.d = {k: cuda.to_device(np.ascontiguousarray(s.arrays[k])) for k in self._field_names()}
        mnt = np.zeros(n, np.int32)  # carried clamps: entry of sim.mounted + 1 per row (module docstring)
        for j, (_, gids) in enumerate(sim.mounted):
            mnt[np.isin(s.gid, gids)] = j + 1
        self.mnt = cuda.to_device(mnt)
        self.gvec = cuda.to_device(np.ascontiguousarray(sim.gvec))
        self.div = cuda.device_array(n)
        self.vfl = cuda.device_array((n, dim)) if sim.subcycle else None
        self.scr1 = cuda.device_array(n)
        self.scr2 = cuda.device_array(n)
        self.dummy_f = cuda.device_array(1)
        if not sim.thin:
            # no thin plate: tT = 0 everywhere keeps the bodies on their plain-boundary branch, and
            # the other plate arrays are never read
            self.no_plates = (cuda.device_array((1, dim)), cuda.device_array((1, dim)), cuda.to_device(np.zeros(n)),
                              cuda.device_array((1, 2)), cuda.device_array((1, 2, dim)))
        self.cnbr = None  # the culled list's buffer (thin plates), sized to the full list's capacity
        # walls.guard: the faces, and the reflections since the last download (added to sim.n_guarded there)
        self.guard_faces = cuda.to_device(sim.guard_faces) if len(sim.guard_faces) else None
        self.guard_count = cuda.to_device(np.zeros(1, np.int64))
        self.cells = DeviceCells(sim.cells.origin, sim.cells.cs, sim.r_list, dim)
        self.bodies = [DeviceBody(b, s, dim) for b in sim.bodies.list if b.n_own > 0]
        self.dhgc_k = sim.bodies.dhgc_k
        if self.multi:
            self.cells.load_list(sim.nlist.start, sim.nlist.nbr)
            if sim.thin:  # the culling searches the host's cell list (owned rows and ghosts)
                self.cells.load_cells(sim.cells)
            self.halo = DeviceHalo(sim.halo, s, self.bodies)
        else:
            # the CPU store is in the order of its last list build, which is the list the run uses:
            # rebuild the same list on the device from the same xb (no displacement check here)
            self.halo = None
            self._build(set_xb=False)
        self.builds = 0
        self.culled = sim.culled

    def download(self, sim=None) -> None:
        """Write the device state into ``sim`` (default: the one uploaded from)."""
        sim = sim or self.sim
        s = sim.store
        if not self.multi:
            s.drop_ghosts()
            gid = self.d["gid"].copy_to_host()
            pos = np.empty(int(s.gid.max()) + 1, np.int64)
            pos[s.gid] = np.arange(s.n)
            s.permute(pos[gid])  # host store in the device's memory order
        # (several ranks: the device keeps the host's rows, ghosts included, from the last upload)
        for k, a in self.d.items():
            s.arrays[k][...] = a.copy_to_host()
        sim.culled = self.culled
        hits = int(self.guard_count.copy_to_host()[0])
        if hits:
            sim.n_guarded += hits
            self.guard_count = cuda.to_device(np.zeros(1, np.int64))
        for db in self.bodies:
            idx = db.idx.copy_to_host()
            own, n = idx[: db.n], db.n
            s.F[own] = db.F.copy_to_host()[:n]
            s.pk1[own] = db.P.copy_to_host()[:n]
            s.herr[own] = db.herr.copy_to_host()
            s.alpha[own] = db.alpha.copy_to_host()[:n]
            s.rsB[own] = db.B.copy_to_host()[:n]
            s.rhos[own] = db.rho.copy_to_host()[:n]
            s.hghist[own] = db.hist.copy_to_host().T
            db.b.idx = idx
        if self.multi:  # lists, cells and the structures' reference data are the host's own
            sim.bodies.dhgc_k = self.dhgc_k
            return
        # lists and cells as the CPU would hold them after the same builds
        c = self.cells
        sim.cells.coords = c.coords.copy_to_host()
        sim.cells.order = c.order.copy_to_host()
        sim.cells.cell_start = c.cell_start.copy_to_host()
        sim.cells.cmin, sim.cells.ncell = c.cmin_h.copy(), c.ncell_h.copy()
        sim.nlist.start = c.start.copy_to_host()
        sim.nlist.nbr = c.nbr[: c.n_entries].copy_to_host() if c.n_entries else np.zeros(0, np.int32)
        if sim.thin:  # the host's culling plan of these rows and cells (Simulation.build_neighbours)
            sim.cull_plan = thin.cull_plan(s.xb, s.gid, s.ptype, s.tT, s.n_owned, sim.h, sim.dp, sim.cells,
                                           sim.nlist.start)
        sim.solid_rows = np.flatnonzero(s.ptype == SOLID)
        sim._fluid_rows = np.flatnonzero(s.ptype[: s.n_owned] == 0)
        sim._div = np.zeros(s.n)
        if sim.bodies:
            sim.bodies.rebuild(s, sim.comm, sim.halo)  # compact indices of the new memory order (same reference data)
        sim.bodies.dhgc_k = self.dhgc_k
        sim.builds += self.builds
        self.builds = 0

    def nbytes(self) -> int:
        """Device memory held by the stepper (particle fields, work arrays, lists, structures)."""
        arrs = list(self.d.values()) + [self.div, self.scr1, self.scr2]
        if self.vfl is not None:
            arrs.append(self.vfl)
        if self.cnbr is not None:
            arrs.append(self.cnbr)
        for db in self.bodies:
            arrs += db.arrays()
        return int(sum(a.nbytes for a in arrs)) + self.cells.nbytes()

    # ------------------------------------------------------------------ neighbours
    def _build(self, set_xb: bool = True) -> None:
        d, n = self.d, self.n
        if set_xb:
            K.launch(k_copy_vec, n, d["x"], d["xb"], n)
        order = self.cells.sort(d["xb"], d["gid"], n)
        if self.reorder:
            for k in list(d):
                src = d[k]
                dst = cuda.device_array(src.shape, dtype=src.dtype)
                K.launch(k_gather_rows, n, _as2d(src), order, _as2d(dst), n)
                d[k] = dst
            mnt = cuda.device_array(self.mnt.shape, dtype=self.mnt.dtype)
            K.launch(k_gather_rows, n, _as2d(self.mnt), order, _as2d(mnt), n)
            self.mnt = mnt
            coords = cuda.device_array(self.cells.coords.shape, dtype=np.int64)
            K.launch(k_gather_rows, n, self.cells.coords, order, coords, n)
            self.cells.permuted(coords, n)
            if self.bodies:
                inv = cuda.device_array(n, dtype=np.int64)
                K.launch(k_inverse, n, order, inv, n)
                for db in self.bodies:
                    K.launch(k_remap, db.nc, db.idx, inv, db.nc)
        self.cells.build_list(d["xb"], d["ptype"], n)
        self.builds += 1

    def ensure_neighbours(self, step_start: bool = False) -> None:
        """Simulation.ensure_neighbours: a build when a particle moved more than skin*h, then the
        motions at t; at a step start where a wall group expires, the CPU's removal (module
        docstring)."""
        sim = self.sim
        if step_start and (sim._motions_due_removal() or (sim._outflow_pending and not self.multi)):
            return self._build_on_host(step_start)  # particle removal (wall groups, health.outflow)
        d, n = self.d, self.n
        K.launch(K.k_displacement2, n, d["x"], d["xb"], n, self.scr1)
        disp = device_max(self.scr1, n) ** 0.5
        if self.multi:
            if step_start and sim._outflow_pending:
                disp = math.inf  # health.outflow: the host build at this step start removes them
            disp = sim.comm.allreduce_max(disp)  # one decision on every rank
        if disp > sim.skin_limit:
            if self.multi:
                return self._build_on_host(step_start)
            self._build()
            self.apply_motions(sim._motion_t)  # the pose last applied, as Simulation.ensure_neighbours
            self.apply_mounted(sim._mounted_t)

    def _build_on_host(self, step_start: bool) -> None:
        """The CPU's own build (Simulation.ensure_neighbours: wall-group removal, rebalance,
        migration, reorder, ghosts, lists, bodies.rebuild, motions), between a download and an
        upload. On several ranks every build goes this way; the host repeats the displacement
        check, on the same state, so it builds too."""
        self.download(self.sim)
        self.sim.ensure_neighbours(step_start=step_start)
        self.upload()

    # ------------------------------------------------------------------ moving walls
    def apply_motions(self, t: float) -> None:
        """Simulation._apply_motions on the device: each group's frame at t, as scalars."""
        self.sim._motion_t = t
        if not self.sim.subcycle:
            self.apply_mounted(t)
        d, n = self.d, self.n_all  # ghosts too: the CPU moves every row of the group it holds
        for motion, lo, hi, removed in self.sim.motions:
            if not removed:
                K.launch(K.k_rigid_motion, n, d["gid"], d["X"], lo, hi, motion.frame(t), n, d["x"], d["v"], d["aw"])

    def apply_mounted(self, t: float) -> None:
        """Simulation._apply_mounted on the device: the carried clamps at t (owned and ghosts)."""
        sim = self.sim
        sim._mounted_t = t
        d, n = self.d, self.n_all
        for j, (mi, _) in enumerate(sim.mounted):
            K.launch(K.k_rigid_mounted, n, self.mnt, j + 1, d["X"], sim.motions[mi][0].frame(t), n, d["x"], d["v"],
                     d["aw"])

    # ------------------------------------------------------------------ rates
    def _refresh(self, names, ptype: int) -> None:
        """Halo.refresh(store, names, ptype) at the CPU's point, on the device (nothing on one rank)."""
        if self.halo is not None:
            self.halo.refresh([self.d[k] for k in names], ptype)

    def fluid_rates(self) -> None:
        sim = self.sim
        if not sim.has_fluid:
            return
        c, fl = sim.case, sim.case.fluid
        d, n, n_all = self.d, self.n, self.n_all
        cl = self.cells
        start, nbr = cl.start, cl.nbr
        h, a_d = sim.h, sim.a_d
        self._refresh(("x", "v", "rho"), FLUID)
        if sim.bodies:
            self._refresh(("x", "v", "vbar") if sim.subcycle else ("x", "v"), SOLID)
        v = d["v"]
        if sim.subcycle:
            K.launch(K.k_fluid_velocity, n_all, d["v"], d["vbar"], d["ptype"], n_all, self.vfl)
            v = self.vfl
        K.launch(K.k_eos, n_all, d["rho"], d["p"], d["ptype"], n_all, sim.c2, sim.rho0)  # owned and ghosts
        tn, tm, tT, psd, vwsd = self._plate_arrays()
        if sim.thin:
            # as Simulation.fluid_rates: the structures' pass 1 (F), the plates' mid-surface and
            # normal, their ghosts', then the list without the pairs that cross a plate
            self._first_pass(False)
            for db in self.bodies:
                a = int(sim.thin_axes[db.b.index])
                if a >= 0:
                    K.launch(K.k_plate, db.n, db.idx, db.F, a, d["x"], d["ptype"], tT, d["td0"], tn, tm, db.n)
            self._refresh(("tn", "tm"), SOLID)
            start, nbr = self.cull()
        no_slip = c.walls.slip == "no_slip"
        clip = walls.CLIP_MODES[c.walls.pressure_clip]
        K.launch(K.k_walls, n, d["x"], v, d["rho"], d["p"], d["vw"], d["aw"], d["ptype"], start, nbr, n, h, a_d,
                 self.gvec, sim.c2, sim.rho0, no_slip, clip, tn, tm, tT, psd, vwsd)
        self._refresh(("p", "rho", "vw"), WALL)
        if sim.bodies:
            self._refresh(("p", "rho", "vw", "psd", "vwsd") if sim.thin else ("p", "rho", "vw"), SOLID)
        vc = v  # the continuity velocity, as Simulation.fluid_rates
        if sim.wall_normals:
            K.launch(K.k_continuity_velocity, n_all, v, d["vw"], d["wn"], n_all, d["vc"])
            vc = d["vc"]
        # the device's thin-plate arrays, then the integer modes exactly as the CPU path builds them
        plates = (d["aw"], tn, tm, tT, psd, vwsd) + sim.plates()[6:]
        visc = wcsph.VISCOSITY[fl.viscosity]
        mf = d["mf"]
        if fl.vem or fl.hpdc:
            K.launch(K.k_velocity_divergence, n, d["x"], vc, d["rho"], mf, d["ptype"], start, nbr, n, h, a_d, self.div)
        if fl.vem:
            thr = fl.surface_threshold if fl.surface_threshold is not None else divergence.DIV_R_THRESHOLD[self.dim]
            K.launch(K.k_free_surface, n, d["x"], d["rho"], mf, d["ptype"], start, nbr, n, h, a_d, float(thr),
                     d["surface"])
            self._refresh(("surface",), FLUID)
            K.launch(K.k_inner_from_surface, n, d["x"], d["ptype"], d["surface"], start, nbr, n, h, d["inner"])
            if sim.bodies:
                self._refresh(("inner",), FLUID)
        pvem = d["pvem"] if (fl.vem or fl.hpdc) else self.dummy_f
        psi = d["psi"] if (fl.vem or fl.hpdc) else self.dummy_f
        if fl.vem:  # as Simulation.fluid_rates: p_VEM and psi on ghosts before the fluid-rates loop
            K.launch(K.k_vem_pressure, n, d["rho"], d["divu"], sim.c0, sim.dt, d["ptype"], n, d["pvem"])
        if fl.vem or fl.hpdc:
            self._refresh(("pvem", "psi") if fl.vem and fl.hpdc else ("pvem",) if fl.vem else ("psi",), FLUID)
        dc = (bool(fl.vem), bool(fl.hpdc), pvem, psi)
        K.launch(K.k_fluid_rates, n, d["x"], v, vc, d["vw"], d["rho"], d["p"], mf, d["ptype"], start, nbr, n, h, a_d,
                 self.gvec, sim.c0, sim.rho0, wcsph.DIFFUSION[fl.diffusion], fl.delta, visc, fl.nu, fl.alpha,
                 no_slip, d["a"], d["drho"], d["inner"], bool(fl.vem), plates, dc)
        if fl.hpdc:
            K.launch(K.k_hpdc_rate, n, d["psi"], self.div, d["p"], d["rho"], d["ptype"], n, sim.c0, fl.hpdc_kp, h,
                     d["dpsi"])
        if sim.bodies:
            K.launch(K.k_structure_force, n, d["x"], v, d["vw"], d["rho"], d["p"], mf, d["m"], d["ptype"], start, nbr,
                     n, h, a_d, sim.c0, visc, fl.nu, fl.alpha, no_slip, d["inner"], bool(fl.vem), pvem,
                     bool(fl.vem), psi, bool(fl.hpdc), d["afsi"], sim.rho0, self.gvec, plates)

    def structure_rates(self, push_history: bool = False) -> None:
        """Simulation.structure_rates: x, v of the ghosts, pass 1 of every body, the ghosts' pass-1
        fields, pass 2 (the refreshes are no-ops on one rank); mirror clamps as bodies.Bodies."""
        d = self.d
        for db in self.bodies:
            if db.n_mir:
                K.launch(K.k_mirror, db.n_mir, db.mir_g, db.mir_m, db.idx, db.X, d["x"], d["v"], db.n_mir)
        self._refresh(("x", "v"), SOLID)
        self._first_pass(push_history)
        if self.halo is not None:
            self.halo.refresh_bodies()
        for db in self.bodies:
            b, m = db.b, db.n
            K.launch(K.k_second, m, db.xc, db.vc, db.X, db.start, db.nbr, db.ga, db.gj, db.wh, db.fr, db.P, db.F,
                     db.alpha, db.B, db.rho, b.rho0, b.E, b.c_p, b.hg_kind != "none", bool(b.riemann), db.fixed,
                     db.acc, m)
            if db.n_mir:
                K.launch(K.k_neighbour_stress, db.n_mir, db.mir_g, db.start, db.nbr, db.gj, db.P, b.rho0, db.ag,
                         db.n_mir)
                K.launch(K.k_mirror_transfer, 1, db.mir_m, db.ag, db.acc, db.n_mir)
            K.launch(K.k_solid_acceleration, m, db.acc, self.gvec, d["afsi"], db.idx, db.fixed, d["a"], m)
        if push_history and self.sim.bodies:
            self.dhgc_k += 1

    def _first_pass(self, push_history: bool) -> None:
        """bodies.Bodies.first_pass: F, P, hourglass error and alpha, RS prefactor and density of
        every body's owned rows (compact arrays), from x, v gathered with the ghosts'."""
        d = self.d
        for db in self.bodies:
            b, m = db.b, db.n
            K.launch(K.k_gather_vec, db.nc, d["x"], db.idx, db.xc, db.nc)
            K.launch(K.k_gather_vec, db.nc, d["v"], db.idx, db.vc, db.nc)
            K.launch(K.k_first, m, db.xc, db.X, db.start, db.nbr, db.gi, db.we, db.den, db.lam, db.mu, b.model,
                     db.rho0a, db.F, db.S, db.P, db.herr, db.B, db.rho, m)
            if db.n_mir_fixed:  # a mirror clamp carries no stress (bodies.Bodies.first_pass)
                K.launch(K.k_zero_mat_rows, db.n_mir_fixed, db.P, db.mir_fixed, db.n_mir_fixed)
            if b.hg_kind == "constant":
                K.launch(K.k_fill, m, db.alpha, float(b.hg_alpha), m)
            elif b.hg_kind == "dynamic":
                K.launch(K.k_dhgc, m, db.herr, db.hist, self.dhgc_k, stabilisation.DHGC_ALPHA_MIN,
                         stabilisation.DHGC_ALPHA_MAX, stabilisation.DHGC_E_FLOOR, bool(push_history), db.alpha, m)
            else:
                K.launch(K.k_fill, m, db.alpha, 0.0, m)

    def _plate_arrays(self):
        """(tn, tm, tT, psd, vwsd): the store's thin-plate fields on the device (placeholders, with
        tT = 0, without thin plates)."""
        if not self.sim.thin:
            return self.no_plates
        d = self.d
        return d["tn"], d["tm"], d["tT"], d["psd"], d["vwsd"]

    def cull(self):
        """The culled CSR (start, nbr) of this evaluation (``cull_list``), into a buffer of the full
        list's capacity (a culled list is never longer); sets ``culled``, the pairs dropped."""
        sim, d, cl = self.sim, self.d, self.cells
        if self.cnbr is None or self.cnbr.shape[0] < cl.nbr.shape[0]:
            self.cnbr = cuda.device_array(cl.nbr.shape[0], dtype=np.int32)
        cstart, total = cull_list(d["x"], d["gid"], d["ptype"], d["tT"], d["tn"], d["tm"], cl, self.n, sim.h, sim.dp,
                                  self.cnbr)
        self.culled = int(cl.n_entries - total)
        return cstart, self.cnbr

    def rates(self, push_history: bool = False) -> None:
        self.fluid_rates()
        if self.sim.bodies:
            self.structure_rates(push_history)

    # ------------------------------------------------------------------ time step
    def fluid_dt(self) -> float:
        sim, c = self.sim, self.sim.case
        d, n = self.d, self.n
        dt = math.inf
        if sim.has_fluid:
            K.launch(K.k_fluid_extremes, n, d["v"], d["a"], d["ptype"], n, self.scr1, self.scr2)
            vmax = math.sqrt(device_max(self.scr1, n))
            amax = math.sqrt(device_max(self.scr2, n))
            dt = timestep.fluid_dt(sim.h, sim.c0, c.time.cfl, vmax, amax, c.fluid.nu, c.fluid.viscosity == "laminar",
                                   c.time.dt_max)
            if c.fluid.hpdc:
                K.launch(K.k_pressure_speed2, n, d["p"], d["rho"], d["ptype"], n, self.scr1)
                smax = c.fluid.hpdc_kp * math.sqrt(device_max(self.scr1, n))
                hdt = sim.h / smax if smax > 0.0 else math.inf
                dt = min(dt, c.time.cfl * hdt)
            if sim.subcycle and sim.added_mass_dt is not None and self._wetted():  # as Simulation._fluid_dt
                dt = min(dt, sim.added_mass_dt)
        elif c.time.dt_max is not None:
            dt = c.time.dt_max
        return sim.comm.allreduce_min(dt)  # as Simulation._fluid_dt

    def _wetted(self) -> bool:
        """Simulation._wetted on the device: any non-zero coupling force on a structure row, on
        any rank (per-row max |afsi| gathered on the device, then device_max)."""
        wet = False
        for db in self.bodies:
            out = cuda.device_array(db.n, dtype=np.float64)
            K.launch(k_rows_absmax, db.n, self.d["afsi"], db.idx, out, db.n)
            if device_max(out, db.n) > 0.0:
                wet = True
                break
        return self.sim.comm.any(wet)

    def structure_dt(self) -> float:
        """bodies.Bodies.time_step: min over bodies of cfl h / (c_p + max |v|), max |v| over all
        ranks (every body, also one with no owned rows here, as the CPU)."""
        sim = self.sim
        here = {db.b.index: db for db in self.bodies}
        dt = math.inf
        for b in sim.bodies.list:
            db = here.get(b.index)
            vmax = 0.0
            if db is not None:
                K.launch(K.k_speed2_rows, db.n, self.d["v"], db.idx, db.n, db.speed2)
                vmax = float(np.sqrt(device_max(db.speed2, db.n)))
            vmax = sim.comm.allreduce_max(vmax)
            dt = min(dt, sim.case.time.cfl * sim.h / (b.c_p + vmax))
        return dt

    # ------------------------------------------------------------------ integration
    def _stage(self, stage: int, dt: float) -> None:
        fl = self.sim.case.fluid
        if not (fl.vem or fl.hpdc):
            return
        d, n = self.d, self.n
        fac = 0.0 if stage == 0 else (0.5 * dt if stage == 1 else dt)
        K.launch(K.k_psi_stage, n, d["psi"], d["psi0"], d["dpsi"], d["divu"], self.div, d["ptype"], n, stage, fac,
                 bool(fl.hpdc))

    def advance(self) -> None:
        """One step, as Simulation.advance (_advance_multirate when sub-cycling, _advance_structures without fluid)."""
        sim = self.sim
        if sim.subcycle:
            return self._advance_multirate()
        if sim.bodies and not sim.has_fluid:
            return self._advance_structures()
        self.ensure_neighbours(step_start=True)
        d, n = self.d, self.n
        self.rates(push_history=True)
        dt = self.fluid_dt()
        if sim.bodies:
            dt = min(dt, self.structure_dt())
        dt = sim._clip_dt(dt)
        sim.dt = dt
        hdt = 0.5 * dt
        K.launch(K.k_save_start, n, d["x"], d["v"], d["rho"], d["x0"], d["v0"], d["rho0"], n, d["ptype"], d["fixed"],
                 K.BOTH)
        self._stage(0, dt)
        K.launch(K.k_predict, n, d["x"], d["v"], d["rho"], d["x0"], d["v0"], d["rho0"], d["a"], d["drho"],
                 d["ptype"], d["fixed"], n, hdt, K.BOTH)
        self._stage(1, dt)
        self.apply_motions(sim.t + hdt)
        self.ensure_neighbours()
        d, n = self.d, self.n  # a build on the host (several ranks) uploads new arrays, maybe new owned rows
        self.rates()
        K.launch(K.k_correct, n, d["x"], d["v"], d["rho"], d["x0"], d["v0"], d["rho0"], d["a"], d["drho"],
                 d["ptype"], d["fixed"], n, dt, hdt, K.BOTH)
        self._stage(2, dt)
        if self.guard_faces is not None:  # as Simulation._guard
            K.launch(K.k_guard, n, d["x"], d["v"], d["ptype"], n, self.guard_faces, self.guard_count)
        self.apply_motions(sim.t + dt)
        if sim.bodies and sim.has_fluid and dt > 0 and sim.case.fsi.structure_acceleration:
            for db in self.bodies:
                K.launch(K.k_rows_accel, db.n, d["v"], d["v0"], db.idx, dt, d["aw"], db.n)
        sim.t += dt
        sim.step += 1

    def _advance_structures(self) -> None:
        """As Simulation._advance_structures: a run without fluid, one structure evaluation per step."""
        sim = self.sim
        self.ensure_neighbours(step_start=True)
        d = self.d
        dt = sim._clip_dt(self.structure_dt())
        sim.dt = dt
        hdt = 0.5 * dt
        for db in self.bodies:
            K.launch(K.k_save_rows, db.n, d["x"], d["v"], d["x0"], d["v0"], db.idx, db.n)
            K.launch(K.k_drift_rows, db.n, d["x"], d["x0"], d["v0"], d["fixed"], db.idx, hdt, db.n)
        self.apply_motions(sim.t + hdt)
        self.ensure_neighbours()
        d = self.d  # a build on the host (several ranks) uploads new arrays and rows
        self.structure_rates(push_history=True)
        for db in self.bodies:
            K.launch(K.k_correct_rows, db.n, d["x"], d["v"], d["x0"], d["v0"], d["a"], d["fixed"], db.idx, dt, hdt,
                     db.n)
        self.apply_motions(sim.t + dt)
        sim.t += dt
        sim.step += 1

    def _advance_multirate(self) -> None:
        sim, c = self.sim, self.sim.case
        self.ensure_neighbours(step_start=True)
        d, n = self.d, self.n
        self.fluid_rates()
        dt = sim._clip_dt(self.fluid_dt())
        sim.dt = dt
        hdt = 0.5 * dt
        F = K.FLUID_ONLY
        K.launch(K.k_save_start, n, d["x"], d["v"], d["rho"], d["x0"], d["v0"], d["rho0"], n, d["ptype"], d["fixed"], F)
        self._stage(0, dt)
        K.launch(K.k_predict, n, d["x"], d["v"], d["rho"], d["x0"], d["v0"], d["rho0"], d["a"], d["drho"],
                 d["ptype"], d["fixed"], n, hdt, F)
        self._stage(1, dt)
        self.apply_motions(sim.t + hdt)
        self.ensure_neighbours()
        d, n = self.d, self.n  # as in advance()
        self.fluid_rates()
        K.launch(K.k_correct, n, d["x"], d["v"], d["rho"], d["x0"], d["v0"], d["rho0"], d["a"], d["drho"],
                 d["ptype"], d["fixed"], n, dt, hdt, F)
        self._stage(2, dt)
        if self.guard_faces is not None:  # as Simulation._guard
            K.launch(K.k_guard, n, d["x"], d["v"], d["ptype"], n, self.guard_faces, self.guard_count)
        self.apply_motions(sim.t + dt)
        if sim.bodies:  # on every rank: the sub-steps exchange halos and reduce the structure step
            for db in self.bodies:
                K.launch(K.k_gather_vec, db.n, d["x"], db.idx, db.xs0, db.n)
                K.launch(K.k_gather_vec, db.n, d["v"], db.idx, db.vs0, db.n)
            dts = self.structure_dt()
            nsub = max(1, int(math.ceil(dt / dts - 1e-9)))
            if nsub > c.fsi.max_substeps:
                raise RuntimeError(f"the fluid step {dt:.3e} s needs {nsub} structure sub-steps of {dts:.3e} s, more "
                                   f"than fsi.max_substeps = {c.fsi.max_substeps}")
            h = dt / nsub
            hh = 0.5 * h
            sim.substeps = nsub
            for k in range(nsub):  # as the CPU (Simulation._advance_multirate): one evaluation per sub-step
                for db in self.bodies:
                    K.launch(K.k_save_rows, db.n, d["x"], d["v"], d["x0"], d["v0"], db.idx, db.n)
                    K.launch(K.k_drift_rows, db.n, d["x"], d["x0"], d["v0"], d["fixed"], db.idx, hh, db.n)
                if sim.mounted:  # carried clamps at the sub-step's midpoint, as the CPU
                    self.apply_mounted(sim.t + (k + 0.5) * h)
                self.structure_rates(push_history=True)
                for db in self.bodies:
                    K.launch(K.k_correct_rows, db.n, d["x"], d["v"], d["x0"], d["v0"], d["a"], d["fixed"], db.idx, h,
                             hh, db.n)
            if sim.mounted:
                self.apply_mounted(sim.t + dt)
            if dt > 0:
                for db in self.bodies:
                    K.launch(K.k_rows_rate, db.n, d["x"], d["v"], db.xs0, db.vs0, db.idx, dt, d["vbar"], d["aw"],
                             bool(sim.case.fsi.structure_acceleration), db.n)
        sim.t += dt
        sim.step += 1

    def run_steps(self, steps: int) -> None:
        for _ in range(int(steps)):
            self.advance()
        cuda.synchronize()
