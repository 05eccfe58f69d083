"""Linearised stiffness of a particle system by central differences (diagnostics and tests).

For accelerations a(x) of a conservative or non-conservative particle model about a state X,
    K[:, dim k + c] = -(a(X + eps e_kc) - a(X - eps e_kc)) / (2 eps),
so that a = -K u for small displacements u of the chosen rows (a per unit mass: with a uniform
mass per degree of freedom the eigenvalues of K are omega^2). Used by
cases/reference/cantilever_sph_modal.py and the stability tests of the structure terms.
"""
from __future__ import annotations

import numpy as np


def stiffness(acc, X: np.ndarray, rows: np.ndarray, eps: float) -> np.ndarray:
    """K over the degrees of freedom of ``rows`` of X (n, dim); ``acc(x)`` returns the
    accelerations of those rows, shape (len(rows), dim)."""
    X = np.asarray(X, dtype=np.float64)
    dim = X.shape[1]
    K = np.zeros((dim * len(rows), dim * len(rows)))
    for k, i in enumerate(rows):
        for c in range(dim):
            y = X.copy()
            y[i, c] += eps
            ap = acc(y)
            y[i, c] -= 2 * eps
            K[:, dim * k + c] = -((ap - acc(y)) / (2 * eps)).ravel()
    return K


def simulation_rates(sim):
    """(rows, acc) for the structures of a Simulation: ``rows`` its free structure rows in global-id
    order, ``acc(x)`` the solver's own structure accelerations of those rows at their positions x
    (len(rows), dim) (Simulation.structure_rates: clamps, mirror images and every term the case
    switches on). For the reference scripts' linearisations; fluid and gravity are whatever the
    case has (the scripts use structure-only cases without gravity)."""
    from parsph.particles.fields import SOLID

    s = sim.store
    rows = np.flatnonzero(s.ptype[: s.n_owned] == SOLID)
    rows = rows[np.argsort(s.gid[rows])]
    rows = rows[s.fixed[rows] == 0]

    def acc(x):
        s.x[rows] = x
        sim.structure_rates()
        return s.a[rows].copy()

    return rows, acc
