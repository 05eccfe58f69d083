"""The run: owns the case, the particles, the clock, the writers and the stop conditions.

One rank is the serial case of the same code: every rank holds its owned particles followed by
ghosts (none on one rank), one global cell grid, global ids from the lattice.
"""
from __future__ import annotations

import glob
import json
import math
import os
import signal
import time

import numpy as np

from parsph import backend
from parsph.boundary import guard, walls
from parsph.config.load import ConfigError, dump_yaml, to_mapping
from parsph.fluid import divergence, eos, noise, wcsph
from parsph.fsi import coupling, thin
from parsph.io import diagnostics, layout
from parsph.io.writer import local_sets, read_state, remove_state, resolve_writer, write_state
from parsph.log import Log, Progress
from parsph.parallel.comm import SerialComm
from parsph.parallel.decompose import Slabs, cost_histogram, default_axis, particle_cost, time_factors
from parsph.parallel.exchange import Halo
from parsph.particles import generate
from parsph.particles.fields import FIELDS, FLUID, SET_NAMES, SET_TYPES, SOLID, STATE_FIELDS, WALL
from parsph.solid.bodies import SOLID_HALO_FIELDS, Bodies
from parsph.particles.store import ParticleStore
from parsph.sph import smoothing
from parsph.sph.cells import CellList
from parsph.sph.neighbours import NeighbourList
from parsph.stepping import integrator, timestep

EXIT_FINISHED, EXIT_ERROR, EXIT_CONFIG, EXIT_HEALTH, EXIT_INCOMPLETE = 0, 1, 2, 3, 75
SMALL_RANK = 5000  # owned particles below which a rank runs one Numba thread unless run.threads says otherwise


class HealthError(RuntimeError):
    """The health check found a broken state; the message says where and what."""


def generate_particles(case) -> tuple[dict, list[tuple[str, str, int, int]]]:
    """All particles of the case as {field: array} in gid order, and the block table
    (name, set, first gid, count). Deterministic: gids follow the case file's block order."""
    dim, dp = case.dim, case.particles.dp
    rho0, c0 = case.fluid.rho0, case.fluid.c0
    blocks: list[generate.Block] = []
    # fluid is not generated inside structures and wall boxes (a plate standing in the water, a
    # gate). A box off the fluid lattice leaves fluid centres between 0 and dp from its faces
    # (nearest-volume rounding: the overlap or gap is below dp/2 either way); a case that needs
    # the fluid exactly dp/2 from a face splits its fluid into blocks that end at the faces
    # (case 3). Removing centres within dp/2 instead was tried: it leaves a gap of up to 1.5 dp on
    # one side of an off-lattice plate, whose start-up ringing tripled the coarse case-3 plate load.
    def outside(x, boxes):
        for b in boxes:
            x = x[~generate.in_block(x, b.lo, b.hi)]
        return x

    for b in case.fluid_blocks:
        blocks.append(generate.Block(b.name, FLUID, outside(generate.lattice(b.lo, b.hi, dp),
                                                            list(case.structures) + list(case.walls.boxes))))
    # nor are walls: a plate root clamped in a tank's floor is the boundary there itself (both
    # overlapped in cases 3 and 5 before 2026-12-14: 8 floor particles inside the root, a doubled
    # boundary mass at the plate's foot). A face-clamped block's clamped part is not structure
    # (generate.clamp_walls): walls may stand there.
    def outside_structures(x):
        for b in case.structures:
            inside = generate.in_block(x, b.lo, b.hi)
            if b.clamp_nodes == "face":
                inside &= ~generate.clamped(x, b.clamps)
            x = x[~inside]
        return x

    for t in case.walls.tanks:
        blocks.append(generate.Block(t.name, WALL, outside_structures(
            generate.tank_walls(t.lo, t.hi, dp, case.tank_layers(t), t.open_top, case.up_axis))))
    for b in case.walls.boxes:
        blocks.append(generate.Block(b.name, WALL, outside_structures(generate.lattice(b.lo, b.hi, dp))))
    n_before_solids = len(blocks)
    for b in case.structures:
        blocks.append(generate.Block(b.name, SOLID, generate.structure_points(b, dp)))
    if case.fluid_blocks:  # the clamp bases (generate.clamp_walls), as walls for the fluid
        for b in case.structures:
            # where walls already stand (a tank's floor, a wall box), they bound the fluid already
            x = outside(generate.clamp_walls(b, dp), case.walls.boxes)
            for t in case.walls.tanks:
                x = x[~generate.in_tank_walls(x, t.lo, t.hi, dp, case.tank_layers(t), t.open_top, case.up_axis)]
            if b.clamp_nodes != "face":  # fill and mirror: the whole clamped lattice is structure
                # a clamp box is a selection region too (it may reach into the tank, around a plate
                # held rigid): the base fills only its part behind the tank walls, outside every
                # tank's interior, structure and fluid block; none without a tank or under a moving
                # tank the clamp does not move with (advisories())
                moving = {m.group for m in case.walls.motions}
                if not case.walls.tanks or (b.clamped_to is None and any(t.name in moving for t in case.walls.tanks)):
                    x = x[:0]
                else:
                    x = outside_structures(outside(x, list(case.walls.tanks) + list(case.fluid_blocks)))
            if len(x):
                blocks.append(generate.Block(generate.clamp_wall_name(b), WALL, x))
    n = sum(b.n for b in blocks)
    data = {
        "gid": np.arange(n, dtype=np.int64),
        "ptype": np.concatenate([np.full(b.n, b.ptype, np.int8) for b in blocks]) if blocks else np.zeros(0, np.int8),
        "x": np.concatenate([b.x for b in blocks]) if blocks else np.zeros((0, dim)),
        "m": np.full(n, rho0 * dp ** dim),
        "rho": np.full(n, rho0),
    }
    data["v"] = np.zeros((n, dim))
    # the reference position: a structure's reference configuration (set below), a wall's pose at
    # t = 0 (moving walls are placed at motion(X, t)); checkpointed for both
    data["X"] = np.zeros((n, dim))
    walls = data["ptype"] == WALL
    data["X"][walls] = data["x"][walls]
    data["V0"] = np.zeros(n)
    data["body"] = np.full(n, -1, np.int32)
    data["fixed"] = np.zeros(n, np.int8)
    data["nref"] = np.zeros(n, np.int32)
    data["rhos"] = np.zeros(n)
    table, off = [], 0
    for k, b in enumerate(blocks):
        table.append((b.name, SET_NAMES[b.ptype], off, b.n))
        sl = slice(off, off + b.n)
        if b.ptype == FLUID and k < len(case.fluid_blocks) and case.fluid_blocks[k].hydrostatic:
            fb = case.fluid_blocks[k]
            data["x"][sl], data["rho"][sl] = generate.hydrostatic_column(b.x, fb.lo, fb.hi, dp, rho0, c0, case.gravity)
        if b.ptype == SOLID:
            s = case.structures[k - n_before_solids]
            generate.init_structure(s, b.x, dp, case.h, {f: data[f][sl] for f in ("X", "V0", "m", "rhos", "v", "fixed", "nref")})
            data["body"][sl] = k - n_before_solids
        off += b.n
    data["vbar"] = data["v"].copy()
    # F = I in the reference state, so a snapshot before the first evaluation has zero stress
    data["F"] = np.zeros((n, dim, dim))
    data["F"][data["ptype"] == SOLID] = np.eye(dim)
    set_fluid_mass(data, rho0)
    return data, table


def set_fluid_mass(data: dict, rho0: float) -> None:
    """``mf``, the mass the fluid kernels see: m for fluid and wall particles; for structure
    particles rho0_fluid V0, so that a structure particle stands for the same fluid volume
    (m/rho = V0) as a wall particle whatever the structure's own density."""
    data["mf"] = np.where(data["ptype"] == SOLID, rho0 * data["V0"], data["m"])


def added_mass_dt(case) -> float | None:
    """The multi-rate fluid step limit while fluid touches a structure: the smaller of

        fsi.added_mass_limit * mu / (rho_f c_f)          (the acoustic impedance against the plate's inertia)
        fsi.interface_limit / omega_i,  omega_i = c_f sqrt(rho_f / (mu dp))

    mu = rho_s T of the lightest structure (T its block's smallest extent). omega_i is the frequency
    of the plate (mass mu per area) on the spring of a compressible fluid layer one particle thick
    (stiffness rho_f c_f^2 / dp per area). With the fluid force held over the fluid step that
    oscillator gains energy once omega_i dt exceeds ~0.06-0.07 (case 3's 4 mm plate rang at
    1446 Hz from t = 0.25 s on at dp = 0.002 with the first limit alone, omega_i dt = 0.078; it
    decays at 0.054, the schema's help has the measurements). The first limit is resolution-
    independent; the second shrinks as sqrt(dp), so it binds at fine resolution. Structures held
    fixed entirely (every particle in a clamp region) do not count. None without fluid, moving structures or
    limits."""
    f = case.fsi
    # a structure whose particles are all clamped (a rigid obstacle) cannot ring
    dp = case.particles.dp
    moving = [st for st in case.structures if not generate.clamped(generate.structure_points(st, dp), st.clamps).all()]
    if not (moving and case.fluid_blocks and case.fluid.c0) or (f.added_mass_limit <= 0 and f.interface_limit <= 0):
        return None
    mu = min(st.material.rho0 * min(hi - lo for lo, hi in zip(st.lo, st.hi)) for st in moving)
    rho, c = case.fluid.rho0, case.fluid.c0
    lims = []
    if f.added_mass_limit > 0:
        lims.append(f.added_mass_limit * mu / (rho * c))
    if f.interface_limit > 0:
        lims.append(f.interface_limit * math.sqrt(mu * dp / rho) / c)
    return min(lims)


