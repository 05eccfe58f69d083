"""The field registry: every per-particle array parsph knows, declared once.

Each field has a name, a dtype, a shape kind (scalar, vector of ``dim``), a unit, a description
and roles:
  - ``state``: part of the integrated state; written to checkpoints in float64 and restored;
  - ``output``: may be chosen for snapshots (``output.snapshot_fields``);
  - ``work``: scratch arrays of the integrator or kernels, never written.
Snapshot writers, checkpoint readers, the postprocessing format (postproc/FORMAT.md) and the
halo exchange all read this table instead of keeping lists of their own.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# particle types (the ``ptype`` field); the set names used in output files
FLUID, WALL, SOLID = 0, 1, 2
SET_NAMES = {FLUID: "fluid", WALL: "wall", SOLID: "solid"}
DHGC_HISTORY = 10  # = parsph.solid.stabilisation.DHGC_N (kept here so the registry needs no solver import)
SET_TYPES = {v: k for k, v in SET_NAMES.items()}


@dataclass(frozen=True)
class Field:
    name: str
    dtype: type
    kind: str  # "scalar" | "vector" (dim) | "tensor" (dim x dim) | "moment" (dim x max(dim, nb)) | "history"
    #            | "sides" (2: the - and + side of a thin plate) | "side_vectors" (2 x dim)
    unit: str
    description: str
    roles: frozenset

    def shape(self, n: int, dim: int) -> tuple:
        if self.kind == "scalar":
            return (n,)
        if self.kind == "vector":
            return (n, dim)
        if self.kind == "tensor":
            return (n, dim, dim)
        if self.kind == "moment":  # F2nd basis: 5 terms in 2D, 9 in 3D
            return (n, dim, 5 if dim == 2 else 9)
        if self.kind == "history":
            return (n, DHGC_HISTORY)
        if self.kind == "sides":
            return (n, 2)
        if self.kind == "side_vectors":
            return (n, 2, dim)
        raise ValueError(self.kind)


def _f(name, dtype, kind, unit, description, *roles):
    return Field(name, dtype, kind, unit, description, frozenset(roles))


FIELDS: dict[str, Field] = {
    f.name: f
    for f in (
        _f("gid", np.int64, "scalar", "1", "global particle id (lattice-derived, rank independent)", "state", "output"),
        _f("ptype", np.int8, "scalar", "1", "particle type: 0 fluid, 1 wall", "state"),
        _f("x", np.float64, "vector", "m", "position", "state", "output"),
        _f("v", np.float64, "vector", "m/s", "velocity", "state", "output"),
        _f("rho", np.float64, "scalar", "kg/m^3", "density", "state", "output"),
        _f("m", np.float64, "scalar", "kg", "mass (per unit depth in 2D)", "state", "output"),
        _f("p", np.float64, "scalar", "Pa", "pressure (EOS for fluid, extrapolated for walls)", "output"),
        _f("vw", np.float64, "vector", "m/s", "walls and structures: Adami ghost velocity 2 v_w - <v_f> (the viscous term's with no-slip; its normal part enters continuity at tank faces)", "output"),
        _f("wn", np.float64, "vector", "1", "tank walls: inward unit normal of the tank face a wall particle lies behind (0 at edges, corners, wall boxes, moving groups and with walls.continuity: wall; derived, not checkpointed)", "output", "work"),
        _f("vc", np.float64, "vector", "m/s", "velocity of a particle in the fluid's continuity sum: v, with the ghost velocity's normal part at tank faces (boundary.walls.continuity_velocity)", "work"),
        _f("a", np.float64, "vector", "m/s^2", "acceleration (last rate evaluation)", "output", "work"),
        _f("drho", np.float64, "scalar", "kg/m^3/s", "density rate (last rate evaluation)", "output", "work"),
        _f("X", np.float64, "vector", "m", "reference position (structure)", "state", "output"),
        _f("V0", np.float64, "scalar", "m^3", "reference volume (structure; m^2 per unit depth in 2D)", "state"),
        _f("body", np.int32, "scalar", "1", "index of the structure in the case file", "state", "output"),
        _f("fixed", np.int8, "scalar", "1", "1 for clamped structure particles", "state", "output"),
        _f("hghist", np.float64, "history", "1", "DHGC: hourglass errors of the last steps (ring buffer)", "state"),
        _f("F", np.float64, "tensor", "1", "deformation gradient", "output"),
        _f("stress", np.float64, "tensor", "Pa", "Cauchy stress sigma = P F^T / det F", "output"),
        _f("vonmises", np.float64, "scalar", "Pa", "von Mises equivalent stress (plane strain in 2D)", "output"),
        _f("strain", np.float64, "tensor", "1", "Green-Lagrange strain E = (F^T F - I)/2", "output"),
        _f("herr", np.float64, "scalar", "1", "hourglass error: Shepard mean of |F_i X_ij - x_ij|/|X_ij|", "output"),
        _f("alpha", np.float64, "scalar", "1", "hourglass control coefficient (DHGC: per particle)", "output"),
        _f("use2", np.int8, "scalar", "1", "1 where F2nd is used, 0 where F1st (fallback or scheme)", "output"),
        _f("rhos", np.float64, "scalar", "kg/m^3", "structure density rho0/det F (the 'rho' of a structure particle is the density the fluid sees)", "output"),
        _f("mf", np.float64, "scalar", "kg", "mass the fluid sees: m for fluid and walls, rho0_fluid V0 for structures (derived from ptype, m, V0; not checkpointed)", "work"),
        _f("vbar", np.float64, "vector", "m/s", "structure velocity averaged over the last fluid step (what the fluid sees when sub-cycling)", "state"),
        _f("aw", np.float64, "vector", "m/s^2", "boundary acceleration in the wall pressure extrapolation: prescribed (moving walls) or the structure's mean over the last step", "state"),
        _f("afsi", np.float64, "vector", "m/s^2", "fluid force on a structure particle per unit mass", "output", "work"),
        _f("psi", np.float64, "scalar", "m^2/s^2", "HPDC divergence-cleaning scalar (Fourtakas et al. 2025)", "state", "output"),
        _f("dpsi", np.float64, "scalar", "m^2/s^3", "HPDC rate d psi/dt (last rate evaluation)", "work"),
        _f("psi0", np.float64, "scalar", "m^2/s^2", "psi at the start of the step", "work"),
        _f("divu", np.float64, "scalar", "1/s", "SPH velocity divergence of the last step (VEM uses the previous step's)", "state", "output"),
        _f("pvem", np.float64, "scalar", "Pa", "VEM pressure -rho c^2 dt <div u>^(k-1)", "output", "work"),
        _f("inner", np.int8, "scalar", "1", "1 for fluid particles in Omega_IN (away from the free surface)", "output"),
        _f("surface", np.int8, "scalar", "1", "1 for free-surface fluid particles (div r below the threshold)", "output"),
        _f("tn", np.float64, "vector", "1", "thin plate: unit normal of the mid-surface at a structure particle, F^-T N0 normalised (zero off thin plates)", "work"),
        _f("tm", np.float64, "vector", "m", "thin plate: the mid-surface point of a structure particle's thickness column, x - d0 n (n: tn)", "work"),
        _f("tT", np.float64, "scalar", "m", "thin plate: reference thickness of the plate a structure particle belongs to (0: not a thin plate; derived, not checkpointed)", "work"),
        _f("td0", np.float64, "scalar", "m", "thin plate: reference offset (X - X_mid).N0 of a structure particle from the mid-surface (derived)", "work"),
        _f("psd", np.float64, "sides", "Pa", "thin plate: pressure a structure particle presents to the fluid on its - and + side (Adami extrapolation from that side's fluid only)", "output"),
        _f("vwsd", np.float64, "side_vectors", "m/s", "thin plate: no-slip ghost velocity a structure particle presents on its - and + side", "work"),
        _f("rsB", np.float64, "tensor", "1", "RS prefactor det(F)^2 F^-T", "work"),
        _f("nref", np.int32, "scalar", "1", "reference neighbours of a structure particle (fixed)", "state"),
        _f("pk1", np.float64, "tensor", "Pa", "first Piola-Kirchhoff stress P = F S (structure)", "work"),
        _f("Lref", np.float64, "tensor", "1", "F1st correction matrix L (reference data; ghosts get their owner's)", "work"),
        _f("Gref", np.float64, "moment", "m", "F2nd rows of the inverse moment matrix (reference data; ghosts get their owner's)", "work"),
        _f("xb", np.float64, "vector", "m", "position at the last neighbour-list build (restarts rebuild the same list)", "state"),
        _f("x0", np.float64, "vector", "m", "position at the start of the step", "work"),
        _f("v0", np.float64, "vector", "m/s", "velocity at the start of the step", "work"),
        _f("rho0", np.float64, "scalar", "kg/m^3", "density at the start of the step", "work"),
    )
}

STATE_FIELDS = tuple(n for n, f in FIELDS.items() if "state" in f.roles)
OUTPUT_FIELDS = tuple(n for n, f in FIELDS.items() if "output" in f.roles)
