# Case 3: sloshing in a rolling tank with an elastic plate (Idelsohn et al. 2008), VALIDATION.md.
# Checks: moving walls (roll from the measured angle, CSV), FSI with a thin plate at resonance,
#   no penetration, fluid mass conservation.
# Set-up: tank 0.609 x 0.3445 m (closed), sunflower oil (rho 917, nu 5e-5) 0.115 m deep, plate
#   0.004 x 0.115 m clamped at the bottom (its root runs 0.02 m into a clamped base below the
#   floor), centred at x = 0.3045 m; roll about the bottom centre, angle from
#   reference/rolling_tank_roll_angle.csv (degrees), acceleration smoothed over 0.05 s (the
#   measured angle's second differences are mostly noise; 0.3 % amplitude loss at 1.214 s).
# Lattice (found 2026-12-24, `parsph check` says so since): at dp = 0.002 the oil depth and the
#   plate's 0.135 m (root and free part) are 57.5 and 67.5 dp, filled with 58 and 68 layers: the
#   oil is 0.116 m deep and the plate's tip at y = 0.116 m (free height +0.87 %, dry frequency
#   ~ -1.7 %); the tank is 0.608 x 0.344 m (304 x 172 layers). Every result below ran on that
#   geometry. At dp = 0.001 (the refinement) every length is whole, so the refinement criterion
#   compares two geometries 1 mm apart as well as two resolutions. Not changed: the 4 mm plate is
#   two layers only at dp = 0.002, and no other dp near it makes 0.115 m whole too.
# Sign of the roll: the data's sign convention against parsph's (counter-clockwise positive) is
#   not documented in the source; it changes the phase, not the frequency criterion.
# The plate turns with the tank (structures[0].clamped_to: tank; 2026-12-14). Before that its
#   clamped root stayed fixed in space: the plate stood upright while the tank rolled +-4 deg
#   around it (the root, at the roll axis, moved < 1.4 mm, which hid it). Every measurement
#   below the next paragraph was made on that wrong set-up; they stay as the record of the
#   boundary treatment, not of this case. The frequency criterion reads the tip in the tank's
#   frame (probe tip_tank, output.probes[k].frame: the plate's deflection); tip is in space.
#   Measured on the corrected set-up (dp = 0.002, 1 thread, 2026-12-14, to t = 1.14 s): min
#   fluid-structure distance per 0.1 s window 0.86 0.74 0.51 0.36 0.43 0.06 0.14 0.21 0.10 0.24
#   0.44 0.32 dp: FAILS 0.5 dp (median 0.72 dp, 15 % of the outputs below 0.5 dp, 1.8 % below
#   0.25; 838 of the 897 outputs below 0.5 dp have the closest fluid particle at the tip's
#   height); fluid mass exact; tip seen from the tank 0.2970 .. 0.3127 m (-7.5 .. +8.2 mm), in
#   space -14.7 .. +15.8 mm; |F_x| <= 56 N/m. The frequency criterion (1.5-5 s) is not measured.
#   Continued to t = 1.63 s (same set-up): windows 1.2-1.6 s 0.25 0.32 0.53 0.22 0.42 dp; median
#   0.72 dp, 14 % below 0.5 dp, 1.5 % below 0.25, min 0.058 dp (the run directory was lost with a machine reset).
#   All of the above ran without the thin-plate contact force (fsi.contact_stiffness, default
#   0.1 since 2026-12-14; fluid.wcsph "Contact with thin plates").
#   With the contact force (this file, dp = 0.002, 1 thread, 2026-12-14, to t = 1.00 s, 0.6 s of
#   flow per hour on a shared machine; run directory lost with a machine reset): min fluid-structure
#   distance per 0.1 s window 0.86 0.74 0.73 0.67 0.69 0.66 0.66 0.63 0.65 0.65 dp, every output
#   above 0.5 dp (min 0.625 dp at t = 0.71 s, at the tip's height; median 0.80 dp), where the run
#   without it had 0.86 0.74 0.51 0.36 0.43 0.06 0.14 0.21 0.10 0.24 over the same windows (15 %
#   of its outputs below 0.5 dp). Same response otherwise: tip seen from the tank -7.8 .. +3.3 mm
#   (without: -7.5 .. +3.3), plate kinetic energy <= 8.9e-4 J/m (9.2e-4), |F_x| <= 40 N/m (41),
#   fluid mass exact. The distance criterion passes to 1 s; 1-5 s and the frequency are not run.
# Thin plate: at dp = 0.002 the plate is two particles thick, thinner than the kernel support
#   (4 dp): the thin-plate treatment is on automatically (parsph.fsi.thin; the run log says so).
# Measured (dp = 0.002, 1 thread, 2026-12-14), min fluid-structure distance per 0.1 s window
#   from t = 0 (criterion 0.5 dp):
#     4b8411e (Adami's symmetric pair term, walls.suction = allow today):
#       0.81 0.61 0.62 0.27 0.035 0.025 0.010 0.008 dp up to 0.8 s: from 0.4 s the fluid sits
#       inside the plate, between its two columns (pair tension pulled it in); FAILS
#     walls.suction = none (the plate rule is the default structures'):
#       0.81 0.63 0.65 0.71 0.38 0.50 0.31 0.31 dp up to 0.8 s; still FAILS (0.31 dp)
#     default (structures; the tank walls keep Adami's form): the same to 0.8 s, then 0.51 0.16
#       0.25 0.08 0.07 dp to 1.27 s (closest pairs near the tip at the free surface); FAILS
#   Both: fluid mass exact, tip x -0.6 to -6.7 mm, |F_x| on the plate <= 51 N/m. The 5 s run
#   (frequency criterion) and the dp = 0.001 refinement were not completed here (hours).
#   Those three runs had only fsi.added_mass_limit. The default run's plate rang at 1446 Hz: its
#   kinetic energy grew from 3e-6 J/m (t = 0.05 s) to 7e-3 J/m at 0.5 s (rms plate velocity
#   0.15 m/s, against ~0.02 m/s of the sloshing response), with the coupling force swinging by
#   40-50 N/m at that frequency; fluid came within 0.07 dp of the plate mid-height at p < 0
#   (t = 1.2 s, 12 rows below the tip). Restarted from t = 1.18 s with a smaller fluid step the
#   ringing decays (added_mass_limit 0.035 / 0.025: kinetic energy 6.3e-3 -> 2.5e-3 / 1.4e-3
#   J/m in 25 ms, unchanged at 0.05), hence fsi.interface_limit (default since 2026-12-14).
#   With it (fluid step 9.29e-6 s, 0.65 s of flow per hour here) to t = 1.107 s: plate kinetic
#   energy 3e-5 - 2e-4 J/m (30-70x less; no ringing), fluid mass exact, tip x -6.5 .. +9.0 mm,
#   |F_x| <= 52 N/m. Min fluid-structure distance per 0.1 s window: 0.81 0.61 0.58 0.22 0.20 0.23
#   0.12 0.08 0.21 0.01 0.42 0.33 dp; median over the outputs 0.66 dp, 21 % below 0.5 dp: FAILS,
#   the close approaches now at the tip (y = 0.115 m, often at p < 0, e.g. -1.2 kPa at 0.40 s).
# Full tier as is (1 rank x 2 threads, 2026-12-25, 0.63 M particle-steps/s, ~28 steps/s: the 5 s
#   take ~5 h here), stopped by the session's end at t = 2.70 s (run directory lost with it):
#   every output above 0.5 dp (min 0.601 dp at t = 1.27 s, at the tip's height; median 0.77 dp;
#   per 0.1 s window 0.60-0.90 dp); fluid mass exact, no outflow, no stray; tip seen from the tank
#   -7.6 .. +9.3 mm; |F_x| <= 55 N/m. Dominant tip frequency over 1.5-2.70 s (the part of the
#   criterion's window reached, 1.55 cycles): 1.290 Hz, FAILS 2 % of 0.8237 (FFT peak 1.52 Hz;
#   not examined: the short window may be dominated by the sloshing's faster content); over
#   0.5-2.70 s (1.8 cycles) 0.829 Hz (+0.65 %), over 1.0-2.70 s 0.799 Hz (-2.9 %). The 1.5-5 s
#   window (~2.9 cycles) is not measured yet.
# Tiers: CI   --set time.end=0.1 (start-up only, runs here in minutes)
#        full (this file, 5 s) and --set particles.dp=0.001 (refinement): hours here, use jobs/
case:
  name: rolling_tank_plate_2d
  description: rolling tank with oil and a clamped elastic plate at resonance
