"""parsph: MPI-parallel SPH for hydroelastic fluid-structure interaction.

Enhanced model of Zhan, Luo & Khayyer (2025): weakly compressible delta-SPH fluid with VEM and
HPDC divergence control, Total Lagrangian SPH structure with F2nd, DHGC and RS stabilisation.
"""

__version__ = "0.1.0"

from parsph import _numba_cache

NUMBA_CACHE_DIR = _numba_cache.configure()  # before any kernel module: see parsph/_numba_cache.py
