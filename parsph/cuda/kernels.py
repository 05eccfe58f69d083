"""CUDA device functions and global kernels, compiled from the same ``build(jit, ...)`` sources as
the CPU bodies (DESIGN.md, habit 2).

Every physics module's ``build`` is called once more here with ``DEVICE_JIT``
(``numba.cuda.jit(device=True)``); each global kernel is a thin launcher ``i = cuda.grid(1);
if i < n and <type test>: body(i, ...)`` over the rows the matching CPU ``prange`` driver visits,
with the same type test. So the arithmetic a particle does on the GPU is, expression for
expression, the one it does on the CPU.

Device bodies (source module -> device functions):
  sph.smoothing      w, f
  fluid.eos          pressure, density
  boundary.walls     extrapolate_one                      (Adami wall/structure extrapolation)
                     continuity_velocity_one              (tank faces' continuity velocity)
  boundary.motion    rigid_one                            (prescribed wall motion, from Motion.frame)
  fluid.wcsph        boundary_pair, thin_boundary, fluid_rates_one
  fluid.divergence   velocity/position divergence, inner_from_surface, VEM, HPDC
  fsi.coupling       structure_force_one
  solid.materials    stress_one, energy_one
  solid.stabilisation  hourglass_one, dhgc_one, rs_prepare_one, rs_one
  solid.pairs        first_one, second_one                (the fused TLSPH passes used in runs)
  sph.cells          cell_key                             (neighbour_cell: the fixed cell-offset order)
  fsi.thin           plate_one, thin_cell_key, thin_candidates, cull_row  (thin plates: geometry, culling)
The integrator (stepping.integrator), the time-step extremes (stepping.timestep) and the
neighbour-list search (sph.neighbours) are not in ``build(jit)`` form yet; their per-particle
arithmetic is written out below with the same expressions in the same order (marked "as
stepping.integrator.predict" etc.). Moving them to ``build(jit)`` in their modules would remove
that duplication; nothing in them is CUDA-specific.

Equality with the CPU (what can break it on a real GPU):
  * FMA contraction. numba-cuda's ``fastmath=False`` leaves NVVM's default ``-fma=1`` in place,
    which fuses a*b + c into one rounding. The CPU build (LLVM without fast-math flags) never
    contracts, so fused products would differ in the last bit and the difference grows over
    steps. ``disable_fma_contraction`` (called at import on a real device) passes ``-fma=0`` to
    NVVM for every compilation without fastmath, by wrapping ``numba.cuda.cudadrv.nvvm.compile_ir``
    (numba-cuda 0.30 has no public option for it; the wrapper is a no-op if the internal moves).
    The CPU contracts only with PARSPH_FMA=1 (parsph.backend, opt-in): device and CPU then agree
    to rounding, not bitwise.
    ``prec_div`` and ``prec_sqrt`` are on by default (IEEE division and square root), as on the CPU.
  * Transcendentals. ``math.log`` (neo-Hookean stress only) comes from libdevice on the GPU and
    from the C library on the CPU: both are faithfully rounded but may differ by one ulp.
    Saint-Venant-Kirchhoff, the fluid, walls, coupling, VEM and HPDC use only + - * / sqrt floor.
  * Summation order is not a risk: every body sums its own neighbours serially in CSR order, and
    the device builds the CSR list in (cell offset, gid) order exactly like the CPU (driver.py);
    reductions are maxima and minima (exact in any order). No kernel uses float atomics.
numba-cuda 0.30.4 cannot lower ``np.sqrt`` / ``np.ceil`` on scalars for the CUDA target (the
shared bodies use them): ``register_scalar_ufuncs`` adds libdevice loops for both (see there).
Every kernel launched by the tests compiles to PTX for sm_90 without a GPU
(tests/unit/test_cuda_backend.py), with no contracted FMA except inside libdevice's log.
Under the simulator (NUMBA_ENABLE_CUDASIM=1) the bodies run as Python on numpy float64 scalars:
IEEE double arithmetic without contraction, so results equal the CPU to the last bit in practice.
"""
from __future__ import annotations

import math
import types

