"""Point-to-point particle traffic between neighbouring slabs: migration, ghosts, ghost refresh.

- ``migrate``: owned particles whose build position xb left the slab move to the neighbour
  (all fields), repeated until every particle is home (a rebalance can move a cut by more than
  one slab width).
- ``build_ghosts``: each rank sends the neighbours copies of its particles within one list
  radius r_list of the shared cut; they are appended after the owned particles (from the left
  neighbour first). The send lists are kept until the next neighbour-list build.
- ``refresh``: before each interaction stage, the fields that stage reads are re-sent for the
  same particles into the same ghost slots.
Only the two neighbours are contacted; collectives carry scalars only (``comm.any``).
"""
from __future__ import annotations

import time

import numpy as np

from parsph.particles.fields import FIELDS

GHOST_FIELDS = ("gid", "ptype", "x", "xb", "v", "vw", "rho", "p", "m", "mf", "vbar", "X", "V0", "body", "fixed", "tT", "wn")


_COLS: dict = {}


def _cols(store, name) -> int:
    """Values per particle of field ``name`` (cached: the packing runs at every ghost refresh)."""
    key = (name, store.dim)
    c = _COLS.get(key)
    if c is None:
        c = _COLS[key] = int(np.prod(FIELDS[name].shape(1, store.dim)[1:], dtype=np.int64))
    return c


def _pack(store, names, idx) -> np.ndarray:
    """Rows ``idx`` of the float64 fields ``names`` side by side in one (m, k) buffer."""
    cols = [store.arrays[n][idx].reshape(len(idx), _cols(store, n)).astype(np.float64, copy=False) for n in names]
    return np.ascontiguousarray(np.concatenate(cols, axis=1)) if cols else np.zeros((len(idx), 0))


def _unpack(store, names, buf) -> dict:
    out, c = {}, 0
    for n in names:
        k = _cols(store, n)
        block = buf[:, c:c + k]
        shape = FIELDS[n].shape(buf.shape[0], store.dim)
        out[n] = block.reshape(shape).astype(FIELDS[n].dtype)
        c += k
    return out


