"""Static mid-span deflection of case 4's plate: thin plate, plane-strain continuum (FE) and the SPH plate.

    python cases/reference/hydrostatic_plate_static.py [--hdp 4 10] [--clamp fill face] [--alpha 0 1 5]
                                                       [--fe 40x2 80x4 160x4]

VALIDATION.md case 4 compares the FSI run's mid-span deflection with the clamped-clamped thin-plate
value w = -q L^4 / (384 D) = -6.85e-5 m, q = g (rho_f H + rho_s h). This script splits a deflection
error into its parts without any fluid or time stepping, under the same load q applied as a uniform
body force over the plate's thickness:
  * the plane-strain continuum (Q9 finite elements, u = 0 on x = 0 and x = L): shear deformation
    at L/h = 20 makes it softer than the thin plate;
  * the SPH plate as the case builds it (lattice cell centres, 0.1 m of clamped plate beyond each
    end, h = 2 dp, F2nd), linearised about its reference state by central differences
    (parsph.solid.linearise) and solved K u = b; without stabilisation, or with the hourglass force
    at a constant alpha (--alpha; K is then not symmetric and is solved as it is). DHGC's
    alpha_i = e_i^k / e_i^(k-N) is 1 for a steady hourglass error, so alpha = 1 is what DHGC
    applies once the plate has come to rest (parsph.solid.stabilisation).
Measured (2026-12-14): continuum +2.45 / +2.75 / +2.82 % (Q9 40x2 / 80x4 / 160x4); SPH +26.4 % at
H/dp = 4 (the CI tier's resolution) and +9.9 % at H/dp = 10 (the full tier's): the SPH plate alone
misses the 5 % criterion at 10 across, first order in dp like case 2's clamp
(cantilever_sph_modal.py).
Hourglass control stiffens it (2026-12-15, clamp face): H/dp = 4, alpha = 0 / 0.1 / 1 / 5 / 10:
+16.0 / +15.1 / +13.2 / +9.2 / +6.4 %; H/dp = 10, alpha = 0 / 1 / 5: +6.33 / +5.09 / +3.70 %, all
still softer than the continuum. The CI tier's FSI run with DHGC (-7.771e-5 m, +13.4 %) sits on the
alpha = 1 value, so the full tier (10 across, DHGC) is expected near +5.1 % against its 5 % bar.
Where the softness is: the plate's bulk alone (free ends, plate_free_free_modal.py) converges at
second order; the clamp's part at order ~1.5: face clamp, H/dp = 4 / 6 / 8 / 10: +16.0 / +9.8 /
+7.5 / +6.33 % against the thin plate, +12.8 / +6.7 / +4.5 / +3.4 % against the continuum (Q9
160 x 8: +2.86 %). The continuum converges at a similar rate (+2.45 / +2.75 / +2.86 % at Q9 40x2 /
80x4 / 160x8): the clamped corners are stress singularities, which slow every discretisation
near a clamp.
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
from parsph.solid import linearise, materials, stabilisation, tlsph  # noqa: E402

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


def sph_deflection(hdp: int, clamp: str = "fill", alpha: float = 0.0) -> float:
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

    n = len(X)

    def acc(x):
        a, F, _ = tlsph.elastic_acceleration(x, ref, lam, mu, RHO_S, "svk", fixed)
        if alpha > 0:
            a = a + stabilisation.hourglass_acceleration(x, F, ref, np.full(n, alpha), np.full(n, E),
                                                         np.full(n, RHO_S), fixed)
        return a[free]

    K = linearise.stiffness(acc, X, free, 1e-7 * dp)
    b = np.zeros((free.size, 2))
    b[:, 1] = -Q / (RHO_S * T)  # per unit mass, as a = -K u
    # the elastic K is symmetric to finite-difference noise (variational); the hourglass force's is not
    u = np.linalg.solve(0.5 * (K + K.T) if alpha == 0 else K, b.ravel()).reshape(-1, 2)
    return float(u[np.abs(X[free, 0] - 0.5 * L) < dp, 1].mean())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hdp", type=int, nargs="*", default=[4, 10], help="SPH particles across the thickness")
    ap.add_argument("--clamp", nargs="*", default=["fill"], choices=["fill", "face"],
                    help="clamp_nodes of the case's plate (fill: the ends held fixed; face: nodes on x = 0 and L)")
    ap.add_argument("--alpha", type=float, nargs="*", default=[0.0],
                    help="constant hourglass coefficient(s); 1 is DHGC's value at rest")
    ap.add_argument("--fe", nargs="*", default=["40x2", "80x4", "160x4"], help="Q9 meshes NXxNY")
    a = ap.parse_args()
    print(f"thin plate: w_mid = {W_THIN:.4e} m")
    for m in a.fe:
        nx, ny = (int(v) for v in m.split("x"))
        w = fe_deflection(nx, ny)
        print(f"plane-strain continuum, Q9 {nx} x {ny}: w_mid = {w:.4e} m ({100 * (w / W_THIN - 1):+.2f} %)", flush=True)
    for hdp, clamp, alpha in ((n, c, al) for n in a.hdp for c in a.clamp for al in a.alpha):
        w = sph_deflection(hdp, clamp, alpha)
        print(f"SPH plate (F2nd, linearised, clamp {clamp}, alpha {alpha:g}), H/dp = {hdp}: w_mid = {w:.4e} m ({100 * (w / W_THIN - 1):+.1f} %)", flush=True)


if __name__ == "__main__":
    main()