import numpy as np
from numba import cuda, int64

from parsph.boundary import guard, motion, walls
from parsph.fluid import divergence, eos, wcsph
from parsph.fsi import coupling, thin
from parsph.particles.fields import FLUID, SOLID, WALL
from parsph.solid import materials, pairs, stabilisation
from parsph.sph import cells, smoothing

BOTH, FLUID_ONLY, SOLID_ONLY = 0, 1, 2  # = stepping.integrator (imported below for the check)
TPB = 128  # threads per block of the per-particle kernels


def simulator() -> bool:
    """True when numba-cuda runs its CPU simulator (NUMBA_ENABLE_CUDASIM=1 at import)."""
    return "simulator" in getattr(cuda.jit, "__module__", "")


def disable_fma_contraction() -> bool:
    """Make NVVM compile without FMA contraction (``-fma=0``) unless fastmath is asked for.
    Returns True when the hook is in place (idempotent; False in the simulator or when the
    internal function it wraps is not where numba-cuda 0.30 keeps it)."""
    if simulator():
        return False
    try:
        from numba.cuda.cudadrv import nvvm
    except ImportError:  # pragma: no cover - other numba-cuda layouts
        return False
    orig = getattr(nvvm, "compile_ir", None)
    if orig is None:
        return False
    if getattr(orig, "_parsph_no_fma", False):
        return True

    def compile_ir(llvmir, **options):
        if not options.get("fastmath", False):
            options.setdefault("fma", False)
        return orig(llvmir, **options)

    compile_ir._parsph_no_fma = True
    nvvm.compile_ir = compile_ir
    return True


NO_FMA = disable_fma_contraction()

def sequential_simulator_blocks() -> bool:
    """Run the simulator's blocks one thread after another (start, join) instead of all at once
    under its polling loop. Returns True when the hook is in place (idempotent; False outside the
    simulator or where numba-cuda's ``BlockManager`` is not as 0.30 has it).

    Why: numba-cuda's ``BlockManager.run`` starts every thread of a block as a Python thread and
    polls them in a busy loop on the launching thread until they end; the poller holds the GIL
    while the block's threads wait for it, so the time a launch takes depends on how the
    interpreter hands the GIL over (switch interval, load): the 3D thin-plate kernel checks
    (mostly culling) took 109 s cold here one day, more than 600 s here warm on 2026-12-24 (the
    launching thread active, every block thread idle waiting for the GIL: py-spy) and more than
    1200 s and 1487 s in two CI runs; 18 s with this hook, same results. No parsph
    kernel synchronises a block (one thread per row, grid-stride reductions, no shared memory, no
    ``syncthreads``), so the threads of a block may run in turn: each still runs as the
    simulator's ``BlockThread`` (its threadIdx and blockIdx are what the kernel reads), the
    launcher waits on ``join`` (releasing the GIL) and re-raises a thread's exception as the
    simulator does. A kernel that calls ``syncthreads`` under this hook raises instead of
    waiting forever."""
    if not simulator():
        return False
    from numba.cuda.simulator import kernel as sim_kernel

    manager, thread = getattr(sim_kernel, "BlockManager", None), getattr(sim_kernel, "BlockThread", None)
    if manager is None or thread is None or not hasattr(manager, "run"):
        return False
    if getattr(manager, "_parsph_sequential", False):
        return True

    def no_syncthreads(self, *args):
        raise RuntimeError("parsph runs the simulator's threads of a block one after another "
                           "(parsph.cuda.kernels.sequential_simulator_blocks): a kernel may not call syncthreads")

    def run(self, grid_point, *args):
        for block_point in np.ndindex(*self._block_dim):
            t = thread(lambda: self._f(*args), self, grid_point, block_point, self._debug)
            t.syncthreads = types.MethodType(no_syncthreads, t)
            t.start()
            t.join()
            if t.exception:
                raise t.exception[0].with_traceback(t.exception[1])

    manager.run = run
    manager._parsph_sequential = True
    return True


SEQUENTIAL_SIMULATOR = sequential_simulator_blocks()


