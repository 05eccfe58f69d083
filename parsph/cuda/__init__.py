"""CUDA backend: the per-particle bodies of the physics modules compiled for the GPU from the same
``build(jit, ...)`` sources as the CPU (``kernels``), cell and neighbour lists built on the device
in the CPU's deterministic order (``cells``), and a device-resident stepper that reproduces
``Simulation.advance`` (``driver.DeviceStepper``). Needs numba-cuda (extra ``gpu``); everything
also runs under numba-cuda's simulator (NUMBA_ENABLE_CUDASIM=1, set before numba is imported).

    from parsph.cuda.driver import DeviceStepper
    st = DeviceStepper.from_simulation(sim)   # sim: an initialised Simulation (one GPU per rank)
    for _ in range(100):
        st.advance()
    st.download(sim)                           # state, clock and lists back into sim
"""


def available() -> bool:
    """True when numba-cuda is installed and sees a CUDA device (or runs its simulator)."""
    try:
        from numba import cuda
    except ImportError:
        return False
    if "simulator" in getattr(cuda.jit, "__module__", ""):
        return True
    try:
        return bool(cuda.is_available())
    except Exception:
        return False
