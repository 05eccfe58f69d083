"""Weakly compressible delta-SPH rates for fluid particles (VALIDATION.md, "Scheme formulas").

With F_ij = (dW/dr)/r (so grad_i W_ij = F_ij r_ij), V_j = m_j / rho_j, u_ij = v_i - v_j:

Continuity with density diffusion (delta-SPH; Molteni & Colagrossi 2009, Fourtakas et al. 2019):
    drho_i/dt = rho_i sum_j u_ij . grad_i W_ij V_j + D_i
    (= -rho_i (div u)_i. VALIDATION.md and the talk print a minus sign with u_ij = u_i - u_j: that
    matches grad_j W_ij = -grad_i W_ij; with grad_i the sign is +, which compresses approaching
    particles; the physics test of the continuity rate checks this.)
    For a boundary neighbour j, u_ij = v_i - vc_j with vc_j its continuity velocity (v_j; at a
    fixed tank's face the normal part of the ghost velocity: parsph.boundary.walls, "Impermeable
    tank faces", walls.continuity); fluid.divergence sums the same products.
    D_i = 2 delta h c_f sum_{j fluid} psi_ij (r_ji . grad_i W_ij)/|r_ij|^2 V_j
        = -2 delta h c_f sum_{j fluid} psi_ij F_ij V_j
    Molteni-Colagrossi: psi_ij = rho_j - rho_i
    Fourtakas (default): psi_ij = (rho_j - rho_i) - (rho_j^H - rho_i^H),
        rho_j^H - rho_i^H = rho_0 g.(x_j - x_i)/c_f^2 = -rho_0 g.r_ij / c_f^2
        (the hydrostatic part, which diffusion must not smear out); only fluid-fluid pairs.

Momentum (Monaghan 1992 symmetric pressure term; Morris et al. 1997 laminar viscosity, the form
of Lo & Shao 2002 used by DualSPHysics):
    du_i/dt = -sum_j m_j (p_i + p_j)/(rho_i rho_j) grad_i W_ij
              + sum_j m_j 4 nu (r_ij . grad_i W_ij) u~_ij / ((rho_i + rho_j)(|r_ij|^2 + eta^2)) + g
    eta = 0.1 h; u~_ij = v_i - vw_j, with vw_j the wall's ghost velocity (no-slip) and walls
    skipped in the viscous sum for free-slip.
  or Monaghan (1992) artificial viscosity in place of the laminar term:
    Pi_ij = -alpha c_f mu_ij / rho_bar_ij for u_ij.r_ij < 0, mu_ij = h u_ij.r_ij/(|r_ij|^2+eta^2),
    du_i/dt += -sum_j m_j Pi_ij grad_i W_ij.

Pressure switch (with VEM; Khayyer et al. 2023, VALIDATION.md): for an inner particle (Omega_IN,
fluid.divergence.inner_set) with p_i < 0 the pair uses p_j - p_i in place of p_i + p_j
(``tic``), which removes the tensile instability of the symmetric form inside the fluid; boundary
pairs (walls, structures) use the same switched p_i.

Divergence control (``dc``): the VEM and HPDC accelerations of fluid.divergence (formulas in its
docstring) are summed in this same neighbour loop, with the products and order of
``divergence.vem_hpdc_acceleration_one``, and added after the momentum sum as
a_i = ((sum + g) + a_i^VEM) + a_i^HPDC, so the fused result is bit for bit the separate kernels'
(tested). Why: each neighbour loop costs about as much as the whole fluid-rates loop whatever it
computes; p^VEM (from the previous step's divergence), psi and the inner flags are all known
before this loop.

Boundary particles (walls and structures) enter through one pair function, ``boundary_pair``,
which the FSI coupling also evaluates (parsph.fsi.coupling), so the fluid-structure forces are
equal and opposite pair by pair.

Thin plates (parsph.fsi.thin; VALIDATION.md "Thin plates"): a structure particle j of a plate
thinner than the kernel support (tT_j > 0) is seen from the side sd of fluid particle i
(sd = [(x_i - m_j) . n_j >= 0], m_j, n_j its mid-surface point and normal) with that side's
extrapolated pressure psd_j,sd and ghost velocity vwsd_j,sd, rho = rho0 + p/c_f^2, and together
with n_c = ceil(2h/T) - 1 copies of itself displaced away from i by c T n_j (c = 1..n_c, T the
plate thickness), which complete the boundary the kernel support needs behind a plate of only
T/dp layers (the fluid on the far side is culled from the lists, parsph.fsi.thin). A copy
carries p_c = max(p_sd + rho_sd (g - a_j) . (x_c - x_j), p_min_j), the Adami hydrostatic
extrapolation to its position with j's wall pressure clip (parsph.boundary.walls), and enters continuity, pressure and viscous terms like any boundary particle; the
coupling gives the structure particle the opposite of all of them. Copies are not used by the
divergence kernels (fluid.divergence): near a plate their boundary sums are incomplete.

Contact with thin plates (``fsi.contact_radius`` r_c in dp, ``fsi.contact_stiffness`` kappa): a
fluid particle i closer than r_c to thin-plate particle j (the particle itself, not its copies)
gets, besides the boundary terms above,
    a_i += kappa c_f^2 / r_c (1 - r/r_c)^2 r_ij / r,        r = |r_ij| < r_c,
and the coupling gives j the opposite of m_i times it (parsph.fsi.coupling, from this same
function). It is the gradient of the pair potential kappa c_f^2 / 3 (1 - r/r_c)^3 (per unit mass of
i): central and conservative, so momentum, angular momentum and energy keep their balance. Why:
the Adami boundary pushes with the fluid's pressure, which is about 0 at a free surface or a
splash front, and the one-sided boundary of a thin plate changes sides once a particle has passed
its mid-surface, so nothing kept such particles out of a 2-layer plate (the impact case
cases/thin_plate_impact_2d.yaml: half of all outputs had a particle closer than 0.5 dp, 6.4 %
closer than 0.25 dp, down to 0.007 dp). The idea is the repulsive boundary force of Monaghan
(1994) and Monaghan & Kajtar (2009), here only inside r_c: with r_c = 0.75 dp (default) it never
acts at the lattice spacing dp of fluid at rest beside a plate, so the Adami boundary alone
carries hydrostatic and slow flows. kappa = 0.1 (default) puts the barrier kappa c_f^2 / 3 at the
kinetic energy of a particle at 0.26 c_f = 2.6 U_ref, above any speed the fluid's sound speed
allows. Measured on the impact case: fraction of outputs below 0.5 dp 54 % -> 1.0 %, minimum
0.007 -> 0.47 dp, mean force on the plate over 0.1-0.2 s and 0.2-0.3 s within 0.6 % and 3.8 % of
the run without. ``fsi.contact_stiffness: 0`` switches it off. Its stiffness at contact,
omega = sqrt(2 kappa) c_f / r_c, is 0.24 / dt of the acoustic step (CFL 0.2, h = 2 dp) at the
defaults: well inside the explicit integrator's stable range, and the force limit of the fluid
step (stepping.timestep) sees its acceleration like any other.

Contact with walls (``walls.contact_radius``, ``walls.contact_stiffness``; off by default): the
same force between a fluid particle and a wall particle (tanks, wall boxes, moving gates; not
thick structures, which would owe the structure its reaction), added to the Adami pair; a wall
is prescribed, so nothing is given back. The problem it addresses: a dam-break front is a film of
surface particles at p ~ 0, the wall pressure extrapolated from them is about rho g dz, and the
wall push barely carries gravity (case 5, 2D, dp = 0.002: mean +9 to +17 m/s^2 on a front
particle that ran 1.1 dp into the floor by 0.07 s). With r_c = 0.75 dp it acts only below the
lattice spacing: on a 2D floor a particle between two wall particles feels it from 0.06 dp above
the floor surface down, in a 3D square lattice's hollow from 0.25 dp below it; fluid resting one
spacing above the wall's first row (a hydrostatic tank) never does. Measured (2026-12-15, case 5
to 0.07 s in 2D at dp = 0.002 and to ~0.2 s in 3D at dp = 0.0125; deepest fluid particle below
the floor surface): Adami walls (the default) 2D -1.12 dp, 3D -0.76 dp by 0.2 s; contact at
kappa = 0.1 with Adami's suction -0.85 dp and -1.07 dp by 0.115 s (the contact and the suction
rattle a particle in and out: +-30 kPa); contact with walls.suction = none +0.09 dp (never below
the surface) and -0.21 dp to 0.217 s, but in 2D a clump of 5-9 particles at -60 to -100 kPa
formed at the foot of the lifting gate at 0.005-0.01 s and shot along the floor at 4-9 m/s (max
density error 16 %; also with the contact limited to walls at rest), so it is not on in any case
file yet.
Without a gate (cases/dam_break_2d.yaml, a/dp = 40, to 0.3 s) the surge front is the same to
0.5 % (both runs' report tables), the deepest particle +0.12 dp against -0.14 dp, but the largest
speed of any particle 9.65 against 6.16 m/s and the largest density error 15 % against 5 %:
the contact makes single particles more violent where the flow hits the walls.
Why the density does not hold the film off the floor (2D front particle, 0.02-0.06 s): its
continuity sum from the walls (+7 000 to +20 000 kg/m^3/s while it sinks at 0.05-0.1 m/s) is
cancelled to 1 % by the sum from its 3-7 fluid neighbours, which it leaves at the same speed (the
kernel-gradient sums over all neighbours nearly vanish, so a particle moving alone through the
lattice is not compressed); p stays at 8-48 Pa. Also tried, not kept (same runs): the walls' ghost
velocity vw in place of v_w in the continuity pairs (mirrored approach, as a ghost fluid would
give): 2D -0.26 dp, but 3D -0.58 dp by 0.09 s with div_rms 1.37 against 0.20 1/s and pressure
noise 1305 against 204 Pa (the mirrored tangential velocity); the psi of HPDC mirrored at walls
(fluid.divergence; VALIDATION.md sets psi = 0 there): 3D -0.78 dp by 0.055 s against -0.14 dp.
The lead, since implemented as walls.continuity: floors (the default; parsph.boundary.walls,
"Impermeable tank faces", with the measurements of the implementation), was this trial: the NORMAL
component only, from the ghost velocity, at floor particles (u_ij . r_ij with v_j's vertical component replaced by vw_j's,
the ghost-fluid form of an impermeable wall): 2D case 5 -0.28 dp by 0.07 s (7 % of outputs below
dp/4, one particle), div_rms 0.218 against 0.208 1/s, p_noise 28 against 27 Pa, largest speed
1.60 against 1.77 m/s; 3D -0.24 dp by 0.2 s (no output below dp/4), div_rms 0.305 against 0.235,
p_noise 258 against 236 Pa; plain dam break (a/dp = 40) +0.04 dp, largest speed 5.71 against
6.16 m/s, density error 3.8 against 5.3 %, front within 1.5 % of the default run, once the tank's
corner particles were left out (with them a particle entered the floor-wall corner and left
through the floor at 13 m/s). The 3D trial continued through the impact (2 ranks): first contact
0.2235 s, tip first peak +0.0747 m at 0.2711 s, to 0.3 s past the default run's health-check
stop at 0.2726 s; the impact still pressed fluid into the seam at the plate root's upstream
corner (-0.67 dp at 0.26 s), which the mirror does not cover (the clamped root is structure),
and from 0.29 s a particle left through a floor/side-wall edge at 22-25 m/s (the trial mirrored
edge particles too, as in the plain dam break before they were left out).

Suction at boundary pairs (``walls.suction``, default structures): the pressure term of a
fluid-structure pair uses max(p_i + p_j, 0) in place of p_i + p_j, so structures push the fluid but
never pull it. Tensile pressures at walls are mostly the WCSPH tensile instability (at a flow
separating from a plate tip, -48 kPa where a fluid particle at 3.6 m/s has rho u^2/2 = 6.5 kPa),
and with them the symmetric term pulled fluid particles into thin plates
(cases/thin_plate_impact_2d.yaml: median min fluid-plate distance 0.29 dp after the first contact,
below 0.25 dp 41 % of the time with ``allow``; see the case file for the default). The structure
receives the opposite of the same pair term (parsph.fsi.coupling), so it is not sucked either.
``none`` applies the rule at walls too: in 2D it kept a dam break's free-surface corner and its
floor impacts out of the walls (min fluid-wall distance 0.62-0.82 dp against 0.10-0.36 dp, in a
run with pressure_clip = all and a trial gradient change also on), but
in the coarse 3D dam break (dp = 0.02) the start-up tension under the rising gate then put two
fluid particles 0.52 dp into the floor (0.26 dp with Adami's form), so it is not the default.
Compressive states are unchanged by either (a hydrostatic tank has p_i + p_w >= 0 everywhere).
``allow`` is Adami's form everywhere.
Tried, not kept yet: holding the boundary pairs' kernel gradient at its maximum below h/2 = dp
(Thomas & Couchman 1992), where Wendland's gradient falls to zero. With it the impact case spent
1.6 % of the time below 0.25 dp (against 6.3 %), but the velocity divergence of the divergence
kernels would then no longer be the continuity sum (tests/unit/test_divergence.py) unless they
follow; left for a later change.

Each body reads neighbours and writes only particle i (no atomics), so the same body runs under
numba.prange and as one CUDA thread per particle.
"""
from __future__ import annotations

