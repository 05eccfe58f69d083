"""Writes one logical HDF5 layout (postproc/FORMAT.md) from rank-local particle data.

Three writers behind one ``write_state`` call: ``gather`` (rank 0 writes one gid-sorted file),
``virtual`` (per-rank files plus a virtual-dataset master; works with serial h5py) and ``mpio``
(one shared file, collective, needs h5py built with MPI). Every file is written to a temporary
name and renamed, so a crash never leaves a half-written file under a real name.
"""
from __future__ import annotations

import os

import h5py
import numpy as np

from parsph import __version__, backend
from parsph.io import layout
from parsph.particles.fields import FIELDS, SET_NAMES, SET_TYPES, SOLID, WALL


# fields that exist only for structure particles (not written for fluid and wall sets)
SOLID_ONLY = {"X", "V0", "body", "fixed", "hghist", "F", "stress", "vonmises", "strain", "herr", "alpha", "use2",
              "pk1", "Lref", "Gref", "rsB", "nref", "rhos", "vbar", "afsi"}  # "aw" is written for walls too (moving walls)
# ... of which walls carry these too: a moving wall's pose at time t is motion(X, t) from its reference
# position X, so a checkpoint without X restarts every moving wall collapsed onto the origin
WALL_TOO = {"X"}


def local_sets(store, fields) -> dict:
    """{set name: {field: owned-particle array}} for the chosen fields (gid always)."""
    n = store.n_owned
    pt = store.ptype[:n]
    out = {}
    names = ["gid"] + [f for f in fields if f != "gid"]
    for code, set_name in SET_NAMES.items():
        sel = np.flatnonzero(pt == code)
        if sel.size == 0:
            continue
        out[set_name] = {f: store.arrays[f][:n][sel] for f in names
                         if code == SOLID or f not in SOLID_ONLY or (code == WALL and f in WALL_TOO)}
    return out


def _merge_sorted(parts: list[dict]) -> dict:
    """Concatenate the per-rank pieces of every set and sort them by gid."""
    merged: dict = {}
    for part in parts:
        for s, flds in part.items():
            merged.setdefault(s, []).append(flds)
    out = {}
    for s, pieces in merged.items():
        gid = np.concatenate([p["gid"] for p in pieces])
        order = np.argsort(gid, kind="stable")
        out[s] = {f: np.concatenate([p[f] for p in pieces])[order] for f in pieces[0]}
    return out


def _write_attrs(f, comm, kind, attrs, writer):
    f.attrs["format"] = layout.FORMAT
    f.attrs["format_version"] = layout.FORMAT_VERSION
    f.attrs["kind"] = kind
    f.attrs["parsph_version"] = __version__
    f.attrs["cpu_fma"] = backend.FMA  # PARSPH_FMA=1 builds differ from default ones in the last bits
    f.attrs["nranks"] = comm.size
    f.attrs["writer"] = writer
    for k, v in attrs.items():
        f.attrs[k] = v


def _write_extras(f, clock, decomp):
    if clock is not None:
        c = f.create_group(layout.CLOCK_GROUP)
        for k, v in clock.items():
            c.attrs[k] = v
    if decomp and decomp[0] is not None:
        d = f.create_group(layout.DECOMP_GROUP)
        d.attrs["axis"] = decomp[0]["axis"]
        for key in ("slab_lo", "slab_hi", "counts"):
            d.create_dataset(key, data=np.array([dd[key] for dd in decomp]))


def _describe(ds, name):
    ds.attrs["unit"] = FIELDS[name].unit
    ds.attrs["description"] = FIELDS[name].description


def resolve_writer(name: str, comm) -> str:
    """``auto``: collective mpio when h5py has MPI and there are several ranks; else per-rank
    files with a virtual master (several ranks) or one plain file (one rank)."""
    if comm.size == 1:
        return "gather"
    if name == "auto":
        return "mpio" if h5py.get_config().mpi else "virtual"
    if name == "mpio" and not h5py.get_config().mpi:
        raise RuntimeError("parallel.writer = mpio needs h5py built with MPI (h5py.get_config().mpi is False); "
                           "use writer: virtual or auto")
    return name


def rank_file(path: str, rank: int) -> str:
    """The per-rank source file of the virtual writer: snapshot_000003.rank0001.h5."""
    stem = path[:-3] if path.endswith(".h5") else path
    return f"{stem}.rank{rank:04d}.h5"