dim: 2
gravity: [0.0, -9.81]
particles:
  dp: 0.002
fluid:
  rho0: 917.0
  u_ref: 1.5             # sqrt(2 g depth) = 1.5 m/s plus the tank's motion
  viscosity: laminar
  nu: 5.0e-5
# two blocks that end at the plate's faces: the plate (0.3025..0.3065) is off the lattice of a
# block starting at x = 0 by dp/4, which put oil 0.25 dp from its right face and 0.75 dp from its
# particles, below the 0.5 dp criterion from the start; each block's lattice starts at its own lo
fluid_blocks:
  - name: oil_left
    lo: [0.0, 0.0]
    hi: [0.3025, 0.115]
  - name: oil_right
    lo: [0.3065, 0.0]
    hi: [0.609, 0.115]
walls:
  tanks:
    - name: tank
      lo: [0.0, 0.0]
      hi: [0.609, 0.3445]
      open_top: false
  motions:
    - group: tank
      kind: rotation
      series: {path: reference/rolling_tank_roll_angle.csv, time_column: "0", value_column: "1", window: 0.05}
      unit: deg
      center: [0.3045, 0.0]
structures:
  - name: plate
    lo: [0.3025, -0.02]
    hi: [0.3065, 0.115]
    material: {model: saint_venant_kirchhoff, rho0: 1100.0, E: 6.0e6, nu: 0.49}
    clamps:
      - {lo: [0.29, -0.03], hi: [0.32, 0.0]}
    clamped_to: tank     # the root turns with the tank (fixed in space before 2026-12-14)
domain:
  lo: [-0.1, -0.1]
  hi: [0.71, 0.45]
time:
  end: 5.0
output:
  snapshot_every: 0.05
  diagnostics_every: 20
  probes:
    - {name: tip, point: [0.3045, 0.115], set: solid}                  # in space
    - {name: tip_tank, point: [0.3045, 0.115], set: solid, frame: tank}  # seen from the tank: the deflection
report:
  criteria:
    - name: dominant tip frequency over 1.5-5 s within 2 % of 1/1.214 Hz
      kind: dominant_frequency
      column: tip_tank_x
      frequency: 0.8237
      tolerance: 0.02
      t_min: 1.5
    - name: no fluid particle inside the plate (min distance > 0.5 dp)
      kind: column_min
      column: min_fs_distance
      limit: 0.001
      by_dp: [{dp: 0.001, limit: 0.0005}]  # 0.5 dp at the refinement too