import numba
import numpy as np

from parsph.backend import CPU_JIT, PARALLEL_JIT
from parsph.fluid import divergence
from parsph.particles.fields import FLUID, SOLID, WALL
from parsph.sph import smoothing

DIFFUSION = {"none": 0, "molteni": 1, "fourtakas": 2}
VISCOSITY = {"none": 0, "laminar": 1, "artificial": 2}


def build(jit, f_kernel, vem_hpdc_pair):
    from parsph.boundary.walls import build_pressure_floor  # the clip rule the walls use

    pressure_floor = build_pressure_floor(jit)

    @jit
    def pair_suction(mode, solid):
        """The suction flag of one boundary pair from walls.suction (boundary.walls.SUCTION):
        0 (no pull) for none, and for structures under structures; 1 (Adami) otherwise."""
        if mode == 2:
            return 0 if solid else 1
        return mode

    @jit
    def boundary_pair(dx, dy, dz, r2, fij, du0, du1, du2, udr, rhoi, rhoj, pi, pj, mj, h, c0, eta2,
                      viscosity, nu, alpha_av, no_slip, suction):
        """Acceleration of fluid particle i due to boundary (wall or structure) particle j.

        The single definition of the fluid-boundary pair force: the fluid rates add it to a_i and
        the FSI coupling (parsph.fsi.coupling) gives the structure particle j exactly -m_i times
        it, so the coupling forces cancel pair by pair. du = v_i - vw_j (the wall's ghost
        velocity) is used by the viscous term, udr = (v_i - v_j).r_ij by the artificial viscosity."""
        ps = pi + pj
        if suction == 0 and ps < 0.0:
            ps = 0.0  # suction flag 0 (pair_suction): the boundary pushes, never pulls (module docstring)
        coef = -mj * ps / (rhoi * rhoj)
        if viscosity == 2 and udr < 0.0:
            coef += mj * alpha_av * c0 * h * udr / ((r2 + eta2) * 0.5 * (rhoi + rhoj))
        coef *= fij
        ax = coef * dx
        ay = coef * dy
        az = coef * dz
        if viscosity == 1 and no_slip:
            cv = mj * 4.0 * nu * fij * r2 / ((rhoi + rhoj) * (r2 + eta2))
            ax += cv * du0
            ay += cv * du1
            az += cv * du2
        return ax, ay, az

    @jit
    def contact(r2, contact_r, contact_k, c0):
        """The contact force per unit mass and per unit length of r_ij (module docstring), 0 beyond
        r_c: (kappa c_f^2 / r_c) (1 - r/r_c)^2 / r, times r_ij for the acceleration of i."""
        rr = np.sqrt(r2)
        if rr < contact_r and rr > 0.0:
            q = 1.0 - rr / contact_r
            return contact_k * c0 * c0 / contact_r * q * q / rr
        return 0.0

    @jit
    def thin_side(xi0, xi1, xi2, j, tm, tn, three):
        """1 if point x_i lies on the + side of thin-plate particle j's mid-surface, else 0."""
        dn = (xi0 - tm[j, 0]) * tn[j, 0] + (xi1 - tm[j, 1]) * tn[j, 1]
        if three:
            dn += (xi2 - tm[j, 2]) * tn[j, 2]
        return 1 if dn >= 0.0 else 0

    @jit
    def thin_copy(c, sg, tj, n0, n1, n2, dx, dy, dz, pj, rhoj, b0, b1, b2, rho0, c2, p_min):
        """Copy c of thin-plate particle j, displaced by -sg c T n_j (away from fluid particle i on
        side sg): the pair vector x_i - x_c, its square, and the copy's extrapolated p and rho."""
        off = sg * c * tj
        ddx = dx + off * n0
        ddy = dy + off * n1
        ddz = dz + off * n2
        pc = max(pj - rhoj * off * (b0 * n0 + b1 * n1 + b2 * n2), p_min)
        return ddx, ddy, ddz, ddx * ddx + ddy * ddy + ddz * ddz, pc, rho0 + pc / c2

    @jit
    def thin_boundary(xi0, xi1, xi2, vi0, vi1, vi2, v, j, dx, dy, dz, three, rhoi, pi, mj, h, a_d, c0, rho0, gvec,
                      eta2, viscosity, nu, alpha_av, no_slip, plates):
        """Fluid particle i against thin-plate particle j (module docstring): j with the pressure
        and ghost velocity of i's side, and its copies, and the contact force. Returns i's acceleration from them and their
        continuity term sum_c (u_ij . r_ic) F_ic V_c; the FSI coupling (parsph.fsi.coupling) gives
        j the opposite of the acceleration, from this same function."""
        aw, tn, tm, tT, psd, vwsd, clip_mode, suction_mode, contact_r, contact_k, _, _ = plates
        suction = pair_suction(suction_mode, True)  # thin plates are structures
        r2max = 4.0 * h * h
        sd = thin_side(xi0, xi1, xi2, j, tm, tn, three)
        sg = 1.0 if sd == 1 else -1.0
        pj = psd[j, sd]
        rj = rho0 + pj / (c0 * c0)
        du0 = vi0 - v[j, 0]
        du1 = vi1 - v[j, 1]
        du2 = (vi2 - v[j, 2]) if three else 0.0
        w0 = vi0 - vwsd[j, sd, 0]
        w1 = vi1 - vwsd[j, sd, 1]
        w2 = (vi2 - vwsd[j, sd, 2]) if three else 0.0
        n0 = tn[j, 0]
        n1 = tn[j, 1]
        n2 = tn[j, 2] if three else 0.0
        b0 = gvec[0] - aw[j, 0]
        b1 = gvec[1] - aw[j, 1]
        b2 = (gvec[2] - aw[j, 2]) if three else 0.0
        tj = tT[j]
        p_min = pressure_floor(clip_mode, aw, j, three)
        nc = int(np.ceil(2.0 * h / tj - 1e-9)) - 1
        ax = 0.0
        ay = 0.0
        az = 0.0
        dri = 0.0
        for c in range(nc + 1):
            ddx, ddy, ddz, rr2, pc, rc = thin_copy(c, sg, tj, n0, n1, n2, dx, dy, dz, pj, rj, b0, b1, b2, rho0,
                                                   c0 * c0, p_min)
            if rr2 >= r2max:
                break  # copies only move away from i
            fc = f_kernel(np.sqrt(rr2), h, a_d)
            udc = du0 * ddx + du1 * ddy + du2 * ddz
            dri += udc * fc * (mj / rc)
            t0, t1, t2 = boundary_pair(ddx, ddy, ddz, rr2, fc, w0, w1, w2, udc, rhoi, rc, pi, pc, mj, h, c0, eta2,
                                       viscosity, nu, alpha_av, no_slip, suction)
            ax += t0
            ay += t1
            az += t2
        if contact_k > 0.0:
            kk = contact(dx * dx + dy * dy + dz * dz, contact_r, contact_k, c0)
            ax += kk * dx
            ay += kk * dy
            az += kk * dz
        return ax, ay, az, dri

    def make_rates(with_dc):
        """The fluid-rates body; with_dc (a constant of the compiled code): with the VEM and HPDC
        sums of ``dc``. Two variants, so that the plain model keeps its loop as it was (the
        divergence-control accumulators cost it about 5 % in 2D when they were only switched off
        at run time)."""

        @jit
        def fluid_rates_one(i, x, v, vc, vw, rho, p, m, ptype, start, nbr, h, a_d, gvec, c0, rho0,
                            diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic, plates, dc):
            # plates = (aw, tn, tm, tT, psd, vwsd, clip_mode, suction, contact_r, contact_k, wall_contact_r,
            # wall_contact_k): one tuple, because a call with more than 30 arguments compiles to
            # CALL_FUNCTION_EX, which Numba cannot inline. dc = (want_vem, want_hpdc, p_vem, psi): the
            # divergence-control accelerations summed in this loop (module docstring)
            p_vem = dc[2]
            psi_h = dc[3]
            if with_dc:
                want_vem = dc[0]
                want_hpdc = dc[1]
            else:
                want_vem = False
                want_hpdc = False
            tT = plates[3]  # the plate thickness marks thin-plate particles (thin_boundary reads the rest)
            suction_mode = plates[7]
            wall_r = plates[10]
            wall_k = plates[11]
            # Vectors are carried as three scalars (z = 0 in 2D): LLVM keeps them in registers,
            # which it cannot do for a[i, d] (a may alias x or v). The dim test is loop invariant.
            three = x.shape[1] == 3
            eta2 = 0.01 * h * h
            r2max = 4.0 * h * h
            hc2 = rho0 / (c0 * c0)
            g0 = gvec[0]
            g1 = gvec[1]
            g2 = gvec[2] if three else 0.0
            xi0 = x[i, 0]
            xi1 = x[i, 1]
            xi2 = x[i, 2] if three else 0.0
            vi0 = v[i, 0]
            vi1 = v[i, 1]
            vi2 = v[i, 2] if three else 0.0
            rhoi = rho[i]
            pi = p[i]
            if tic and pi < 0.0 and inner[i] != 0:
                pi = -pi  # the F switch (VEM, Khayyer et al. 2023): p_j - p_i for inner particles under tension
            pvi = p_vem[i] if want_vem else 0.0
            sgn = -1.0 if (pvi < 0.0 and inner[i] != 0) else 1.0  # VEM's F = p_j + sgn p_i
            psii = psi_h[i] if want_hpdc else 0.0
            dri = 0.0
            diff = 0.0
            ax = 0.0
            ay = 0.0
            az = 0.0
            ex = 0.0  # a^VEM sum
            ey = 0.0
            ez = 0.0
            hx = 0.0  # a^HPDC sum
            hy = 0.0
            hz = 0.0
            for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):  # unsigned: backend.py
                j = np.uint64(nbr[k])
                dx = xi0 - x[j, 0]
                dy = xi1 - x[j, 1]
                dz = (xi2 - x[j, 2]) if three else 0.0
                r2 = dx * dx + dy * dy + dz * dz
                if r2 >= r2max:
                    continue
                fij = f_kernel(np.sqrt(r2), h, a_d)
                rhoj = rho[j]
                mj = m[j]
                vj = mj / rhoj
                jfluid = ptype[j] == FLUID
                du0 = vi0 - v[j, 0]
                du1 = vi1 - v[j, 1]
                du2 = (vi2 - v[j, 2]) if three else 0.0
                udr = du0 * dx + du1 * dy + du2 * dz
                # VEM and HPDC (fluid.divergence.vem_hpdc_acceleration_one, the same products in the
                # same order): every neighbour within 2h, thin-plate particles as plain boundary ones
                if want_vem or want_hpdc:
                    ce, ch = vem_hpdc_pair(j, jfluid, fij, mj, rhoj, p_vem, pvi, sgn, psi_h, psii, want_vem, want_hpdc)
                    ex += ce * dx
                    ey += ce * dy
                    ez += ce * dz
                    hx += ch * dx
                    hy += ch * dy
                    hz += ch * dz
                if not jfluid and tT[j] > 0.0:
                    t0, t1, t2, dt = thin_boundary(xi0, xi1, xi2, vi0, vi1, vi2, v, j, dx, dy, dz, three, rhoi, pi, mj,
                                                   h, a_d, c0, rho0, gvec, eta2, viscosity, nu, alpha_av, no_slip,
                                                   plates)
                    ax += t0
                    ay += t1
                    az += t2
                    dri += dt
                    continue
                if jfluid:
                    dri += udr * fij * vj
                else:
                    # continuity with the boundary's continuity velocity vc_j (v_j, or at a tank face
                    # its normal part from the ghost velocity: boundary.walls), in the products and
                    # order of fluid.divergence; the artificial viscosity keeps the wall's own v_j
                    uc0 = vi0 - vc[j, 0]
                    uc1 = vi1 - vc[j, 1]
                    uc2 = (vi2 - vc[j, 2]) if three else 0.0
                    dri += (uc0 * dx + uc1 * dy + uc2 * dz) * fij * vj
                    # walls and structures: the wall's ghost velocity (Adami no-slip) replaces v_j
                    w0 = vi0 - vw[j, 0]
                    w1 = vi1 - vw[j, 1]
                    w2 = (vi2 - vw[j, 2]) if three else 0.0
                    t0, t1, t2 = boundary_pair(dx, dy, dz, r2, fij, w0, w1, w2, udr, rhoi, rhoj, pi, p[j], mj, h,
                                               c0, eta2, viscosity, nu, alpha_av, no_slip,
                                               pair_suction(suction_mode, ptype[j] == SOLID))
                    if wall_k > 0.0 and ptype[j] == WALL:
                        kk = contact(r2, wall_r, wall_k, c0)  # walls: no reaction to give
                        t0 += kk * dx
                        t1 += kk * dy
                        t2 += kk * dz
                    ax += t0
                    ay += t1
                    az += t2
                    continue
                if diffusion != 0:
                    psi = rhoj - rhoi
                    if diffusion == 2:
                        psi += hc2 * (g0 * dx + g1 * dy + g2 * dz)
                    diff += psi * fij * vj
                # pressure, and the artificial viscosity which shares its direction r_ij
                coef = -mj * (pi + p[j]) / (rhoi * rhoj)
                if viscosity == 2 and udr < 0.0:
                    coef += mj * alpha_av * c0 * h * udr / ((r2 + eta2) * 0.5 * (rhoi + rhoj))
                coef *= fij
                ax += coef * dx
                ay += coef * dy
                az += coef * dz
                if viscosity == 1:
                    cv = mj * 4.0 * nu * fij * r2 / ((rhoi + rhoj) * (r2 + eta2))
                    ax += cv * du0
                    ay += cv * du1
                    az += cv * du2
            a0 = ax + g0
            a1 = ay + g1
            a2 = az + g2
            if want_vem:  # added as the separate kernels' a^VEM, then a^HPDC, were: the same bits
                ri = 1.0 / rhoi
                a0 += -ri * ex
                a1 += -ri * ey
                a2 += -ri * ez
            if want_hpdc:
                a0 += hx
                a1 += hy
                a2 += hz
            a[i, 0] = a0
            a[i, 1] = a1
            if three:
                a[i, 2] = a2
            drho[i] = rhoi * dri - 2.0 * delta * h * c0 * diff

        return fluid_rates_one

    fluid_rates_one = make_rates(False)
    fluid_rates_dc_one = make_rates(True)

    return pair_suction, boundary_pair, thin_boundary, fluid_rates_one, fluid_rates_dc_one


