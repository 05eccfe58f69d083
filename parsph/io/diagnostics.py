"""Per-step diagnostics series (DIR/diagnostics.csv), appended by rank 0 and flushed per row.

Columns (SI, per unit depth in 2D):
  step, time, dt, n_fluid, mass_fluid, momentum_<axis> (fluid, sum m v), kinetic_energy (fluid,
  sum m v^2/2), potential_energy (fluid, sum -m g.x), max_speed, max_density_error
  (max |rho - rho0| / rho0);
  with structures: solid_kinetic_energy, strain_energy, solid_momentum_<axis>,
  angular_momentum (about the origin, z component), herr_max, herr_mean (hourglass error),
  n_f1st_fallback;
  with fluid: div_rms (RMS of the SPH velocity divergence over the inner fluid particles,
  Omega_IN of fluid.divergence, 1/s), p_noise_rms (RMS over the same particles of the pressure
  minus its SPH-smoothed value, fluid.noise, Pa);
  with fluid and structures: fsi_force_<axis> (the fluid's force on all structures, N per unit
  depth in 2D), min_fs_distance (smallest fluid-structure particle distance, m) and
  min_fs_<axis> (where: the fluid particle of that pair; ties to the lower gids);
  per probe: <name>_<axis>, the position of the probed particle (in a moving wall group's own
  frame for a probe with ``frame``: Simulation.diagnostics transforms it after the reduction).
"""
from __future__ import annotations

import csv
import os

import numpy as np

from parsph.particles.fields import FLUID

AXES = "xyz"


def columns(dim: int, solid: bool = False, probes=(), fluid: bool = False) -> list[str]:
    cols = (["step", "time", "dt", "n_fluid", "mass_fluid"] + [f"momentum_{AXES[d]}" for d in range(dim)]
            + ["kinetic_energy", "potential_energy", "max_speed", "max_density_error"])
    if fluid:
        # n_outflow: fluid removed outside the domain, n_stray: removed as strays (health.stray),
        # n_guarded: reflections at tank faces (walls.guard), so far
        cols += ["div_rms", "p_noise_rms", "n_outflow", "n_stray", "n_guarded"]
    if solid:
        cols += (["solid_kinetic_energy", "strain_energy"] + [f"solid_momentum_{AXES[d]}" for d in range(dim)]
                 + ["angular_momentum", "herr_max", "herr_mean", "n_f1st_fallback"])
    if solid and fluid:
        cols += ([f"fsi_force_{AXES[d]}" for d in range(dim)] + ["min_fs_distance"]
                 + [f"min_fs_{AXES[d]}" for d in range(dim)])
    for p in probes:
        cols += [f"{p}_{AXES[d]}" for d in range(dim)]
    return cols


def local_sums(store, gvec, rho0, bodies=None, probe_gids=()) -> dict:
    n = store.n_owned
    f = store.ptype[:n] == FLUID
    m = store.m[:n][f]
    v = store.v[:n][f]
    x = store.x[:n][f]
    v2 = (v * v).sum(axis=1)
    out = {
        "n_fluid": int(f.sum()),
        "mass_fluid": float(m.sum()),
        "momentum": (m[:, None] * v).sum(axis=0),
        "kinetic_energy": float(0.5 * (m * v2).sum()),
        "potential_energy": float(-(m * (x @ np.asarray(gvec))).sum()),
        "max_speed": float(np.sqrt(v2.max())) if v2.size else 0.0,
        "max_density_error": float(np.abs(store.rho[:n][f] / rho0 - 1.0).max()) if m.size else 0.0,
    }
    if bodies:
        e = bodies.energies(store)
        out.update(solid_kinetic_energy=e["kinetic"], strain_energy=e["strain"], solid_momentum=e["momentum"],
                   angular_momentum=e["angular"], max_herr=e["herr_max"], herr_sum=e["herr_sum"], herr_n=e["n"])
    for k, g in enumerate(probe_gids):
        hit = np.flatnonzero(store.gid[:n] == g)
        out[f"probe{k}"] = store.x[hit[0]].copy() if hit.size else np.zeros(store.dim)
    return out


def reduce(comm, s: dict) -> dict:
    out = {}
    for k, v in s.items():
        if k.startswith("max_"):
            out[k] = comm.allreduce_max(v)
        elif isinstance(v, np.ndarray):
            out[k] = np.asarray(comm.allreduce_sum(v))
        else:
            out[k] = comm.allreduce_sum(v)
    return out


class DiagnosticsWriter:
    """Rank 0 appends rows; on restart rows after the restart step are dropped first."""

    def __init__(self, path: str, dim: int, rank: int, restart_step: int | None, solid: bool = False, probes=(),
                 fluid: bool = False):
        self.path, self.dim, self.rank = path, dim, rank
        self.solid, self.nprobes, self.fluid = solid, len(probes), fluid
        self.cols = columns(dim, solid, probes, fluid)
        if rank != 0:
            return
        if restart_step is not None and os.path.exists(path):
            with open(path, newline="") as f:
                rows = list(csv.reader(f))
            keep = [r for r in rows[1:] if r and int(r[0]) <= restart_step]
            if rows and rows[0] != self.cols:
                # a run begun by another parsph version: its rows under this version's columns, by
                # name, with nan where it had no such column (columns it had and this one lacks go)
                col = {c: k for k, c in enumerate(rows[0])}
                keep = [[r[col[c]] if c in col and col[c] < len(r) else "nan" for c in self.cols] for r in keep]
            with open(path, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(self.cols)
                w.writerows(keep)
        else:
            with open(path, "w", newline="") as f:
                csv.writer(f).writerow(self.cols)

    def write(self, step, time, dt, s: dict, n_fallback: int = 0) -> None:
        if self.rank != 0:
            return
        row = [step, repr(float(time)), repr(float(dt)), s["n_fluid"], repr(s["mass_fluid"])]
        row += [repr(float(c)) for c in s["momentum"]]
        row += [repr(s[k]) for k in ("kinetic_energy", "potential_energy", "max_speed", "max_density_error")]
        if self.fluid:
            row += [repr(float(np.sqrt(s["div2_sum"] / s["div_n"])) if s["div_n"] else "nan")]
            row += [repr(float(np.sqrt(s["pnoise2_sum"] / s["div_n"])) if s["div_n"] else "nan")]
            row += [int(s.get("n_outflow", 0)), int(s.get("n_stray", 0)), int(s.get("n_guarded", 0))]
        if self.solid:
            row += [repr(s["solid_kinetic_energy"]), repr(s["strain_energy"])]
            row += [repr(float(c)) for c in s["solid_momentum"]]
            row += [repr(s["angular_momentum"]), repr(s["max_herr"]),
                    repr(s["herr_sum"] / max(s["herr_n"], 1)), n_fallback]
        if self.solid and self.fluid:
            row += [repr(float(c)) for c in s["fsi_force"]] + [repr(float(s["min_fs_distance"]))]
            row += [repr(float(c)) for c in s["min_fs_position"]]
        for k in range(self.nprobes):
            row += [repr(float(c)) for c in s[f"probe{k}"]]
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerow(row)
