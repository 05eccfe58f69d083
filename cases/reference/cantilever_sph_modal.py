"""Linear modal analysis of case 2's SPH cantilever: the period of the discretisation itself.

    python cases/reference/cantilever_sph_modal.py [--hdp 5 10] [--scheme f2nd f1st] [--alpha 0 5]

The time-domain period of `cases/cantilever_plate_2d.yaml` mixes four things: the SPH
discretisation of the plane-strain continuum, the stabilisation terms (hourglass control stiffens,
RS damps), the amplitude (V_f = 0.01) and the period estimate from a few zero crossings. This
script isolates the first two. It builds the plate exactly as the case does (lattice cell centres,
root 0.06 m held fixed, h = 2 dp), linearises the TLSPH acceleration about the reference state by
central differences, K[:, k] = -(a(X + eps e_k) - a(X - eps e_k)) / (2 eps), and takes the
eigenvalues of K (the mass per degree of freedom is uniform, so a = -K u): T_1 = 2 pi / sqrt(lambda_min).

Without hourglass control K is symmetric to finite-difference noise (the F2nd momentum equation is
variational) and eigvalsh is used. With --alpha > 0 the hourglass force makes K non-symmetric and
the script also prints the fastest growth rate max Im sqrt(lambda) (flutter; see
parsph/solid/stabilisation.py "Hourglass control is not conservative").

Compare with cantilever_plane_strain_fe.py (the continuum, T = 0.25515 s) and the thin-plate
T = 0.2541 s. Measured (2026-12-14, this script): F2nd H/dp = 5, 10, 20: T_1 = 0.27479, 0.26340,
0.25910 s (+7.70, +3.23, +1.55 % vs the continuum: first order in dp, the clamp's error; at H/dp =
20 the lowest eigenvalue, T = 0.26902 s, is a spurious mode with no overlap with the bending shape);
F1st 0.61291, 0.28564 s. Cost: H/dp = 10 about 20 s, H/dp = 20 five minutes and ~3 GB (dense
eigenvectors of 8000 degrees of freedom).
Mirror clamp (--clamp mirror, 2026-12-23; the rates are the solver's since then): H/dp = 5 T_1 =
0.26233 s (+2.82 % vs the continuum; face +4.20 %, fill +7.70 %), H/dp = 10 0.25752 s (+0.93 %; face
+1.68 %); with constant alpha = 1 (DHGC at rest) at H/dp = 10: mirror 0.25708 s (+0.76 %), face
0.25784 s (+1.06 %), the time-domain periods of the case's CI tier (0.257061 / 0.25782 s). At H/dp =
5 (an odd layer count) the mirror plate's lowest mode, T = 0.30213 s below the bending one, is
spurious: a zig-zag of u_y along the middle row, largest at the clamp and fading to the tip. The odd
image continues a zig-zag across the face unchanged (u(-x) = -u(x) of an alternating row is the
same alternation), so the clamp no longer pins this zero-energy mode of the nodal integration as
fill's zeros and face's nodes do; hourglass control acts on it. None below the bending mode at
H/dp = 10.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

from parsph.particles import generate  # noqa: E402
from parsph.solid import linearise  # noqa: E402

L, H, ROOT = 0.2, 0.02, 0.06
E, NU, RHO = 2.0e6, 0.3975, 1000.0
T_THIN, T_CONTINUUM = 0.2541, 0.25515


def plate(dp: float, clamp: str = "fill"):
    """The case's plate, built by the case's generator (parsph.particles.generate.structure_points):
    cell centres of [-ROOT, L] x [-H/2, H/2], held fixed for x <= 0 (clamp "fill"), or the free
    lattice x > 0 plus fixed nodes on the face x = 0 (clamp "face")."""
    spec = SimpleNamespace(lo=(-ROOT, -H / 2), hi=(L, H / 2), clamp_nodes=clamp,
                           clamps=(SimpleNamespace(lo=(-ROOT - H, -H), hi=(0.0, H)),))
    X = generate.structure_points(spec, dp)
    return X, generate.clamped(X, spec.clamps)


def bending_shape(dp: float, clamp: str = "fill") -> np.ndarray:
    """Unit vector of the free degrees of freedom: v_y = f(x)/f(L), v_x = 0 (VALIDATION.md case 2)."""
    X, fixed = plate(dp, clamp)
    k, x = 1.875 / L, X[~fixed, 0]
    f = ((math.cos(k * L) + math.cosh(k * L)) * (np.cosh(k * x) - np.cos(k * x))
         + (math.sin(k * L) - math.sinh(k * L)) * (np.sinh(k * x) - np.sin(k * x)))
    u = np.zeros((x.size, 2))
    u[:, 1] = f
    u = u.ravel()
    return u / np.linalg.norm(u)


def stiffness(dp: float, scheme: str, alpha: float, clamp: str = "fill") -> np.ndarray:
    """K of the free degrees of freedom: the solver's structure rates (cases/cantilever_plate_2d.yaml
    at this dp and clamp, RS off, hourglass none or constant alpha; Simulation.structure_rates through
    parsph.solid.linearise.simulation_rates) linearised by central differences. Since 2026-12-23
    (for the mirror clamp, whose images the solver moves); the same numbers as the direct tlsph
    evaluation it replaced (H/dp = 5: fill and face unchanged to the printed digits)."""
    from parsph.config import load_case
    from parsph.config.schema import Case
    from parsph.simulation import Simulation

    hg = ["structures[0].hourglass.kind=none"] if alpha == 0 else [
        "structures[0].hourglass.kind=constant", f"structures[0].hourglass.alpha={alpha!r}"]
    case = load_case(os.path.join(os.path.dirname(__file__), "..", "cantilever_plate_2d.yaml"), Case,
                     [f"particles.dp={dp!r}", f"structures[0].clamp_nodes={clamp}", f"structures[0].gradient={scheme}",
                      "structures[0].riemann=false", *hg])
    with tempfile.TemporaryDirectory() as folder:
        sim = Simulation(case, os.path.join(folder, "run"))
        rows, acc = linearise.simulation_rates(sim)
        X = sim.store.X[rows].copy()
        return linearise.stiffness(acc, X, np.arange(len(rows)), 1e-7 * dp)


def bending_mode(vec, shape):
    """(index, overlaps) of the first bending mode among the eigenvectors ``vec`` (columns): the one
    closest to the case's initial velocity shape (the lowest eigenvalue can be a spurious, nearly
    zero-energy mode)."""
    share = np.abs(np.conj(vec).T @ shape) / np.linalg.norm(vec, axis=0)
    return int(np.argmax(share)), share


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hdp", type=int, nargs="+", default=[5, 10], help="particles across the thickness H/dp")
    ap.add_argument("--scheme", nargs="+", default=["f2nd"], choices=["f1st", "f2nd"])
    ap.add_argument("--alpha", type=float, nargs="+", default=[0.0], help="constant hourglass coefficient(s)")
    ap.add_argument("--clamp", nargs="+", default=["fill"], choices=["fill", "face", "mirror"],
                    help="clamp_nodes of the case's structure (fill: the root held fixed; face: nodes on x = 0; "
                         "mirror: the root within 4h as the odd image of the free plate)")
    a = ap.parse_args()
    for hdp in a.hdp:
        dp = H / hdp
        for scheme, alpha, clamp in ((s, al, c) for s in a.scheme for al in a.alpha for c in a.clamp):
            t0 = time.time()
            K = stiffness(dp, scheme, alpha, clamp)
            asym = np.abs(K - K.T).max() / np.abs(K).max()
            shape = bending_shape(dp, clamp)
            if alpha > 0:
                lam, vec = np.linalg.eig(K)
                growth = float(np.sqrt(lam.astype(complex)).imag.max())
                extra = f", fastest growth {growth:.3g} /s"
            else:
                lam, vec = np.linalg.eigh(0.5 * (K + K.T))
                extra = ""
            k, share = bending_mode(vec, shape)
            lowest = int(np.argmin(lam.real))
            T = 2 * math.pi / math.sqrt(lam[k].real)
            if k != lowest:
                extra += (f"; the lowest mode (T = {2 * math.pi / math.sqrt(lam[lowest].real):.5f} s, "
                          f"overlap {share[lowest]:.2f}) is not the bending one (overlap {share[k]:.2f})")
            print(f"H/dp = {hdp:3d} {scheme} alpha = {alpha:g} clamp {clamp}: T_1 = {T:.5f} s ({100 * (T / T_CONTINUUM - 1):+.2f} % "
                  f"vs the continuum, {100 * (T / T_THIN - 1):+.2f} % vs thin plate); |K-K^T|/|K| = {asym:.1e}"
                  f"{extra}  [{time.time() - t0:.0f} s]", flush=True)


if __name__ == "__main__":
    main()
