"""Wall boundary: dummy particles with extrapolated pressure (Adami, Hu & Adams 2012, JCP 231).

For a wall particle w with fluid neighbours f (Shepard sums over the kernel support):

    p_w = ( sum_f p_f W_wf + (g - a_w) . sum_f rho_f r_wf W_wf ) / sum_f W_wf,   r_wf = x_w - x_f
    rho_w = rho_0 + p_w / c_f^2                               (inverse of the linear EOS)
    vw_w = 2 v_w - sum_f v_f W_wf / sum_f W_wf                (ghost velocity; v_w without fluid)
    no-slip: the viscous term uses vw_w; free-slip: it skips walls (vw_w is then only read by the
    continuity velocity below)

Thin plates (parsph.fsi.thin): a structure particle of a thin plate sees fluid on both faces
through the plate, so the same sums are also made per side, over the fluid particles f with
sign((x_f - m_i) . n_i) = -1 and +1 (m_i, n_i: the mid-surface point and normal of its thickness
column): psd[i, side] and vwsd[i, side] are what fluid on that side sees (the fluid kernels look
them up by the side of the fluid particle); p, rho, vw keep the two-sided values for output.

Pressure clip (``walls.pressure_clip``): p_w = max(p_w, p_min_i), p_min_i = 0 where the clip
applies and -inf elsewhere (``pressure_floor``; mode 1 "accelerating", the default: wall particles
with a non-zero prescribed acceleration a_w; mode 2 "all"; mode 0 "none"). Adami's (g - a_w) term
takes the whole acceleration, but a wall moving along itself does not carry the fluid with it:
only the normal part is physical. Case 5's gate lifts at up to 15 g, so the gate particles above
the water's top corner get a large negative pressure and pull that corner into the gate (it then
rides up inside and leaves the domain); clipping removes the suction. At fixed walls the negative
values above a free surface are the consistent hydrostatic extrapolation (clipping them everywhere,
mode "all", lets a hydrostatic tank's surface corners drift: max |v| 3.6 mm/s against 2.7 mm/s
at H/dp = 20), so the default leaves them. TrixiParticles clips every dummy-particle pressure for
the same "sticking" artefact.

Impermeable tank faces (``walls.continuity``: ``floors``, the default, ``faces`` or ``wall``): in
the fluid's continuity sum (fluid.wcsph) and the velocity divergence of VEM and HPDC
(fluid.divergence), a wall particle w standing behind exactly one face of a fixed tank (with
``floors`` only the faces across the up axis: the floor, and the top of a closed tank) enters with
its continuity velocity
    vc_w = v_w + ((vw_w - v_w) . n_w) n_w,    i.e.  vc_w . n_w = 2 v_w . n_w - <v_f> . n_w,
its tangential part the wall's own (``continuity_velocity``; n_w the face's inward unit normal,
``tank_normals``, the field ``wn``). That is the normal velocity of a ghost fluid mirrored at the
face, the kinematic condition of an impermeable wall: fluid approaching the face at u_n is
compressed as if its mirror image came at it with -u_n, twice the rate of Adami's form (v_w in
continuity), which sees only the fluid side approach. Why: a dam-break front is a film of surface
particles at p ~ 0; its continuity sum from the wall is cancelled to ~1 % by that from the few
fluid neighbours it leaves at the same speed (a particle moving through a lattice alone is barely
compressed), its pressure stays at 8-48 Pa and the Adami push, about rho g dz, barely carries
gravity: with v_w in continuity such particles sank up to 1.1 dp (2D) and 0.76 dp (3D) into the
floor of case 5 and slid along inside it (fluid.wcsph, "Contact with walls", has the trials). The
tangential part is not mirrored (that trial raised the 3D velocity divergence 7x and the pressure
noise 6x), and edge and corner particles, behind two or three faces, keep v_w: mirroring either
face there let a particle into the corner and out through the floor (2D, a/dp = 40, 13 m/s).
Wall boxes (gates, obstacles), the clamp walls of structures and moving tanks (whose faces turn;
not implemented) carry no normal, so they keep Adami's form; ``wall`` restores it everywhere.
The Adami pressure, the momentum terms and the artificial viscosity keep v_w and vw_w as before.
Why floors only by default (measured 2026-12-15): with every face mirrored (``faces``) the 2D
hydrostatic tank's CI tier (H/dp = 20, 2 s) ended with the first column beside each side wall
sliding down at 3.8 mm/s (max |v| 3.79 against 2.68 mm/s with ``wall``; the case's bar 3.13),
with floors only 2.73 mm/s; in the plain dam break (cases/dam_break_2d.yaml, a/dp = 40, to 0.3 s)
the right-wall impact reached a 9.8 % density error with ``faces`` against 5.3 % with ``wall``.
It is not a growing drift but the start-up motion of the column (the surface layer settling)
damped more slowly: run on (CI tier to 6 s), max |v| with ``faces`` / ``wall`` is 10.9 / 6.4
(0.5 s), 3.80 / 2.68 (2 s), 2.07 / 1.61 (3 s), 1.13 / 1.16 mm/s (6 s); at the full tier (H/dp =
50, to 3 s) ``faces`` passes (max |v| 1.22 / 1.07 mm/s at 2 s), but its RMS speed stays near
0.4 mm/s to 3 s where ``wall``'s falls from 0.66 to 0.13 mm/s. Why it damps more slowly is not
understood (a guess, not tested: a mirrored face gives back the normal motion like a rigid mirror,
where Adami's form, v_w in continuity, yields half as much and so absorbs some of the slow
modes). ``faces`` kept the 3D dam break's fluid
closer inside the side walls (dp = 0.0125, to 0.2 s: deepest -0.41 dp beyond a side face, 2
particles beyond dp/4, against -0.97 dp and 40 with ``wall``). With ``floors`` case 5 in 2D
(dp = 0.002, to 0.07 s) has its deepest particle at -0.42 dp instead of -1.12 dp, in 3D (dp =
0.0125) -0.20 dp by 0.2 s instead of -0.76 dp, and the 3D run went through the impact past the
old health-check stop (cases/dam_break_elastic_plate_3d.yaml has the figures and what is still
wrong: impact pressures still press fluid into the floor-root seam, and fluid passes the plate's
side edges through the side walls).

A wall particle without fluid neighbours keeps p = 0, rho = rho_0. The wall's own velocity
``v_w`` enters the continuity equation of the fluid (moving walls, Adami eq. 22-23; at tank faces
with a normal, the continuity velocity above); ``a_w`` is
the wall's prescribed acceleration (zero for fixed walls; for a structure particle zero, or its
mean acceleration over the previous step with fsi.structure_acceleration).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.particles import generate
from parsph.particles.fields import SOLID, WALL
from parsph.sph import smoothing


CLIP_MODES = {"none": 0, "accelerating": 1, "all": 2}
"""walls.pressure_clip -> the integer mode the kernels take."""
SUCTION = {"none": 0, "allow": 1, "structures": 2}
"""walls.suction -> the integer mode of the fluid-boundary pressure term (fluid.wcsph)."""


def build_pressure_floor(jit):
    @jit
    def pressure_floor(mode, a_wall, i, three):
        """The floor of wall particle i's extrapolated pressure: 0 where the clip applies (module
        docstring), -inf elsewhere."""
        if mode == 2:
            return 0.0
        if mode == 1 and (a_wall[i, 0] != 0.0 or a_wall[i, 1] != 0.0 or (three and a_wall[i, 2] != 0.0)):
            return 0.0
        return -math.inf

    return pressure_floor


def build(jit, w_kernel):
    pressure_floor = build_pressure_floor(jit)

    @jit
    def extrapolate_one(i, x, v, rho, p, vw, a_wall, start, nbr, h, a_d, gvec, c2, rho0, no_slip, clip_mode, tn, tm,
                        tT, psd, vwsd):
        three = x.shape[1] == 3  # vectors as three scalars, z = 0 in 2D (see fluid.wcsph)
        p_min = pressure_floor(clip_mode, a_wall, i, three)
        r2max = 4.0 * h * h
        thin = tT[i] > 0.0
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2] if three else 0.0
        b0 = gvec[0] - a_wall[i, 0]
        b1 = gvec[1] - a_wall[i, 1]
        b2 = (gvec[2] - a_wall[i, 2]) if three else 0.0
        # index 0: fluid on the - side of a thin plate, 1: the + side (a plain wall uses both)
        sw_0 = 0.0
        sw_1 = 0.0
        sp_0 = 0.0
        sp_1 = 0.0
        srg_0 = 0.0  # (g - a_w) . sum rho_f r_wf W
        srg_1 = 0.0
        su0_0 = 0.0
        su1_0 = 0.0
        su2_0 = 0.0
        su0_1 = 0.0
        su1_1 = 0.0
        su2_1 = 0.0
        if thin:
            m0 = tm[i, 0]
            m1 = tm[i, 1]
            m2 = tm[i, 2] if three else 0.0
            n0 = tn[i, 0]
            n1 = tn[i, 1]
            n2 = tn[i, 2] if three else 0.0
        else:
            m0 = m1 = m2 = n0 = n1 = n2 = 0.0
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):  # unsigned: backend.py
            j = np.uint64(nbr[k])
            dx = xi0 - x[j, 0]
            dy = xi1 - x[j, 1]
            dz = (xi2 - x[j, 2]) if three else 0.0
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= r2max:
                continue
            wij = w_kernel(np.sqrt(r2), h, a_d)
            plus = True
            if thin:
                zj = (x[j, 2] - m2) if three else 0.0
                plus = (x[j, 0] - m0) * n0 + (x[j, 1] - m1) * n1 + zj * n2 >= 0.0
            if plus:
                sw_1 += wij
                sp_1 += p[j] * wij
                srg_1 += rho[j] * (b0 * dx + b1 * dy + b2 * dz) * wij
                su0_1 += v[j, 0] * wij
                su1_1 += v[j, 1] * wij
                if three:
                    su2_1 += v[j, 2] * wij
            else:
                sw_0 += wij
                sp_0 += p[j] * wij
                srg_0 += rho[j] * (b0 * dx + b1 * dy + b2 * dz) * wij
                su0_0 += v[j, 0] * wij
                su1_0 += v[j, 1] * wij
                if three:
                    su2_0 += v[j, 2] * wij
        if thin:
            for sd in range(2):
                sws = sw_1 if sd == 1 else sw_0
                if sws > 0.0:
                    psd[i, sd] = max(((sp_1 + srg_1) if sd == 1 else (sp_0 + srg_0)) / sws, p_min)
                else:
                    psd[i, sd] = 0.0
                if no_slip and sws > 0.0:
                    vwsd[i, sd, 0] = 2.0 * v[i, 0] - (su0_1 if sd == 1 else su0_0) / sws
                    vwsd[i, sd, 1] = 2.0 * v[i, 1] - (su1_1 if sd == 1 else su1_0) / sws
                    if three:
                        vwsd[i, sd, 2] = 2.0 * v[i, 2] - (su2_1 if sd == 1 else su2_0) / sws
                else:
                    for d in range(x.shape[1]):
                        vwsd[i, sd, d] = v[i, d]
        sw = sw_0 + sw_1
        if sw > 0.0:
            pw = max((sp_0 + sp_1 + srg_0 + srg_1) / sw, p_min)
            p[i] = pw
            rho[i] = rho0 + pw / c2
            # the ghost velocity in both slip modes: with free slip the viscous term skips walls,
            # but its normal part still enters continuity at tank faces (continuity_velocity_one)
            vw[i, 0] = 2.0 * v[i, 0] - (su0_0 + su0_1) / sw
            vw[i, 1] = 2.0 * v[i, 1] - (su1_0 + su1_1) / sw
            if three:
                vw[i, 2] = 2.0 * v[i, 2] - (su2_0 + su2_1) / sw
        else:
            p[i] = 0.0
            rho[i] = rho0
            for d in range(x.shape[1]):
                vw[i, d] = v[i, d]

    return extrapolate_one


def build_continuity(jit):
    @jit
    def continuity_velocity_one(i, v, vw, wn, out):
        """out_i = v_i + ((vw_i - v_i) . n_i) n_i: particle i's velocity in the fluid's continuity
        sum, with its normal component from the ghost velocity where it has a face normal n_i (wn,
        0 elsewhere: out_i = v_i bit for bit)."""
        three = v.shape[1] == 3
        n0 = wn[i, 0]
        n1 = wn[i, 1]
        n2 = wn[i, 2] if three else 0.0
        v0 = v[i, 0]
        v1 = v[i, 1]
        v2 = v[i, 2] if three else 0.0
        if n0 != 0.0 or n1 != 0.0 or n2 != 0.0:
            dn = (vw[i, 0] - v0) * n0 + (vw[i, 1] - v1) * n1
            if three:
                dn += (vw[i, 2] - v2) * n2
            v0 += dn * n0
            v1 += dn * n1
            v2 += dn * n2
        out[i, 0] = v0
        out[i, 1] = v1
        if three:
            out[i, 2] = v2

    return continuity_velocity_one


_extrapolate_one = build(CPU_JIT, smoothing.w)
_continuity_velocity_one = build_continuity(CPU_JIT)


@PARALLEL_JIT
def continuity_velocity(v, vw, wn, n, out):
    """out = the continuity velocity of rows 0..n-1, owned and ghosts (module docstring,
    "Impermeable tank faces"): v, with the ghost velocity's normal part at tank-face particles."""
    for i in numba.prange(n):
        _continuity_velocity_one(i, v, vw, wn, out)


