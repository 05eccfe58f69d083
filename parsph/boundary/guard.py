"""Tank-face guard (``walls.guard: reflect``): fluid that crossed a fixed tank's face goes back.

A fluid particle whose centre is behind the inner face of a fixed tank (the floor, a side wall,
a closed top), by at most half the wall's thickness, is mirrored back across the face plane and
loses its velocity component into the wall, at the end of every fluid step:

    d = s (c - x_a) > 0  and  d <= layers dp / 2   ->   x_a <- c + s d,   v_a <- s max(s v_a, 0)

(face coordinate c on axis a, s = +1 for a lower face, -1 for an upper one; only where the other
coordinates lie within the tank's outer box, wall layers included, so corners count and a splash
above an open tank's wall top does not). A plain inelastic collision with the face plane, the
"reflective boundary" of early particle codes; the wall takes the normal momentum.

Why: Adami's dummy-particle walls (parsph.boundary.walls) hold the fluid off by pressure, but a
particle that has slipped between the wall lattice's first rows (a dam-break front at p ~ 0;
parsph.fluid.wcsph, "Contact with walls") is surrounded by wall particles whose extrapolated
pressure is its own: nothing pushes it back, and a positive pressure drives it deeper. In the 2D
case-5 full tier (2026-12-15) one such particle ran along the floor 3 dp below the surface at
4.6 m/s, met the plate's clamped root, went down beside it into the empty clamp box and reached
the sound speed at t = 0.579 s (health.stray now removes such particles). Half the thickness as
the depth limit: a particle from inside crosses the face by a small fraction of dp per step, so it
is caught at once, while fluid touching a wall's outer side (a splash falling past an open tank)
is never sent through it.

Measured (2026-12-15, 2D case 5 at dp = 0.002 to t = 0.07 s, 1 thread, snapshots every 2 ms;
`--set walls.guard=reflect` against the default): deepest fluid particle below the floor face
0.000 dp against -0.423 dp (3 of 36 outputs with one below dp/4 against 0), 1 089 reflections in
2 621 steps (the collapsing front is pressed onto the floor all along), largest speed 2.19
against 2.02 m/s (the jet under the lifting gate), div_rms 0.2270 against 0.2271 1/s and pressure
noise 26.87 against 26.85 Pa (means over the diagnostics rows): the flow is otherwise the same.

Measured (2026-12-24, the 3D dam break's CI tier at dp = 0.02 on 2 ranks to 0.5 s, the case's
header): without the guard the health check stopped the run at 0.396 s (fluid films 1.2-3.7 dp
into the side and end walls, 2 strays); with it the run ends at 0.5 s with no stray and its three
criteria pass (contact 0.1854 s against 0.1857 s, the turning point at 0.258 s +0.0852 m against
+0.0870 m). It reflects 46 particle crossings by 0.1 s, 134 k by 0.3 s and 1.11 M by 0.5 s (90 a
step of 2 000 fluid particles at the end, the films running up the end wall and along the side
walls at 100-800 Pa): the guard, not the wall pressure, keeps those films in the tank.

Not covered: moving tanks (their faces turn; the guard skips them and says so), wall boxes, gates,
structures and clamp walls. Off by default (``none``); both dam-break cases (2D and 3D) set it. The 2D
one's full tier (dp = 0.002, 1 s, 2026-12-24) reaches 1 s with no stray and passes its three
criteria with it (1.40 M reflections), where without it 10 fluid particles sunk into the floor's
wall layers behind the plate stopped the run at 0.74 s. The other cases are not re-validated with it.
"""
from __future__ import annotations

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.particles import generate
from parsph.particles.fields import FLUID

COLS = 10  # axis, side, face coordinate, depth limit, then (lo, hi) of the outer box on 3 axes


def faces(case) -> tuple[np.ndarray, list[str]]:
    """Rows of the guarded faces of the case's fixed tanks, and the names of the moving tanks skipped."""
    dim, dp, up = case.dim, case.particles.dp, case.up_axis
    moving = {m.group for m in case.walls.motions}
    rows, skipped = [], []
    for t in case.walls.tanks:
        if t.name in moving:
            skipped.append(t.name)
            continue
        layers = case.tank_layers(t)
        lo, hi, olo, ohi = generate.tank_boxes(t.lo, t.hi, dp, layers, t.open_top, up)
        box = np.zeros(6)
        box[0::2], box[1::2] = -np.inf, np.inf
        box[0:2 * dim:2], box[1:2 * dim:2] = olo, ohi
        for a in range(dim):
            for side, c in ((1.0, lo[a]), (-1.0, hi[a])):
                if side < 0 and a == up and t.open_top:
                    continue
                rows.append([a, side, c, 0.5 * layers * dp, *box])
    return np.asarray(rows, dtype=np.float64).reshape(-1, COLS), skipped


def build(jit):
    @jit
    def guard_one(i, x, v, faces):
        """Mirror particle i back across every guarded face it is behind; returns the number of faces."""
        dim = x.shape[1]
        hits = 0
        for f in range(faces.shape[0]):
            a = int(faces[f, 0])
            s = faces[f, 1]
            d = s * (faces[f, 2] - x[i, a])
            if d <= 0.0 or d > faces[f, 3]:
                continue
            inside = True
            for b in range(dim):
                if b != a and (x[i, b] < faces[f, 4 + 2 * b] or x[i, b] > faces[f, 5 + 2 * b]):
                    inside = False
            if not inside:
                continue
            x[i, a] = faces[f, 2] + s * d
            if s * v[i, a] < 0.0:
                v[i, a] = 0.0
            hits += 1
        return hits

    return guard_one


_guard_one = build(CPU_JIT)


@PARALLEL_JIT
def guard(x, v, ptype, n, faces):
    """guard_one over the owned fluid particles; the number of reflections."""
    hits = np.zeros(n, np.int64)
    for i in numba.prange(n):
        if ptype[i] == FLUID:
            hits[i] = _guard_one(i, x, v, faces)
    return hits.sum()
