# Thin-plate impact (2D): a small dam break onto a rigid plate two particles thick.
# Checks: no fluid particle enters a thin plate or a wall under an impact and the flow over the
#   plate's tip (#5: "No fluid particle may enter the structure"; VALIDATION.md case 3's bar of
#   0.5 dp on the fluid-structure distance). The rule at play: walls.suction (structures
#   push the fluid, never pull it; fluid.wcsph docstring).
# Set-up: water 0.1 x 0.2 m at the left of a tank 0.3 m long, 0.4 m high (closed); a plate
#   0.008 m thick (2 particles at dp = 0.004), 0.08 m high above the floor, its face at x = 0.2,
#   clamped everywhere (rigid: the test is about the fluid side). The surge reaches the plate at
#   ~0.1 s at ~2 m/s, runs up it and falls over the tip onto the far side.
# Measured (2026-12-14, this file, 1 thread, 70-100 s then; test_fsi_cases.py
#   ::test_thin_plate_impact_keeps_the_fluid_out):
#   Default (walls.suction = structures): median min fluid-plate distance after the first contact
#   0.50 dp, below 0.25 dp in 4.3 % of the outputs, minimum 0.016 dp; walls.suction=none: 0.54 dp,
#   6.3 %, 0.039 dp; walls.suction=allow (Adami's form, the earlier scheme): 0.29 dp, 41 %,
#   0.003 dp. The criterion below (every output > 0.5 dp) therefore fails in all three.
#   Those ran under fsi.added_mass_limit (fluid step 2.3e-5 s). A plate clamped entirely is exempt
#   from the light-plate step limits since 2026-12-14, so the fluid steps at its acoustic CFL
#   step (8e-5 s, 28 s per run): default 0.51 dp, 4.8 %, 0.069 dp; allow 0.29 dp, 42 %, 0.011 dp.
#   Since the tank's floor no longer overlaps the plate's root (walls are not generated inside
#   structures, 2026-12-14): default 0.48 dp, 6.4 %, 0.007 dp; with g = 9.80 instead of 9.81
#   0.52 dp, 5.2 %, 0.026 dp (the old code: 0.52 dp, 4.1 %, 0.108 dp): the flow is chaotic and
#   two samples per code do not separate the change from the scatter.
#   With the thin-plate contact force (fsi.contact_radius 0.75 dp, fsi.contact_stiffness 0.1, the
#   defaults since 2026-12-14; fluid.wcsph "Contact with thin plates"): median 0.68 dp, below
#   0.5 dp in 1.0 % of the outputs from the first contact on, never below 0.25 dp, minimum 0.47 dp
#   (without it, same code: 0.48 dp, 55 %, 6.5 % below 0.25 dp, 0.007 dp). The criterion below
#   (every output > 0.5 dp) still fails, by 0.03 dp, in 6 of 600 outputs. The mean force on the
#   plate over 0.1-0.2 s and 0.2-0.3 s: 113.7 and 56.1 N/m with it, 114.4 and 54.1 without.
# Tiers: CI (this file, dp = 0.004); finer: --set particles.dp=0.002 with the plate box
#   lo [0.2, -0.02], hi [0.204, 0.08].
case:
  name: thin_plate_impact_2d
  description: small dam break onto a rigid thin plate (penetration check)
dim: 2
gravity: [0.0, -9.81]
particles:
  dp: 0.004
fluid:
  rho0: 997.0
  u_ref: 2.0               # sqrt(2 g 0.2)
  viscosity: laminar
  nu: 8.93e-7
fluid_blocks:
  - name: water
    lo: [0.0, 0.0]
    hi: [0.1, 0.2]
walls:
  tanks:
    - name: tank
      lo: [0.0, 0.0]
      hi: [0.3, 0.4]
      open_top: false
structures:
  - name: plate
    lo: [0.2, -0.024]
    hi: [0.208, 0.08]
    material: {model: saint_venant_kirchhoff, rho0: 1161.54, E: 12.0e6, nu: 0.4}
    clamps:
      - {lo: [0.1, -0.1], hi: [0.3, 0.1]}
domain:
  lo: [-0.1, -0.1]
  hi: [0.4, 0.5]
time:
  end: 0.3
output:
  snapshot_every: 0.01
  diagnostics_every: 5
report:
  criteria:
    - name: no fluid particle inside the plate (min fluid-structure distance > 0.5 dp = 0.002 m)
      kind: column_min
      column: min_fs_distance
      limit: 0.002