def register_scalar_ufuncs() -> list[str]:
    """Give numba-cuda CUDA lowerings for ``np.sqrt`` and ``np.ceil`` on float scalars.

    numba-cuda 0.30.4 types these ufuncs on scalars but its CUDA ufunc table has no loop for
    them (lowering fails with ``KeyError: <ufunc 'sqrt'>``), and the shared bodies (walls,
    wcsph, divergence, coupling) call ``np.sqrt`` and ``np.ceil`` on scalars. The loops added
    here are libdevice's ``__nv_sqrt`` (IEEE round-to-nearest with numba-cuda's default
    prec_sqrt=1, so bitwise the CPU's llvm.sqrt) and ``__nv_ceil`` (exact). Returns the names
    added (none where numba-cuda has them, or in the simulator). The cleaner fix is
    ``math.sqrt`` / ``math.ceil`` in those sources (bitwise the same on the CPU)."""
    if simulator():
        return []
    from numba.cuda import ufuncs
    from numba.cuda.mathimpl import get_unary_impl_for_fn_and_ty

    db = ufuncs.ufunc_db()
    added = []
    for uf, fn in ((np.sqrt, math.sqrt), (np.ceil, math.ceil)):
        if uf in db:
            continue

        def impl(context, builder, sig, args, fn=fn):
            return get_unary_impl_for_fn_and_ty(fn, sig.args[0])(context, builder, sig, args)

        db[uf] = {"f->f": impl, "d->d": impl}
        added.append(uf.__name__)
    return added


SCALAR_UFUNCS_ADDED = register_scalar_ufuncs()

DEVICE_JIT = cuda.jit(device=True, fastmath=False)
KERNEL_JIT = cuda.jit(fastmath=False)

# ------------------------------------------------------------------ device bodies (shared sources)
w, f = smoothing.build(DEVICE_JIT)
pressure, density = eos.build(DEVICE_JIT)
extrapolate_one = walls.build(DEVICE_JIT, w)
continuity_velocity_one = walls.build_continuity(DEVICE_JIT)
rigid_one = motion.build(DEVICE_JIT)
guard_one = guard.build(DEVICE_JIT)
div_bodies = divergence.build(DEVICE_JIT, w, f)
pair_suction, boundary_pair, thin_boundary, fluid_rates_one, fluid_rates_dc_one = wcsph.build(DEVICE_JIT, f,
                                                                                       div_bodies.vem_hpdc_pair)
structure_force_one = coupling.build(DEVICE_JIT, f, pair_suction, boundary_pair, thin_boundary)
stress_one, energy_one = materials.build(DEVICE_JIT)
hourglass_one, dhgc_one, rs_prepare_one, rs_one = stabilisation.build(DEVICE_JIT, w, f)
first_one, second_one = pairs.build(DEVICE_JIT, stress_one, rs_prepare_one)
mirror_one, neighbour_stress_one, transfer_all = pairs.build_mirror(DEVICE_JIT)
cell_key = DEVICE_JIT(cells.neighbour_cell.py_func)  # the CPU's cell-offset order (sph.cells)
is_thin, plate_one, thin_cell_key, thin_candidates, cull_row = thin.build(DEVICE_JIT, cell_key)

_velocity_divergence_one = div_bodies.velocity_divergence
_position_divergence_one = div_bodies.position_divergence
_inner_from_surface_one = div_bodies.inner_from_surface
_vem_pressure_one = div_bodies.vem_pressure
_vem_acceleration_one = div_bodies.vem_acceleration
_hpdc_rate_one = div_bodies.hpdc_rate
_hpdc_acceleration_one = div_bodies.hpdc_acceleration


