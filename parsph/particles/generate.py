"""Deterministic lattice generation of fluid boxes, wall boxes and tanks.

Particles sit at cell centres of a square (cubic) lattice of spacing dp: a box [lo, hi] holds
n_d = round((hi_d - lo_d)/dp) particles per axis at lo_d + (i_d + 1/2) dp. Global ids come from
the lattice index (x fastest) plus an offset that is the total count of the blocks before it in
the case file, so they never depend on the rank count.

A tank's inner box is the fluid's container; its walls are ``layers`` lattice layers outside it
(default ceil(2h/dp): the full kernel support of a fluid particle touching the wall), corners
included, the top left open when ``open_top``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from parsph.particles.fields import FLUID, WALL


@dataclass(frozen=True)
class Block:
    """One generated block: its name, type and lattice positions (in gid order)."""

    name: str
    ptype: int
    x: np.ndarray  # (n, dim)

    @property
    def n(self) -> int:
        return self.x.shape[0]


def lattice_counts(lo, hi, dp) -> np.ndarray:
    return np.maximum(np.rint((np.asarray(hi, float) - np.asarray(lo, float)) / dp).astype(np.int64), 0)


def lattice(lo, hi, dp) -> np.ndarray:
    """Cell-centre lattice of the box [lo, hi], x index fastest."""
    lo = np.asarray(lo, float)
    counts = lattice_counts(lo, hi, dp)
    axes = [lo[d] + (np.arange(counts[d]) + 0.5) * dp for d in range(lo.size)]
    grids = np.meshgrid(*axes[::-1], indexing="ij")  # last axis slowest ... x fastest
    return np.stack([g.ravel() for g in grids[::-1]], axis=1)


def in_block(x, lo, hi) -> np.ndarray:
    """Mask of the points x (n, dim) inside the box lo..hi, its faces included to 1e-9 m (a
    lattice centre never lies within 1e-9 of a block's face; a point from another block's
    lattice may lie on it)."""
    return np.all((x > np.asarray(lo) - 1e-9) & (x < np.asarray(hi) + 1e-9), axis=1)


def in_box(x, r) -> np.ndarray:
    """Mask of the points x (n, dim) inside the closed box r.lo..r.hi (a clamp region)."""
    return np.all((x >= np.asarray(r.lo)) & (x <= np.asarray(r.hi)), axis=1)


def clamped(x, clamps) -> np.ndarray:
    """Mask of the points x (n, dim) inside any of the clamp regions (closed boxes lo..hi; face nodes
    of ``clamp_nodes: face`` lie on the boundary and count as inside)."""
    fixed = np.zeros(len(x), bool)
    for r in clamps:
        fixed |= in_box(x, r)
    return fixed


class ClampFaceError(ValueError):
    """A clamp that ``clamp_nodes: face`` cannot use: ``clamp`` its index, ``reason`` the text."""

    def __init__(self, clamp: int, reason: str):
        super().__init__(f"clamps[{clamp}]: {reason}")
        self.clamp, self.reason = clamp, reason


def clamp_faces(lo, hi, clamps, dp) -> list[tuple[int, float, int]]:
    """The interface planes of ``clamp_nodes: face``: per clamp box, the one box face that cuts the
    structure block [lo, hi] (strictly inside it along its axis), as (axis, coordinate, side) with
    side +1 when the free part lies at larger coordinates. Raises ClampFaceError when a clamp has no such face or several (a corner clamp), or when the face is not a
    cell boundary of the block's lattice (lo + k dp): the first free layer must sit dp/2 from it."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    out = []
    for c, r in enumerate(clamps):
        rlo, rhi = np.asarray(r.lo, float), np.asarray(r.hi, float)
        faces = []
        for d in range(lo.size):
            for value, side in ((rhi[d], +1), (rlo[d], -1)):
                if lo[d] + 1e-9 < value < hi[d] - 1e-9:
                    faces.append((d, float(value), side))
        if len(faces) != 1:
            raise ClampFaceError(c, "clamp_nodes: face needs exactly one face of the clamp box inside the structure "
                                 f"block (the plane between clamped and free part); this clamp has {len(faces)}"
                                 + (" (a corner clamp)" if faces else " (it covers the block or misses it)"))
        d, value, _ = faces[0]
        k = (value - lo[d]) / dp
        if abs(k - round(k)) > 1e-6:
            raise ClampFaceError(c, f"with clamp_nodes: face the clamp face at coordinate {value:g} (axis {d}) must "
                                 f"be a cell boundary of the structure's lattice, lo + k dp = {lo[d]:g} + k * {dp:g}")
        out.append(faces[0])
    return out