def tank_normals(x: np.ndarray, lo, hi, dp: float, layers: int, open_top: bool, up_axis: int,
                 floors_only: bool = False) -> np.ndarray:
    """Inward unit normal of the face of tank [lo, hi] (its inner box, snapped as generate.tank_boxes)
    that each of the points x (the tank's wall particles at rest) lies behind: +-e_d where x is
    outside the inner box along exactly one axis d, 0 at edges and corners (outside along two or
    more axes; a particle there has no single face, and mirroring along either let fluid through
    the corner in a trial, module docstring) and inside it. ``floors_only``: only the faces across
    the up axis (floor, closed top) get theirs (walls.continuity: floors)."""
    lo_in, hi_in, _, _ = generate.tank_boxes(lo, hi, dp, layers, open_top, up_axis)
    below = x < lo_in
    above = x > hi_in
    one = (below | above).sum(axis=1) == 1
    # +1 below a lower face, -1 above an upper one: the inward normal where exactly one axis is out
    wn = np.where(one[:, None], below.astype(np.float64) - above.astype(np.float64), 0.0)
    if floors_only:
        side = np.arange(x.shape[1]) != up_axis
        wn[:, side] = 0.0
    return wn


@PARALLEL_JIT
def extrapolate_walls(x, v, rho, p, vw, a_wall, ptype, start, nbr, n, h, a_d, gvec, c2, rho0, no_slip, clip_mode, tn,
                      tm, tT, psd, vwsd):
    """Adami extrapolation for every owned wall and structure particle (see module docstring;
    structure particles are moving walls for the fluid, parsph.fsi.coupling)."""
    for i in numba.prange(n):
        if ptype[i] == WALL or ptype[i] == SOLID:
            _extrapolate_one(i, x, v, rho, p, vw, a_wall, start, nbr, h, a_d, gvec, c2, rho0, no_slip, clip_mode, tn,
                             tm, tT, psd, vwsd)
