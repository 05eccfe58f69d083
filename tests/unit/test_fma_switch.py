"""The CPU kernels' FMA contraction switch, PARSPH_FMA=1 (parsph.backend.JIT_FLAGS; off by default).

a*b - c with a = 1 + 2^-30, b = 1 - 2^-30, c = 1: the exact product is 1 - 2^-60, which rounds
to 1.0 in double precision, so the unfused expression gives 0.0 and the fused one (one rounding,
of the exact -2^-60) gives -2^-60. Each case runs in its own process: the flags are read when
parsph.backend is imported.
"""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = r"""
import numba
from parsph import backend

@numba.njit(**{**backend.JIT_FLAGS, "cache": False})
def fms(a, b, c):
    return a * b - c

print(backend.FMA, repr(fms(1.0 + 2.0 ** -30, 1.0 - 2.0 ** -30, 1.0)))
"""


def _host_has_fma() -> bool:
    import llvmlite.binding as ll

    return "+fma" in ll.get_host_cpu_features().flatten().split(",")


def _probe(fma: str | None):
    env = dict(os.environ)
    env.pop("PARSPH_FMA", None)
    if fma is not None:
        env["PARSPH_FMA"] = fma
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    flag, value = out.stdout.split()
    return flag == "True", float(value)


def test_default_build_rounds_every_product():
    assert _probe(None) == (False, 0.0)
    assert _probe("0") == (False, 0.0)


@pytest.mark.skipif(not _host_has_fma(), reason="this CPU has no FMA instruction: LLVM cannot contract")
def test_fma_switch_contracts_multiply_add():
    assert _probe("1") == (True, -(2.0 ** -60))


def test_output_files_say_which_build_wrote_them(tmp_path):
    """Every file's root attributes carry ``cpu_fma`` (postproc/FORMAT.md): runs of the two builds
    differ in the last bits, and the files must say which one they come from."""
    import h5py

    from parsph import backend
    from parsph.io import writer

    class OneRank:
        size = 1

    with h5py.File(tmp_path / "f.h5", "w") as f:
        writer._write_attrs(f, OneRank(), "snapshot", {}, "gather")
    with h5py.File(tmp_path / "f.h5", "r") as f:
        assert bool(f.attrs["cpu_fma"]) is backend.FMA is False  # the tests run the default build
