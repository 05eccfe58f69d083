"""Bulk bending accuracy of the SPH plate: first free-free bending frequency, SPH against the continuum.

    python cases/reference/plate_free_free_modal.py [--hdp 4 5 6 8 10] [--fe 40x4]

Case 2's cantilever (cantilever_sph_modal.py) and case 4's clamped plate (hydrostatic_plate_static.py)
come out softer than the plane-strain continuum. This script takes the clamp away to tell how much
of that is the plate itself: case 2's plate (length L = 0.2 m, thickness H = 0.02 m, E = 2 MPa,
nu = 0.3975, plane strain), free at both ends, as the cell-centre lattice the generator builds,
h = 2 dp, F2nd, no stabilisation, linearised about its reference state (parsph.solid.linearise),
against the same plate in Q9 finite elements (cantilever_plane_strain_fe.assemble, no constraint).
The bending mode is picked by its overlap with the Euler-Bernoulli free-free shape (kL = 4.730),
because the SPH plate has lower, spurious modes at H/dp >= 5 (interior hourglass modes of the
nodal integration; counted in the output).

Measured (2026-12-15), omega_1 against the continuum (Q9 40 x 4; 80 x 4 differs in the 6th digit):
H/dp = 4 / 5 / 6 / 8 / 10 / 20: -4.43 / -2.75 / -1.89 / -1.05 / -0.66 / -0.16 %: second order in dp
(ratio 4.1-4.2 per halving; H/dp = 20 takes ~10 min here), so the slower-converging part of the
clamped plates' error is the clamp's. 0 / 4 / 7 / 8 / 9 / 10 spurious modes lie below the bending one.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.dirname(__file__))

import cantilever_plane_strain_fe as fe  # noqa: E402  (Q9 shape functions and plane-strain elasticity)
import cantilever_sph_modal as md  # noqa: E402  (bending_mode: the eigenvector nearest a shape)
from parsph.particles import generate  # noqa: E402
from parsph.solid import linearise, materials, tlsph  # noqa: E402

L, H = fe.L, fe.H
E, NU, RHO = fe.E, fe.NU, fe.RHO
KL = 4.730040745  # first free-free root of cos(kL) cosh(kL) = 1


def fe_omega(nx: int, ny: int) -> float:
    """First flexural omega of the free plate in Q9 elements (the 4th eigenvalue: 3 rigid modes)."""
    K, M, _, _ = fe.assemble(nx, ny, L, H, load=0.0, young=E, nu=NU, rho=RHO)
    C = np.linalg.inv(np.linalg.cholesky(M))
    lam = np.linalg.eigvalsh(C @ K @ C.T)
    return math.sqrt(lam[3])


def shape(X: np.ndarray) -> np.ndarray:
    """Unit vector of the Euler-Bernoulli free-free first mode, u_y = phi(x), u_x = 0."""
    k, x = KL / L, X[:, 0]
    s = (math.cosh(KL) - math.cos(KL)) / (math.sinh(KL) - math.sin(KL))
    u = np.zeros_like(X)
    u[:, 1] = np.cosh(k * x) + np.cos(k * x) - s * (np.sinh(k * x) + np.sin(k * x))
    u = u.ravel()
    return u / np.linalg.norm(u)


def sph_omega(hdp: int):
    """(omega of the bending mode, its overlap with the beam shape, number of lower non-rigid modes)."""
    dp = H / hdp
    X = generate.lattice((0.0, -H / 2), (L, H / 2), dp)
    ref = tlsph.setup_reference(X, dp * dp, 2 * dp, dp)
    lam_, mu_ = materials.lame(E, NU)
    fixed = np.zeros(len(X), bool)

    def acc(x):
        return tlsph.elastic_acceleration(x, ref, lam_, mu_, RHO, "svk", fixed)[0]

    K = linearise.stiffness(acc, X, np.arange(len(X)), 1e-7 * dp)
    lam, vec = np.linalg.eigh(0.5 * (K + K.T))
    k, share = md.bending_mode(vec, shape(X))
    return math.sqrt(lam[k]), float(share[k]), k - 3


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hdp", type=int, nargs="+", default=[4, 5, 6, 8, 10], help="particles across the thickness H/dp")
    ap.add_argument("--fe", default="40x4", help="Q9 mesh NXxNY of the reference")
    a = ap.parse_args()
    nx, ny = (int(v) for v in a.fe.split("x"))
    w_fe = fe_omega(nx, ny)
    print(f"plane-strain continuum, Q9 {nx} x {ny}: omega_1 = {w_fe:.4f} rad/s", flush=True)
    for hdp in a.hdp:
        t0 = time.time()
        w, share, below = sph_omega(hdp)
        print(f"SPH plate (F2nd, linearised), H/dp = {hdp}: omega_1 = {w:.4f} rad/s ({100 * (w / w_fe - 1):+.2f} % vs "
              f"the continuum; overlap with the beam shape {share:.3f}; {below} spurious modes below it)"
              f"  [{time.time() - t0:.0f} s]", flush=True)


if __name__ == "__main__":
    main()
