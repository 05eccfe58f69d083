# Case 5 in 3D: dam break onto an elastic plate spanning the tank (Liao, Hu & Sueyoshi 2015, APOR),
#   the original study's headline case (VALIDATION.md case 5, "3D").
# Checks: 3D moving and vanishing walls (the gate, lifted by its polynomial law and removed after
#   0.15 s), impact on a clamped elastic plate, VEM + HPDC divergence control, in 3D.
# Set-up: tank 0.8 x 0.2 x 0.6 m (x along the tank, y across, z up), water 0.2 x 0.2 x 0.4 m at
#   the left wall (rho 997, nu 8.93e-7), gate at x = 0.2 m across the whole width (the 2D case's
#   motion block, lifted along z), plate 0.004 x 0.2 x 0.09 m spanning the width, clamped at the
#   floor (root 0.02 m in a clamped base below the floor), right face at x = 0.6 m, its side faces
#   free next to the tank's side walls; E = 12 MPa, nu = 0.4, rho = 1161.54 (the enhanced model's
#   authors). Variant: --set structures[0].material.E=3.5e6 --set structures[0].material.nu=0.45.
#   Without divergence control: --set fluid.vem=false --set fluid.hpdc=false.
# Gravity: not given, so the default for dim 3: (0, 0, -9.81).
# This file: dp = 0.002 (the 2D case's resolution): 2 particles across the plate, 2.0 M water,
#   3.5 M particles in all; too big for this machine (a GPU node or a CPU cluster job).
# Thin plate: at dp = 0.002 the plate is 2 particles thick, thinner than the kernel support
#   (4 dp): the thin-plate treatment (parsph.fsi.thin) is on automatically; all its particles use
#   F1st (the F2nd moment matrix of a two-layer plate is singular).
#   The measurements below ran without the thin-plate contact force (fsi.contact_stiffness,
#   default 0.1 since 2026-12-14; fluid.wcsph "Contact with thin plates") unless they say so.
# Tiers (runtimes measured here, 2 shared cores; see the 3D section of benchmarks/README.md):
#   CI     (very coarse, ~1-3 min here): the coarse tier's equivalent plate at dp = 0.02:
#          --set particles.dp=0.02 --set walls.boxes[0].hi=[0.28,0.2,0.45]
#          --set structures[0].lo=[0.56,0.0,-0.04] --set structures[0].clamps[0].lo=[0.54,-0.01,-0.05]
#          --set structures[0].material.E=12000 --set structures[0].material.rho0=116.154
#          --set output.probes[0].point=[0.58,0.1,0.09] --set time.end=0.25
#          measured before the wall pressure clip (1 rank, 14.5 min here under load): first
#          contact t = 0.1194 s, then at t = 0.179 s the health check stopped the run (exit 3): a
#          fluid particle carried up by the accelerating gate left the domain at 8.9 m/s (the 2D
#          case's gate problem, see its header). With the clip on every wall and structure
#          (walls.pressure_clip = all), to 0.25 s (22 min, 1 thread, shared cores): no stop; first
#          contact (0.1 N) t = 0.1647 s; tip displacement positive, +0.0318 m at 0.245 s. With the
#          default clip (accelerating walls only), to 0.4 s (68 min, 1 thread): exit 0, first
#          contact t = 0.1720 s, tip positive, +0.090 m (both criteria pass)
#   coarse (2 ranks here, first impact; see benchmarks/README.md for its wall time):
#          dp = 0.01 cannot hold a 4 mm plate, so this tier uses a plate two particles (0.02 m)
#          thick with the same right face, the same bending stiffness per width E h^3/12 and the
#          same mass per area rho h: E = 12e6 (0.004/0.02)^3 = 96 kPa, rho = 1161.54 x 0.2 =
#          232.308 (nu = 0.4), its tip then deflects like the 4 mm plate under the same load
#          (beam theory); the gate is 4 dp thick:
#          mpirun -n 2 parsph cases/dam_break_elastic_plate_3d.yaml --threads 1
#          --set particles.dp=0.01 --set walls.boxes[0].hi=[0.24,0.2,0.45]
#          --set structures[0].lo=[0.58,0.0,-0.02] --set structures[0].material.E=96000
#          --set structures[0].material.rho0=232.308 --set output.probes[0].point=[0.59,0.1,0.09]
#          --set time.end=0.4   (second resolution: the same with dp=0.0125, plate 0.025 thick:
#          lo=[0.575,0.0,-0.025], E = 12e6 (0.004/0.025)^3 = 49152, rho0 = 185.846, probe x 0.5875)
#          measured: dp = 0.01 (~80 000 particles) needs ~2 h here on 2 ranks to 0.4 s (not run);
#          dp = 0.0125 (51 424 particles), before the wall pressure clip: the health check stopped
#          it at t = 0.163 s (exit 3) as in the CI tier (fluid carried out by the rising gate).
#   Two resolutions with the default clip and the thin-plate contact force (2026-12-14, gate 4 dp
#          thick: at dp = 0.0125 walls.boxes[0].hi=[0.25,0.2,0.45]):
#            dp = 0.02 (CI tier, 20 376 particles, 1 thread, to 0.261 s in 45 min, shared cores):
#              first contact (|F| > 0.1 N) t = 0.1727 s (without the contact force 0.1720 s);
#              first tip peak +0.0960 m at 0.253 s; min fluid-structure distance after contact
#              0.431 dp; fluid mass exact (walls.continuity did not exist yet: Adami's "wall")
#            dp = 0.02 with walls.continuity = floors (2026-12-15, 2 ranks, to 0.3 s, 15 494 steps in
#              30 min; 19.9 min since the list-build, culling and VEM + HPDC speed-ups of the same
#              day, with a bitwise identical diagnostics.csv): first contact 0.1869 s, first tip peak +0.0887 m at 0.283 s (+0.0768 m at
#              0.30 s), both criteria pass; floor: run-out >= -0.36 dp (2 particles beyond dp/4 at
#              0.24 s only); side faces: deepest -0.49 dp before 0.25 s (up to 20 particles beyond
#              dp/4), -0.92 dp and 32 in 0.25-0.3 s. The same with walls.continuity = faces: contact
#              0.1835 s, first peak +0.0825 m at 0.277 s; side faces -0.29 dp (at most 4 beyond dp/4)
#              before 0.25 s, -0.61 dp and 20 in 0.25-0.3 s; floor >= -0.12 dp: faces reduces the
#              side leak through the impact by about a third, it does not remove it.
#              Continued (floors) from its 0.3 s checkpoint to 0.5 s (2026-12-15, 24 034 steps,
#              35 min on 2 ranks): the plate rings about a deflected mean, turning points
#              +0.0749 m at 0.295 s, +0.0867 at 0.324 s, +0.0717 at 0.335 s, +0.0847 at 0.360 s,
#              then the mean falls: +0.0596 m at 0.451 s, +0.0491 m at 0.491 s. Recovery criterion
#              (>= 30 % of the first peak given back, >= 2 turning points after it): r = 0.208 by
#              0.4 s (fails there), 0.328 by 0.45 s, 0.446 by 0.5 s, 4 turning points: passes
#              from about 0.44 s on. The state is the same on 1 rank (bitwise), so the CI tier's
#              slow test runs to 0.5 s.
#            dp = 0.02 with the compressed hydrostatic start (generate.hydrostatic_column, 2026-12-24;
#              the water column starts 0.4 mm lower, in balance), 2 ranks, to 0.5 s asked: first
#              contact 0.1857 s, first tip peak +0.0870 m at 0.258 s (both criteria pass), turning
#              points +0.0716 m at 0.307 s, +0.0848 m at 0.345 s; then the health check stopped it
#              at t = 0.3963 s (27 150 steps, ~34 min): 2 strays (rho 667; one at y = 0.273 m, 3.7 dp
#              into the side wall's 4 layers); at the stop 27 fluid particles beyond dp/4 into each
#              side wall (deepest 1.23 dp, x = 0.42-0.55 m, z ~ 0.07 m), 22 into the right end wall
#              (2.9 dp), 6 into the floor (0.76 dp). Recovery r = 0.212 by then (bar 0.3, which the
#              lattice start passed from 0.44 s): the slow test is a strict xfail. The same wall
#              leak as at dp = 0.0125 below, now at the CI tier.
#            dp = 0.02 with walls.guard = reflect (the case's setting since 2026-12-24: fluid behind
#              a tank face goes back across it, parsph.boundary.guard), 2 ranks, to 0.5 s (39 671
#              steps, 45 min): no health-check stop, no stray, fluid mass exact; first contact
#              0.1854 s, turning points +0.0852 m at 0.258 s (the unguarded run's first peak
#              +0.0870 m at 0.258 s), +0.0724 at 0.316 s, +0.0863 at 0.332 s (the largest), then
#              the mean falls to +0.0370 m at 0.5 s: recovery r = 0.571 with 2 turning points,
#              all three criteria pass. What the guard holds back (cumulative reflections):
#              46 by 0.1 s, 8 946 by 0.2 s, 134 k by 0.3 s, 387 k by 0.4 s, 1.11 M by 0.5 s (90 a
#              step at the end, of 2 000 fluid particles); at 0.5 s 200 fluid particles lie within
#              dp/4 of the right end wall's face, 107 of each side wall's, 38 of the floor's, at
#              median pressures 100-800 Pa: the films running up the end wall and along the sides,
#              which Adami's extrapolated pressure (their own, ~0) does not push off. So the walls
#              still do not hold such films by pressure; the guard keeps them in the tank. The
#              CI tier's plate: structures[0].lo z = -0.04 fills 6 layers (0.13 m is 6.5 dp), so
#              the plate's top face is at z = 0.08 m, not 0.09 (the snapped-box warning): its
#              free length is 0.08 m (stiffer than the 0.09 m plate, by (9/8)^3 = 1.42 in beam
#              theory); a top face at 0.09 m needs a particle row centred on the floor face.
#            dp = 0.0125 (2 ranks, to 0.2726 s, 11 500 steps in 1 h 40 min of running): first contact
#              t = 0.1942 s; tip +0.0624 m at 0.2724 s, still rising (no first peak yet); min
#              fluid-structure distance after contact 0.349 dp; fluid mass to round-off. Then the
#              health check stopped it (exit 3, t = 0.2726 s): two fluid particles (a mirror pair in
#              y) had gone through the floor's 4 wall layers at the plate's upstream root corner
#              (x = 0.574 m, z = -0.049 m, 44 m/s); 6 fluid particles were more than dp/2 into the
#              floor there, at the seam of the floor's wall particles and the clamped plate root.
#              Diagnosis (2026-12-15, snapshots of that run and reruns to 0.235 s): the fluid did
#              not get in at the root. From t ~ 0.12 s the run-out's bottom-row particles sank
#              into the floor at ~0.2 m/s with small forces (surface particles of a thin sheet at
#              p ~ 100-500 Pa: the Adami push barely carries gravity): deepest -0.49 dp at 0.13 s,
#              -0.76 dp at 0.195 s, 20-40 particles deeper than dp/4 from 0.13 s on. They slid
#              along inside the floor's top layer to the plate, where the impact pressed them down
#              the seam: the plate's first free row had rotated 42 degrees against the clamped
#              row (the equivalent plate is 40x softer in shear than the 4 mm one), leaving the
#              seam open. The culling of the clamped particles (their normals tilt up to 29
#              degrees with F) was checked: it removes the same fluid-wall pairs as reference
#              normals would. Remedies measured (parsph.fluid.wcsph, "Contact with walls"): none
#              was on then; walls.continuity = floors, since the default, is measured below.
#              Correction: the "first contact" at 0.1942 s was these in-floor particles reaching the
#              clamped root (at 0.190-0.195 s every fluid particle within 2h of the plate was below
#              the floor surface; they ran 2.3 cm ahead of the front above the floor). With the
#              floor kept clear (trials of 2026-12-15: wall contact + suction none, or the floor
#              mirroring the fluid's normal velocity in the continuity sum) no fluid touched the
#              plate by 0.217 s, and the front above the floor, 0.497 m at 0.2 s (mirror trial),
#              is within 0.3 cm of the 2D front at dp = 0.002 (0.500 m) where this run's was at
#              0.539 m. (That held for the trial only: see the next entry.)
#            dp = 0.0125 with walls.continuity = floors (the default since 2026-12-15: the floor
#              mirrors the fluid's normal velocity in continuity and in the VEM/HPDC divergence;
#              parsph.boundary.walls), 2 ranks, stopped by hand at t = 0.2906 s (12 762 steps,
#              1 h 37 min on shared cores; restartable from its checkpoint), past the old stop:
#              no health-check stop; run-out floor penetration -0.20 dp by 0.2 s (no particle
#              below dp/4; -0.76 dp before), front above the floor 0.536 m at 0.2 s (0.539 before;
#              the trial's 0.497 m is not reproduced; a rerun to 0.2 s with the VEM/HPDC
#              divergence on v_w as in the trial, the continuity mirrored as in the default, gave
#              0.4915 m and -0.32 dp: the 4.4 cm are the divergence, not the trial's edges; which
#              is right is open, the 2D front at dp = 0.002 is 0.500 m); report: both criteria PASS, first contact
#              (|F| > 0.1 N) 0.2033 s, which is fluid on the floor above the clamped root; first
#              fluid within dp of the plate above the floor 0.2124 s (min_fs_distance < dp; the
#              trial by the same measure 0.2327 s); largest
#              F_x 35.0 N at 0.277 s; tip +0.0647 m at 0.2906 s, still rising (no first peak
#              yet); min fluid-structure distance after 0.23 s 0.51 dp; fluid mass exact; largest
#              speed 5.6 m/s, density error 6.4 %. RMS div_rms / p_noise_rms: 0.228 1/s / 164 Pa
#              (0.1-0.2 s), 0.322 / 311 (30 ms after contact), 0.645 / 629 (0.242-0.29 s).
#              Still wrong: (1) the impact presses fluid into the seam between floor and clamped
#              root (-0.69 to -0.83 dp at the plate's upstream root from 0.24 s, 2 particles), and
#              a particle near x = 0.545 m into the floor (-0.82 dp at 0.265 s, p 5.3 kPa): the
#              mirror helps low-pressure films, not impact pressures; (2) from 0.26 s fluid goes
#              round the plate's side edges through the side walls' layers (the plate spans the
#              width; deepest -1.68 dp beyond a side face at 0.29 s, 60 particles beyond dp/4, at
#              x = 0.55-0.61 m, up to 0.11 m high). walls.continuity = faces (every face) kept the
#              side penetration at -0.41 dp to 0.2 s (against -0.69 dp) but was not run through the
#              impact (it damps the hydrostatic tank's start-up motion more slowly; boundary.walls).
#              Continued from its checkpoint (2026-12-15, --restart auto, the same --set list and
#              --set time.end=0.4; stopped by hand at t = 0.3305 s, 17 551 steps): first tip peak
#              +0.0674 m at 0.310 s, then +0.0647 m at 0.329 s under F_x 22-27 N. But from 0.30 s
#              the side leak grows: 86 particles beyond dp/4 of a side face at 0.305 s and 124 at
#              0.325 s, the deepest 3.0-3.4 dp out (through 3 of the 4 wall layers), at x = 0.11-0.84
#              m and up to z = 0.35 m; others in the right wall's corner with the floor (x = 0.82 m,
#              z = -0.03 m, 100 kPa); the largest density error rose to 36 % and the fastest
#              (leaked) particles to 13-21 m/s. The leaked particles are mostly at low positive
#              pressure (median 0.2-0.8 kPa; 10th percentile -0.1 to -17 kPa), like the run-out film
#              before the floor mirror: not suction; walls.continuity = faces cut the side leak by
#              about a third at dp = 0.02 (above).
#              So the peak at 0.310 s is this resolution's figure, with a leaking side.
#          The contact comes later on refinement (2D, dp = 0.002: 0.2420 s); at dp = 0.0125 mostly
#          because of the in-floor artefact above. Part of it is the equivalent plate: its upstream
#          face is 0.036 m (dp = 0.02) and 0.021 m (dp = 0.0125) nearer the gate than the 4 mm
#          plate's, ~12 and ~7 ms at the ~3 m/s front.
#   full   the original study's resolution, dp = 0.001 (4 particles across the 4 mm plate;
#          16 M water, ~22 M particles in all; GPU or CPU cluster nodes):
#          --set particles.dp=0.001   (jobs/dam_break_3d.sbatch)
case:
  name: dam_break_elastic_plate_3d
  description: 3D dam break through a lifted gate onto a clamped elastic plate spanning the tank