def blocks(n: int) -> int:
    return max(1, (int(n) + TPB - 1) // TPB)


def launch(kernel, n, *args):
    """kernel[blocks, TPB](*args) over n threads (nothing for n = 0)."""
    if n > 0:
        kernel[blocks(n), TPB](*args)


# ------------------------------------------------------------------ fluid, walls, coupling
@KERNEL_JIT
def k_eos(rho, p, ptype, n, c2, rho0):
    """as fluid.eos.update_fluid_pressure"""
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        p[i] = pressure(rho[i], c2, rho0)


@KERNEL_JIT
def k_rigid_motion(gid, X, lo, hi, frame, n, x, v, aw):
    """as Simulation._apply_motions for one group: x, v, aw of the rows with lo <= gid < hi
    (selected by gid: the device keeps rows in its own order) from X and the group's
    ``Motion.frame(t)`` (FRAME_SIZE floats, passed by value)."""
    i = cuda.grid(1)
    if i < n and gid[i] >= lo and gid[i] < hi:
        rigid_one(X, i, frame, x, v, aw)


@KERNEL_JIT
def k_rigid_mounted(mnt, which, X, frame, n, x, v, aw):
    """as Simulation._apply_mounted for entry ``which - 1`` of Simulation.mounted: x, v, aw of the
    rows with mnt == which (clamped particles carried by a moving wall group) from X and the
    group's ``Motion.frame(t)``."""
    i = cuda.grid(1)
    if i < n and mnt[i] == which:
        rigid_one(X, i, frame, x, v, aw)


@KERNEL_JIT
def k_walls(x, v, rho, p, vw, a_wall, ptype, start, nbr, n, h, a_d, gvec, c2, rho0, no_slip, clip_mode, tn, tm, tT, psd,
            vwsd):
    """as boundary.walls.extrapolate_walls"""
    i = cuda.grid(1)
    if i < n and (ptype[i] == WALL or ptype[i] == SOLID):
        extrapolate_one(i, x, v, rho, p, vw, a_wall, start, nbr, h, a_d, gvec, c2, rho0, no_slip, clip_mode, tn, tm, tT, psd,
                        vwsd)


@KERNEL_JIT
def k_continuity_velocity(v, vw, wn, n, out):
    """as boundary.walls.continuity_velocity (every row, owned and ghosts)"""
    i = cuda.grid(1)
    if i < n:
        continuity_velocity_one(i, v, vw, wn, out)


@KERNEL_JIT
def k_fluid_rates(x, v, vc, vw, rho, p, m, ptype, start, nbr, n, h, a_d, gvec, c0, rho0,
                  diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic, plates, dc):
    """as fluid.wcsph.fluid_rates (``plates``: the tuple (aw, tn, tm, tT, psd, vwsd) of device arrays
    and the integer modes; ``dc``: (want_vem, want_hpdc, p_vem, psi), device arrays)"""
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        if dc[0] or dc[1]:  # the same for every thread: no divergence
            fluid_rates_dc_one(i, x, v, vc, vw, rho, p, m, ptype, start, nbr, h, a_d, gvec, c0, rho0,
                               diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic, plates, dc)
        else:
            fluid_rates_one(i, x, v, vc, vw, rho, p, m, ptype, start, nbr, h, a_d, gvec, c0, rho0,
                            diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic, plates, dc)


@KERNEL_JIT
def k_velocity_divergence(x, v, rho, m, ptype, start, nbr, n, h, a_d, out):
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        _velocity_divergence_one(i, x, v, rho, m, start, nbr, h, a_d, out)


@KERNEL_JIT
def k_position_divergence(x, rho, m, ptype, start, nbr, n, h, a_d, out):
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        out[i] = _position_divergence_one(i, x, rho, m, start, nbr, h, a_d)


@KERNEL_JIT
def k_free_surface(x, rho, m, ptype, start, nbr, n, h, a_d, threshold, out_surface):
    """as fluid.divergence.free_surface"""
    i = cuda.grid(1)
    if i < n:
        s = 0
        if ptype[i] == FLUID:
            if _position_divergence_one(i, x, rho, m, start, nbr, h, a_d) < threshold:
                s = 1
        out_surface[i] = s


@KERNEL_JIT
def k_inner_from_surface(x, ptype, surface, start, nbr, n, h, out_inner):
    """as fluid.divergence.inner_from_surface"""
    i = cuda.grid(1)
    if i < n:
        s = 0
        if ptype[i] == FLUID:
            s = _inner_from_surface_one(i, x, ptype, surface, start, nbr, h)
        out_inner[i] = s


@KERNEL_JIT
def k_vem_pressure(rho, div_prev, c, dt, ptype, n, out):
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        _vem_pressure_one(i, rho, div_prev, c, dt, out)


@KERNEL_JIT
def k_vem_acceleration(x, rho, m, ptype, p_vem, inner, start, nbr, n, h, a_d, out):
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        _vem_acceleration_one(i, x, rho, m, ptype, p_vem, inner, start, nbr, h, a_d, out)


@KERNEL_JIT
def k_hpdc_rate(psi, div, p, rho, ptype, n, c_h, K_p, h, out):
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        _hpdc_rate_one(i, psi, div, p, rho, c_h, K_p, h, out)


@KERNEL_JIT
def k_hpdc_acceleration(x, rho, m, ptype, psi, start, nbr, n, h, a_d, out):
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        _hpdc_acceleration_one(i, x, rho, m, ptype, psi, start, nbr, h, a_d, out)


@KERNEL_JIT
def k_structure_force(x, v, vw, rho, p, mf, m, ptype, start, nbr, n, h, a_d, c0, viscosity, nu, alpha_av,
                      no_slip, inner, tic, pvem, vem, psi, hpdc, out, rho0, gvec, plates):
    """as fsi.coupling.structure_force"""
    j = cuda.grid(1)
    if j < n and ptype[j] == SOLID:
        structure_force_one(j, x, v, vw, rho, p, mf, m, ptype, start, nbr, h, a_d, c0, viscosity, nu,
                            alpha_av, no_slip, inner, tic, pvem, vem, psi, hpdc, out, rho0, gvec, plates)


@KERNEL_JIT
def k_fluid_velocity(v, vbar, ptype, n, out):
    """The velocity the fluid sees when sub-cycling: v, with vbar on structure rows."""
    i = cuda.grid(1)
    if i < n:
        if ptype[i] == SOLID:
            for d in range(v.shape[1]):
                out[i, d] = vbar[i, d]
        else:
            for d in range(v.shape[1]):
                out[i, d] = v[i, d]


# ------------------------------------------------------------------ thin plates (fsi.thin)
CULL_CAP = 128  # candidates a thread keeps in local memory; beyond, fsi.thin's cull_row searches again


@KERNEL_JIT
def k_plate(idx, F, a, x, ptype, tT, td0, tn, tm, n):
    """as fsi.thin.plate_geometry for one body's owned rows: compact row r is store row idx[r],
    its F the body's compact F[r] (normal axis a)."""
    r = cuda.grid(1)
    if r < n:
        k = idx[r]
        if is_thin(ptype, tT, k):
            plate_one(k, r, a, x, F, td0, tn, tm)


@KERNEL_JIT
def k_thin_cells(coords, ptype, tT, cmin, ncell, flag, n):
    """as fsi.thin._thin_cells: flag[key] = 1 for every cell holding a thin-plate particle (every
    writer writes the same 1, so the race is harmless); flag zeroed beforehand."""
    k = cuda.grid(1)
    if k < n:
        key = thin_cell_key(k, coords, ptype, tT, cmin, ncell)
        if key >= 0:
            flag[key] = 1


@KERNEL_JIT
def k_cull(x, gid, ptype, tT, tn, tm, start, nbr, n, r2max, r2tan, coords, order, cell_start, cmin, ncell, cflag,
           cstart, out, fill, cap):
    """One row of fsi.thin.cull (count pass: fill = False; fill pass: fill = True), with the
    candidates in a local array of min(cap, CULL_CAP) (cap < CULL_CAP only to test the
    search-again branch). Unlike the CPU's fill, the fill pass decides the pairs again: a byte per
    list entry would cost a quarter of the list's memory."""
    i = cuda.grid(1)
    if i < n:
        buf = cuda.local.array(CULL_CAP, int64)
        c = min(cap, CULL_CAP)
        nk = 0
        if not is_thin(ptype, tT, i):
            nk = thin_candidates(i, -1, x, gid, ptype, tT, tn, tm, coords, order, cell_start, cmin, ncell, cflag, r2max,
                                 r2tan, buf, c)
        cull_row(i, nk, buf, c, x, gid, ptype, tT, tn, tm, start, nbr, r2max, r2tan, coords, order, cell_start, cmin,
                 ncell, cflag, cstart, out, fill, out, -1)


# ------------------------------------------------------------------ structures (pairs.py passes)
@KERNEL_JIT
def k_first(x, X, start, nbr, gi, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho, n):
    """as solid.pairs.first_all over rows 0..n-1"""
    i = cuda.grid(1)
    if i < n:
        first_one(i, x, X, start, nbr, gi, we, den, lam, mu, model, rho0, F, S, P, herr, B, rho)


@KERNEL_JIT
def k_second(x, v, X, start, nbr, ga, gj, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc, n):
    """as solid.pairs.second_all over rows 0..n-1"""
    i = cuda.grid(1)
    if i < n:
        second_one(i, x, v, X, start, nbr, ga, gj, wh, fr, P, F, alpha, B, rho, rho0, Ey, c0, hg, rs, fixed, acc)


@KERNEL_JIT
def k_mirror(mg, mm, idx, X, x, v, n):
    """as solid.pairs.mirror_rows: the mirror clamp's images follow their free particles"""
    r = cuda.grid(1)
    if r < n:
        mirror_one(r, mg, mm, idx, X, x, v)


@KERNEL_JIT
def k_zero_mat_rows(P, rows, n):
    """P[rows[r]] = 0 (bodies.Bodies.first_pass: a mirror clamp carries no stress)"""
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        for a in range(P.shape[1]):
            for b in range(P.shape[2]):
                P[i, a, b] = 0.0


@KERNEL_JIT
def k_neighbour_stress(mg, start, nbr, gj, P, rho0, acc, n):
    """as solid.pairs.neighbour_stress_rows"""
    r = cuda.grid(1)
    if r < n:
        neighbour_stress_one(r, mg, start, nbr, gj, P, rho0, acc)


@KERNEL_JIT
def k_mirror_transfer(mm, ag, acc, n):
    """as solid.pairs.mirror_transfer: one thread, the rows in order (a mirror may receive from two
    images on a short plate: no race, the CPU's order)"""
    if cuda.grid(1) == 0:
        transfer_all(mm, ag, acc)


@KERNEL_JIT
def k_dhgc(err, hist, k, alpha_min, alpha_max, e_floor, push, alpha, n):
    """as solid.stabilisation._dhgc_all"""
    i = cuda.grid(1)
    if i < n:
        dhgc_one(i, i, err, hist, k, alpha_min, alpha_max, e_floor, push, alpha)


@KERNEL_JIT
def k_hourglass(x, X, V0, rho0, start, nbr, h, a_d, F, alpha, Ey, fixed, acc, n):
    i = cuda.grid(1)
    if i < n:
        hourglass_one(i, x, X, V0, rho0, start, nbr, h, a_d, F, alpha, Ey, fixed, acc)


@KERNEL_JIT
def k_rs(x, v, X, V0, rho0, start, nbr, h, a_d, B, rho, c0, symmetric, fixed, acc, n):
    i = cuda.grid(1)
    if i < n:
        rs_one(i, x, v, X, V0, rho0, start, nbr, h, a_d, B, rho, c0, symmetric, fixed, acc)


@KERNEL_JIT
def k_fill(a, value, n):
    i = cuda.grid(1)
    if i < n:
        a[i] = value


@KERNEL_JIT
def k_gather_vec(src, idx, out, n):
    """out[r] = src[idx[r]] for vector rows."""
    r = cuda.grid(1)
    if r < n:
        j = idx[r]
        for d in range(src.shape[1]):
            out[r, d] = src[j, d]


@KERNEL_JIT
def k_solid_acceleration(acc, gvec, afsi, idx, fixed, a, n):
    """a[idx[r]] = acc_r + g + afsi (0 where clamped): the end of bodies.Bodies.second_pass."""
    r = cuda.grid(1)
    if r < n:
        i = idx[r]
        for d in range(a.shape[1]):
            if fixed[r]:
                a[i, d] = 0.0
            else:
                a[i, d] = acc[r, d] + gvec[d] + afsi[i, d]


# ------------------------------------------------------------------ integrator (as stepping.integrator)
@cuda.jit(device=True)
def _moves(t, fixed, which):
    if t == FLUID:
        return which != SOLID_ONLY
    return t == SOLID and fixed == 0 and which != FLUID_ONLY


@KERNEL_JIT
def k_save_start(x, v, rho, x0, v0, rho0, n, ptype, fixed, which):
    i = cuda.grid(1)
    if i < n:
        if which != BOTH and not _moves(ptype[i], fixed[i], which):
            return
        rho0[i] = rho[i]
        for d in range(x.shape[1]):
            x0[i, d] = x[i, d]
            v0[i, d] = v[i, d]


@KERNEL_JIT
def k_predict(x, v, rho, x0, v0, rho0, a, drho, ptype, fixed, n, hdt, which):
    """hdt = 0.5 dt (computed once, as in stepping.integrator.predict)"""
    i = cuda.grid(1)
    if i < n:
        t = ptype[i]
        if _moves(t, fixed[i], which):
            if t == FLUID:
                rho[i] = rho0[i] + hdt * drho[i]
            for d in range(x.shape[1]):
                v[i, d] = v0[i, d] + hdt * a[i, d]
                x[i, d] = x0[i, d] + hdt * v0[i, d]


@KERNEL_JIT
def k_guard(x, v, ptype, n, faces, count):
    """as boundary.guard.guard (count[0]: the reflections, added atomically)"""
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        hits = guard_one(i, x, v, faces)
        if hits > 0:
            cuda.atomic.add(count, 0, hits)


@KERNEL_JIT
def k_correct(x, v, rho, x0, v0, rho0, a, drho, ptype, fixed, n, dt, hdt, which):
    i = cuda.grid(1)
    if i < n:
        t = ptype[i]
        if _moves(t, fixed[i], which):
            if t == FLUID:
                rho[i] = rho0[i] + dt * drho[i]
            for d in range(x.shape[1]):
                vn = v0[i, d] + dt * a[i, d]
                v[i, d] = vn
                x[i, d] = x0[i, d] + hdt * (v0[i, d] + vn)


@KERNEL_JIT
def k_save_rows(x, v, x0, v0, rows, n):
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        for d in range(x.shape[1]):
            x0[i, d] = x[i, d]
            v0[i, d] = v[i, d]


@KERNEL_JIT
def k_drift_rows(x, x0, v0, fixed, rows, hdt, n):
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        if fixed[i] == 0:
            for d in range(x.shape[1]):
                x[i, d] = x0[i, d] + hdt * v0[i, d]


@KERNEL_JIT
def k_correct_rows(x, v, x0, v0, a, fixed, rows, dt, hdt, n):
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        if fixed[i] == 0:
            for d in range(x.shape[1]):
                vn = v0[i, d] + dt * a[i, d]
                v[i, d] = vn
                x[i, d] = x0[i, d] + hdt * (v0[i, d] + vn)


@KERNEL_JIT
def k_psi_stage(psi, psi0, dpsi, divu, div, ptype, n, stage, fac, hpdc):
    """Simulation._divergence_stage: 0 start (psi0 = psi), 1 predict (psi = psi0 + fac dpsi,
    fac = 0.5 dt), 2 correct (psi = psi0 + fac dpsi, fac = dt; divu = div)."""
    i = cuda.grid(1)
    if i < n and ptype[i] == FLUID:
        if stage == 0:
            psi0[i] = psi[i]
        else:
            if hpdc:
                psi[i] = psi0[i] + fac * dpsi[i]
            if stage == 2:
                divu[i] = div[i]


@KERNEL_JIT
def k_rows_rate(x, v, xs0, vs0, rows, dt, vbar, aw, with_aw, n):
    """vbar = (x - xs0)/dt and, with_aw (fsi.structure_acceleration), aw = (v - vs0)/dt on
    structure rows (end of the multi-rate step)."""
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        for d in range(x.shape[1]):
            vbar[i, d] = (x[i, d] - xs0[r, d]) / dt
            if with_aw:
                aw[i, d] = (v[i, d] - vs0[r, d]) / dt


@KERNEL_JIT
def k_rows_accel(v, v0, rows, dt, aw, n):
    """aw = (v - v0)/dt on structure rows (end of the single-rate FSI step)."""
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        for d in range(v.shape[1]):
            aw[i, d] = (v[i, d] - v0[i, d]) / dt


# ------------------------------------------------------------------ reductions (exact: max/min)
@KERNEL_JIT
def k_fluid_extremes(v, a, ptype, n, vm, am):
    """|v|^2 and |a|^2 of fluid rows, 0 elsewhere (as stepping.timestep.fluid_extremes)."""
    i = cuda.grid(1)
    if i < n:
        s = 0.0
        t = 0.0
        if ptype[i] == FLUID:
            for d in range(v.shape[1]):
                s += v[i, d] * v[i, d]
                t += a[i, d] * a[i, d]
        vm[i] = s
        am[i] = t


@KERNEL_JIT
def k_pressure_speed2(p, rho, ptype, n, out):
    """|p|/rho on fluid rows, 0 elsewhere (as fluid.divergence._max_pressure_speed2)."""
    i = cuda.grid(1)
    if i < n:
        s = 0.0
        if ptype[i] == FLUID:
            s = abs(p[i]) / rho[i]
        out[i] = s


@KERNEL_JIT
def k_displacement2(x, xb, n, out):
    """|x - xb|^2 (as stepping.integrator.max_displacement)."""
    i = cuda.grid(1)
    if i < n:
        s = 0.0
        for d in range(x.shape[1]):
            t = x[i, d] - xb[i, d]
            s += t * t
        out[i] = s


@KERNEL_JIT
def k_speed2_rows(v, rows, n, out):
    """|v|^2 of structure rows (bodies.Bodies.time_step)."""
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        s = 0.0
        for d in range(v.shape[1]):
            s += v[i, d] * v[i, d]
        out[r] = s


@KERNEL_JIT
def k_strided_max(a, n, stride, out):
    """out[t] = max(a[t], a[t + stride], ...) for t < stride (a >= 0 here; 0 if none)."""
    t = cuda.grid(1)
    if t < stride:
        best = 0.0
        k = t
        while k < n:
            if a[k] > best:
                best = a[k]
            k += stride
        out[t] = best


@KERNEL_JIT
def k_strided_minmax_i8(c, col, n, stride, lo, hi):
    """lo[t], hi[t] = min, max of c[t::stride, col] (integer cell coordinates)."""
    t = cuda.grid(1)
    if t < stride and t < n:
        a = c[t, col]
        b = a
        k = t + stride
        while k < n:
            u = c[k, col]
            if u < a:
                a = u
            if u > b:
                b = u
            k += stride
        lo[t] = a
        hi[t] = b


# ------------------------------------------------------------------ halo staging (host buffers)
@KERNEL_JIT
def k_pack(a2, rows, buf, pos, col, n):
    """buf[pos[r], col + c] = a2[rows[r], c]: the send side of a halo refresh (a field viewed as
    (N, k) into its k columns of the float64 buffer, from ``col`` on; pos: the rows' places in the
    buffer). Integer fields are converted, as parallel.exchange._pack does."""
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        b = pos[r]
        for c in range(a2.shape[1]):
            buf[b, col + c] = a2[i, c]


@KERNEL_JIT
def k_unpack(buf, pos, col, a2, rows, n):
    """a2[rows[r], c] = buf[pos[r], col + c]: the receive side (rows: the ghost rows)."""
    r = cuda.grid(1)
    if r < n:
        i = rows[r]
        b = pos[r]
        for c in range(a2.shape[1]):
            a2[i, c] = buf[b, col + c]


def _check_constants():
    from parsph.stepping import integrator

    assert (integrator.BOTH, integrator.FLUID_ONLY, integrator.SOLID_ONLY) == (BOTH, FLUID_ONLY, SOLID_ONLY)


_check_constants()
