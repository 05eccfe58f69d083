# Case 5: dam break onto an elastic plate (Liao, Hu & Sueyoshi 2015, APOR), VALIDATION.md.
# Checks: moving and vanishing walls (the gate, lifted by its polynomial law and removed after
#   0.15 s), impact on a thin elastic plate, VEM + HPDC divergence control.
# Set-up: tank 0.8 x 0.6 m, water 0.2 x 0.4 m at the left wall (rho 997, nu 8.93e-7), gate at
#   x = 0.2 m, plate 0.004 x 0.09 m clamped at the floor (root 0.02 m in a clamped base below the
#   floor), right face at x = 0.6 m; E = 12 MPa, nu = 0.4, rho = 1161.54 (the enhanced model's
#   authors). Variant: --set structures[0].material.E=3.5e6 --set structures[0].material.nu=0.45.
#   Without divergence control: --set fluid.vem=false --set fluid.hpdc=false.
# Thin plate: at dp = 0.002 the plate is two particles thick, thinner than the kernel support:
#   the thin-plate treatment is on automatically (parsph.fsi.thin; the run log says so).
#   With the thin-plate contact force (fsi.contact_stiffness 0.1, contact_radius 0.75 dp: the
#   defaults since 2026-12-14; fluid.wcsph "Contact with thin plates"), this file to 0.3 s
#   (2026-12-14, 1 thread, 53 min on a shared core, 21 060 steps): first contact t = 0.2420 s
#   (criterion 0.12-0.25 s), tip +0.0503 m at 0.289 s (upstream dip -1.8 mm); both report
#   criteria pass (the third, recovery after the first peak, added 2026-12-15, needs the run well
#   past 0.3 s: see the 2026-12-15 run below). Min fluid-structure distance (diagnostics rows, every 20 steps): 0.356 dp in
#   the 30 ms after contact (median 0.61 dp, 11 % of rows below 0.5 dp, none below 0.25 dp; the
#   closest fluid sits on the upstream face 0.01-0.05 m above the floor during the impact), 0.607
#   dp after that (median 0.69 dp); without the force (the interface_limit run below): 0.025
#   and 0.315 dp. So the impact still brings fluid within 0.5 dp of the plate (VALIDATION.md's
#   case 3 bar; case 5 has none). RMS over the rows of div_rms / p_noise_rms: 0.265 1/s / 43 Pa
#   (0.14 s to contact), 1.04 / 145 (30 ms after), 0.43 / 69 (after), against 0.262 / 43,
#   0.797 / 121 and 0.406 / 64 without the force: the contact springs add divergence and
#   pressure noise during the impact. Fluid mass exact.
#   Floor penetration (snapshots of that run, 2026-12-15): a front particle sank into the floor
#   from t ~ 0.03 s and travelled with the flow 1.16 dp below the floor surface (between the wall
#   layers) until at least 0.18 s; 4-7 particles deeper than dp/4 from 0.04 s on. To 0.07 s:
#   default -1.12 dp; walls.suction = none -0.30 dp (10 % of outputs below dp/4); without VEM and
#   HPDC -0.65 dp; VEM without HPDC -2.31 dp (p down to -76 kPa). Why and what was tried:
#   parsph.fluid.wcsph, "Contact with walls". Since 2026-12-15 the floor mirrors the fluid's
#   normal velocity in the continuity sum (walls.continuity: floors, parsph.boundary.walls): to
#   0.07 s -0.42 dp (one particle; 3 of 29 outputs below dp/4, against 14 with walls.continuity =
#   wall), div_rms 0.221 against 0.208 1/s, p_noise 26.8 against 26.6 Pa (means over 0.01-0.07 s),
#   fastest particle 2.02 against 1.77 m/s (the jet under the lifting gate at 0.0125 s; Torricelli
#   sqrt(2 g H) = 2.8 m/s).
#   This file as it is (floors, contact force), 1 thread, 2026-12-15 (83 min, 56 850 steps; the
#   wetted step 4.9e-6 s): first contact 0.2097 s, tip peak +0.0497 m at 0.310 s (first two
#   criteria pass); then the plate creeps back without ringing: +0.0447 m at 0.38 s, +0.0419 at
#   0.40, lowest +0.0384 at 0.455 s: recovery r = 0.226 with no turning point of 0.1 x the peak,
#   so the recovery criterion FAILS on that span (the 3D coarse tier rings from the first peak
#   and passes by 0.5 s). The run stopped at 0.462 s: a splash climbed the right wall, went over
#   its top (the tank is open, 0.6 m high) and fell out of the domain (x > 0.9 m), which the
#   health check then treated as a failure. Since then such fluid is removed and counted
#   (health.outflow, README): continued from 0.38 s to 0.55 s, 23 of 20 000 fluid particles went
#   out (0.462 s on) and the plate kept creeping back, +0.0268 m at 0.52 s, lowest +0.0167 m at
#   0.545 s: r = 0.664 (met) but still 0 turning points by 0.55 s. Continued (2026-12-15, same
#   file) from 0.55 s: the plate swung back up to +0.0246 m at 0.620 s and down again with the
#   flow (+0.0138 at 0.72, +0.0078 at 0.80, -0.0010 at 0.86, -0.0184 at 0.92, -0.0368 m at 0.966
#   s, pushed upstream by the returning flow): all three report criteria PASS (recovery r = 1.74,
#   2 turning points: 0.0167 m at 0.545 s, 0.0246 m at 0.620 s). The run stopped at t = 0.9665 s
#   on the stray cap (health.stray, README): 11 of 20 000 fluid particles removed as strays, more
#   than health.max_stray (0.05 %). All 11 had tunnelled into the floor's wall layers: 3 beside
#   the plate's clamped root, where they fell into the clamp box under the floor (only the root
#   is there; 0.579, 0.590, 0.6405 s, 28-73 m/s, density 2-353; before the stray rule the first
#   ended the run), 8 in the floor's bottom layer (y = -0.007 m, 3.5 dp deep) under the returning
#   flow at x = 0.60-0.78 m, moving left at 8-17 m/s with density below 700 (0.738-0.966 s).
#   134 particles left the domain by then (splashes over the open tank's right wall). The
#   refinement (dp = 0.001) is not run. walls.guard: reflect (parsph.boundary.guard, off by
#   default) keeps fluid out of the floor in the first 0.07 s (deepest 0.000 dp against -0.423 dp);
#   not run through the impact yet. Since 2026-12-15 (after this run) the clamp box under the
#   floor is filled with wall particles (the clamp base, generate.clamp_walls: 208 walls around
#   the root below the floor's layers), so a particle there no longer stands in a void.
#   This file as it is but from the lattice start it had before the compressed hydrostatic
#   start (the validation tier, PARSPH_VALIDATION_DIR=.../case5, 2 threads, over four sessions to
#   2026-12-24, stopped and continued with --restart auto): first contact 0.2097 s, tip peak +0.049757 m at 0.3108 s, recovery
#   r = 0.750 with 2 turning points (0.01484 m at 0.557 s, 0.02126 m at 0.630 s): all three report
#   criteria PASS on the data written; but the run STOPPED at t = 0.7406 s (step 113 606) on the
#   stray cap: 11 of 20 000 fluid particles removed as strays, 10 of them sunk into the floor's
#   wall layers (y = -0.003 to -0.028 m) downstream of the plate (x = 0.59-0.81 m) at 4.7-9.1 m/s
#   with density 595-697 (the jet falling over the plate, and the returning flow), the first at
#   0.433 s just past the plate (x = 0.602 m, y = -0.0003, rho 1302); 19 left the domain over the
#   right wall. So this tier does not reach 1 s and the validation test fails with exit 3.
#   This file as it is now (walls.guard: reflect and health.max_outflow: 0.05 since 2026-12-24,
#   the compressed start; 2 threads, 1 rank, from t = 0 over two sessions, stopped and continued
#   with --restart auto; the validation tier's run): reaches 1 s (169 353 steps) with NO stray;
#   first contact 0.2044 s, tip peak +0.05072 m at 0.3046 s, recovery r = 1.58 with 3 turning
#   points (+0.0124 m at 0.714 s, +0.0179 at 0.754, -0.0292 at 0.952 s): all three report
#   criteria PASS (test_case5_dam_break_plate passes on it). The guard reflected 1.40 M crossings
#   of the floor and walls by 1 s (2 358 by 0.1 s, 13 107 by 0.3 s, 282 k by 0.5 s). 372 of 20 000
#   fluid particles (1.9 %) splashed over the open tank's 0.6 m right wall and out of the domain
#   (from 0.47 s; 201 by 0.869 s, where the default health.max_outflow of 1 % stopped the first
#   pass: hence 0.05 here; a real leak is far above that). Its differences from the unguarded run
#   above mix the guard and the compressed start. Restarts of that run (before 495bcfc) began
#   one step without VEM pressure: not bitwise the uninterrupted run.
#   The measurements below ran without the contact force.
# The gate: its lift reaches 15 g, and Adami's (g - a_w) term then gave the gate particles above
#   the water's top corner a negative pressure that pulled the corner into the gate, which carried
#   it out of the domain (health-check stop at t = 0.17 s). walls.pressure_clip = accelerating
#   (the default) clips the pressure of accelerating walls at 0; tests/regression/test_fsi_cases.py
#   checks the gate stays empty.
# Measured at dp = 0.002, 0.3 s, 1 thread, 2026-12-14 (30 min; impact sub-cycled at the
#   added-mass limit): first contact t = 0.2414 s (criterion 0.12-0.25 s); tip displacement
#   positive during the impact, +0.0386 m at 0.29 s. VEM + HPDC against plain delta-SPH, both with
#   the clip on every wall and structure (pressure_clip = all): contact 0.2053 vs 0.2426 s; div_rms
#   0.156 vs 0.304 1/s over the 0.1 s before contact (1.95x), 0.342 vs 1.345 over the 30 ms after
#   it (3.9x), 0.70 vs 0.88 over the next 27 ms: the 5x criterion FAILS; p_noise_rms 25 vs 50,
#   56 vs 137, 102 vs 81 Pa. At first impact fluid particles got inside the two-layer plate
#   (min fluid-structure distance 0.005-0.03 dp), pulled in by tensile pair pressures.
#   With walls.suction = none (structures and walls push, never pull; for the plate the same rule
#   as the default structures), same settings otherwise: contact 0.2413 s, tip +0.0457 m at
#   0.30 s, min fluid-plate distance 0.039 dp in the 30 ms after contact (median 0.43 dp, 16 % of
#   outputs below 0.25 dp), 0.24 dp after that; div_rms 0.250 / 0.780, p_noise 41 / 128 Pa.
#   Like for like (walls.suction = none, default clip), plain delta-SPH: contact 0.2408 s, tip
#   +0.0442 m at 0.30 s; div_rms ratio plain / VEM+HPDC 1.20 (0.1-0.2 s), 1.26 (0.14 s to
#   contact), 1.28 (30 ms after), 1.16 (after): the 5x criterion FAILS by far (the 1.95x / 3.9x
#   above compare runs whose contacts differ by 37 ms); p_noise 31 / 52 / 139 / 82 Pa plain
#   against 25 / 41 / 128 / 285 Pa with VEM + HPDC (higher after the impact).
#   Why the ratio is small (snapshots of those two runs, 2026-12-14): the instantaneous RMS
#   divergence (0.06-0.9 1/s) is a fluctuation with a period of a few hundredths of a second:
#   -d ln(rho)/dt averaged over >= 0.03 s is only 0.010-0.017 1/s in the column (both runs), and a
#   kernel-gradient-corrected estimator gives the same RMS and ratios (1.14-1.83), so it is not
#   estimator noise. It is the tank's domain-scale acoustics (period ~ 2 x 0.8 m / c_f = 0.057 s),
#   which HPDC damps at c_f h k^2 / 2 (~0.9 1/s for that mode, c_h = c_f as specified) and VEM
#   (an extra pressure rho c^2 dt div) more weakly still: both act at the kernel scale (the
#   patch-impact unit test gets >= 10x there), not at the tank's.
#   With fsi.interface_limit (the default since 2026-12-14: wetted fluid step 4.9e-6 s instead of
#   8.3e-6 s), the default settings, VEM + HPDC, 0.3 s (45 min wetted here): contact 0.2410 s, tip
#   +0.0480 m at 0.30 s (upstream dip -1.8 mm), min fluid-plate distance 0.025 dp in the 30 ms after
#   contact and 0.315 dp after; div_rms 0.262 / 0.797 / 0.406 1/s and p_noise 43 / 121 / 64 Pa
#   (before contact from 0.14 s / 30 ms after / after), against 0.248 / 0.780 / 0.484 and
#   41 / 127 / 285 Pa in the walls.suction = none run above (which also differs in the tank walls'
#   suction rule, so the lower late pressure noise is not yet attributed). The plain delta-SPH run
#   under the new step was not repeated.
#   dp = 0.001 (the refinement criterion) not run.
# Tiers: CI   --set time.end=0.05 (gate and start of the collapse)
#        full (this file, dp = 0.002, 1 s) and --set particles.dp=0.001 (the original study's
#        resolution; hours: use jobs/)
case:
  name: dam_break_elastic_plate_2d
  description: dam break through a lifted gate onto a clamped elastic plate
