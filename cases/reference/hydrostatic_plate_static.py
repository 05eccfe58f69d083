"""Static mid-span deflection of case 4's plate: thin plate, plane-strain continuum (FE) and the SPH plate.

    python cases/reference/hydrostatic_plate_static.py [--hdp 4 10] [--clamp fill face mirror] [--alpha 0 1 5]
                                                       [--fe 40x2 80x4 160x4]

VALIDATION.md case 4 compares the FSI run's mid-span deflection with the clamped-clamped thin-plate
value w = -q L^4 / (384 D) = -6.85e-5 m, q = g (rho_f H + rho_s h). This script splits a deflection
error into its parts without any fluid or time stepping, under the same load q applied as a uniform
body force over the plate's thickness:
  * the plane-strain continuum (Q9 finite elements, u = 0 on x = 0 and x = L): shear deformation
    at L/h = 20 makes it softer than the thin plate;
  * the SPH plate as the case builds it (lattice cell centres, 0.1 m of clamped plate beyond each
    end, h = 2 dp, F2nd): the solver's own structure rates (a structure-only case through
    parsph.simulation.Simulation, --clamp fill / face / mirror) linearised about the reference state
    by central differences (coloured, sph_static) and solved K u = b; without stabilisation, or
    with the hourglass force at a constant alpha (--alpha; K is then not symmetric and is solved
    as it is). DHGC's alpha_i = e_i^k / e_i^(k-N) is 1 for a steady hourglass error, so alpha = 1
    is what DHGC applies once the plate has come to rest (parsph.solid.stabilisation).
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
Mirror clamp (--clamp mirror, 2026-12-23, parsph.solid.bodies): H/dp = 4 / 5 / 6 / 8 / 10 at
alpha 0: +13.06 / +9.27 / +7.42 / +5.59 / +4.72 % against the thin plate, +9.9 / +6.2 / +4.4 / +2.7 /
+1.8 % against the continuum (order ~2.0 / 2.0 / 1.9 between them), K symmetric to 1e-8; alpha 1
at H/dp = 4: +12.03 %. So the 10 %-at-5 and 5 %-at-10 criteria pass on the plate alone with it
(face: +12.07 % at 5, +6.33 % at 10).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.dirname(__file__))

import cantilever_plane_strain_fe as fe  # noqa: E402  (Q9 shape functions and plane-strain elasticity)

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


PLATE_CASE = """
case: {{name: hydrostatic_plate_static}}
dim: 2
gravity: [0.0, 0.0]
particles: {{dp: {dp!r}}}
structures:
  - name: plate
    lo: [-0.1, {lo_y!r}]
    hi: [{hi_x!r}, 0.0]
    material: {{model: saint_venant_kirchhoff, rho0: {rho!r}, E: {E!r}, nu: {nu!r}}}
    clamp_nodes: {clamp}
    clamps:
      - {{lo: [-0.2, -0.1], hi: [0.0, 0.1]}}
      - {{lo: [{L!r}, -0.1], hi: [1.2, 0.1]}}
    gradient: f2nd
    hourglass: {hourglass}
    riemann: false
domain: {{lo: [-0.2, -0.3], hi: [1.2, 0.3]}}
time: {{end: 0.1}}
"""


def plate_simulation(hdp: int, clamp: str, alpha: float, folder: str):
    """The case's plate block and clamps as a structure-only parsph case (F2nd, no RS; hourglass
    control at a constant alpha, none at 0), built by the solver itself."""
    from parsph.config import load_case
    from parsph.config.schema import Case
    from parsph.simulation import Simulation

    hg = "{kind: none}" if alpha == 0 else f"{{kind: constant, alpha: {alpha!r}}}"
    path = os.path.join(folder, "plate.yaml")
    with open(path, "w") as f:
        f.write(PLATE_CASE.format(dp=T / hdp, lo_y=-T, hi_x=L + 0.1, rho=RHO_S, E=E, nu=NU, clamp=clamp, L=L,
                                  hourglass=hg))
    return Simulation(load_case(path, Case), os.path.join(folder, "run"))


def sph_static(hdp: int, clamp: str = "fill", alpha: float = 0.0) -> tuple[float, float]:
    """(w_mid, asymmetry of K) of the SPH plate: Simulation.structure_rates linearised about the
    reference state by central differences, solved K u = b for the load as a body force.

    K is coloured: the acceleration of a particle depends on positions within two kernel supports
    (8 dp at h = 2 dp) and, for a mirror clamp, on those of the images of particles there; particles
    18 columns apart (and in one row and component) are therefore perturbed together and each
    response is given to the nearest perturbed particle or image. Equal to the one-column-at-a-time
    K (the case-4 numbers below did not change), 13x fewer evaluations at 10 across."""
    from parsph.solid import linearise

    dp = T / hdp
    with tempfile.TemporaryDirectory() as folder:
        sim = plate_simulation(hdp, clamp, alpha, folder)
        free, acc = linearise.simulation_rates(sim)
        Xf = sim.store.X[free].copy()
        nf = len(free)
        col = np.rint((Xf[:, 0] + 0.1) / dp - 0.5).astype(int)
        row = np.rint((Xf[:, 1] + T) / dp - 0.5).astype(int)
        image = np.where(Xf[:, 0] < 0.1, -Xf[:, 0], np.where(Xf[:, 0] > L - 0.1, 2 * L - Xf[:, 0], np.inf))
        K = np.zeros((2 * nf, 2 * nf))
        eps = 1e-7 * dp
        colours = 18
        for c in range(colours):
            for r in range(row.max() + 1):
                sel = np.flatnonzero((col % colours == c) & (row == r))
                if not sel.size:
                    continue
                dist = np.minimum(np.abs(Xf[:, None, 0] - Xf[None, sel, 0]), np.abs(Xf[:, None, 0] - image[None, sel]))
                owner = sel[np.argmin(dist, axis=1)]
                for d in range(2):
                    y = Xf.copy()
                    y[sel, d] += eps
                    ap = acc(y)
                    y[sel, d] -= 2 * eps
                    da = -(ap - acc(y)) / (2 * eps)
                    for comp in range(2):
                        K[2 * np.arange(nf) + comp, 2 * owner + d] = da[:, comp]
    b = np.zeros((nf, 2))
    b[:, 1] = -Q / (RHO_S * T)  # per unit mass, as a = -K u
    asym = float(np.abs(K - K.T).max() / np.abs(K).max())
    # the elastic K is symmetric to finite-difference noise (variational); the hourglass force's is not
    u = np.linalg.solve(0.5 * (K + K.T) if alpha == 0 else K, b.ravel()).reshape(-1, 2)
    return float(u[np.abs(Xf[:, 0] - 0.5 * L) < dp, 1].mean()), asym


def sph_deflection(hdp: int, clamp: str = "fill", alpha: float = 0.0) -> float:
    return sph_static(hdp, clamp, alpha)[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hdp", type=int, nargs="*", default=[4, 10], help="SPH particles across the thickness")
    ap.add_argument("--clamp", nargs="*", default=["fill"], choices=["fill", "face", "mirror"],
                    help="clamp_nodes of the case's plate (fill: the ends held fixed; face: nodes on x = 0 and L; "
                         "mirror: the clamped particles as odd images of the free part)")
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
        w, asym = sph_static(hdp, clamp, alpha)
        print(f"SPH plate (F2nd, linearised, clamp {clamp}, alpha {alpha:g}), H/dp = {hdp}: w_mid = {w:.5e} m "
              f"({100 * (w / W_THIN - 1):+.2f} %; K asymmetry {asym:.1e})", flush=True)


if __name__ == "__main__":
    main()