_pair_suction, _boundary_pair, _thin_boundary, _fluid_rates_one, _fluid_rates_dc_one = build(
    CPU_JIT, smoothing.f, divergence._vem_hpdc_pair)


@PARALLEL_JIT
def fluid_rates(x, v, vc, vw, rho, p, m, ptype, start, nbr, n, h, a_d, gvec, c0, rho0,
                diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic, plates, dc):
    """a_i and drho_i/dt of every owned fluid particle (module docstring). ``vc``: the velocity of
    boundary particles in the continuity sum (boundary.walls.continuity_velocity; ``v`` itself
    where no tank face mirrors its normal velocity). ``plates``: the tuple
    (aw, tn, tm, tT, psd, vwsd, clip_mode, suction, contact_r, contact_k, wall_contact_r,
    wall_contact_k) of the thin-plate data, the wall pressure clip mode (boundary.walls.CLIP_MODES),
    the suction mode of boundary pairs (boundary.walls.SUCTION) and the contact forces of thin
    plates and walls (Simulation.plates); ``no_thin_plates`` when there are no thin plates.
    ``dc``: (want_vem, want_hpdc, p_vem, psi), the divergence-control accelerations added to a_i
    from the same neighbour loop (fluid.divergence: p_vem and psi valid on ghosts; inner the
    Omega_IN flags); ``NO_DIVERGENCE_CONTROL`` for neither."""
    if dc[0] or dc[1]:
        for i in numba.prange(n):
            if ptype[i] == FLUID:
                _fluid_rates_dc_one(i, x, v, vc, vw, rho, p, m, ptype, start, nbr, h, a_d, gvec, c0, rho0,
                                    diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic, plates, dc)
    else:
        for i in numba.prange(n):
            if ptype[i] == FLUID:
                _fluid_rates_one(i, x, v, vc, vw, rho, p, m, ptype, start, nbr, h, a_d, gvec, c0, rho0,
                                 diffusion, delta, viscosity, nu, alpha_av, no_slip, a, drho, inner, tic, plates, dc)


NO_DIVERGENCE_CONTROL = (False, False, np.zeros(1), np.zeros(1))
"""The ``dc`` argument of ``fluid_rates`` without VEM and HPDC (the arrays are not read)."""


def no_thin_plates(n: int, dim: int, clip_mode: int = 1, suction: int = 2, wall_contact: tuple = (0.0, 0.0)) -> tuple:
    """(aw, tn, tm, tT, psd, vwsd, clip_mode, suction, contact_r, contact_k, wall_contact_r,
    wall_contact_k) for a particle set without thin plates (no plate contact then; wall contact:
    (r_c in m, kappa), off by default):
    the ``plates`` argument of ``fluid_rates`` and ``fsi.coupling.structure_force`` for callers
    outside Simulation (the clip mode only acts on thin-plate copies, so it does not matter here;
    suction is the walls.suction mode, default structures as in a case)."""
    return (np.zeros((n, dim)), np.zeros((n, dim)), np.zeros((n, dim)), np.zeros(n), np.zeros((n, 2)),
            np.zeros((n, 2, dim)), int(clip_mode), int(suction), 0.0, 0.0, float(wall_contact[0]),
            float(wall_contact[1]))