dim: 2
gravity: [0.0, -9.81]
particles:
  dp: 0.002
fluid:
  rho0: 997.0
  u_ref: 2.8             # sqrt(2 g 0.4)
  viscosity: laminar
  nu: 8.93e-7
  vem: true
  hpdc: true
fluid_blocks:
  - name: water
    lo: [0.0, 0.0]
    hi: [0.2, 0.4]
walls:
  # the falling jet behind the plate and the returning flow push fluid into the floor's wall
  # layers, which Adami's pressure does not push back: without the guard 10 such particles
  # stopped the full tier on the stray cap at 0.74 s (header)
  guard: reflect
  tanks:
    - name: tank
      lo: [0.0, 0.0]
      hi: [0.8, 0.6]
  boxes:
    - name: gate
      lo: [0.2, 0.0]
      hi: [0.208, 0.45]
  motions:
    - group: gate
      kind: translation
      displacement: ["0", "-285.115 * t**3 + 72.305 * t**2 + 0.1463 * t"]
      until: 0.15
structures:
  - name: plate
    lo: [0.596, -0.02]
    hi: [0.6, 0.09]
    material: {model: saint_venant_kirchhoff, rho0: 1161.54, E: 12.0e6, nu: 0.4}
    clamps:
      - {lo: [0.58, -0.03], hi: [0.62, 0.0]}
domain:
  lo: [-0.1, -0.1]
  hi: [0.9, 1.2]
time:
  end: 1.0
health:
  # the run-up on the right wall goes over the open 0.6 m tank's top: 201 fluid particles (1.0 %)
  # had fallen out of the domain by 0.869 s, where the default 1 % cap stopped the full tier;
  # 372 (1.9 %) by 1 s (header)
  max_outflow: 0.05
output:
  snapshot_every: 0.01
  diagnostics_every: 20
  probes:
    - {name: tip, point: [0.598, 0.09], set: solid}
report:
  criteria:
    - name: first fluid-plate contact between 0.12 and 0.25 s
      kind: first_exceed
      columns: [fsi_force_x, fsi_force_y]
      threshold: 0.5
      t_lo: 0.12
      t_hi: 0.25
    - name: tip displacement positive (downstream) during the first impact
      kind: extremum_sign
      column: tip_x
      window: [0.12, 0.4]
      sign: 1
    - name: the plate recovers and oscillates after the first impact
      kind: recovery         # gives back >= 30 % of its first-peak deflection, >= 2 turning points after it
      column: tip_x
      window: [0.12, 0.4]
      sign: 1