def structure_points(spec, dp: float) -> np.ndarray:
    """Positions of a structure block's particles, in gid order.

    clamp_nodes: fill (default) -- the cell-centre lattice of [lo, hi]; particles inside a clamp box
    are held fixed (a plate root in its base, VALIDATION.md case 2).
    clamp_nodes: face -- the lattice outside the clamp boxes, plus one layer of fixed nodes ON each
    clamp face (the clamped layer next to the free part moved by dp/2 onto the face; deeper clamped
    particles are left out). The condition u = 0 then acts where it holds, at the face: the free
    cells tile the free part exactly and the fits of the particles next to the clamp see the
    boundary value at distance dp/2 instead of a zero field over a root 2h deep, whose jump in
    curvature at the face they smear (the root rotation that makes the plain clamp soft). The face
    nodes keep V0 = dp^dim and their strain energy, so the TLSPH equations are unchanged and stay
    variational (symmetric stiffness). Measured with cases/reference/cantilever_sph_modal.py and
    hydrostatic_plate_static.py: see the case-2 header; still first order in dp, with about half
    the plain clamp's error."""
    x = lattice(spec.lo, spec.hi, dp)
    if getattr(spec, "clamp_nodes", "fill") != "face" or not spec.clamps:
        return x
    faces = clamp_faces(spec.lo, spec.hi, spec.clamps, dp)
    keep = ~clamped(x, spec.clamps)
    nodes = []
    for r, (d, value, side) in zip(spec.clamps, faces):
        layer = in_box(x, r) & (np.abs(x[:, d] - (value - side * 0.5 * dp)) < 0.25 * dp)
        y = x[layer].copy()
        y[:, d] = value
        nodes.append(y)
    return np.concatenate([x[keep]] + nodes)


# the mirror clamp's band, in smoothing lengths: the clamped particles within two kernel supports
# (4h) of the face are images (those within 2h are free particles' neighbours, and their F needs
# their own neighbours'); config validation, bodies.Bodies and the slab cuts all use this one value
MIRROR_BAND_H = 4.0


def mirror_images(spec, X, dp: float) -> tuple[np.ndarray, np.ndarray]:
    """(images, depth) of the clamped points X (n, dim) of a ``clamp_nodes: mirror`` block: each
    point reflected across the face of the first clamp box that holds it (clamp_faces), and its
    distance from that face. Points in no clamp box get image = the point and depth = inf.

    The mirror clamp (bodies.Bodies, 2026-12-23) gives a clamped particle the odd image of the
    free displacement, u(X_g) = -u(X_m): u = 0 holds on the face with a continuous gradient, so
    the kernel fits next to the clamp see a smooth field instead of a zero root. The lattice is
    fill's (cell centres): a face on a cell boundary maps centres onto centres."""
    X = np.asarray(X, float)
    img = X.copy()
    depth = np.full(len(X), np.inf)
    todo = np.ones(len(X), bool)
    for r, (d, value, side) in zip(spec.clamps, clamp_faces(spec.lo, spec.hi, spec.clamps, dp)):
        sel = todo & in_box(X, r)
        img[sel, d] = 2.0 * value - X[sel, d]
        depth[sel] = np.abs(X[sel, d] - value)
        todo &= ~sel
    return img, depth


