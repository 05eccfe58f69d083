"""The CUDA backend on a real device: the device stepper against the CPU Simulation over 100 steps,
positions equal to relative 1e-12 (issue 6), 2D and 3D, fluid + walls and FSI, thin plates included.

Skipped (with the reason) where numba-cuda is missing, where no CUDA device is visible, or
under the simulator (tests/unit/test_cuda_backend.py covers that). Run on a GPU node with

    NUMBA_CACHE_DIR=.numba_cache python -m pytest -p no:cacheprovider tests/gpu -v

The kernels are compiled with NVVM's FMA contraction off (parsph.cuda.kernels.NO_FMA), so the
expected difference is zero in practice; the neo-Hookean stress (math.log from libdevice) may
differ by an ulp, which is why the tolerance is relative 1e-12 and not bitwise.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba_cuda", reason="numba-cuda is not installed (pip install -e '.[gpu]')")
from numba import cuda  # noqa: E402

if "simulator" in getattr(cuda.jit, "__module__", ""):
    pytest.skip("NUMBA_ENABLE_CUDASIM is set: the device tests need a real GPU", allow_module_level=True)
if not cuda.is_available():
    pytest.skip("no CUDA device is visible (numba.cuda.is_available() is False)", allow_module_level=True)

REPO = Path(__file__).resolve().parents[2]
CASES = REPO / "cases"
STEPS = 100

CASE_3D = """
case: {name: cuda_device_3d, description: 3D dam break onto a plate for the device test}
dim: 3
gravity: [0.0, 0.0, -9.81]
particles: {dp: 0.0125}
fluid: {u_ref: 1.5, viscosity: artificial, alpha: 0.05}
fluid_blocks:
  - {name: column, lo: [0.0, 0.0, 0.0], hi: [0.1, 0.05, 0.15]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0, 0.0], hi: [0.25, 0.05, 0.2]}
structures:
  - name: plate
    lo: [0.15, 0.0, -0.05]
    hi: [0.175, 0.05, 0.08]
    material: {model: saint_venant_kirchhoff, rho0: 1100.0, E: 2.0e5, nu: 0.4}
    thin: false
    clamps:
      - {lo: [0.1, -0.1, -0.1], hi: [0.2, 0.2, 0.0]}
time: {end: 1.0}
"""


def _sim(path, sets):
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.simulation import Simulation

    return Simulation(load_case(Path(path), Case, list(sets)), tempfile.mkdtemp(prefix="parsph-gpu-"))


def _rel(a, b):
    scale = float(np.max(np.abs(b))) if b.size else 0.0
    d = float(np.max(np.abs(a - b))) if b.size else 0.0
    return d / scale if scale > 0 else d


@pytest.fixture(scope="module")
def case3d(tmp_path_factory):
    p = tmp_path_factory.mktemp("case") / "cuda_device_3d.yaml"
    p.write_text(CASE_3D)
    return p


RUNS = {
    "fluid_2d": (CASES / "smoke_2d.yaml", []),
    "fsi_2d_subcycled": (CASES / "fsi_smoke_2d.yaml", ["structures[0].thin=false", "fluid.vem=true",
                                                       "fluid.hpdc=true"]),
    "fsi_2d_single_rate": (CASES / "fsi_smoke_2d.yaml", ["structures[0].thin=false", "fsi.subcycling=false"]),
    "fsi_3d": (None, []),
    # thin plates (parsph.fsi.thin: plate geometry and culled lists on the device): the FSI smoke
    # plate as a thin plate in 2D (fsi_smoke_2d at dp = 0.02 is 2 particles thick), and the 3D case's
    "thin_plate_2d": (CASES / "fsi_smoke_2d.yaml", ["particles.dp=0.02", "structures[0].thin=true",
                                                    "fluid.vem=true", "fluid.hpdc=true"]),
    "thin_plate_3d": (None, ["structures[0].thin=true"]),
}


@pytest.mark.parametrize("name", list(RUNS))
def test_device_stepper_equals_cpu_after_100_steps(name, case3d):
    from parsph.cuda.driver import DeviceStepper

    path, sets = RUNS[name]
    path = path or case3d
    cpu = _sim(path, sets)
    gpu = _sim(path, sets)
    st = DeviceStepper.from_simulation(gpu)
    for _ in range(STEPS):
        cpu.advance()
        st.advance()
    st.download(gpu)
    assert np.array_equal(cpu.store.gid, gpu.store.gid)
    assert gpu.step == cpu.step == STEPS
    rel = {f: _rel(gpu.store.arrays[f], cpu.store.arrays[f]) for f in ("x", "v", "rho")}
    print(name, "relative differences after", STEPS, "steps:", rel, "bitwise x:",
          bool(np.array_equal(gpu.store.x, cpu.store.x)))
    assert rel["x"] <= 1e-12, rel
    assert abs(gpu.t - cpu.t) <= 1e-12 * cpu.t
    if name.startswith("thin_plate"):  # the culling ran (100 steps: the water reaches the plate)
        assert gpu.thin and cpu.culled == gpu.culled, (cpu.culled, gpu.culled)