dim: 3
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
    lo: [0.0, 0.0, 0.0]
    hi: [0.2, 0.2, 0.4]
walls:
  # fluid films along the tank's faces (the run-up on the end wall, the returning flow along the
  # side walls) are not held off by the walls' pressure; without the guard they leak into the wall
  # layers and the health check stops the CI tier at 0.396 s (header)
  guard: reflect
  tanks:
    - name: tank
      lo: [0.0, 0.0, 0.0]
      hi: [0.8, 0.2, 0.6]
  boxes:
    - name: gate
      lo: [0.2, 0.0, 0.0]
      hi: [0.208, 0.2, 0.45]
  motions:
    - group: gate
      kind: translation
      displacement: ["0", "0", "-285.115 * t**3 + 72.305 * t**2 + 0.1463 * t"]
      until: 0.15
structures:
  - name: plate
    lo: [0.596, 0.0, -0.02]
    hi: [0.6, 0.2, 0.09]
    material: {model: saint_venant_kirchhoff, rho0: 1161.54, E: 12.0e6, nu: 0.4}
    clamps:
      - {lo: [0.5, -0.01, -0.03], hi: [0.62, 0.21, 0.0]}
domain:
  lo: [-0.1, -0.1, -0.1]
  hi: [0.9, 0.3, 1.2]
time:
  end: 1.0
output:
  snapshot_every: 0.01
  diagnostics_every: 20
  probes:
    - {name: tip, point: [0.598, 0.1, 0.09], set: solid}
report:
  criteria:
    - name: first fluid-plate contact between 0.12 and 0.25 s
      kind: first_exceed
      columns: [fsi_force_x, fsi_force_z]
      threshold: 0.1         # N: the 2D case's 0.5 N/m times the 0.2 m width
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