def write_state(path: str, comm, kind: str, sets: dict, attrs: dict, clock: dict | None = None,
                decomposition: dict | None = None, writer: str = "gather") -> None:
    """Collective: write the particle sets of all ranks into the logical file ``path``.

    gather: rank 0 receives everything and writes one file sorted by gid. virtual: every rank
    writes ``rank_file(path, r)`` (its particles, sorted by gid) and rank 0 a master file whose
    datasets are virtual concatenations of them in rank order. mpio: one shared file written
    collectively, rank blocks in rank order. Readers sort by gid (postproc/FORMAT.md)."""
    decomp = comm.gather(decomposition, root=0)
    decomp = comm.bcast(decomp, root=0)
    if writer == "gather":
        parts = comm.gather(sets, root=0)
        if comm.rank == 0:
            data = _merge_sorted(parts)
            tmp = path + ".tmp"
            with h5py.File(tmp, "w") as f:
                _write_attrs(f, comm, kind, attrs, "gather")
                g = f.create_group(layout.SETS_GROUP)
                for s, flds in data.items():
                    gs = g.create_group(s)
                    gs.attrs["count"] = len(flds["gid"])
                    for name, arr in flds.items():
                        _describe(gs.create_dataset(name, data=arr), name)
                _write_extras(f, clock, decomp)
            os.replace(tmp, path)
        comm.barrier()
        return
    # the layout every rank agrees on: set names, counts per rank, field shapes
    local = {s: len(f["gid"]) for s, f in sets.items()}
    counts_all = comm.allgather(local)
    names = sorted({s for c in counts_all for s in c}, key=lambda s: SET_TYPES[s])
    fields = {}
    for part in comm.allgather({s: list(f) for s, f in sets.items()}):
        for s, fl in part.items():
            fields.setdefault(s, fl)
    counts = {s: [c.get(s, 0) for c in counts_all] for s in names}
    dim = int(attrs["dim"])
    if writer == "virtual":
        src = rank_file(path, comm.rank)
        with h5py.File(src + ".tmp", "w") as f:
            _write_attrs(f, comm, kind, attrs, "virtual-source")
            g = f.create_group(layout.SETS_GROUP)
            for s in names:
                gs = g.create_group(s)
                for name in fields[s]:
                    fl = FIELDS[name]
                    arr = sets[s][name] if s in sets else np.zeros(fl.shape(0, dim), fl.dtype)
                    gs.create_dataset(name, data=arr)
        os.replace(src + ".tmp", src)
        comm.barrier()
        if comm.rank == 0:
            tmp = path + ".tmp"
            with h5py.File(tmp, "w") as f:
                _write_attrs(f, comm, kind, attrs, "virtual")
                g = f.create_group(layout.SETS_GROUP)
                for s in names:
                    gs = g.create_group(s)
                    total = sum(counts[s])
                    gs.attrs["count"] = total
                    for name in fields[s]:
                        fl = FIELDS[name]
                        shape = fl.shape(total, dim)
                        lay = h5py.VirtualLayout(shape=shape, dtype=fl.dtype)
                        off = 0
                        for r, c in enumerate(counts[s]):
                            if c:
                                vs = h5py.VirtualSource(os.path.basename(rank_file(path, r)),
                                                        f"{layout.SETS_GROUP}/{s}/{name}", shape=fl.shape(c, dim))
                                lay[off:off + c] = vs
                            off += c
                        _describe(gs.create_virtual_dataset(name, lay), name)
                _write_extras(f, clock, decomp)
            os.replace(tmp, path)
        comm.barrier()
        return
    if writer == "mpio":
        from mpi4py import MPI

        tmp = path + ".tmp"
        tmp = comm.bcast(tmp, root=0)
        with h5py.File(tmp, "w", driver="mpio", comm=comm.comm) as f:
            _write_attrs(f, comm, kind, attrs, "mpio")
            g = f.create_group(layout.SETS_GROUP)
            for s in names:
                gs = g.create_group(s)
                total = sum(counts[s])
                gs.attrs["count"] = total
                off = sum(counts[s][:comm.rank])
                c = counts[s][comm.rank]
                for name in fields[s]:
                    fl = FIELDS[name]
                    ds = gs.create_dataset(name, shape=fl.shape(total, dim), dtype=fl.dtype)
                    _describe(ds, name)
                    with ds.collective:
                        if c:
                            ds[off:off + c] = sets[s][name]
                        else:
                            _empty_collective_write(ds)
            _write_extras(f, clock, decomp)
        comm.barrier()
        if comm.rank == 0:
            os.replace(tmp, path)
        comm.barrier()
        return
    raise ValueError(f"unknown writer {writer!r}")


def _empty_collective_write(ds) -> None:
    """Take part in a collective write with nothing to write (a rank that owns no particle of a set).

    Why not ``ds[0:0] = ...``: h5py skips the H5Dwrite call for an empty selection, so this rank
    would never enter the collective and the ranks that do would wait forever (found with the
    Debian MPICH stack: the FSI smoke case on 2 ranks, all fluid on rank 0, hung at step 0)."""
    import h5py

    fspace = ds.id.get_space()
    fspace.select_none()
    mspace = h5py.h5s.create_simple((1,))
    mspace.select_none()
    ds.id.write(mspace, fspace, np.zeros(1, ds.dtype), dxpl=ds._dxpl)


def remove_state(path: str) -> None:
    """Delete a logical file and the per-rank sources of a virtual one."""
    import glob

    stem = path[:-3] if path.endswith(".h5") else path
    for p in [path] + glob.glob(f"{stem}.rank*.h5"):
        if os.path.exists(p):
            os.remove(p)


def read_state(path: str):
    """(attrs, clock, {set: {field: array}}) of a file written by ``write_state``."""
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != layout.FORMAT:
            raise ValueError(f"{path} is not a parsph file")
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        clock = dict(f[layout.CLOCK_GROUP].attrs) if layout.CLOCK_GROUP in f else {}
        sets = {}
        for s in f[layout.SETS_GROUP]:
            g = f[layout.SETS_GROUP][s]
            d = {k: g[k][...] for k in g if k != "perm"}
            order = np.argsort(d["gid"], kind="stable")  # virtual and mpio files are in rank order
            sets[s] = {k: v[order] for k, v in d.items()}
    return attrs, clock, sets