def mirror_band_errors(spec, dp: float, band: float) -> list[str]:
    """Why a ``clamp_nodes: mirror`` block cannot hold its mirror images: every clamped particle
    within ``band`` (two kernel supports, 4h) of its clamp face needs its image in the block's free
    part. Empty when it can."""
    x = lattice(spec.lo, spec.hi, dp)
    fix = clamped(x, spec.clamps)
    img, depth = mirror_images(spec, x[fix], dp)
    need = depth < band
    ok = in_block(img, spec.lo, spec.hi) & ~clamped(img, spec.clamps)
    if np.all(ok[need]):
        return []
    return [f"clamp_nodes: mirror reflects the clamped particles within two kernel supports ({band:g} m) "
            f"of the clamp face into the free part, but {int((need & ~ok).sum())} of their images fall outside "
            f"it: the free part must reach at least {band:g} m beyond each clamp face (or use clamp_nodes: face)"]


def clamp_wall_name(spec) -> str:
    """Name of the wall block that stands for a structure's clamp base (clamp_walls); a carried
    clamp (clamped_to) carries it too."""
    return f"{spec.name}_clamp"


def aligned_lattice(origin, lo, hi, dp) -> np.ndarray:
    """The cell centres origin + (k + ½) dp (the lattice of a block whose lower corner is origin)
    whose cells [centre ± dp/2] lie in the box [lo, hi], x index fastest."""
    origin = np.asarray(origin, float)
    axes = []
    for d in range(origin.size):
        k0 = int(np.ceil((lo[d] - origin[d]) / dp - 1e-9))
        k1 = int(np.floor((hi[d] - origin[d]) / dp - 1.0 + 1e-9))
        axes.append(origin[d] + (np.arange(k0, k1 + 1) + 0.5) * dp)
    grids = np.meshgrid(*axes[::-1], indexing="ij")
    return np.stack([g.ravel() for g in grids[::-1]], axis=1)


def clamp_walls(spec, dp: float) -> np.ndarray:
    """Wall particles for the base a structure is clamped in, where the fluid needs it (the caller
    drops those where tank walls or wall boxes stand already).

    ``fill`` (2026-12-15): the points of the block's lattice, continued beyond the block, that lie
    in a clamp box but outside the block: the solid around the clamped particles (which are
    structure and bound the fluid themselves). Without it a clamp box that reaches below a tank's
    floor held only the root: in case 5's full tier (2D, dp = 0.002) three fluid particles that
    had tunnelled into the floor's wall layers met the root, fell beside it into the empty box,
    lost their neighbours and reached the sound speed (0.579, 0.590, 0.6405 s). With the base
    filled such a particle stays among wall particles. Far from the free fluid (deeper than the
    tank wall layers, beyond 2h), so runs without tunnelling are unchanged.

    ``face``: the lattice points of the block inside its clamp boxes (the block's clamped part,
    which the face clamp leaves out of the structure).

    The face clamp leaves the block's clamped lattice out of the structure, so a fluid next to the
    clamp face (water on a plate clamped under the tank's side walls, case 4) would find no boundary
    in the corner the root used to fill: at 4 particles across, case 4's plate then rang 7x more
    (range of the mid-span deflection over 0.1..0.2 s 3.4e-5 m; fill 0.61e-5) and fluid came to
    0.63 dp of it (fill 1.00 dp). With these walls (the base the plate is clamped in, as the fluid
    sees it): range 0.47e-5 m, 0.89 dp, mean deflection unchanged (+13.4 % against the thin-plate
    value; fill +23.9 %). They are not structure particles, so the TLSPH equations and the face
    nodes are unchanged."""
    dim = len(spec.lo)
    if not spec.clamps:
        return np.zeros((0, dim))
    if getattr(spec, "clamp_nodes", "fill") == "face":
        x = lattice(spec.lo, spec.hi, dp)
        return x[clamped(x, spec.clamps)]
    pts = [aligned_lattice(spec.lo, r.lo, r.hi, dp) for r in spec.clamps]
    x = np.concatenate(pts) if pts else np.zeros((0, dim))
    x = x[~in_block(x, spec.lo, spec.hi)]
    # overlapping clamp boxes: each lattice point once (rows identified by their cell index)
    _, first = np.unique(np.rint((x - np.asarray(spec.lo, float)) / dp - 0.5).astype(np.int64), axis=0,
                         return_index=True)
    return x[np.sort(first)]


