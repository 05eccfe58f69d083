"""Structure-of-arrays particle storage for one rank.

All particles of a rank live in one store: owned particles first (``0 .. n_owned``), then ghost
copies received from neighbouring ranks (``n_owned .. n``). Every field of the registry
(``parsph.particles.fields``) is one contiguous numpy array. The order of particles in memory is
an implementation detail (it follows the cell list for cache locality); the global id ``gid`` is
the identity, and every sum over neighbours runs in an order fixed by global cells and gids, so
the memory order never changes a result.
"""
from __future__ import annotations

import numpy as np

from parsph.particles.fields import FIELDS


class ParticleStore:
    def __init__(self, dim: int, n: int = 0):
        self.dim = dim
        self.n_owned = n
        self.arrays: dict[str, np.ndarray] = {
            name: np.zeros(f.shape(n, dim), dtype=f.dtype) for name, f in FIELDS.items()
        }

    @property
    def n(self) -> int:
        return self.arrays["gid"].shape[0]

    def __getattr__(self, name):
        try:
            return self.__dict__["arrays"][name]
        except KeyError:
            raise AttributeError(name) from None

    @classmethod
    def from_fields(cls, dim: int, data: dict[str, np.ndarray]) -> "ParticleStore":
        """A store of ``len(data['gid'])`` owned particles; fields not given are zero."""
        n = len(data["gid"])
        s = cls(dim, n)
        for k, v in data.items():
            s.arrays[k][...] = v
        return s

    def permute(self, order: np.ndarray) -> None:
        """Reorder every array by ``order`` (a permutation of 0..n-1)."""
        for k, a in self.arrays.items():
            self.arrays[k] = np.ascontiguousarray(a[order])

    def permute_owned(self, order: np.ndarray) -> None:
        """Reorder the owned particles by ``order`` (a permutation of 0..n_owned-1); ghosts stay."""
        n = self.n_owned
        if n == self.n:  # no ghosts (the list build's case): one gather per field, no copy back
            for k, a in self.arrays.items():
                self.arrays[k] = a[order]
            return
        for a in self.arrays.values():
            a[:n] = a[:n][order]

    def drop_ghosts(self) -> None:
        n = self.n_owned
        for k, a in self.arrays.items():
            self.arrays[k] = a[:n]

    def take(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """Copies of every field of particles ``idx``."""
        return {k: a[idx] for k, a in self.arrays.items()}

    def remove_owned(self, idx: np.ndarray, add: list[dict[str, np.ndarray]] = ()) -> None:
        """Delete owned particles ``idx`` (no ghosts may be present) and append the owned
        particles of the dicts ``add`` (fields not given are zero), one copy of each field
        (migration: what leaves and what arrives)."""
        add = [d for d in add if len(d["gid"])]
        if len(idx) == 0 and not add:
            return
        if self.n != self.n_owned:
            raise RuntimeError("remove owned particles before the ghosts are appended")
        keep = np.ones(self.n, bool)
        keep[idx] = False
        for k, a in self.arrays.items():
            self.arrays[k] = np.concatenate([a[keep]] + [self._block(k, d) for d in add]) if add else a[keep]
        self.n_owned = self.n

    def _block(self, k: str, d: dict[str, np.ndarray]) -> np.ndarray:
        """Field ``k`` of the particles of ``d`` in the store's dtype (zeros where ``d`` lacks it)."""
        f = FIELDS[k]
        return (d[k] if k in d else np.zeros(f.shape(len(d["gid"]), self.dim), f.dtype)).astype(f.dtype, copy=False)

    def append(self, data: dict[str, np.ndarray] | list[dict[str, np.ndarray]], owned: bool) -> None:
        """Append particles (every field not given is zero), of one dict or of several in order
        (one copy of each field); owned ones only before any ghost."""
        add = [d for d in ([data] if isinstance(data, dict) else data) if len(d["gid"])]
        if not add:
            return
        if owned and self.n != self.n_owned:
            raise RuntimeError("append owned particles before the ghosts")
        for k, a in self.arrays.items():
            self.arrays[k] = np.concatenate([a] + [self._block(k, d) for d in add])
        if owned:
            self.n_owned += sum(len(d["gid"]) for d in add)

    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.arrays.values())
