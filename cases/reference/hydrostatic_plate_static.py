"""Static mid-span deflection of case 4's plate: thin plate, plane-strain continuum (FE) and the SPH plate.

    python cases/reference/hydrostatic_plate_static.py [--hdp 4 10] [--fe 40x2 80x4 160x4]

VALIDATION.md case 4 compares the FSI run's mid-span deflection with the clamped-clamped thin-plate
value w = -q L^4 / (384 D) = -6.85e-5 m, q = g (rho_f H + rho_s h). This script splits a deflection
error into its parts without any fluid or time stepping, under the same load q applied as a uniform
body force over the plate's thickness:
  * the plane-strain continuum (Q9 finite elements, u = 0 on x = 0 and x = L): shear deformation
    at L/h = 20 makes it softer than the thin plate;
  * the SPH plate as the case builds it (lattice cell centres, 0.1 m of clamped plate beyond each
    end, h = 2 dp, F2nd, no stabilisation), linearised about its reference state by central
    differences (parsph.solid.linearise) and solved K u = b.
Measured (2026-12-14): continuum +2.45 / +2.75 / +2.82 % (Q9 40x2 / 80x4 / 160x4); SPH +26.4 % at
H/dp = 4 (the CI tier's resolution) and +9.9 % at H/dp = 10 (the full tier's): the SPH plate alone
misses the 5 % criterion at 10 across, first order in dp like case 2's clamp
(cantilever_sph_modal.py).
"""
from __future__ import annotations

import argparse
import os
import sys
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.dirname(__file__))

import cantilever_plane_strain_fe as fe  # noqa: E402  (Q9 shape functions and plane-strain elasticity)
from parsph.particles import generate  # noqa: E402
from parsph.solid import linearise, materials, tlsph  # noqa: E402

L, T = 1.0, 0.05
E, NU, RHO_S = 67.5e9, 0.34, 2700.0
RHO_F, G, H_WATER = 1000.0, 9.81, 2.0
Q = G * (RHO_F * H_WATER + RHO_S * T)
W_THIN = -Q * L ** 4 / (384 * E * T ** 3 / (12 * (1 - NU ** 2)))


def fe_deflection(nx: int, ny: int) -> float:
    K, _, f, nnx = fe.assemble(nx, ny, L, T, load=-Q / T, young=E, nu=NU, rho=RHO_S)
    free = np.array([d for d in range(K.shape[0]) if (d // 2) % nnx not in (0, nnx - 1)])  # both ends clamped
    u = np.zeros(K.shape[0])
    u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
    return float(np.mean([u[2 * (r * nnx + nx) + 1] for r in range(2 * ny + 1)]))


def sph_deflection(hdp: int, clamp: str = "fill") -> float:
    dp = T / hdp
    # the case's plate block and clamps, built by the case's generator
    spec = SimpleNamespace(lo=(-0.1, -T), hi=(L + 0.1, 0.0), clamp_nodes=clamp,
                           clamps=(SimpleNamespace(lo=(-0.2, -2 * T), hi=(0.0, T)),
                                   SimpleNamespace(lo=(L, -2 * T), hi=(L + 0.2, T))))
    X = generate.structure_points(spec, dp)
    fixed = generate.clamped(X, spec.clamps)
    ref = tlsph.setup_reference(X, dp * dp, 2 * dp, dp)
    lam, mu = materials.lame(E, NU)
    free = np.flatnonzero(~fixed)

    def acc(x):
        return tlsph.elastic_acceleration(x, ref, lam, mu, RHO_S, "svk", fixed)[0][free]

    K = linearise.stiffness(acc, X, free, 1e-7 * dp)
    b = np.zeros((free.size, 2))
    b[:, 1] = -Q / (RHO_S * T)  # per unit mass, as a = -K u
    u = np.linalg.solve(0.5 * (K + K.T), b.ravel()).reshape(-1, 2)
    return float(u[np.abs(X[free, 0] - 0.5 * L) < dp, 1].mean())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hdp", type=int, nargs="*", default=[4, 10], help="SPH particles across the thickness")
    ap.add_argument("--clamp", nargs="*", default=["fill"], choices=["fill", "face"],
                    help="clamp_nodes of the case's plate (fill: the ends held fixed; face: nodes on x = 0 and L)")
    ap.add_argument("--fe", nargs="*", default=["40x2", "80x4", "160x4"], help="Q9 meshes NXxNY")
    a = ap.parse_args()
    print(f"thin plate: w_mid = {W_THIN:.4e} m")
    for m in a.fe:
        nx, ny = (int(v) for v in m.split("x"))
        w = fe_deflection(nx, ny)
        print(f"plane-strain continuum, Q9 {nx} x {ny}: w_mid = {w:.4e} m ({100 * (w / W_THIN - 1):+.2f} %)", flush=True)
    for hdp, clamp in ((n, c) for n in a.hdp for c in a.clamp):
        w = sph_deflection(hdp, clamp)
        print(f"SPH plate (F2nd, linearised, clamp {clamp}), H/dp = {hdp}: w_mid = {w:.4e} m ({100 * (w / W_THIN - 1):+.1f} %)", flush=True)


if __name__ == "__main__":
    main()