def default_domain(case, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if case.domain.lo is not None:
        return np.asarray(case.domain.lo, float), np.asarray(case.domain.hi, float)
    lo, hi = x.min(axis=0), x.max(axis=0)
    ext = np.maximum(hi - lo, case.particles.dp)
    lo = lo - 0.1 * ext
    hi = hi + 0.1 * ext
    hi[case.up_axis] += 0.9 * ext[case.up_axis]
    return lo, hi


class Simulation:
    def __init__(self, case, out_dir: str, comm=None, log: Log | None = None, restart: str | None = None,
                 max_wall: float | None = None, case_dir: str = "."):
        self.bodies = Bodies(case, case.h, case.particles.dp)
        self.case = case
        self.out = out_dir
        self.comm = comm or SerialComm()
        self.log = log or Log(self.comm.rank)
        self.max_wall = max_wall
        self.dim = case.dim
        self.dp = case.particles.dp
        self.h = case.h
        self.a_d = smoothing.alpha(self.dim, self.h)
        self.has_fluid = bool(case.fluid_blocks)
        self.c0 = case.fluid.c0 if case.fluid.c0 is not None else 1.0  # unused without fluid
        self.c2 = self.c0 * self.c0
        self.vlim = case.health.max_speed_factor * self.c0  # fluid faster than this: unstable, or a stray
        self.rho0 = case.fluid.rho0
        self.gvec = np.asarray(case.gravity, dtype=np.float64)
        self.r_list = 2.0 * self.h * (1.0 + case.particles.skin)
        self.skin_limit = case.particles.skin * self.h
        self.config_yaml = dump_yaml(case)
        for w in case.advisories():
            self.log.warn(w)
        self.threads = backend.set_threads(case.run.threads)
        self.writer = resolve_writer(case.parallel.writer, self.comm)
        if case.run.backend == "cuda":
            from parsph import cuda as _cuda

            if not _cuda.available():
                raise ConfigError(["run.backend: 'cuda' needs numba-cuda (pip install 'parsph[gpu]') and a visible "
                                   "CUDA device (NUMBA_ENABLE_CUDASIM=1 runs numba-cuda's simulator, for tests)"])

        data, self.blocks = generate_particles(case)
        self.domain_lo, self.domain_hi = default_domain(case, data["x"])
        self.t, self.step, self.dt = 0.0, 0, 0.0
        self.snapshot_index = 0
        self.next_snapshot_time = 0.0
        self.restart_step = None
        self.n_outflow = 0  # fluid particles removed after leaving the domain (health.outflow)
        self.n_stray = 0  # fluid particles removed as strays: faster than the sound speed or off-density (health.stray)
        # walls.guard = reflect: the faces of the fixed tanks (boundary.guard), reflections so far on this rank
        self.guard_faces, self.guard_skipped = (guard.faces(case) if case.walls.guard == "reflect" and self.has_fluid
                                                else (np.zeros((0, guard.COLS)), []))
        self.n_guarded = 0
        self._outflow_pending = False  # the health check saw some: remove them at the next step start
        if restart is not None:
            self._load_checkpoint(restart, data)
            set_fluid_mass(data, self.rho0)
        else:
            data["xb"] = data["x"].copy()
        self.motions = self._build_motions(case, case_dir)
        self.mounted = self._build_mounted(case, data)
        self._mounted_t = self.t
        self._mounted_rows = (-1, [])  # (self.builds when found, rows per entry of self.mounted)
        axis = case.parallel.axis if case.parallel.axis is not None else default_axis(self.domain_lo, self.domain_hi)
        self.slabs = Slabs(self.comm.size, axis, self.domain_lo[axis], self.r_list,
                           self.domain_hi[axis] - self.domain_lo[axis])
        for st in case.structures:  # a mirror clamp's images stay with their free particles (bodies.Bodies)
            if st.clamp_nodes == "mirror":
                for d, value, _ in generate.clamp_faces(st.lo, st.hi, st.clamps, self.dp):
                    if d == axis:  # a face along another axis maps every point into its own column
                        band = generate.MIRROR_BAND_H * self.h + self.dp
                        self.slabs.keep_together(value - band, value + band)
        # every rank holds the whole generated (or checkpointed) set here, so the first balance
        # needs no communication; then each keeps its slab
        self.slabs.balance(cost_histogram(self.slabs, data["xb"][:, axis], data["ptype"], case.parallel.wall_cost))
        self.probe_gids = self._find_probes(data)
        # thin plates (parsph.fsi.thin): per-particle thickness and mid-plane offset, derived
        self.thin = thin.thin_bodies(case, self.h) if self.has_fluid else []
        self.thin_axes = thin.axes_array(self.thin, len(case.structures))
        if self.thin:
            data["tT"], data["td0"] = thin.reference_fields(data["ptype"], data["body"], data["X"], self.thin)
        # impermeable tank faces (walls.continuity; boundary.walls): the faces' normals, derived from X
        data["wn"] = self._tank_normals(case, data)
        self.wall_normals = bool(np.any(data["wn"] != 0.0))
        mine = self.slabs.owner(data["xb"][:, axis]) == self.comm.rank
        self.store = ParticleStore.from_fields(self.dim, {k: v[mine] for k, v in data.items()})
        del data
        self.n_total = self.comm.allreduce_sum(self.store.n_owned)
        if case.run.threads is None and self.threads > 1 and self.store.n_owned < SMALL_RANK:
            # each parallel region costs a thread wake-up (10 us idle, milliseconds when cores are
            # oversubscribed): below this size one thread is faster
            self.threads = backend.set_threads(1)
        self.cells = CellList(self.domain_lo, self.r_list)
        self.nlist = NeighbourList(self.r_list)
        self.halo = Halo(self.comm, self.slabs, self.r_list)
        self._at_step_start = False
        self.subcycle = bool(self.bodies) and self.has_fluid and case.fsi.subcycling
        # added-mass limit of the multi-rate step (Fsi.added_mass_limit): with the fluid force held
        # over a fluid step, a plate much lighter than the fluid it moves (mass per area mu = rho_s T
        # against the acoustic impedance rho_f c_f) rings up unless dt_f << mu / (rho_f c_f); it
        # applies while fluid touches a structure (_wetted)
        self.added_mass_dt = added_mass_dt(case) if self.subcycle else None
        self.substeps = 1
        self.solid_rows = np.zeros(0, np.int64)
        self._stop_signal = None
        self.builds = 0
        self.culled = 0  # pairs culled across thin plates at the last fluid evaluation
        self.rebalances = 0
        # time-based balance (parallel.balance = time): compute seconds (step time less the time
        # inside MPI calls) and particle cost summed over the steps of the current window. The
        # first window (JIT compilation, start-up) is measured but not used
        self._cost = 0.0  # this rank's particle cost since the last list build
        self._win = [0.0, 0.0, 0]  # busy seconds, cost x steps, steps
        self._win_used = False
        self.busy_total = 0.0
        # PARSPH_BALANCE_SKEW=rank:factor multiplies one rank's measured compute time (tests of the
        # time-based balance: a deterministic "slow rank")
        f = os.environ.get("PARSPH_BALANCE_SKEW")
        self._skew = float(f.split(":")[1]) if f and int(f.split(":")[0]) == self.comm.rank else 1.0
        self._warned_dt = False
        # PARSPH_FAULT=rank:step raises an error on one rank (tests that a failing rank ends all ranks)
        f = os.environ.get("PARSPH_FAULT")
        self._fault = tuple(int(v) for v in f.split(":")) if f else None
        self.build_neighbours(from_checkpoint=True)
        self._apply_motions(self.t)
        self._apply_mounted(self.t)
        eos.update_fluid_pressure(self.store.rho, self.store.p, self.store.ptype, self.store.n, self.c2, self.rho0)
        self.device = None  # CUDA backend: the state lives on the GPU between host syncs (parsph.cuda)
        if case.run.backend == "cuda":
            from parsph.cuda.driver import DeviceStepper

            self.device = DeviceStepper.from_simulation(self)

    def _sync_host(self) -> None:
        """CUDA backend: bring the device state into the host store before the host reads it."""
        if self.device is not None:
            self.device.download(self)

    # ------------------------------------------------------------------ moving walls
    def _build_motions(self, case, case_dir: str) -> list:
        """[(Motion, first gid, end gid, removed)] of walls.motions; the group's reference positions are
        its X (= x at t = 0, set at generation and checkpointed)."""
        from parsph.boundary import motion as mo

        out = []
        for k, m in enumerate(case.walls.motions):
            where = f"walls.motions[{k}]"
            first, count = self._wall_block(m.group)
            law = None
            if m.series is not None:
                sf = m.series
                col = lambda c: int(c) if str(c).isdigit() else c  # noqa: E731
                law = mo.load_series(sf.path, col(sf.time_column), col(sf.value_column), base_dir=case_dir,
                                     window=sf.window, name=f"{where}.series")
            if m.kind == "rotation":
                motion = mo.Motion("rotation", self.dim, angle=law if law is not None else m.angle, center=m.center,
                                   axis=m.axis, unit=m.unit, start=m.start, until=m.until, name=where)
            else:
                disp = list(m.displacement) if m.displacement is not None else ["0"] * self.dim
                if law is not None:
                    disp[m.series_axis if m.series_axis is not None else case.up_axis] = law
                motion = mo.Motion("translation", self.dim, displacement=disp, start=m.start, until=m.until,
                                   name=where)
            removed = m.until is not None and self.t > m.until
            out.append([motion, first, first + count, removed])
        return out

    def _tank_normals(self, case, data) -> np.ndarray:
        """wn of every particle (boundary.walls.tank_normals): the inward normal of the face behind which
        a fixed tank's wall particle stands, from its rest position X; 0 elsewhere, everywhere with
        walls.continuity: wall, and without fluid. Moving tanks keep 0: their faces turn with them."""
        wn = np.zeros((len(data["gid"]), self.dim))
        if not self.has_fluid or case.walls.continuity == "wall":
            return wn
        moving = {m.group for m in case.walls.motions}
        for t in case.walls.tanks:
            if t.name in moving:
                continue
            first, count = self._wall_block(t.name)
            rows = (data["gid"] >= first) & (data["gid"] < first + count) & (data["ptype"] == WALL)
            wn[rows] = walls.tank_normals(data["X"][rows], t.lo, t.hi, self.dp, case.tank_layers(t), t.open_top,
                                          case.up_axis, case.walls.continuity == "floors")
        return wn

    def _wall_block(self, name: str):
        """(first gid, count) of the wall block ``name`` (a tank, a wall box or a structure's clamp
        walls) in the generation table; None when there is none (names are unique, Case checks)."""
        for bname, kind, first, count in self.blocks:
            if kind == "wall" and bname == name:
                return first, count
        return None

    def _build_mounted(self, case, data) -> list:
        """[(index into self.motions, gids)] of the clamped particles that a moving wall group
        carries (structures[k].clamped_to), in gid order."""
        out = []
        for k, st in enumerate(case.structures):
            if st.clamped_to is None:
                continue
            mi = [i for i, m in enumerate(case.walls.motions) if m.group == st.clamped_to][0]
            sel = (data["ptype"] == SOLID) & (data["body"] == k) & (data["fixed"] != 0)
            blk = self._wall_block(generate.clamp_wall_name(st))
            if blk is not None:
                sel |= (data["gid"] >= blk[0]) & (data["gid"] < blk[0] + blk[1])
            out.append((mi, np.sort(data["gid"][sel])))
        return out

    def _apply_mounted(self, t: float) -> None:
        """Clamped particles carried by a moving wall group (structures[k].clamped_to): x, v and
        aw of the group's rigid motion at time t from their reference positions X, owned and ghosts.
        The structure's free particles follow through the TLSPH forces. Single-rate steps call it
        with the walls (_apply_motions); multi-rate steps at every structure sub-stage, so that the
        clamp moves continuously under the sub-cycled plate and vbar is its mean velocity.
        Remembers t for the re-application after a list build."""
        self._mounted_t = t
        if not self.mounted:
            return
        s = self.store
        if self._mounted_rows[0] != self.builds:  # rows change only at list builds (reorder, ghosts)
            self._mounted_rows = (self.builds, [np.flatnonzero(np.isin(s.gid, gids)) for _, gids in self.mounted])
        for (mi, _), rows in zip(self.mounted, self._mounted_rows[1]):
            self._move_rows(self.motions[mi][0], rows, t)

    def _move_rows(self, motion, rows, t: float) -> None:
        """x, v and aw of the store's rows from their reference positions X by ``motion`` at t."""
        if rows.size == 0:
            return
        s = self.store
        x = np.empty((rows.size, self.dim))
        v = np.empty_like(x)
        a = np.empty_like(x)
        motion.apply(s.X[rows], t, x, v, a)
        s.x[rows] = x
        s.v[rows] = v
        s.aw[rows] = a

    def _apply_motions(self, t: float) -> None:
        """Positions, velocities and accelerations (aw) of every moving group at time t, owned and ghosts.
        Remembers t: a neighbour-list build re-applies the motions at the pose the walls were last
        given (the predictor's t + dt/2 when the build falls between predictor and corrector).
        Single-rate steps move the clamps that the groups carry with them (_apply_mounted)."""
        self._motion_t = t
        if not self.subcycle:
            self._apply_mounted(t)
        s = self.store
        for motion, lo, hi, removed in self.motions:
            if removed:
                continue
            self._move_rows(motion, np.flatnonzero((s.gid >= lo) & (s.gid < hi)), t)

    def _motions_due_removal(self) -> bool:
        return any(not m[3] and m[0].until is not None and self.t > m[0].until for m in self.motions)

    def _remove_expired_groups(self) -> None:
        s = self.store
        for m in self.motions:
            motion, lo, hi, removed = m
            if not removed and motion.until is not None and self.t > motion.until:
                n = s.n_owned
                idx = np.flatnonzero((s.gid[:n] >= lo) & (s.gid[:n] < hi))
                s.remove_owned(idx)
                m[3] = True
                gone = self.comm.allreduce_sum(int(idx.size))
                self.n_total -= gone
                self.log.info(f"t = {self.t:.6g} s: removed wall group '{motion.name}' ({gone} particles; until = "
                              f"{motion.until:g} s)")

    def _outside(self, x) -> np.ndarray:
        return np.any((x < self.domain_lo) | (x > self.domain_hi), axis=1)

    def _domain_text(self) -> str:
        return f"{[round(float(q), 6) for q in self.domain_lo]}..{[round(float(q), 6) for q in self.domain_hi]}"

    def _too_fast(self, n: int) -> np.ndarray:
        return (self.store.v[:n] ** 2).sum(axis=1) > self.vlim * self.vlim

    def _off_density(self, n: int) -> np.ndarray:
        return np.abs(self.store.rho[:n] / self.rho0 - 1.0) > self.case.health.stray_density

    def _remove_outflow(self) -> None:
        """Remove lost fluid particles at a step start (like the removal of expired wall groups, so
        counts change between steps only), each kind logged with its first gid, position and
        velocity and counted (diagnostics, checkpoints):

        - health.outflow = remove: owned fluid particles outside the domain box (a splash over the
          wall of an open tank would otherwise fall forever), n_outflow; more than
          health.max_outflow of the fluid gone stops the run (a leak, not a splash);
        - health.stray = remove: fluid particles faster than health.max_speed_factor x c_f or with
          |rho / rho0 - 1| > health.stray_density, n_stray; more than health.max_stray of the fluid
          stops the run as unstable. Why: in the 2D case-5 full tier (2026-12-15) one particle
          that had travelled inside the floor's wall layers (snapshots 0.55-0.57 s: 3 dp below
          the surface, at 4.6 m/s, normal density) met the plate's clamped root, went down beside
          it into the empty clamp box under the floor (density 353) and reached the sound speed
          at t = 0.579 s: the speed check ended a 2-hour run. Continued with the removal, a
          second one went the same way (0.590 s) and a third sat alone in that void (density 2-3)
          for 10 ms, cutting the fluid step from 4.9e-6 to 1.6e-6 s, before it reached c_f
          (0.6405 s): hence the density range too (DualSPHysics's RhopOut, 700-1300 kg/m^3 for
          water, is the same 30 %). A real instability makes many particles fast within a few
          checks; the cap (0.05 % by default, 10 of case 5's 20 000) stops it with the health check's words."""
        s, hc = self.store, self.case.health
        n = s.n_owned
        x = s.x[:n]
        fluid = (s.ptype[:n] == FLUID) & np.isfinite(x).all(axis=1) & np.isfinite(s.v[:n]).all(axis=1)
        out = fluid & self._outside(x) if hc.outflow == "remove" else np.zeros(n, bool)
        fast = fluid & ~out & (self._too_fast(n) | self._off_density(n)) if hc.stray == "remove" else np.zeros(n, bool)
        self._outflow_pending = False
        counts = self.comm.allreduce_sum(np.array([int(out.sum()), int(fast.sum())]))
        if not counts.any():
            return
        mine = []  # this rank's first (lowest gid) particle of each kind, then the lowest over the ranks
        for mask in (out, fast):
            idx = np.flatnonzero(mask)
            i = idx[np.argmin(s.gid[idx])] if idx.size else None
            mine.append(None if i is None else (int(s.gid[i]), [round(float(q), 6) for q in s.x[i]],
                                                [round(float(q), 6) for q in s.v[i]], float(s.rho[i])))
        every = self.comm.allgather(mine)
        firsts = [min((r[k] for r in every if r[k] is not None), default=None) for k in range(2)]
        s.remove_owned(np.flatnonzero(out | fast))
        gone_out, gone_fast = int(counts[0]), int(counts[1])
        self.n_total -= gone_out + gone_fast
        self.n_outflow += gone_out
        self.n_stray += gone_fast
        n_fluid = self.comm.allreduce_sum(int((s.ptype[: s.n_owned] == FLUID).sum())) + self.n_outflow + self.n_stray
        box = self._domain_text()
        head = f"health check failed at step {self.step}, t = {self.t:.6g} s: "
        if gone_out:
            g, xq, vq, _ = firsts[0]
            self.log.info(f"t = {self.t:.6g} s: {gone_out} fluid particle(s) left the domain {box} and were removed "
                          f"(first gid {g} at x = {xq}, v = {vq}); {self.n_outflow} of {n_fluid} so far "
                          f"(health.outflow = remove)")
        if gone_fast:
            g, xq, vq, rq = firsts[1]
            self.log.warn(f"t = {self.t:.6g} s: {gone_fast} stray fluid particle(s) (faster than {self.vlim:g} m/s, the "
                          f"sound speed, or density more than {100 * hc.stray_density:g} % from rho0) removed (first gid {g} at x = "
                          f"{xq}, v = {vq}, rho = {rq:.6g}); "
                          f"{self.n_stray} of {n_fluid} so far (health.stray = remove)")
        if gone_out and self.n_outflow > hc.max_outflow * n_fluid:
            g, xq, vq, _ = firsts[0]
            raise HealthError(head + f"{self.n_outflow} of {n_fluid} fluid particles ({100 * self.n_outflow / n_fluid:.2g} "
                              f"%) have left the domain {box}, more than health.max_outflow = {hc.max_outflow:g} (a "
                              f"leak or an unstable run, not a splash); last removed first: set 'fluid', gid {g}, "
                              f"x = {xq}, v = {vq}")
        if gone_fast and self.n_stray > hc.max_stray * n_fluid:
            g, xq, vq, rq = firsts[1]
            raise HealthError(head + f"{self.n_stray} of {n_fluid} fluid particles ({100 * self.n_stray / n_fluid:.2g} %) "
                              f"ran faster than {self.vlim:g} m/s (the sound speed) or left the "
                              f"density range (1 +- {hc.stray_density:g}) rho0, more than health.max_stray = {hc.max_stray:g}: unstable; last removed first: set 'fluid', gid {g}, "
                              f"x = {xq}, v = {vq}, rho = {rq:.6g}")

    # ------------------------------------------------------------------ state files
    def _load_checkpoint(self, path: str, data: dict) -> None:
        attrs, clock, sets = read_state(path)
        generated_X = data["X"]  # indexed by gid (generate_particles numbers 0..n-1)
        names = sorted(sets, key=lambda s: SET_TYPES[s])
        counts = [len(sets[s]["gid"]) for s in names]
        for name in STATE_FIELDS:
            f = FIELDS[name]
            parts = []
            for s, c in zip(names, counts):
                if name == "ptype":
                    parts.append(np.full(c, SET_TYPES[s], np.int8))
                elif name in sets[s]:
                    parts.append(sets[s][name].astype(f.dtype))
                elif name == "X" and s == "wall":
                    # checkpoints written before walls carried X (parsph <= 6f81cc7): the walls' t = 0
                    # pose, regenerated from the case file, is exactly what they held
                    parts.append(generated_X[sets[s]["gid"]])
                else:  # structure-only fields of fluid and wall sets
                    parts.append(np.full(f.shape(c, self.dim), -1 if name == "body" else 0, f.dtype))
            data[name] = np.concatenate(parts)
        order = np.argsort(data["gid"], kind="stable")
        for k in list(data):
            if k in STATE_FIELDS:
                data[k] = data[k][order]
            else:
                del data[k]
        self.t = float(clock["time"])
        self.step = int(clock["step"])
        self.snapshot_index = int(clock["snapshot_index"])
        self.next_snapshot_time = float(clock["next_snapshot_time"])
        self.bodies.dhgc_k = int(clock.get("dhgc_k", 0))
        self.n_outflow = int(clock.get("n_outflow", 0))
        self.n_stray = int(clock.get("n_stray", 0))
        self.n_guarded = int(clock.get("n_guarded", 0)) if self.comm.rank == 0 else 0  # a global count, kept on rank 0
        self.dt = float(clock.get("dt", 0.0))  # the last step's (VEM reads it at the next step's start)
        if "dt" not in clock and self.case.fluid.vem and self.step > 0:
            self.log.warn(f"{path} predates checkpointed time steps (2026-12-24): the first step after the restart "
                          "has no VEM pressure, so the continued run is not bitwise the uninterrupted one")
        self.restart_step = self.step
        self.log.info(f"restarting from {path} at step {self.step}, t = {self.t:.6g} s")

    def _attrs(self, kind: str) -> dict:
        return {"kind": kind, "time": self.t, "step": self.step, "dim": self.dim, "dp": self.dp, "h": self.h,
                "kernel": "wendland_c2", "config": self.config_yaml}

    def _decomposition(self) -> dict:
        b = self.slabs.bounds
        r = self.comm.rank
        return {"axis": self.slabs.axis, "slab_lo": float(b[r]), "slab_hi": float(b[r + 1]),
                "counts": int(self.store.n_owned)}

    def write_snapshot(self) -> None:
        self._sync_host()
        path = os.path.join(self.out, layout.SNAPSHOT_DIR, layout.snapshot_name(self.snapshot_index))
        fields = list(self.case.output.snapshot_fields)
        if "x" not in fields:
            fields.insert(0, "x")
        if self.bodies:
            self._solid_output_fields()
        write_state(path, self.comm, "snapshot", local_sets(self.store, fields), self._attrs("snapshot"),
                    decomposition=self._decomposition(), writer=self.writer)
        self.snapshot_index += 1
        self.next_snapshot_time += self.case.output.snapshot_every
        # land on the output grid: the next snapshot time is the first grid time after t
        every = self.case.output.snapshot_every
        if self.next_snapshot_time <= self.t:
            self.next_snapshot_time = (math.floor(self.t / every + 1e-9) + 1) * every

    def _solid_output_fields(self) -> None:
        """Cauchy stress, von Mises stress and Green strain of the structure particles from F."""
        from parsph.solid import materials

        s = self.store
        for b in self.bodies.list:
            own = b.idx[: b.n_own]
            if not len(own):
                continue
            F = np.ascontiguousarray(s.F[own])
            P, _ = materials.stress(F, b.lam, b.mu, b.model)
            J = np.linalg.det(F)
            sig = np.einsum("nij,nkj->nik", P, F) / J[:, None, None]
            s.stress[own] = sig
            s.strain[own] = 0.5 * (np.einsum("nki,nkj->nij", F, F) - np.eye(self.dim))
            if self.dim == 2:  # plane strain: sigma_zz = nu (s_xx + s_yy)
                nu = b.spec.material.nu
                sxx, syy, sxy = sig[:, 0, 0], sig[:, 1, 1], sig[:, 0, 1]
                szz = nu * (sxx + syy)
                vm = np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3 * sxy ** 2)
            else:
                d = sig - np.trace(sig, axis1=1, axis2=2)[:, None, None] * np.eye(3) / 3
                vm = np.sqrt(1.5 * np.einsum("nij,nij->n", d, d))
            s.vonmises[own] = vm

    def write_checkpoint(self) -> str:
        self._sync_host()
        d = os.path.join(self.out, layout.CHECKPOINT_DIR)
        path = os.path.join(d, layout.checkpoint_name(self.step))
        clock = {"time": self.t, "step": self.step, "snapshot_index": self.snapshot_index,
                 "next_snapshot_time": self.next_snapshot_time, "dhgc_k": self.bodies.dhgc_k,
                 "n_outflow": self.n_outflow, "n_stray": self.n_stray,
                 "n_guarded": self.comm.allreduce_sum(self.n_guarded),
                 # the last step: VEM's pressure at the next step's start is rho c^2 dt div u of it
                 "dt": self.dt}
        write_state(path, self.comm, "checkpoint", local_sets(self.store, STATE_FIELDS), self._attrs("checkpoint"),
                    clock=clock, decomposition=self._decomposition(), writer=self.writer)
        if self.comm.rank == 0:
            old = sorted(glob.glob(os.path.join(d, "checkpoint_" + "[0-9]" * 9 + ".h5")))
            for p in old[:-self.case.output.checkpoint_keep]:
                remove_state(p)
        self.comm.barrier()
        return path

    def write_status(self, state: str, code: int, message: str = "") -> None:
        if self.comm.rank != 0:
            return
        tmp = os.path.join(self.out, layout.STATUS_FILE + ".tmp")
        with open(tmp, "w") as f:
            json.dump({"state": state, "exit_code": code, "step": self.step, "time": self.t, "message": message}, f)
        os.replace(tmp, os.path.join(self.out, layout.STATUS_FILE))

    def _note_progress(self) -> None:
        """status.json's step and time follow the newest output (snapshot or checkpoint) while the
        run goes, so a run killed without a word shows where its outputs end. Not over a state
        other than running: a failing rank records its failure there itself (cli._record_failure)
        while the others may still be finishing an output."""
        if self.comm.rank != 0:
            return
        try:
            with open(os.path.join(self.out, layout.STATUS_FILE)) as f:
                state = json.load(f).get("state")
        except (OSError, ValueError, AttributeError):
            state = None
        if state == "running":
            self.write_status("running", -1)

    # ------------------------------------------------------------------ physics
    def build_neighbours(self, from_checkpoint: bool = False) -> None:
        """Rebalance if needed, migrate, reorder, exchange ghosts, build the neighbour list.

        Everything here is a function of the build positions ``xb``: ownership, ghosts, cells
        and the list. A restart rebuilds from the checkpointed ``xb`` (``from_checkpoint``), so
        the continued run sums in the same order (bitwise restart, on any rank count)."""
        s = self.store
        s.drop_ghosts()
        if self._at_step_start and self._motions_due_removal():  # particle counts change only between steps
            self._remove_expired_groups()
        if self._at_step_start and "remove" in (self.case.health.outflow, self.case.health.stray):
            self._remove_outflow()
        n = s.n_owned
        if not from_checkpoint:
            # a NaN position would give garbage cell keys (out-of-bounds writes) below: stop first
            bad = not np.isfinite(s.x[:n]).all()
            if self.comm.any(bad):
                raise HealthError(self.health_check() if bad else None)
            s.xb[:n] = s.x[:n]
        self._maybe_rebalance()
        self.halo.migrate(s)
        if self.comm.size > 1 and self.case.parallel.balance == "time":  # what the step's time is per unit
            self._cost = self._particle_cost()
        # owned particles in (cell, gid) order in memory: neighbours are close in memory too
        s.permute_owned(self.cells.sort(s.xb[:s.n_owned], s.gid[:s.n_owned]))
        self.halo.build_ghosts(s)
        self.cells.sort(s.xb, s.gid)
        self.nlist.build(s.xb, s.ptype, self.cells, s.n_owned)
        if self.thin:  # what the plate culling of every rate evaluation until the next build shares
            self.cull_plan = thin.cull_plan(s.xb, s.gid, s.ptype, s.tT, s.n_owned, self.h, self.dp, self.cells,
                                            self.nlist.start)
        self.solid_rows = np.flatnonzero(s.ptype == SOLID)
        self._fluid_rows = np.flatnonzero(s.ptype[: s.n_owned] == FLUID)
        self._div = np.zeros(s.n)
        if self.bodies:
            self.bodies.rebuild(s, self.comm, self.halo)
        self.builds += 1

    def _guard(self, n: int) -> None:
        """walls.guard = reflect: fluid behind a fixed tank face goes back across it (boundary.guard)."""
        if len(self.guard_faces):
            s = self.store
            self.n_guarded += int(guard.guard(s.x, s.v, s.ptype, n, self.guard_faces))

    def _particle_cost(self) -> float:
        return float(particle_cost(self.store.ptype[: self.store.n_owned], self.case.parallel.wall_cost).sum())

    def _waited(self) -> float:
        return self.comm.waited + self.halo.waited

    def _maybe_rebalance(self) -> None:
        """Move the slab cuts when the ranks' loads differ by more than parallel.imbalance.

        balance = count: the load is the particle cost (fluid 1, others wall_cost), checked at
        every build. balance = time: the load is each rank's compute time over the last
        balance_every steps (Simulation.advance: step time less the time inside MPI calls, so a
        rank's waiting for a slower one does not count); the new cuts split the cost histogram
        weighted per rank by its measured seconds per unit of cost (decompose.time_factors). In
        the 3D dam break's coarse tier the particle-count balance left rank 0 (floor, plate,
        dense water) 1.3x busier than rank 1 (2026-12-15 profile, benchmarks/README.md).
        Ownership changes what each rank computes, never a sum's order: results stay bitwise."""
        if self.comm.size == 1:
            return
        s, c = self.store, self.case
        n = s.n_owned
        axis = self.slabs.axis
        weight = 1.0
        if c.parallel.balance == "time":
            busy, cost, steps = self._win
            if steps < c.parallel.balance_every:  # the same step count on every rank: a collective decision
                return
            self._win = [0.0, 0.0, 0]
            if not self._win_used:  # the first window holds the JIT compilation
                self._win_used = True
                return
            loads = self.comm.allgather((busy * self._skew, cost))
            times = [b for b, _ in loads]
            k = time_factors(times, [q for _, q in loads])
            weight = float(k[self.comm.rank])
        else:
            times = self.comm.allgather(self._particle_cost())
        mean = sum(times) / len(times)
        if mean > 0 and max(times) / mean > c.parallel.imbalance:
            hist = self.comm.allreduce_sum(weight * cost_histogram(self.slabs, s.xb[:n, axis], s.ptype[:n],
                                                                   c.parallel.wall_cost))
            old = self.slabs.cuts.copy()
            # time: half way (decompose.Slabs.balance), the factors overrate a rank with little cost
            self.slabs.balance(np.asarray(hist), step=0.5 if c.parallel.balance == "time" else 1.0)
            if not np.array_equal(old, self.slabs.cuts):
                self.rebalances += 1

    def ensure_neighbours(self, step_start: bool = False) -> None:
        """Rebuild the list when any particle (on any rank) moved more than skin*h since the
        last build: then every pair closer than 2h is still in the list (module sph.neighbours)."""
        s = self.store
        self._at_step_start = step_start
        disp = integrator.max_displacement(s.x, s.xb, s.n_owned)
        if step_start and self._outflow_pending:
            disp = math.inf  # a build at this step start removes them (one decision on every rank)
        if self.comm.allreduce_max(disp) > self.skin_limit or (step_start and self._motions_due_removal()):
            self.build_neighbours()
            # new ghosts of moving walls lack aw (not a ghost field): re-apply the current pose.
            # Before 2026-12-14 this used the step's start time t, which put the walls back at t for
            # the corrector's rates whenever the build fell between predictor and corrector
            self._apply_motions(self._motion_t)
            self._apply_mounted(self._mounted_t)

    def rates(self, push_history: bool = False) -> None:
        """Fluid rates (with the coupling force on the structures), then structure rates
        (``push_history``: this is the first evaluation of a step, which records the DHGC error history)."""
        self.fluid_rates()
        if self.bodies:
            self.structure_rates(push_history)

    def fluid_rates(self) -> None:
        """Pressure, wall and structure extrapolation, fluid rates, and the fluid force on the
        structure particles (``afsi``; parsph.fsi.coupling)."""
        if not self.has_fluid:
            return
        s, c = self.store, self.case
        n = s.n_owned
        nl = self.nlist
        self.halo.refresh(s, ("x", "v", "rho"), FLUID)  # fixed walls: their x, v do not change
        v = s.v
        if self.bodies:
            self.halo.refresh(s, ("x", "v", "vbar") if self.subcycle else ("x", "v"), SOLID)
            if self.subcycle:  # the fluid sees the structures' velocity averaged over the last step
                v = s.v.copy()
                v[self.solid_rows] = s.vbar[self.solid_rows]
        eos.update_fluid_pressure(s.rho, s.p, s.ptype, s.n, self.c2, self.rho0)  # owned and ghosts
        start, nbr = nl.start, nl.nbr
        if self.thin:
            # thin plates: current mid-surface and normal (F at the current positions), then the
            # list without the pairs that cross a plate (parsph.fsi.thin)
            self.bodies.first_pass(s, False)
            thin.plate_geometry(s.x, s.F, s.body, s.ptype, s.tT, s.td0, self.thin_axes, n, s.tn, s.tm)
            self.halo.refresh(s, ("tn", "tm"), SOLID)
            start, nbr = thin.cull(s.x, s.gid, s.ptype, s.tT, s.tn, s.tm, nl.start, nl.nbr, n, self.h, self.dp,
                                   self.cells, self.cull_plan)
            self.culled = int(len(nl.nbr) - len(nbr))
        self.fluid_lists = (start, nbr)  # the lists the fluid kernels used (tests, diagnostics)
        no_slip = c.walls.slip == "no_slip"
        clip = walls.CLIP_MODES[c.walls.pressure_clip]
        walls.extrapolate_walls(s.x, v, s.rho, s.p, s.vw, s.aw, s.ptype, start, nbr, n, self.h, self.a_d,
                                self.gvec, self.c2, self.rho0, no_slip, clip, s.tn, s.tm, s.tT, s.psd, s.vwsd)
        self.halo.refresh(s, ("p", "rho", "vw"), WALL)  # ghost walls get their owner's extrapolation
        if self.bodies:
            self.halo.refresh(s, ("p", "rho", "vw", "psd", "vwsd") if self.thin else ("p", "rho", "vw"), SOLID)
        # the continuity velocity (walls.continuity): v with the ghost velocity's normal part at
        # tank faces, for the continuity sum and the velocity divergence alike (rows with ghosts)
        vc = v
        if self.wall_normals:
            walls.continuity_velocity(v, s.vw, s.wn, s.n, s.vc)
            vc = s.vc
        visc = wcsph.VISCOSITY[c.fluid.viscosity]
        fl = c.fluid
        plates = self.plates()
        if fl.vem:
            # the inner set, with div u computed in its first pass (one neighbour loop)
            divergence.inner_set(s.x, s.rho, s.mf, s.ptype, start, nbr, n, self.h, self.a_d, self.dim, s.inner,
                                 threshold=fl.surface_threshold, surface=s.surface,
                                 exchange=lambda _: self.halo.refresh(s, ("surface",), FLUID),
                                 v=vc, out_div=self._div)
            if self.bodies:  # the coupling kernel reads the flags of fluid neighbours, ghosts included
                self.halo.refresh(s, ("inner",), FLUID)
        elif fl.hpdc:
            divergence.velocity_divergence(s.x, vc, s.rho, s.mf, s.ptype, start, nbr, n, self.h, self.a_d,
                                           self._div)
        if fl.vem:  # p_VEM from the previous step's divergence and step (zero on the first step)
            divergence.vem_pressure(s.rho, s.divu, self.c0, self.dt, s.ptype, n, s.pvem)
        if fl.vem or fl.hpdc:  # the fluid-rates loop reads both on fluid ghosts
            self.halo.refresh(s, ("pvem", "psi") if fl.vem and fl.hpdc else ("pvem",) if fl.vem else ("psi",), FLUID)
        dc = (bool(fl.vem), bool(fl.hpdc), s.pvem, s.psi) if (fl.vem or fl.hpdc) else wcsph.NO_DIVERGENCE_CONTROL
        wcsph.fluid_rates(s.x, v, vc, s.vw, s.rho, s.p, s.mf, s.ptype, start, nbr, n, self.h, self.a_d,
                          self.gvec, self.c0, self.rho0, wcsph.DIFFUSION[fl.diffusion], fl.delta,
                          visc, fl.nu, fl.alpha, no_slip, s.a, s.drho, s.inner, fl.vem, plates, dc)
        if fl.hpdc:
            divergence.hpdc_rate(s.psi, self._div, s.p, s.rho, s.ptype, n, self.c0, fl.hpdc_kp, self.h, s.dpsi)
        if self.bodies:
            coupling.structure_force(s.x, v, s.vw, s.rho, s.p, s.mf, s.m, s.ptype, start, nbr, n, self.h,
                                     self.a_d, self.c0, visc, fl.nu, fl.alpha, no_slip, s.inner, fl.vem, s.pvem,
                                     fl.vem, s.psi, fl.hpdc, s.afsi, self.rho0, self.gvec, plates)

    def structure_rates(self, push_history: bool = False) -> None:
        """TLSPH rates of the structures (plus the held fluid force ``afsi``)."""
        s = self.store
        self.bodies.apply_mirrors(s)  # mirror clamps follow their images (bodies.Bodies)
        self.halo.refresh(s, ("x", "v"), SOLID)
        self.bodies.first_pass(s, push_history)
        self.halo.refresh(s, SOLID_HALO_FIELDS, SOLID)
        self.bodies.second_pass(s)

    def _divergence_stage(self, stage: str, dt: float) -> None:
        """HPDC's psi follows the fluid's predictor-corrector; VEM keeps the step's divergence."""
        fl = self.case.fluid
        if not (fl.vem or fl.hpdc):
            return
        s, f = self.store, self._fluid_rows
        if stage == "start":
            s.psi0[f] = s.psi[f]
        elif stage == "predict":
            if fl.hpdc:
                s.psi[f] = s.psi0[f] + 0.5 * dt * s.dpsi[f]
        else:
            if fl.hpdc:
                s.psi[f] = s.psi0[f] + dt * s.dpsi[f]
            s.divu[f] = self._div[f]

    def _fluid_dt(self) -> float:
        s, c = self.store, self.case
        dt = math.inf
        if self.has_fluid:
            vmax, amax = timestep.fluid_extremes(s.v, s.a, s.ptype, s.n_owned)
            dt = timestep.fluid_dt(self.h, self.c0, c.time.cfl, vmax, amax, c.fluid.nu, c.fluid.viscosity == "laminar",
                                   c.time.dt_max)
            if c.fluid.hpdc:
                dt = min(dt, c.time.cfl * divergence.hpdc_time_step(s.p, s.rho, s.ptype, s.n_owned, self.h,
                                                                    c.fluid.hpdc_kp))
            if self.subcycle and self.added_mass_dt is not None and self._wetted():
                dt = min(dt, self.added_mass_dt)
        elif c.time.dt_max is not None:
            dt = c.time.dt_max
        return self.comm.allreduce_min(dt)

    def _wetted(self) -> bool:
        """True when fluid touches a structure (a non-zero coupling force on any rank, from the
        last fluid evaluation): only then does the added-mass limit apply."""
        rows = self.solid_rows[self.solid_rows < self.store.n_owned]
        return self.comm.any(bool(np.any(self.store.afsi[rows] != 0.0)))

    def plates(self) -> tuple:
        """The ``plates`` argument of the fluid and coupling kernels (fluid.wcsph.fluid_rates):
        the thin-plate arrays of the store, the walls' pressure clip and suction modes, and the
        thin-plate contact radius (m) and stiffness (fsi.contact_radius, fsi.contact_stiffness) and
        those of walls (walls.contact_radius, walls.contact_stiffness)."""
        s, w, f = self.store, self.case.walls, self.case.fsi
        return (s.aw, s.tn, s.tm, s.tT, s.psd, s.vwsd, walls.CLIP_MODES[w.pressure_clip], walls.SUCTION[w.suction],
                float(f.contact_radius * self.dp), float(f.contact_stiffness), float(w.contact_radius * self.dp),
                float(w.contact_stiffness))

    def _clip_dt(self, dt: float) -> float:
        c = self.case
        if c.time.dt_fixed is not None:
            if c.time.dt_fixed > dt and not self._warned_dt:
                self.log.warn(f"time.dt_fixed = {c.time.dt_fixed:g} s exceeds the CFL time step {dt:.3e} s")
                self._warned_dt = True
            dt = c.time.dt_fixed
        return min(dt, c.time.end - self.t)

    def advance(self) -> None:
        """One step: predictor-corrector (stepping.integrator) of everything with one time step,
        or, when sub-cycling, of the fluid followed by the structures' sub-steps, or, without
        fluid, the structures' one-evaluation step (_advance_structures). Measures this
        rank's compute time for the time-based balance (_maybe_rebalance)."""
        t0, w0 = time.perf_counter(), self._waited()
        cost = self._cost  # the cost this step started with (a build inside it may change it)
        self._advance()
        busy = time.perf_counter() - t0 - (self._waited() - w0)
        self._win[0] += busy
        self._win[1] += cost
        self._win[2] += 1
        self.busy_total += busy

    def _advance(self) -> None:
        if self.device is not None:
            return self.device.advance()  # updates t, step, dt, substeps
        if self.subcycle:
            return self._advance_multirate()
        if self.bodies and not self.has_fluid:
            return self._advance_structures()
        s = self.store
        self.ensure_neighbours(step_start=True)
        n = s.n_owned
        self.rates(push_history=True)
        dt = self._fluid_dt()
        if self.bodies:
            dt = min(dt, self.bodies.time_step(s, self.case.time.cfl, self.comm))
        dt = self._clip_dt(dt)
        self.dt = dt
        integrator.save_start(s.x, s.v, s.rho, s.x0, s.v0, s.rho0, n, s.ptype, s.fixed)
        self._divergence_stage("start", dt)
        integrator.predict(s.x, s.v, s.rho, s.x0, s.v0, s.rho0, s.a, s.drho, s.ptype, s.fixed, n, dt)
        self._divergence_stage("predict", dt)
        self._apply_motions(self.t + 0.5 * dt)
        self.ensure_neighbours()
        n = s.n_owned  # a rebuild here may have migrated particles: the corrector must see the new owned rows
        self.rates()
        integrator.correct(s.x, s.v, s.rho, s.x0, s.v0, s.rho0, s.a, s.drho, s.ptype, s.fixed, n, dt)
        self._divergence_stage("correct", dt)
        self._guard(n)
        self._apply_motions(self.t + dt)
        if self.bodies and self.has_fluid and dt > 0 and self.case.fsi.structure_acceleration:
            rows = self.solid_rows[self.solid_rows < n]
            s.aw[rows] = (s.v[rows] - s.v0[rows]) / dt  # the structure's mean acceleration, for the wall extrapolation
        self.t += dt
        self.step += 1

    def _advance_structures(self) -> None:
        """Single-rate step of a run without fluid (cases 1 and 2, the 3D cantilever): the
        structure sub-step of _advance_multirate with h = dt, ONE rate evaluation per step:
            x* = x^n + dt/2 v^n,  v* = v^n,   a* = a(x*, v*)
            v^{n+1} = v^n + dt a*,  x^{n+1} = x^n + dt/2 (v^n + v^{n+1})
        (drift-kick-drift leapfrog, second order, stable for omega dt < 2). The fluid's
        predictor-corrector (advance with fluid) evaluates the rates at the step start as well, to
        kick v* = v^n + dt/2 a^n; x* does not use that kick, the elastic and hourglass forces depend
        on the positions alone, so only RS (velocity-dependent: it now sees v^n) and DHGC's error
        history (now sampled at x*) used it: with RS off and a constant alpha the step is bit for bit
        the two-evaluation one (tests/unit/test_structure_run.py), at half the cost.
        Walls and carried clamps move as in advance (t + dt/2 for the evaluation, t + dt after)."""
        s = self.store
        self.ensure_neighbours(step_start=True)
        n = s.n_owned
        dt = self._clip_dt(self.bodies.time_step(s, self.case.time.cfl, self.comm))
        self.dt = dt
        rows = self.solid_rows[self.solid_rows < n]
        integrator.save_rows(s.x, s.v, s.x0, s.v0, rows)
        integrator.drift_rows(s.x, s.x0, s.v0, s.fixed, rows, dt)
        self._apply_motions(self.t + 0.5 * dt)
        self.ensure_neighbours()
        n = s.n_owned  # as in advance(): the owned rows after a mid-step rebuild (migration)
        self.structure_rates(push_history=True)
        rows = self.solid_rows[self.solid_rows < n]
        integrator.correct_rows(s.x, s.v, s.x0, s.v0, s.a, s.fixed, rows, dt)
        self._apply_motions(self.t + dt)
        self.t += dt
        self.step += 1

    def _advance_multirate(self) -> None:
        """Multi-rate step (DESIGN.md "Time stepping for FSI"; the multi-time-step scheme of
        SPHinXsys, Zhang, Rezavand & Hu 2021 JCP 429):

          1. fluid predictor-corrector over dt_f (CFL of the fluid), the structures held at t^n and
             seen with vbar, their velocity averaged over the previous step; the coupling force
             afsi of the corrector evaluation (fluid at t^n+1/2) is kept;
          2. the structures advance from t^n to t^n + dt_f in n_sub = ceil(dt_f / dt_s) equal
             sub-steps (dt_s: CFL with the p-wave speed), with afsi held, each the midpoint
             predictor-corrector with ONE rate evaluation, at the predicted state:
                 x* = x^k + dt_s/2 v^k,  v* = v^k,   a* = a(x*, v*)
                 v^{k+1} = v^k + dt_s a*,  x^{k+1} = x^k + dt_s/2 (v^k + v^{k+1})
             (the drift-kick-drift leapfrog: symplectic, second order, stable for
             omega dt_s < 2). The fluid's predictor-corrector also evaluates the rates at the step
             start, to kick v* = v^n + dt/2 a^n; for the structure that evaluation fed nothing
             but RS, the one velocity-dependent term (its dissipation of approaching pairs now
             sees v^k, half a sub-step old), and DHGC's error history (now sampled at x*): the
             elastic and hourglass forces depend on x* alone, so with RS off and a constant alpha
             the sub-step is bit for bit the two-evaluation one
             (tests/unit/test_fsi.py::test_structure_substep_needs_one_evaluation), at half the
             cost. The structure is most of a sub-cycled step: case 4's full tier 61 % of it,
             ~115 evaluations per fluid step before (2026-12-15, session 18; benchmarks/README.md);
          3. vbar = (x_s^{n+1} - x_s^n) / dt_f, which is exactly the time average of the
             sub-steps' velocity (each sub-step moves x by dt_s (v^k + v^{k+1})/2).
        Single-rate steps with fluid (advance) keep the two evaluations for fluid and structure
        alike; runs without fluid take this sub-step as their step (_advance_structures).
        """
        s, c = self.store, self.case
        self.ensure_neighbours(step_start=True)
        n = s.n_owned
        self.fluid_rates()
        dt = self._clip_dt(self._fluid_dt())
        self.dt = dt
        integrator.save_start(s.x, s.v, s.rho, s.x0, s.v0, s.rho0, n, s.ptype, s.fixed, integrator.FLUID_ONLY)
        self._divergence_stage("start", dt)
        integrator.predict(s.x, s.v, s.rho, s.x0, s.v0, s.rho0, s.a, s.drho, s.ptype, s.fixed, n, dt,
                           integrator.FLUID_ONLY)
        self._divergence_stage("predict", dt)
        self._apply_motions(self.t + 0.5 * dt)
        self.ensure_neighbours()
        n = s.n_owned  # as in advance(): the owned rows after a mid-step rebuild (migration)
        self.fluid_rates()
        integrator.correct(s.x, s.v, s.rho, s.x0, s.v0, s.rho0, s.a, s.drho, s.ptype, s.fixed, n, dt,
                           integrator.FLUID_ONLY)
        self._divergence_stage("correct", dt)
        self._guard(n)
        self._apply_motions(self.t + dt)
        if self.bodies:
            rows = self.solid_rows[self.solid_rows < n]
            xs0 = s.x[rows].copy()
            vs0 = s.v[rows].copy()
            dts = self.bodies.time_step(s, c.time.cfl, self.comm)
            nsub = max(1, int(math.ceil(dt / dts - 1e-9)))
            if nsub > c.fsi.max_substeps:
                raise RuntimeError(f"the fluid step {dt:.3e} s needs {nsub} structure sub-steps of {dts:.3e} s, more "
                                   f"than fsi.max_substeps = {c.fsi.max_substeps}: check the structure's modulus, "
                                   "or raise fsi.max_substeps")
            h = dt / nsub
            self.substeps = nsub
            for k in range(nsub):
                integrator.save_rows(s.x, s.v, s.x0, s.v0, rows)
                integrator.drift_rows(s.x, s.x0, s.v0, s.fixed, rows, h)
                if self.mounted:  # carried clamps at the sub-step's midpoint (_apply_mounted)
                    self._apply_mounted(self.t + (k + 0.5) * h)
                self.structure_rates(push_history=True)
                integrator.correct_rows(s.x, s.v, s.x0, s.v0, s.a, s.fixed, rows, h)
            if self.mounted:
                self._apply_mounted(self.t + dt)
            if dt > 0:
                s.vbar[rows] = (s.x[rows] - xs0) / dt
                if c.fsi.structure_acceleration:  # off by default: see Fsi.structure_acceleration
                    s.aw[rows] = (s.v[rows] - vs0) / dt
        self.t += dt
        self.step += 1

    # ------------------------------------------------------------------ checks
    def health_check(self) -> str | None:
        """None if the state is healthy, else a message naming step, time, set, gid and problem."""
        self._sync_host()
        s = self.store
        n = s.n_owned
        f = s.ptype[:n] == FLUID
        problems = []
        for name in ("x", "v", "rho"):
            a = s.arrays[name][:n]
            bad = ~np.isfinite(a if a.ndim == 1 else a.sum(axis=1))
            if bad.any():
                problems.append((bad, f"non-finite {name}"))
        problems.append((f & (s.rho[:n] <= 0.0), "negative density"))
        if self.bodies:
            sol = np.flatnonzero(s.ptype[:n] == SOLID)
            bad = np.zeros(n, bool)
            bad[sol] = ~(np.linalg.det(s.F[sol]) > 0.0)
            problems.append((bad, "det F <= 0 (inverted structure element)"))
        out = self._outside(s.x[:n])
        if self.case.health.outflow == "remove" and (out & f).any():
            self._outflow_pending = True  # removed at the next step start (_remove_outflow)
            out &= ~f
        problems.append((out, f"positions outside the domain {self._domain_text()}"))
        fast = f & self._too_fast(n)
        dens = f & self._off_density(n)
        if self.case.health.stray == "remove" and (fast | dens).any():
            self._outflow_pending = True  # removed at the next step start (_remove_outflow), capped there
            fast[:] = False
            dens[:] = False
        problems.append((fast, f"speed above {self.vlim:g} m/s (the sound speed): unstable"))
        problems.append((dens, f"density more than {self.case.health.stray_density:g} rho0 from rho0 = {self.rho0:g}: "
                               "unstable"))
        for mask, what in problems:
            idx = np.flatnonzero(mask)
            if idx.size:
                i = idx[np.argmin(s.gid[idx])]
                return (f"health check failed at step {self.step}, t = {self.t:.6g} s: {idx.size} particle(s) with {what}; "
                        f"first: set '{SET_NAMES[int(s.ptype[i])]}', gid {int(s.gid[i])}, x = {[round(float(q), 6) for q in s.x[i]]}, "
                        f"v = {[round(float(q), 6) for q in s.v[i]]}, rho = {s.rho[i]:.6g} (rank {self.comm.rank})")
        return None

    def diagnostics(self) -> dict:
        self._sync_host()
        s = self.store
        loc = diagnostics.local_sums(s, self.gvec, self.rho0, self.bodies, self.probe_gids)
        if self.has_fluid:
            # RMS velocity divergence over Omega_IN (the VEM / HPDC figure of merit)
            nl, n = self.nlist, s.n_owned
            self.halo.refresh(s, ("x", "v", "rho"), FLUID)
            start, nbr = nl.start, nl.nbr
            if self.thin:  # the lists the fluid sees (plate geometry of the last rate evaluation)
                start, nbr = thin.cull(s.x, s.gid, s.ptype, s.tT, s.tn, s.tm, nl.start, nl.nbr, n, self.h, self.dp,
                                       self.cells, self.cull_plan)
            div = np.zeros(s.n)
            inner = np.zeros(s.n, np.int8)
            surface = np.zeros(s.n, np.int8)
            divergence.velocity_divergence(s.x, s.v, s.rho, s.mf, s.ptype, start, nbr, n, self.h, self.a_d, div)

            def swap(flags):
                s.surface[:] = flags
                self.halo.refresh(s, ("surface",), FLUID)
                flags[:] = s.surface

            divergence.inner_set(s.x, s.rho, s.mf, s.ptype, start, nbr, n, self.h, self.a_d, self.dim, inner,
                                 threshold=self.case.fluid.surface_threshold, surface=surface, exchange=swap)
            sel = inner[:n] == 1
            loc["div2_sum"] = float((div[:n][sel] ** 2).sum())
            loc["div_n"] = int(sel.sum())
            # pressure noise: p minus its Shepard-smoothed value, over the same inner set
            eos.update_fluid_pressure(s.rho, s.p, s.ptype, s.n, self.c2, self.rho0)
            pn = np.zeros(s.n)
            noise.pressure_noise(s.x, s.p, s.rho, s.mf, s.ptype, start, nbr, n, self.h, self.a_d, pn)
            loc["pnoise2_sum"] = float((pn[:n][sel] ** 2).sum())
            if self.bodies:
                sol = np.flatnonzero(s.ptype[:n] == SOLID)
                loc["fsi_force"] = (s.m[sol, None] * s.afsi[sol]).sum(axis=0)
                dmin, where = coupling.closest_fluid(s.x, s.ptype, s.gid, nl.start, nl.nbr, n, self.comm)
        out = diagnostics.reduce(self.comm, loc)
        for k, pr in enumerate(self.case.output.probes):
            if pr.frame is not None and f"probe{k}" in out:  # in the moving group's own frame (Probe.frame)
                mo = [m for m, mc in zip(self.motions, self.case.walls.motions) if mc.group == pr.frame][0][0]
                out[f"probe{k}"] = mo.to_reference(np.asarray(out[f"probe{k}"], float), self.t)
        if self.has_fluid and self.bodies:
            out["min_fs_distance"], out["min_fs_position"] = dmin, where  # reduced already
        out["n_outflow"], out["n_stray"] = self.n_outflow, self.n_stray  # global already
        out["n_guarded"] = self.comm.allreduce_sum(self.n_guarded)
        return out

    def _find_probes(self, data) -> list[int]:
        """Global id of the particle nearest to each probe point at the start (by X for structures)."""
        gids = []
        for p in self.case.output.probes:
            sel = np.flatnonzero(data["ptype"] == SET_TYPES[p.set])
            if sel.size == 0:
                raise ConfigError([f"output.probes '{p.name}': the case has no {p.set} particles (set: "
                                   f"{', '.join(n for n in SET_TYPES if (data['ptype'] == SET_TYPES[n]).any())})"])
            pos = data["X"][sel] if p.set == "solid" else data["x"][sel]
            d = ((pos - np.asarray(p.point)) ** 2).sum(axis=1)
            gids.append(int(data["gid"][sel[np.argmin(d)]]))
        return gids

    # ------------------------------------------------------------------ run loop
    def _on_signal(self, signum, frame):
        self._stop_signal = signal.Signals(signum).name

    def run(self) -> int:
        c = self.case
        comm, log = self.comm, self.log
        out = self.out
        if comm.rank == 0:
            for sub in (layout.SNAPSHOT_DIR, layout.CHECKPOINT_DIR):
                os.makedirs(os.path.join(out, sub), exist_ok=True)
            with open(os.path.join(out, layout.CONFIG_FILE), "w") as f:
                f.write(self.config_yaml)
        comm.barrier()
        self.write_status("running", -1)
        for sig in (signal.SIGUSR1, signal.SIGTERM):
            try:
                signal.signal(sig, self._on_signal)
            except ValueError:  # not the main thread (e.g. inside a test runner thread)
                pass
        diag = diagnostics.DiagnosticsWriter(os.path.join(out, layout.DIAGNOSTICS_FILE), self.dim, comm.rank,
                                             self.restart_step, bool(self.bodies), [p.name for p in c.output.probes],
                                             fluid=self.has_fluid)
        # owned rows only: after a restart the store already holds ghosts here
        n_fluid = comm.allreduce_sum(int((self.store.ptype[: self.store.n_owned] == FLUID).sum()))
        log.info(f"case '{c.case.name}': {self.dim}D, {self.n_total} particles ({n_fluid} fluid), dp = {self.dp:g} m, "
                 f"h = {self.h:g} m" + (f", c_f = {self.c0:g} m/s" if self.has_fluid else "")
                 + f", {comm.size} rank(s) x {self.threads} thread(s), output {out}")
        thin_of = {b: (axis, T) for b, axis, T, _ in self.thin}
        for b in self.bodies.list:
            extra = ""
            if b.index in thin_of:
                axis, T = thin_of[b.index]
                extra = (f"; thin plate (T = {T:g} m = {T / self.dp:.3g} dp < 2h = {2 * self.h:g} m, normal along axis "
                         f"{axis}): fluid pairs across it culled, one-sided boundary with "
                         f"{int(math.ceil(2 * self.h / T - 1e-9)) - 1} copy layer(s)")
            log.info("  " + b.describe() + (f"; {self.bodies.n_fallback} F1st fallback(s)" if b.gradient == "f2nd" else "")
                     + extra)
        if self.added_mass_dt is not None:
            f = self.case.fsi
            log.info(f"  multi-rate: fluid step at most {self.added_mass_dt:.3e} s while wetted (fsi.added_mass_limit = "
                     f"{f.added_mass_limit:g} of mu / (rho_f c_f), fsi.interface_limit = {f.interface_limit:g} over "
                     f"omega_i, for the lightest structure)")
        if c.walls.guard == "reflect" and self.has_fluid:
            log.info(f"  walls.guard = reflect: {len(self.guard_faces)} faces of fixed tanks guarded"
                     + (f"; moving tank(s) {', '.join(self.guard_skipped)} not guarded" if self.guard_skipped else ""))
        if self.has_fluid and c.walls.continuity != "wall":
            n_face = comm.allreduce_sum(int(np.any(self.store.wn[: self.store.n_owned] != 0.0, axis=1).sum()))
            log.info(f"  walls.continuity = {c.walls.continuity}: {n_face} tank wall particles mirror the fluid's "
                     f"normal velocity in continuity" + ("" if n_face else " (none: no fixed tank face)"))
        if self.restart_step is None:
            self.rates()
            diag.write(self.step, self.t, 0.0, self.diagnostics(), self.bodies.n_fallback)
            self.write_snapshot()
        wall0 = time.perf_counter()
        last_ckpt = wall0
        progress = Progress(log, c.output.progress_every, c.time.end, self.n_total, self.step)
        eps_t = 1e-12 * max(c.time.end, 1.0)
        reason = None
        while True:
            if self.t >= c.time.end - eps_t:
                reason = "finished"
                break
            if c.time.max_steps is not None and self.step >= c.time.max_steps:
                reason = "max_steps"
                break
            try:
                self.advance()
            except HealthError as e:  # raised on every rank together (collective test)
                return self._fail(e.args[0])
            step = self.step
            if self._fault is not None and self._fault == (comm.rank, step):
                raise RuntimeError(f"fault injected by PARSPH_FAULT on rank {comm.rank} at step {step}")
            if step % c.health.every == 0 or self.t >= c.time.end - eps_t:
                msg = self.health_check()
                if comm.any(msg is not None):
                    return self._fail(msg)
            if step % c.output.diagnostics_every == 0:
                diag.write(step, self.t, self.dt, self.diagnostics(), self.bodies.n_fallback)
            if self.t >= self.next_snapshot_time - eps_t:
                self.write_snapshot()
                self._note_progress()
            now = time.perf_counter()
            stop = self._stop_signal is not None
            if step % 20 == 0:
                stop = stop or os.path.exists(os.path.join(out, layout.STOP_FILE))
                if self.max_wall is not None and now - wall0 > self.max_wall:
                    stop = True
            if comm.any(stop):
                reason = self._stop_signal or "stop requested"
                break
            due = c.output.checkpoint_every_steps is not None and step % c.output.checkpoint_every_steps == 0
            due = comm.any(due or (comm.rank == 0 and now - last_ckpt > c.output.checkpoint_every_wall))
            if due:
                self.write_checkpoint()
                self._note_progress()
                last_ckpt = time.perf_counter()
            progress.n = self.n_total  # removed groups (a gate) and removed strays leave the count
            progress.update(self.t, step, self.dt)
        progress.update(self.t, self.step, self.dt, force=True)
        self._log_decomposition()
        path = self.write_checkpoint()
        if reason == "finished":
            self.write_status("finished", EXIT_FINISHED)
            log.info(f"finished at t = {self.t:.6g} s after {self.step} steps; checkpoint {path}")
            return EXIT_FINISHED
        self.write_status("incomplete", EXIT_INCOMPLETE, reason)
        log.info(f"stopped ({reason}) at t = {self.t:.6g} s, step {self.step}; checkpoint {path}; "
                 f"continue with --restart auto (exit code {EXIT_INCOMPLETE})")
        return EXIT_INCOMPLETE

    def _log_decomposition(self) -> None:
        if self.comm.size == 1:
            return
        counts = self.comm.allgather(self.store.n_owned)
        moved = self.comm.allreduce_sum(self.halo.migrated)
        sent = self.comm.allreduce_sum(sum(self.halo.bytes.values()))
        busy = self.comm.allgather(self.busy_total)
        waited = self.comm.allgather(self._waited())
        b = self.slabs.bounds
        self.log.info(f"decomposition along axis {self.slabs.axis} (balance: {self.case.parallel.balance}): cuts "
                      f"{[round(float(v), 6) for v in b[1:-1]]}, owned per rank {counts}, {self.rebalances} rebalance(s), "
                      f"{moved} migration(s), {self.builds} list builds, {sent / 1e6:.1f} MB sent between ranks; "
                      f"compute s per rank {[round(v, 1) for v in busy]} (max / mean "
                      f"{max(busy) / max(sum(busy) / len(busy), 1e-30):.2f}), in MPI calls {[round(v, 1) for v in waited]}")

    def _fail(self, msg: str | None) -> int:
        """Health failure: report (from the rank that saw it), keep the checkpoints, dump the bad state."""
        msgs = [m for m in self.comm.allgather(msg) if m]
        self.log.error(msgs[0])
        fields = [n for n, f in FIELDS.items() if "output" in f.roles]
        write_state(os.path.join(self.out, layout.FAILURE_FILE), self.comm, "failure", local_sets(self.store, fields),
                    self._attrs("failure"), writer=self.writer)
        self.write_status("failed", EXIT_HEALTH, msgs[0])
        self.log.error(f"the bad state is in {os.path.join(self.out, layout.FAILURE_FILE)}; the last good checkpoint "
                       f"(if any) is kept in {os.path.join(self.out, layout.CHECKPOINT_DIR)}")
        return EXIT_HEALTH


def newest_checkpoint(out_dir: str) -> str | None:
    files = sorted(glob.glob(os.path.join(out_dir, layout.CHECKPOINT_DIR, "checkpoint_" + "[0-9]" * 9 + ".h5")))
    return files[-1] if files else None