class Halo:
    def __init__(self, comm, slabs, r_list: float):
        self.comm, self.slabs, self.r_list = comm, slabs, float(r_list)
        self.rank, self.size = comm.rank, comm.size
        self.send_left = self.send_right = np.zeros(0, np.int64)
        self.n_left = self.n_right = 0
        self.bytes = {"migrate": 0, "ghost_build": 0, "refresh": 0}
        self.migrated = 0
        self.seconds = {"migrate": 0.0, "ghost_build": 0.0, "refresh": 0.0}
        self.waited = 0.0  # seconds inside the point-to-point calls (transfer and waiting for the neighbour)
        if self.size > 1:
            from mpi4py import MPI

            self.c = comm.comm
            self.left = self.rank - 1 if self.rank > 0 else MPI.PROC_NULL
            self.right = self.rank + 1 if self.rank < self.size - 1 else MPI.PROC_NULL

    # -------------------------------------------------------------- primitives
    def _counts(self, n_to_left: int, n_to_right: int) -> tuple[int, int]:
        """(from left, from right)."""
        t0 = time.perf_counter()
        from_right = self.c.sendrecv(n_to_left, dest=self.left, sendtag=11, source=self.right, recvtag=11)
        from_left = self.c.sendrecv(n_to_right, dest=self.right, sendtag=12, source=self.left, recvtag=12)
        self.waited += time.perf_counter() - t0
        return from_left or 0, from_right or 0

    def _swap(self, to_left: np.ndarray, to_right: np.ndarray, n_from_left: int, n_from_right: int, phase: str):
        tail = to_left.shape[1:]
        rl = np.empty((n_from_left,) + tail, to_left.dtype)
        rr = np.empty((n_from_right,) + tail, to_left.dtype)
        t0 = time.perf_counter()
        self.c.Sendrecv(to_left, dest=self.left, sendtag=21, recvbuf=rr, source=self.right, recvtag=21)
        self.c.Sendrecv(to_right, dest=self.right, sendtag=22, recvbuf=rl, source=self.left, recvtag=22)
        self.waited += time.perf_counter() - t0
        self.bytes[phase] += to_left.nbytes + to_right.nbytes
        return rl, rr

    def _send_particles(self, store, names, il, ir, phase):
        """Exchange fields ``names`` of particles il (to the left) and ir (to the right)."""
        nfl, nfr = self._counts(len(il), len(ir))
        fnames = [n for n in names if FIELDS[n].dtype == np.float64]
        inames = [n for n in names if FIELDS[n].dtype != np.float64]
        fl, fr = self._swap(_pack(store, fnames, il), _pack(store, fnames, ir), nfl, nfr, phase)
        il_i = np.ascontiguousarray(np.stack([store.arrays[n][il].astype(np.int64) for n in inames], axis=1))
        ir_i = np.ascontiguousarray(np.stack([store.arrays[n][ir].astype(np.int64) for n in inames], axis=1))
        gl, gr = self._swap(il_i, ir_i, nfl, nfr, phase)
        out = []
        for fb, ib in ((fl, gl), (fr, gr)):
            d = _unpack(store, fnames, fb)
            for k, n in enumerate(inames):
                d[n] = ib[:, k].astype(FIELDS[n].dtype)
            out.append(d)
        return out

    # -------------------------------------------------------------- operations
    def migrate(self, store) -> int:
        """Move owned particles to the rank owning their xb; returns how many left this rank."""
        if self.size == 1:
            return 0
        t0 = time.perf_counter()
        moved_total = 0
        axis = self.slabs.axis
        names = list(FIELDS)
        while True:
            own = self.slabs.owner(store.xb[:store.n_owned, axis])
            il = np.flatnonzero(own < self.rank)
            ir = np.flatnonzero(own > self.rank)
            got = self._send_particles(store, names, il, ir, "migrate")
            store.remove_owned(np.concatenate([il, ir]), add=got)
            moved_total += len(il) + len(ir)
            self.migrated += len(il) + len(ir)
            if not self.comm.any(len(il) + len(ir) > 0):
                self.seconds["migrate"] += time.perf_counter() - t0
                return moved_total

    def build_ghosts(self, store) -> None:
        if self.size == 1:
            return
        t0 = time.perf_counter()
        n = store.n_owned
        c = store.xb[:n, self.slabs.axis]
        b = self.slabs.bounds
        lo, hi = b[self.rank], b[self.rank + 1]
        self.send_left = np.flatnonzero(c < lo + self.r_list) if self.rank > 0 else np.zeros(0, np.int64)
        self.send_right = np.flatnonzero(c >= hi - self.r_list) if self.rank < self.size - 1 else np.zeros(0, np.int64)
        dl, dr = self._send_particles(store, GHOST_FIELDS, self.send_left, self.send_right, "ghost_build")
        self.n_left, self.n_right = len(dl["gid"]), len(dr["gid"])
        store.append([dl, dr], owned=False)
        # per particle type: the sender's subset of each send list and the receiver's ghost rows,
        # in the same order, so a refresh can carry one type only
        pt = store.ptype
        n0 = store.n_owned
        gl = np.arange(n0, n0 + self.n_left)
        gr = np.arange(n0 + self.n_left, store.n)
        self.typed = {}
        for code in np.unique(pt):
            self.typed[int(code)] = (self.send_left[pt[self.send_left] == code], self.send_right[pt[self.send_right] == code],
                                     gl[pt[gl] == code], gr[pt[gr] == code])
        self.seconds["ghost_build"] += time.perf_counter() - t0

    def refresh(self, store, names, ptype: int | None = None) -> None:
        """Re-send fields ``names`` (float64) of the current ghosts (of one particle type, or all)
        into their ghost slots."""
        if self.size == 1:
            return
        t0 = time.perf_counter()
        if ptype is None:
            n0 = store.n_owned
            sl, sr = self.send_left, self.send_right
            rl, rr = np.arange(n0, n0 + self.n_left), np.arange(n0 + self.n_left, store.n)
        else:
            e = np.zeros(0, np.int64)
            sl, sr, rl, rr = self.typed.get(int(ptype), (e, e, e, e))
        fl, fr = self._swap(_pack(store, names, sl), _pack(store, names, sr), len(rl), len(rr), "refresh")
        for rows, buf in ((rl, fl), (rr, fr)):
            d = _unpack(store, names, buf)
            for k in names:
                store.arrays[k][rows] = d[k]
        self.seconds["refresh"] += time.perf_counter() - t0
