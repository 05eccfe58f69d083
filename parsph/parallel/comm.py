"""The communicator: mpi4py's COMM_WORLD, or a serial stand-in with the same few methods.

Only scalars go through collectives (dt, stop flags, diagnostics); particle data moves
point-to-point between neighbouring slabs (``parallel.exchange``). ``waited`` counts the seconds
a rank spent inside collectives (mostly waiting for slower ranks): the time-based balance
(``Simulation._maybe_rebalance``) takes it out of the rank's step time.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np


class SerialComm:
    rank = 0
    size = 1
    waited = 0.0

    def node_rank(self) -> int:
        return 0

    def allreduce_max(self, x):
        return x

    def allreduce_min(self, x):
        return x

    def allreduce_sum(self, x):
        return x

    def any(self, flag: bool) -> bool:
        return bool(flag)

    def bcast(self, obj, root=0):
        return obj

    def gather(self, obj, root=0):
        return [obj]

    def allgather(self, obj):
        return [obj]

    def barrier(self):
        pass

    def abort(self, code: int = 1):
        os._exit(code)


class MPIComm:
    def __init__(self, comm):
        from mpi4py import MPI

        self._MPI = MPI
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.waited = 0.0  # seconds inside collectives

    def node_rank(self) -> int:
        """This rank's index among the ranks on its node (MPI shared-memory split): one GPU per rank."""
        node = self.comm.Split_type(self._MPI.COMM_TYPE_SHARED)
        r = node.Get_rank()
        node.Free()
        return r

    def _timed(self, call, *args, **kw):
        """call(*args, **kw), its seconds added to ``waited``."""
        t0 = time.perf_counter()
        r = call(*args, **kw)
        self.waited += time.perf_counter() - t0
        return r

    def allreduce_max(self, x):
        return self._timed(self.comm.allreduce, x, op=self._MPI.MAX)

    def allreduce_min(self, x):
        return self._timed(self.comm.allreduce, x, op=self._MPI.MIN)

    def allreduce_sum(self, x):
        return self._timed(self.comm.allreduce, x, op=self._MPI.SUM)

    def any(self, flag: bool) -> bool:
        return bool(self._timed(self.comm.allreduce, bool(flag), op=self._MPI.LOR))

    def bcast(self, obj, root=0):
        return self.comm.bcast(obj, root=root)

    def gather(self, obj, root=0):
        return self.comm.gather(obj, root=root)

    def allgather(self, obj):
        return self._timed(self.comm.allgather, obj)

    def barrier(self):
        self._timed(self.comm.Barrier)

    def abort(self, code: int = 1):
        sys.stdout.flush()
        sys.stderr.flush()
        self.comm.Abort(code)


def world():
    """COMM_WORLD when running under an MPI launcher with mpi4py installed, else SerialComm.

    PARSPH_NO_MPI=1 forces the serial communicator (useful where MPI cannot start)."""
    if os.environ.get("PARSPH_NO_MPI") == "1":
        return SerialComm()
    try:
        from mpi4py import MPI
    except ImportError:
        return SerialComm()
    c = MPI.COMM_WORLD
    return MPIComm(c) if c.Get_size() > 1 else SerialComm()
