"""Slab decomposition along one axis, with cuts on the global cell grid.

Rank r owns the particles whose build position xb lies in [bounds[r], bounds[r+1]) along
``axis`` (bounds[0] = -inf, bounds[-1] = +inf). Cuts sit on a fixed global grid of columns
(origin = domain lower corner, width = neighbour-list radius / SUB), every slab is at least SUB
columns (one list radius) wide, so a rank's ghosts (particles within one list radius of its
slab) all belong to its two neighbours. The cuts split the total cost as evenly as the column
grid allows: particles weighted by type (``cost_histogram``), and in the time-based balance
(``parallel.balance: time``) each rank's particles further weighted by that rank's measured
seconds per unit of cost (``time_factors``).
"""
from __future__ import annotations

import numpy as np

from parsph.particles.fields import FLUID, WALL


def default_axis(lo, hi) -> int:
    return int(np.argmax(np.asarray(hi) - np.asarray(lo)))


SUB = 8  # balance columns per neighbour-list radius


class Slabs:
    def __init__(self, nranks: int, axis: int, origin: float, r_list: float, extent: float):
        self.nranks, self.axis, self.origin = nranks, axis, float(origin)
        self.cs = float(r_list) / SUB
        self.ncol = max(SUB, int(np.ceil(extent / self.cs)))
        self.cuts = np.zeros(nranks + 1, dtype=np.int64)  # in cell columns
        self.cuts[-1] = self.ncol
        self.keep = []  # (first, last) column ranges no cut may split (keep_together)

    def keep_together(self, lo: float, hi: float) -> None:
        """Never cut inside [lo, hi] along the axis (a mirror clamp's images and their free
        particles, parsph.solid.bodies): a cut there moves to the nearer end of the range."""
        c0 = int(np.floor((lo - self.origin) / self.cs))
        c1 = int(np.floor((hi - self.origin) / self.cs))
        self.keep.append((c0, c1))

    def _outside_kept(self, cuts: np.ndarray) -> np.ndarray:
        """The cuts moved out of the kept ranges (cut k splits columns < k from >= k), where the
        slabs stay ordered and >= SUB columns wide; others are left (the run then stops with a message)."""
        p = self.nranks
        for r in range(1, p):
            for c0, c1 in self.keep:
                k = int(cuts[r])
                if not (c0 < k <= c1):
                    continue
                for cand in sorted((c0, c1 + 1), key=lambda c: abs(c - k)):
                    if cuts[r - 1] + SUB <= cand <= cuts[r + 1] - SUB:
                        cuts[r] = cand
                        break
        return cuts

    @property
    def bounds(self) -> np.ndarray:
        b = self.origin + self.cuts.astype(np.float64) * self.cs
        b[0], b[-1] = -np.inf, np.inf
        return b

    def owner(self, coord: np.ndarray) -> np.ndarray:
        """Rank owning each coordinate along the axis (same column arithmetic as the cell list)."""
        col = np.floor((coord - self.origin) / self.cs).astype(np.int64)
        return np.searchsorted(self.cuts[1:-1], col, side="right")

    def columns(self, coord: np.ndarray) -> np.ndarray:
        return np.clip(np.floor((coord - self.origin) / self.cs).astype(np.int64), 0, self.ncol - 1)

    def balance(self, hist: np.ndarray, step: float = 1.0) -> None:
        """Place the cuts so that each slab holds about 1/nranks of the cost histogram (per column),
        or move them the fraction ``step`` of the way there (rounded away from the old cuts).

        The time-based balance moves half way: its per-rank factors (``time_factors``) take a
        rank's time as proportional to its cost, but a fixed per-step overhead (Python, kernel
        launches) makes a rank with little cost look dear per unit, and full moves then
        oscillate (measured on the 2D smoke case, 2026-12-15); half moves converge to the
        equal-time cut (tests/unit/test_decompose.py)."""
        p = self.nranks
        if p == 1:
            return
        if self.ncol < p * SUB:
            raise ValueError(f"{p} ranks need slabs at least one neighbour-list radius ({SUB * self.cs:g} m) wide "
                             f"along axis {self.axis}; the domain is {self.ncol * self.cs:g} m: use at most "
                             f"{self.ncol // SUB} ranks")
        cum = np.cumsum(hist, dtype=np.float64)
        total = cum[-1]
        cuts = np.zeros(p + 1, dtype=np.int64)
        cuts[-1] = self.ncol
        for r in range(1, p):
            c = int(np.searchsorted(cum, total * r / p, side="left")) + 1
            cuts[r] = min(max(c, cuts[r - 1] + SUB), self.ncol - (p - r) * SUB)  # every slab >= SUB columns
        if step < 1.0:  # old + step (new - old), rounded away from old; still ordered, still >= SUB wide
            d = cuts - self.cuts
            cuts = self.cuts + np.sign(d) * np.ceil(np.abs(d) * step).astype(np.int64)
        self.cuts = self._outside_kept(cuts) if self.keep else cuts


def particle_cost(ptype: np.ndarray, wall_cost: float) -> np.ndarray:
    """Balance weight of each particle: fluid 1, every other particle ``wall_cost``."""
    return np.where(ptype == FLUID, 1.0, wall_cost)


def cost_histogram(slabs: Slabs, coord: np.ndarray, ptype: np.ndarray, wall_cost: float) -> np.ndarray:
    return np.bincount(slabs.columns(coord), weights=particle_cost(ptype, wall_cost), minlength=slabs.ncol)


def time_factors(busy: list[float], cost: list[float]) -> np.ndarray:
    """Seconds per unit of particle cost on each rank, from the compute time ``busy`` each rank
    measured over the same steps and its particle cost ``cost`` summed over those steps.

    The time-based balance weighs each rank's cost histogram with its factor: the particles a
    rank owns are assumed to cost what they cost it, so a rank whose particles are dearer (dense
    interior fluid, a structure, thin-plate culling, a slower node) gets a narrower slab. A rank
    without particles (cost 0) has no measurement: it gets the mean factor of the others."""
    busy = np.asarray(busy, dtype=np.float64)
    cost = np.asarray(cost, dtype=np.float64)
    have = cost > 0
    k = np.zeros(len(busy))
    k[have] = busy[have] / cost[have]
    k[~have] = k[have].mean() if have.any() else 1.0
    return k
