"""The case schema: every key a case file may hold, its default, unit, range and help text.

Frozen dataclasses read by the strict loader (``parsph.config.load``). ``parsph defaults``
prints this schema as a commented reference case. Cross-checks that involve several keys live
in each section's ``check()``; they return ``(dotted path, message)`` pairs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Optional

from parsph.config.fields import param


def _vec_errors(path: str, v, dim: int) -> list[tuple[str, str]]:
    if v is not None and len(v) != dim:
        return [(path, f"expected {dim} components for a {dim}D case, got {len(v)}")]
    return []


def _box_errors(lo, hi, dim, dp=None, what="box") -> list[tuple[str, str]]:
    errs = _vec_errors("lo", lo, dim) + _vec_errors("hi", hi, dim)
    if errs:
        return errs
    for d in range(dim):
        if not hi[d] > lo[d]:
            errs.append(("hi", f"hi[{d}] = {hi[d]} must be larger than lo[{d}] = {lo[d]}"))
        elif dp is not None and hi[d] - lo[d] < dp:
            errs.append(("hi", f"the {what} is {hi[d] - lo[d]:g} m along axis {d}, smaller than dp = {dp:g} m"))
    return errs


def default_gravity(dim: int) -> tuple[float, ...]:
    """The gravity of a case without a ``gravity`` key: -9.81 m/s^2 along the last (vertical) axis."""
    return (0.0,) * (dim - 1) + (-9.81,)


@dataclass(frozen=True)
class CaseInfo:
    name: str = param(required=True, example="my_case", help="case name; default output folder is out/<name>")
    description: str = param("", help="one line: what the case checks")


@dataclass(frozen=True)
class Particles:
    dp: float = param(required=True, example=0.01, unit="m", min=0.0, min_exclusive=True,
                      help="initial particle spacing")
    h_over_dp: float = param(2.0, min=1.0, max=4.0, help="smoothing length over dp (kernel support is 2h)")
    skin: float = param(0.1, min=0.0, max=1.0, help="neighbour-list skin as a fraction of the support 2h; "
                        "the list is rebuilt when a particle moved more than skin*h since the last build")


@dataclass(frozen=True)
class Fluid:
    rho0: float = param(1000.0, unit="kg/m^3", min=0.0, min_exclusive=True, help="reference density")
    sound_speed: Optional[float] = param(None, unit="m/s", min=0.0, min_exclusive=True,
                                         help="numerical sound speed c_f; default sound_speed_factor * u_ref")
    u_ref: Optional[float] = param(None, unit="m/s", min=0.0, min_exclusive=True, example=2.0,
                                   help="largest expected flow speed (e.g. sqrt(2 g H)); used when sound_speed is not given")
    sound_speed_factor: float = param(10.0, min=1.0, help="c_f = factor * u_ref (>= 10 keeps density variations near 1 %)")
    viscosity: Literal["laminar", "artificial", "none"] = param("laminar", help="viscous term")
    nu: float = param(1.0e-6, unit="m^2/s", min=0.0, help="kinematic viscosity of the laminar term")
    alpha: float = param(0.01, min=0.0, max=1.0, help="Monaghan artificial viscosity coefficient (viscosity: artificial)")
    diffusion: Literal["fourtakas", "molteni", "none"] = param("fourtakas", help="delta-SPH density diffusion form")
    delta: float = param(0.1, min=0.0, max=1.0, help="density diffusion coefficient")
    vem: bool = param(False, help="velocity-divergence error mitigation (Khayyer et al. 2023), with its pressure "
                      "switch F(p_i, p_j) on the main pressure term for inner particles under tension")
    hpdc: bool = param(False, help="hyperbolic/parabolic divergence cleaning (Fourtakas et al. 2025): a scalar psi "
                       "advected with the fluid, d psi/dt = -c_f^2 div u - psi/tau")
    hpdc_kp: float = param(1.0, min=0.0, help="HPDC K_p of the decay rate 1/tau = max(c_f, K_p sqrt(|p|/rho))/h")
    surface_threshold: Optional[float] = param(None, min=0.0, help="free-surface detection: div r below this marks "
                                               "a surface particle (default 1.5 in 2D, 2.4 in 3D; Lee et al. 2008)")

    @property
    def c0(self) -> float | None:
        """The numerical sound speed, or None when neither sound_speed nor u_ref is given."""
        if self.sound_speed is not None:
            return self.sound_speed
        return self.sound_speed_factor * self.u_ref if self.u_ref is not None else None


@dataclass(frozen=True)
class FluidBlock:
    name: str = param("fluid", help="label of the block")
    lo: tuple[float, ...] = param(required=True, example=(0.0, 0.0), unit="m", help="lower corner")
    hi: tuple[float, ...] = param(required=True, example=(1.0, 1.0), unit="m", help="upper corner")
    hydrostatic: bool = param(True, help="start at rest under gravity: the hydrostatic density, the column compressed to match it (generate.hydrostatic_column)")


@dataclass(frozen=True)
class Tank:
    name: str = param("tank", help="label of the tank")
    lo: tuple[float, ...] = param(required=True, example=(0.0, 0.0), unit="m", help="inner lower corner (the floor and left wall faces)")
    hi: tuple[float, ...] = param(required=True, example=(1.0, 1.0), unit="m", help="inner upper corner")
    layers: Optional[int] = param(None, min=1, help="wall layers; default ceil(2h/dp), the full kernel support")
    open_top: bool = param(True, help="leave the top of the tank open")


@dataclass(frozen=True)
class WallBox:
    name: str = param("obstacle", help="label of the box")
    lo: tuple[float, ...] = param(required=True, example=(0.0, 0.0), unit="m", help="lower corner")
    hi: tuple[float, ...] = param(required=True, example=(0.1, 0.1), unit="m", help="upper corner")


@dataclass(frozen=True)
class SeriesFile:
    path: str = param(required=True, example="reference/rolling_tank_roll_angle.csv",
                      help="CSV file (relative to the case file); linear interpolation, held beyond its ends")
    time_column: str = param("0", help="time column: a header name or a 0-based index")
    value_column: str = param("1", help="value column: a header name or a 0-based index")
    window: Optional[float] = param(None, unit="s", min=0.0, min_exclusive=True,
                                    help="running-mean window of the acceleration (measured data: its second "
                                    "differences are mostly noise)")


@dataclass(frozen=True)
class WallMotion:
    group: str = param(required=True, example="tank", help="name of the tank or wall box that moves")
    kind: Literal["rotation", "translation"] = param(required=True, example="rotation", help="rigid motion")
    angle: Optional[str] = param(None, example="3.94 * sin(2 * pi * t / 1.214)",
                                 help="rotation: angle theta(t), a formula in t (numbers, t, + - * / **, math "
                                 "functions), counter-clockwise positive in 2D")
    displacement: Optional[tuple[str, ...]] = param(None, help="translation: one formula in t per component (m), "
                                                    "e.g. ['0', '0.1 * t']")
    series: Optional[SeriesFile] = param(None, help="the angle (rotation) or the displacement along series_axis "
                                         "(translation) from a CSV time series instead of a formula")
    series_axis: Optional[int] = param(None, min=0, max=2, help="translation from a series: the moving axis "
                                       "(default the vertical)")
    unit: Literal["deg", "rad"] = param("rad", help="unit of the rotation angle")
    center: Optional[tuple[float, ...]] = param(None, unit="m", example=(0.5, 0.0), help="rotation centre")
    axis: Optional[tuple[float, ...]] = param(None, help="rotation axis (3D; 2D: (0, 0, -1) turns clockwise)")
    start: float = param(0.0, unit="s", help="the motion's clock starts here (rest before)")
    until: Optional[float] = param(None, unit="s", help="the group is removed after this time (e.g. a lifted gate)")


@dataclass(frozen=True)
class Walls:
    slip: Literal["no_slip", "free_slip"] = param("no_slip", help="wall condition of the viscous term")
    pressure_clip: Literal["accelerating", "all", "none"] = param(
        "accelerating", help="clip the extrapolated wall pressure at 0 (no fluid-wall suction): accelerating: where "
        "the wall particle's prescribed acceleration is non-zero (a lifted gate, a rolling tank; Adami's (g - a_w) "
        "term pulls the fluid into a wall accelerating along itself); all: every wall and structure particle; "
        "none: Adami's form everywhere")
    suction: Literal["structures", "none", "allow"] = param(
        "structures", help="pressure term of fluid-boundary pairs: structures: max(p_f + p_w, 0) at structure "
        "particles, which push but never pull on the fluid (tensile pressures, mostly the tensile instability, "
        "pulled fluid into thin plates at impacts), Adami's p_f + p_w at walls; none: max(p_f + p_w, 0) at walls "
        "too; allow: Adami's p_f + p_w everywhere")
    contact_radius: float = param(0.75, min=0.0, max=1.0, max_exclusive=True, unit="dp",
                                  help="range r_c of the fluid-wall contact force, in particle spacings; below the "
                                  "lattice spacing, so fluid at rest on a wall never feels it (parsph.fluid.wcsph, "
                                  "'Contact with walls')")
    contact_stiffness: float = param(0.0, min=0.0, help="kappa of the fluid-wall contact force kappa c_f^2 / r_c "
                                     "(1 - r/r_c)^2 on a fluid particle within r_c of a wall particle, the thin-plate "
                                     "contact force (fsi.contact_stiffness) at walls; experimental, measured in "
                                     "parsph.fluid.wcsph ('Contact with walls'). 0 (the default) switches it off")
    continuity: Literal["floors", "faces", "wall"] = param(
        "floors", help="velocity of a tank's wall particles in the fluid's continuity sum (and the velocity "
        "divergence of VEM and HPDC): floors: at particles behind the floor (or a closed top) of a fixed tank, the "
        "wall's velocity with its normal component mirrored, 2 v_w.n - <v_f>.n from the Adami ghost velocity, so "
        "fluid approaching the floor is compressed as by a mirrored ghost fluid and a low-pressure film (a dam-break "
        "front) is kept out of it; faces: the same at every face (side walls too); wall: the wall's own velocity "
        "everywhere (Adami 2012). Edges, corners, wall boxes, clamp walls and moving tanks always use the wall's "
        "velocity. parsph.boundary.walls, 'Impermeable tank faces', has the measurements")
    guard: Literal["none", "reflect"] = param(
        "none", help="reflect: a fluid particle behind a fixed tank's inner face (by at most half the wall's "
        "thickness) is mirrored back across it at the end of each fluid step, its velocity into the wall removed "
        "(an inelastic collision with the face; fluid that slipped between the wall's first rows is not pushed out "
        "by Adami's pressure). Off by default; cases/dam_break_elastic_plate_3d.yaml sets it (without it fluid "
        "films leak into that tank's side and end walls): parsph.boundary.guard")
    tanks: tuple[Tank, ...] = param((), help="tanks: wall layers around an inner box")
    boxes: tuple[WallBox, ...] = param((), help="boxes filled with wall particles")
    motions: tuple[WallMotion, ...] = param((), help="prescribed rigid motions of tanks or wall boxes")


@dataclass(frozen=True)
class Material:
    model: Literal["saint_venant_kirchhoff", "neo_hookean"] = param("saint_venant_kirchhoff", help="constitutive model (plane strain in 2D)")
    rho0: float = param(required=True, example=1000.0, unit="kg/m^3", min=0.0, min_exclusive=True, help="reference density")
    E: float = param(required=True, example=2.0e6, unit="Pa", min=0.0, min_exclusive=True, help="Young's modulus")
    nu: float = param(required=True, example=0.3, min=-1.0, max=0.5, max_exclusive=True, help="Poisson's ratio")


@dataclass(frozen=True)
class Region:
    lo: tuple[float, ...] = param(required=True, example=(0.0, 0.0), unit="m", help="lower corner")
    hi: tuple[float, ...] = param(required=True, example=(0.1, 0.1), unit="m", help="upper corner")


@dataclass(frozen=True)
class InitialVelocity:
    kind: Literal["none", "uniform", "rotation", "cantilever_mode"] = param(
        "none", help="uniform: v = value; rotation: v = omega x (x - center) (2D: about z); cantilever_mode: "
        "v_vertical(s) = vf c_K f(s)/f(length), s = x_axis - root, the first bending mode of VALIDATION.md case 2")
    value: Optional[tuple[float, ...]] = param(None, unit="m/s", help="velocity of kind uniform")
    omega: float = param(0.0, unit="rad/s", help="angular velocity of kind rotation (about z)")
    center: Optional[tuple[float, ...]] = param(None, unit="m", help="rotation centre (default: the block centre)")
    vf: float = param(0.0, help="amplitude factor V_f of kind cantilever_mode (v_max = V_f c_K)")
    root: float = param(0.0, unit="m", help="cantilever_mode: coordinate of the clamped root along axis")
    length: float = param(0.0, unit="m", help="cantilever_mode: free length L")
    axis: int = param(0, min=0, max=2, help="cantilever_mode: axis along the plate")


@dataclass(frozen=True)
class Hourglass:
    kind: Literal["none", "constant", "dynamic"] = param("dynamic", help="hourglass control: none, constant "
                                                        "coefficient (Ganzenmueller 2015) or DHGC (dynamic)")
    alpha: float = param(5.0, min=0.0, help="coefficient of kind constant")


@dataclass(frozen=True)
class Structure:
    name: str = param("structure", help="label of the body")
    lo: tuple[float, ...] = param(required=True, example=(0.0, 0.0), unit="m", help="lower corner of the lattice block")
    hi: tuple[float, ...] = param(required=True, example=(0.2, 0.02), unit="m", help="upper corner of the lattice block")
    material: Material = param(factory=Material, help="material")
    clamps: tuple[Region, ...] = param((), help="regions whose particles are held fixed (e.g. a plate root in its base)")
    clamp_nodes: Literal["fill", "face", "mirror"] = param("fill", help="fill: the lattice particles inside a clamp box are held "
                                                 "fixed; face: one layer of fixed nodes on the clamp face instead "
                                                 "(u = 0 where it holds; about half the clamp error of fill on a "
                                                 "cantilever, see parsph.particles.generate.structure_points); "
                                                 "mirror: fill's particles, those within two kernel supports of the "
                                                 "clamp face moved as the odd mirror image of the free part "
                                                 "(u(X_g) = -u(X_m), parsph.solid.bodies; about second order; not "
                                                 "with clamped_to). "
                                                 "face and mirror need each clamp to cut the block with one face on a cell "
                                                 "boundary of the lattice. With fluid in the case, the clamp base "
                                                 "becomes the wall block '<name>_clamp' for the fluid: for fill and mirror, the "
                                                 "rest of the clamp boxes (outside the block, tank walls and wall "
                                                 "boxes), for face the block's clamped part (generate.clamp_walls)")
    clamped_to: Optional[str] = param(None, example="tank", help="a moving wall group (walls.motions[k].group) that "
                                      "carries the clamped particles: they follow its rigid motion (a plate "
                                      "mounted in a rolling tank). Default: the clamps are fixed in space")
    initial_velocity: InitialVelocity = param(factory=InitialVelocity, help="initial velocity field")
    preset: Literal["enhanced", "original"] = param("enhanced", help="enhanced: F2nd + DHGC + RS (Zhan, Luo & Khayyer "
                                                     "2025); original: F1st, no hourglass control, no RS. "
                                                     "gradient/hourglass/riemann override single parts")
    gradient: Optional[Literal["f1st", "f2nd"]] = param(None, help="deformation gradient (default from preset)")
    hourglass: Optional[Hourglass] = param(None, help="hourglass control (default from preset)")
    riemann: Optional[bool] = param(None, help="Riemann stabilisation RS (default from preset)")
    thin: Optional[bool] = param(None, help="thin-plate treatment for the fluid (parsph.fsi.thin): fluid pairs "
                                 "across the plate are culled, each side sees its own extrapolated pressure and a "
                                 "complete boundary. Default (null): on when the block's smallest extent is below "
                                 "the kernel support 2h; the plate normal is that smallest extent's axis")

    @property
    def scheme(self) -> tuple[str, str, float, bool]:
        """(gradient, hourglass kind, alpha, riemann) after applying the preset."""
        enh = self.preset == "enhanced"
        g = self.gradient or ("f2nd" if enh else "f1st")
        hg = self.hourglass or Hourglass(kind="dynamic" if enh else "none")
        rs = self.riemann if self.riemann is not None else enh
        return g, hg.kind, hg.alpha, rs


@dataclass(frozen=True)
class Fsi:
    subcycling: bool = param(True, help="multi-rate stepping: the structures sub-cycle inside each fluid step with "
                             "their own time step, holding the fluid force; the fluid sees the structures' velocity "
                             "averaged over the step (false: one common time step for fluid and structures)")
    max_substeps: int = param(2000, min=1, help="a fluid step that would need more structure sub-steps stops the run "
                              "with a message (a guard against a mistyped modulus)")
    added_mass_limit: float = param(0.05, min=0.0, help="sub-cycling only: the fluid step is at most this times "
                                    "mu / (rho_f c_f), mu = rho_s T the mass per area of the lightest structure "
                                    "(T its block's smallest extent), while fluid touches a structure; the held fluid force then stays stable on "
                                    "light plates (measured on a 4.4 kg/m^2 plate in oil: stable at 0.063, growing "
                                    "oscillation at 0.084 and above, both at dp = 0.004). 0 switches the limit off")
    interface_limit: float = param(0.045, min=0.0, help="sub-cycling only, with added_mass_limit: the fluid step is "
                                   "also at most this over omega_i = c_f sqrt(rho_f / (mu dp)), the frequency of the "
                                   "plate on the fluid's kernel-scale layer, which grows as dp shrinks. Measured on case "
                                   "3's plate: a 1446 Hz ringing grew at omega_i dt = 0.078 (dp = 0.002, added_mass_limit "
                                   "0.05) and decayed at 0.054; 0.069 and below stayed stable at dp = 0.004. 0 switches it off")
    contact_radius: float = param(0.75, min=0.0, max=1.0, max_exclusive=True, unit="dp",
                                  help="thin plates: range r_c of the fluid-plate contact force, in particle "
                                  "spacings; below the lattice spacing, so fluid at rest beside a plate never feels it "
                                  "(parsph.fluid.wcsph, 'Contact with thin plates')")
    contact_stiffness: float = param(0.1, min=0.0, help="thin plates: kappa of the contact force kappa c_f^2 / r_c "
                                     "(1 - r/r_c)^2 on a fluid particle within r_c of a plate particle (the plate gets "
                                     "the opposite); its barrier kappa c_f^2 / 3 stops a particle up to 0.26 c_f at "
                                     "0.1. It keeps zero-pressure fluid (free surfaces, splashes) out of plates two "
                                     "particles thick. 0 switches it off")
    structure_acceleration: bool = param(False, help="use the structure's mean acceleration over the previous step in "
                                         "the (g - a) term of the wall pressure extrapolation of structure particles. "
                                         "Off by default: the one-step lag makes it an explicit feedback that drives "
                                         "light plates unstable (the added-mass instability; measured on case 3's "
                                         "4 mm plate: diverged within 2 ms with it, stable without)")


@dataclass(frozen=True)
class Domain:
    lo: Optional[tuple[float, ...]] = param(None, unit="m", help="lower corner of the domain; default: "
                                            "bounding box of all particles, extended by 10 % on each side")
    hi: Optional[tuple[float, ...]] = param(None, unit="m", help="upper corner of the domain (a particle "
                                            "leaving the domain stops the run); default as lo, extended by 100 % upwards")


@dataclass(frozen=True)
class Time:
    end: float = param(required=True, example=1.0, unit="s", min=0.0, min_exclusive=True, help="end time")
    cfl: float = param(0.2, min=0.0, max=1.0, min_exclusive=True,
                       help="Courant number of the acoustic and force limits")
    max_steps: Optional[int] = param(None, min=1, help="stop after this many steps (exit code 75: incomplete)")
    dt_max: Optional[float] = param(None, unit="s", min=0.0, min_exclusive=True, help="upper bound of the time step")
    dt_fixed: Optional[float] = param(None, unit="s", min=0.0, min_exclusive=True,
                                      help="fixed time step instead of the adaptive CFL step (for step-size studies; "
                                      "a warning is printed when it exceeds the CFL limit)")


@dataclass(frozen=True)
class Probe:
    name: str = param(required=True, example="tip", help="probe name: diagnostics.csv gets columns <name>_x, <name>_y[, <name>_z]")
    point: tuple[float, ...] = param(required=True, example=(0.2, 0.01), unit="m",
                                     help="follows the particle nearest to this point at t = 0")
    set: Literal["solid", "fluid", "wall"] = param("solid", help="particle set to pick the particle from")
    frame: Optional[str] = param(None, example="tank", help="a moving wall group (walls.motions[k].group): record "
                                 "the position in that group's own frame (its t = 0 pose), e.g. the tip of a plate "
                                 "in a rolling tank relative to the tank. Default: the global frame")


@dataclass(frozen=True)
class Output:
    snapshot_every: float = param(0.01, unit="s", min=0.0, min_exclusive=True, help="simulated time between snapshots")
    snapshot_fields: tuple[str, ...] = param(("x", "v", "rho", "p", "m", "X", "F", "stress", "vonmises", "strain", "herr", "alpha"),
                                             help="fields written to snapshots (gid and x always; structure fields for structures only)")
    checkpoint_every_steps: Optional[int] = param(None, min=1, help="write a checkpoint every N steps")
    checkpoint_every_wall: float = param(1800.0, unit="s", min=0.0, min_exclusive=True,
                                         help="write a checkpoint after this much wall-clock time")
    checkpoint_keep: int = param(2, min=1, help="checkpoints kept (older ones are deleted)")
    diagnostics_every: int = param(10, min=1, help="steps between rows of diagnostics.csv")
    probes: tuple[Probe, ...] = param((), help="particles whose position is recorded in diagnostics.csv")
    progress_every: float = param(5.0, unit="s", min=0.0, help="wall-clock seconds between progress lines (0: every step)")

    def check(self):
        from parsph.particles.fields import FIELDS

        errs = []
        for k, f in enumerate(self.snapshot_fields):
            if f not in FIELDS or "output" not in FIELDS[f].roles:
                import difflib

                ok = [n for n, fl in FIELDS.items() if "output" in fl.roles]
                near = difflib.get_close_matches(f, ok, 1)
                hint = f"; did you mean '{near[0]}'?" if near else f"; choose from {', '.join(ok)}"
                errs.append((f"snapshot_fields[{k}]", f"unknown field '{f}'{hint}"))
        return errs


@dataclass(frozen=True)
class Health:
    every: int = param(50, min=1, help="steps between health checks (non-finite values, negative density, particles outside the domain)")
    max_speed_factor: float = param(1.0, min=0.0, min_exclusive=True,
                                    help="a fluid speed above this factor times the sound speed is reported as unstable")
    outflow: Literal["remove", "stop"] = param(
        "remove", help="fluid particles that leave the domain box (a splash over an open tank's wall): removed at the "
        "next step start, each removal logged and counted (diagnostics column n_outflow), or the run stops")
    max_outflow: float = param(0.01, min=0.0, max=1.0,
                               help="the run stops when more than this fraction of the fluid particles has left the "
                               "domain (a leaking wall rather than a splash)")
    stray: Literal["remove", "stop"] = param(
        "remove", help="fluid particles faster than max_speed_factor x the sound speed, or with a density more than "
        "stray_density from rho0, while few (a particle that tunnelled into a wall and was shot out of it, or sits "
        "alone in a void): removed at the next step start, each removal logged and counted (diagnostics column "
        "n_stray), or the run stops as unstable at the first")
    stray_density: float = param(0.3, min=0.0, min_exclusive=True,
                                 help="a fluid density outside (1 +- this) rho0 marks a stray (DualSPHysics's RhopOut "
                                 "range 700-1300 kg/m^3 for water is the same 30 %); weakly compressible flow "
                                 "stays within a few per cent")
    max_stray: float = param(0.0005, min=0.0, max=1.0,
                             help="the run stops as unstable when more than this fraction of the fluid particles has "
                             "been removed as strays (an instability, not a stray)")


@dataclass(frozen=True)
class Run:
    backend: Literal["cpu", "cuda"] = param("cpu", help="compute backend")
    threads: Optional[int] = param(None, min=1, help="Numba threads per rank (default NUMBA_NUM_THREADS)")


@dataclass(frozen=True)
class Parallel:
    axis: Optional[int] = param(None, min=0, max=2, help="slab axis; default the longest axis of the domain")
    balance: Literal["time", "count"] = param(
        "time", help="what the slab cuts balance: time = each rank's measured compute time (waits for other ranks "
        "excluded), checked every balance_every steps; count = the particle cost (wall_cost), checked at every "
        "neighbour-list build. Results are bitwise the same either way: only the speed differs")
    balance_every: int = param(50, min=1, help="steps over which the time-based balance measures before it decides")
    imbalance: float = param(1.1, min=1.0, help="rebalance the slabs when max / mean over the ranks (compute time, or "
                             "particle cost with balance = count) exceeds this")
    wall_cost: float = param(0.3, min=0.0, help="cost of a wall particle relative to a fluid particle in the balance")
    writer: Literal["auto", "gather", "virtual", "mpio"] = param(
        "auto", help="HDF5 writer: mpio (one shared file, needs h5py built with MPI), virtual (per-rank files and "
        "a virtual-dataset master), gather (rank 0 writes; for debugging); auto = mpio if available, else virtual")


def _criteria_errors(criteria, dp) -> list[tuple[str, str]]:
    """report.criteria checked as 'parsph-post report' will check them (parsph_post.criteria), so
    that a typo fails before the run, not after it; nothing where parsph_post is not installed."""
    if not criteria:
        return []
    try:
        from parsph_post.criteria import check_criteria
        from parsph_post.reader import PostError
    except ImportError:  # a separate package: the report checks them when it runs
        return []
    try:
        check_criteria([dict(c) if isinstance(c, dict) else c for c in criteria], dp=dp)
    except PostError as e:
        return [("report.criteria", m.strip()) for m in str(e).splitlines()[1:]] or [("report.criteria", str(e))]
    return []


@dataclass(frozen=True)
class Report:
    criteria: tuple[dict, ...] = param((), help="pass criteria evaluated by 'parsph-post report' "
                                       "(each a mapping with name, kind and the kind's parameters; see postproc/README.md)")


@dataclass(frozen=True)
class Case:
    case: CaseInfo = param(factory=CaseInfo, help="identification")
    dim: int = param(2, choices=(2, 3), help="spatial dimension")
    gravity: Optional[tuple[float, ...]] = param(None, unit="m/s^2", help="gravity vector; default (null): -9.81 "
                                                 "m/s^2 along the last (vertical) axis, [0.0, -9.81] in 2D and "
                                                 "[0.0, 0.0, -9.81] in 3D")
    particles: Particles = param(factory=Particles, help="resolution")
    fluid: Fluid = param(factory=Fluid, help="fluid properties and scheme")
    fluid_blocks: tuple[FluidBlock, ...] = param((), help="boxes filled with fluid particles")
    walls: Walls = param(factory=Walls, help="wall boundaries")
    structures: tuple[Structure, ...] = param((), help="elastic bodies (Total Lagrangian SPH)")
    fsi: Fsi = param(factory=Fsi, help="fluid-structure coupling and multi-rate time stepping")
    domain: Domain = param(factory=Domain, help="simulation domain")
    time: Time = param(factory=Time, help="time integration")
    output: Output = param(factory=Output, help="snapshots, checkpoints, diagnostics, progress")
    health: Health = param(factory=Health, help="run-time health checks")
    run: Run = param(factory=Run, help="execution")
    parallel: Parallel = param(factory=Parallel, help="domain decomposition over MPI ranks and parallel output")
    report: Report = param(factory=Report, help="pass criteria for 'parsph-post report'")

    def advisories(self) -> list[str]:
        """Valid but known-bad model combinations: ``parsph check`` and the run print each as a warning."""
        out = self._snapped_boxes()
        for k, b in enumerate(self.structures):
            _, hg, alpha, rs = b.scheme
            if hg != "none" and not rs:
                out.append(
                    f"structures[{k}] ('{b.name}'): hourglass control ({hg}) without Riemann stabilisation is "
                    f"unstable. Ganzenmueller's hourglass force is not the gradient of an energy: its linearised "
                    f"stiffness is non-symmetric and has growing (flutter) modes whatever the time step. On case "
                    f"2's cantilever at H/dp = 10 they grow at 185 /s with alpha = 5 and the run blows up by "
                    f"t = 0.02-0.07 s (constant or DHGC); RS damps them. Keep riemann: true (the enhanced preset).")
        # a clamp that touches a moving wall group but is not carried by it stays fixed in space
        # (case 3's plate did so until 2026-12-14, its tank rolling around it)
        from parsph.particles import generate  # numpy-only module, imported where needed

        dp = self.particles.dp
        # (outer box, inner box or None) of each wall group: a tank's walls are its layers only
        boxes = {b.name: ((b.lo, b.hi), None) for b in self.walls.boxes}
        for t in self.walls.tanks:
            lo, hi_in, olo, ohi = generate.tank_boxes(t.lo, t.hi, dp, self.tank_layers(t), t.open_top, self.up_axis)
            boxes[t.name] = ((olo, ohi), (lo, hi_in))
        for k, b in enumerate(self.structures):
            if b.clamped_to is not None:
                continue
            for mo in self.walls.motions:
                if mo.group not in boxes:
                    continue
                (glo, ghi), inner = boxes[mo.group]
                dim = len(b.lo)
                touch = False
                for r in b.clamps:  # the clamped part of the block against the group's walls
                    lo = [max(b.lo[d], r.lo[d]) for d in range(dim)]
                    hi = [min(b.hi[d], r.hi[d]) for d in range(dim)]
                    meets = all(max(lo[d], glo[d]) < min(hi[d], ghi[d]) for d in range(dim))
                    within = inner is not None and all(inner[0][d] <= lo[d] and hi[d] <= inner[1][d] for d in range(dim))
                    touch |= meets and not within
                if touch:
                    out.append(f"structures[{k}] ('{b.name}'): a clamp lies in the moving wall group "
                               f"'{mo.group}' but is not carried by it, so it stays fixed in space while the group "
                               f"moves; if the structure is mounted there, set structures[{k}].clamped_to: {mo.group}")
        return out

    def _snapped_boxes(self) -> list[str]:
        """One line per box (fluid block, tank, wall box, structure) whose extent along an axis is
        not a whole number of particle spacings: particles.generate fills round((hi - lo) / dp)
        layers from lo, so the particles cover another box than the one written (the 3D tank's
        0.5 m floor is 0.48 m at dp = 0.04), and silently."""
        from parsph.particles import generate  # numpy-only module, imported where needed

        dp = self.particles.dp
        out = []
        boxes = ([(f"fluid_blocks[{k}]", b) for k, b in enumerate(self.fluid_blocks)]
                 + [(f"walls.tanks[{k}]", b) for k, b in enumerate(self.walls.tanks)]
                 + [(f"walls.boxes[{k}]", b) for k, b in enumerate(self.walls.boxes)]
                 + [(f"structures[{k}]", b) for k, b in enumerate(self.structures)])
        for path, b in boxes:
            snapped = []
            counts = generate.lattice_counts(b.lo, b.hi, dp)  # the layers the lattice fills
            for d in range(len(b.lo)):
                n = (b.hi[d] - b.lo[d]) / dp
                if abs(n - counts[d]) > 1e-6:
                    snapped.append(f"axis {d}: {b.hi[d] - b.lo[d]:g} m = {n:.4g} dp, filled with {counts[d]} layers, "
                                   f"hi -> {b.lo[d] + counts[d] * dp:g}")
            if snapped:
                out.append(f"{path} ('{b.name}'): its extent is not a whole number of particle spacings at dp = "
                           f"{dp:g}, so its particles cover a box snapped to the lattice ({'; '.join(snapped)}); "
                           f"choose dp or the box so that (hi - lo) / dp is whole")
        return out

    def __post_init__(self):
        # the default gravity follows dim: -9.81 m/s^2 along the vertical (last) axis
        if self.gravity is None:
            object.__setattr__(self, "gravity", default_gravity(self.dim))

    def check(self):
        dim = self.dim
        dp = self.particles.dp
        errs = _vec_errors("gravity", self.gravity, dim)
        if not self.fluid_blocks and not self.walls.tanks and not self.walls.boxes and not self.structures:
            errs.append(("fluid_blocks", "the case has no particles: add fluid_blocks, walls or structures"))
        for k, b in enumerate(self.structures):
            box = _box_errors(b.lo, b.hi, dim, dp, "structure")
            errs += [(f"structures[{k}].{p}", m) for p, m in box]
            for d in range(dim if not box else 0):
                layers = round((b.hi[d] - b.lo[d]) / dp)  # as particles.generate.lattice_counts
                if layers < 2:
                    errs.append((f"structures[{k}].hi", f"structure '{b.name}' is {layers} particle layer thick "
                                 f"along axis {d} at dp = {dp:g}; Total Lagrangian SPH needs at least 2 (one layer "
                                 f"makes its correction matrix singular): use particles.dp <= "
                                 f"{(b.hi[d] - b.lo[d]) / 2:g}"))
            clamp_errs = [(f"structures[{k}].clamps[{c}].{p}", m)
                          for c, r in enumerate(b.clamps) for p, m in _box_errors(r.lo, r.hi, dim)]
            errs += clamp_errs
            if b.clamp_nodes in ("face", "mirror") and not box and not clamp_errs:
                from parsph.particles import generate  # numpy-only module, imported where needed

                if not b.clamps:
                    errs.append((f"structures[{k}].clamp_nodes", f"{b.clamp_nodes} needs at least one clamp"))
                try:
                    generate.clamp_faces(b.lo, b.hi, b.clamps, dp)
                except generate.ClampFaceError as e:
                    errs.append((f"structures[{k}].clamps[{e.clamp}]", e.reason.replace("clamp_nodes: face", f"clamp_nodes: {b.clamp_nodes}")))
                else:
                    if b.clamp_nodes == "mirror":
                        errs += [(f"structures[{k}].clamp_nodes", m)
                                 for m in generate.mirror_band_errors(b, dp, generate.MIRROR_BAND_H * self.h)]
            if b.clamp_nodes == "mirror":
                if b.clamped_to is not None:
                    errs.append((f"structures[{k}].clamp_nodes", "mirror clamps are fixed in space: not with clamped_to "
                                 "(use fill or face for a clamp that a moving wall group carries)"))
            iv = b.initial_velocity
            if iv.kind == "uniform":
                errs += _vec_errors(f"structures[{k}].initial_velocity.value", iv.value, dim)
                if iv.value is None:
                    errs.append((f"structures[{k}].initial_velocity.value", "kind uniform needs a value"))
            if iv.kind == "cantilever_mode" and not iv.length > 0:
                errs.append((f"structures[{k}].initial_velocity.length", "kind cantilever_mode needs the free length"))
            if iv.center is not None:
                errs += _vec_errors(f"structures[{k}].initial_velocity.center", iv.center, dim)
        if self.fluid_blocks and self.fluid.c0 is None:
            errs.append(("fluid.sound_speed", "give fluid.sound_speed or fluid.u_ref (the sound speed is "
                         "sound_speed_factor * u_ref)"))
        for k, b in enumerate(self.fluid_blocks):
            errs += [(f"fluid_blocks[{k}].{p}", m) for p, m in _box_errors(b.lo, b.hi, dim, dp, "fluid block")]
        for k, t in enumerate(self.walls.tanks):
            errs += [(f"walls.tanks[{k}].{p}", m) for p, m in _box_errors(t.lo, t.hi, dim, dp, "tank")]
        for k, b in enumerate(self.walls.boxes):
            errs += [(f"walls.boxes[{k}].{p}", m) for p, m in _box_errors(b.lo, b.hi, dim, dp, "wall box")]
        groups = [t.name for t in self.walls.tanks] + [b.name for b in self.walls.boxes]
        for k, mo in enumerate(self.walls.motions):
            where = f"walls.motions[{k}]"
            if mo.group not in groups:
                errs.append((f"{where}.group", f"no tank or wall box named '{mo.group}'; known: {', '.join(groups) or 'none'}"))
            if mo.kind == "rotation":
                if (mo.angle is None) == (mo.series is None):
                    errs.append((f"{where}.angle", "a rotation needs exactly one of angle (formula) or series"))
                if mo.center is None:
                    errs.append((f"{where}.center", "a rotation needs its centre"))
                else:
                    errs += _vec_errors(f"{where}.center", mo.center, dim)
            else:
                if (mo.displacement is None) == (mo.series is None):
                    errs.append((f"{where}.displacement", "a translation needs exactly one of displacement "
                                 "(formulas) or series"))
                elif mo.displacement is not None:
                    errs += _vec_errors(f"{where}.displacement", mo.displacement, dim)
        from parsph.particles.generate import clamp_wall_name  # numpy-only module, imported where needed

        for k, b in enumerate(self.structures):
            name = clamp_wall_name(b)
            if b.clamps and self.fluid_blocks and name in groups:
                errs.append((f"structures[{k}].name", f"the clamp base's wall block is named '{name}', and a "
                             f"tank or wall box already has that name: rename one of them"))
        moving = [mo.group for mo in self.walls.motions]
        known = ", ".join(moving) or "none (walls.motions is empty)"
        for k, b in enumerate(self.structures):
            if b.clamped_to is not None:
                if b.clamped_to not in moving:
                    errs.append((f"structures[{k}].clamped_to", f"no moving wall group named '{b.clamped_to}'; "
                                 f"moving groups: {known}"))
                elif not b.clamps:
                    errs.append((f"structures[{k}].clamped_to", "the structure has no clamps to carry"))
                else:
                    until = [mo.until for mo in self.walls.motions if mo.group == b.clamped_to][0]
                    if until is not None:
                        errs.append((f"structures[{k}].clamped_to", f"group '{b.clamped_to}' is removed at "
                                     f"t = {until:g} s (walls.motions until): its clamps would be left behind"))
        for k, pr in enumerate(self.output.probes):
            if pr.frame is not None and pr.frame not in moving:
                errs.append((f"output.probes[{k}].frame", f"no moving wall group named '{pr.frame}'; moving groups: "
                             f"{known}"))
        if any("must be larger" in m or "components" in m for _, m in errs):
            return errs  # the containment checks below need well-formed boxes
        # every fluid block must sit inside some tank (when tanks exist)
        tanks = self.walls.tanks
        if tanks:
            for k, b in enumerate(self.fluid_blocks):
                inside = any(all(t.lo[d] - 1e-9 <= b.lo[d] and b.hi[d] <= t.hi[d] + 1e-9 for d in range(dim))
                             for t in tanks)
                if not inside:
                    errs.append((f"fluid_blocks[{k}]", f"fluid block {list(b.lo)}..{list(b.hi)} is not inside any tank"))
        if self.domain.lo is not None or self.domain.hi is not None:
            if self.domain.lo is None or self.domain.hi is None:
                errs.append(("domain", "give both domain.lo and domain.hi, or neither"))
            else:
                errs += [(f"domain.{p}", m) for p, m in _box_errors(self.domain.lo, self.domain.hi, dim)]
        h = self.particles.h_over_dp * dp
        c0 = self.fluid.c0
        if c0 is not None and self.fluid_blocks:
            g = math.sqrt(sum(x * x for x in self.gravity))
            depth = max(max(b.hi[d] - b.lo[d] for d in range(dim)) for b in self.fluid_blocks)
            u = math.sqrt(2.0 * g * depth)
            if g > 0 and c0 < 3.0 * u:
                errs.append(("fluid.sound_speed", f"c_f = {c0:g} m/s is below 3 sqrt(2 g H) = {3 * u:g} m/s for "
                             f"the deepest block: density errors would be far above 1 %"))
        if self.parallel.axis is not None and self.parallel.axis >= dim:
            errs.append(("parallel.axis", f"axis {self.parallel.axis} does not exist in {dim}D"))
        if self.time.dt_max is not None and self.time.dt_max <= 0:
            errs.append(("time.dt_max", "must be positive"))
        if h <= 0:
            errs.append(("particles", "h must be positive"))
        errs += _criteria_errors(self.report.criteria, dp)
        return errs

    # derived quantities (one place for each)
    @property
    def h(self) -> float:
        return self.particles.h_over_dp * self.particles.dp

    @property
    def up_axis(self) -> int:
        return self.dim - 1

    def tank_layers(self, tank: Tank) -> int:
        """Wall layers of a tank: its own ``layers``, else ceil(2h/dp), the full kernel support."""
        return tank.layers if tank.layers is not None else int(math.ceil(2.0 * self.particles.h_over_dp - 1e-9))
