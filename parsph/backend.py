"""The compute target and the one place that decides how kernels are compiled.

Every physics module exposes ``build(jit)`` returning its per-particle bodies; ``CPU_JIT`` is the
decorator used to compile those bodies for the CPU (the CUDA backend compiles the same bodies
with ``numba.cuda.jit(device=True)``). Drivers that loop over particles use ``PARALLEL_JIT``.
"""
from __future__ import annotations

import os

import numba

from parsph._numba_cache import env_switch

# fastmath stays off: it lets LLVM reassociate sums, which would make results depend on the
# vectorisation width and break the bitwise 1-rank = N-rank guarantee.
# PARSPH_FMA=1 (opt-in) allows only its "contract" flag: LLVM may fuse a multiply and the add
# that uses it into one FMA instruction (one rounding instead of two). Measured 2026-12-25
# (benchmarks/fma.py, benchmarks/README.md): 2D dam break x1.07-1.23, the 2D FSI dam break
# x1.10-1.19, the structure's pass 2 x1.07-1.23. Not the default because it broke the
# 1-rank = N-rank equality: the 2-rank cantilever of tests/mpi/test_two_ranks.py (structure,
# face clamp) drifted from its 1-rank run with a fresh compile cache (twice) and matched it with
# a warm one (four times). Where LLVM fuses depends on the code around an expression, not on the
# expression alone (our guess, not traced: inlining of callees compiled in the same process
# against ones loaded from the cache). Without contraction, IEEE arithmetic gives the same bits
# whatever the code around it.
FMA = env_switch("PARSPH_FMA")
JIT_FLAGS = dict(cache=True, fastmath=({"contract"} if FMA else False), error_model="numpy")
# Never compile one Python function twice with different options (e.g. a serial copy of a
# prange driver, ``SERIAL_JIT(f.py_func)``): numba's cache index ignores the target options
# (numba#6845), so both names load whichever variant was compiled first. The structure passes
# had such serial copies for small bodies until 2026-12-15; they were also slower than the
# prange drivers at one thread (pass 2 of a 2 020-particle plate 0.42 against 0.15 ms).

CPU_JIT = numba.njit(inline="always", **JIT_FLAGS)
# Neighbour loops index with unsigned integers, ``for k in range(np.uint64(start[i]),
# np.uint64(start[i + 1])): j = np.uint64(nbr[k])``: Numba gives every signed array index a
# negative-index wraparound (a compare and a select per index, which LLVM cannot drop because it
# cannot prove the index >= 0), and the pair loops index about fifteen arrays per pair. Unsigned,
# the same arithmetic in the same order (the same bits): the 2D dam break's step x1.28, the
# structure's pass 2 -17 % (benchmarks/README.md, 2026-12-24). Use the unsigned j for indexing
# only: mixed int64/uint64 arithmetic or comparisons become float64 in Numba.
# PARSPH_SERIAL_KERNELS=1 compiles the particle loops serially (prange as range): for debugging
# with NUMBA_BOUNDSCHECK=1, whose checks are unreliable inside parallel loops (numba#9380).
PARALLEL_JIT = numba.njit(parallel=not env_switch("PARSPH_SERIAL_KERNELS"), **JIT_FLAGS)
SERIAL_JIT = numba.njit(**JIT_FLAGS)


def set_threads(n: int | None) -> int:
    """Set the Numba thread count (None: NUMBA_NUM_THREADS or all cores). Returns the count used."""
    if n is None:
        n = int(os.environ.get("NUMBA_NUM_THREADS", numba.config.NUMBA_NUM_THREADS))
    n = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n