def tank_boxes(lo, hi, dp, layers: int, open_top: bool, up_axis: int):
    """(inner lo, inner hi snapped to the lattice, outer lo, outer hi) of a tank's wall layers."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    # snap the inner box to the lattice so that walls sit exactly dp/2 + k dp outside it
    hi_in = lo + lattice_counts(lo, hi, dp) * dp
    olo = lo - layers * dp
    ohi = hi_in + layers * dp
    if open_top:
        ohi[up_axis] = hi_in[up_axis]
    return lo, hi_in, olo, ohi


def in_tank_walls(x, lo, hi, dp, layers: int, open_top: bool, up_axis: int) -> np.ndarray:
    """Mask of the points x inside the wall layers of a tank whose inner (fluid) box is [lo, hi]."""
    lo, hi_in, olo, ohi = tank_boxes(lo, hi, dp, layers, open_top, up_axis)
    return in_block(x, olo, ohi) & ~np.all((x > lo) & (x < hi_in), axis=1)


def tank_walls(lo, hi, dp, layers: int, open_top: bool, up_axis: int) -> np.ndarray:
    """Wall particles of a tank whose inner (fluid) box is [lo, hi]."""
    _, _, olo, ohi = tank_boxes(lo, hi, dp, layers, open_top, up_axis)
    x = lattice(olo, ohi, dp)
    return x[in_tank_walls(x, lo, hi, dp, layers, open_top, up_axis)]


def hydrostatic_column(x, lo, hi, dp, rho0, c0, gvec) -> tuple[np.ndarray, np.ndarray]:
    """Positions and density of a fluid block at rest under gravity, consistent with the particle
    mass m = rho0 dp^dim and the linear EOS p = c0^2 (rho - rho0).

    A particle of the block's lattice at depth d below the lattice's top face (the face opposite
    to gravity; d is the Lagrangian depth, the undeformed one) carries the weight of the fluid
    above it, so
        p = rho0 |g| d,   rho = rho0 (1 + |g| d / c0^2),
    and the column is compressed along gravity towards the block's bottom face so that every
    particle's volume m / rho is the volume its spacing gives: the compressed depth is
        d_c = (c0^2 / |g|) ln(1 + |g| d / c0^2)   (d d_c / d d = rho0 / rho),
    measured from the compressed top face; the bottom face stays where it is and the top face
    sinks by D - D_c (D the block's depth; 2.5 mm for 1 m at c0 = 44 m/s).
    Why not the lattice with rho from the depth alone (what parsph did up to 2026-12-24, with
    rho0 exp(|g| depth / c0^2)): the volumes m / rho_j = dp^dim rho0 / rho_j then disagree with
    the spacing, and the pressure term -sum_j m_j (p_i + p_j) / (rho_i rho_j) grad W_ij, exact for
    a linear field with consistent volumes, falls short of rho g by 3 p_i / (rho_i c0^2) of it: 2
    from 2 p_i sum_j (m_j / rho_j) grad W_ij (the volumes grow upwards), 1 from the volumes being
    rho0 / rho too small (tests/unit/test_fluid_physics.py measures both starts). The column then
    settled with a pressure gradient that much steeper than rho g (1.5 % at the floor of a 1 m
    column at c0 = 44 m/s), and the tanks' bottom pressure came out 0.8-1.0 % high at every
    resolution (2D, H/dp = 25 / 50: +0.82 / +1.02 %; now +0.01 / +0.25 %).
    Blocks above a structure or wall box are compressed towards their own bottom face all the
    same (a gap above an obstacle inside the block closes by at most that compression)."""
    g = np.asarray(gvec, float)
    x = np.asarray(x, float)
    gn = float(np.linalg.norm(g))
    if gn == 0.0 or x.shape[0] == 0:
        return x.copy(), np.full(x.shape[0], float(rho0))
    e = g / gn
    lo = np.asarray(lo, float)
    top = lo + lattice_counts(lo, hi, dp) * dp  # the lattice's upper faces (hi rounded to whole layers)
    surf = np.where(g < 0, top, lo)
    bottom = np.where(g < 0, lo, top)
    k = gn / (c0 * c0)
    d = np.maximum((x - surf) @ e, 0.0)  # Lagrangian depth
    depth = float((bottom - surf) @ e)
    dc, depth_c = np.log1p(k * d) / k, np.log1p(k * depth) / k
    shift = (depth - depth_c) - (d - dc)  # along gravity: 0 at the bottom face, D - D_c at the top
    return x + shift[:, None] * e, rho0 * (1.0 + k * d)


def cantilever_mode_shape(s: np.ndarray, length: float) -> np.ndarray:
    """First bending mode of a clamped-free beam, kL = 1.875 (VALIDATION.md case 2):
    f(s) = (cos kL + cosh kL)(cosh ks - cos ks) + (sin kL - sinh kL)(sinh ks - sin ks)."""
    k = 1.875 / length
    kl = k * length
    return ((np.cos(kl) + np.cosh(kl)) * (np.cosh(k * s) - np.cos(k * s))
            + (np.sin(kl) - np.sinh(kl)) * (np.sinh(k * s) - np.sin(k * s)))


def init_structure(spec, x: np.ndarray, dp: float, h: float, out: dict) -> None:
    """Reference state, masses, clamps and initial velocity of one structure block (in place).

    V0 = dp^dim, m = rho0 V0, X = x; particles inside a clamp region are fixed; the initial
    velocity follows ``spec.initial_velocity``; ``nref`` counts each particle's reference
    neighbours (|X_i - X_j| < 2h), which the run checks after every rebuild."""
    from parsph.solid import materials, tlsph

    dim = x.shape[1]
    m = spec.material
    out["X"][...] = x
    out["V0"][...] = dp ** dim
    out["m"][...] = m.rho0 * dp ** dim
    out["rhos"][...] = m.rho0
    fixed = clamped(x, spec.clamps)
    out["fixed"][...] = fixed
    iv = spec.initial_velocity
    v = np.zeros_like(x)
    if iv.kind == "uniform":
        v[:] = np.asarray(iv.value, float)
    elif iv.kind == "rotation":
        c = np.asarray(iv.center, float) if iv.center is not None else x.mean(axis=0)
        r = x - c
        v[:, 0] = -iv.omega * r[:, 1]
        v[:, 1] = iv.omega * r[:, 0]
    elif iv.kind == "cantilever_mode":
        s = x[:, iv.axis] - iv.root
        up = dim - 1 if iv.axis != dim - 1 else 0
        cK = materials.c_K(m.E, m.nu, m.rho0)
        prof = np.where(s > 0, cantilever_mode_shape(np.maximum(s, 0.0), iv.length) / cantilever_mode_shape(
            np.array([iv.length]), iv.length)[0], 0.0)
        v[:, up] = iv.vf * cK * prof
    v[fixed] = 0.0
    out["v"][...] = v
    start, _ = tlsph.reference_neighbours(np.ascontiguousarray(x), h)
    out["nref"][...] = np.diff(start)
