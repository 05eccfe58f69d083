# Thin-plate verification (2D), VALIDATION.md "Thin plates": a rigid plate thinner than the kernel
#   support separates water at two levels.
# Checks: the thin-plate treatment (parsph.fsi.thin): fluid pairs across the plate culled, each
#   face with its own extrapolated pressure and a complete (copied) boundary. Without it the
#   fluid on the two faces interacts through the plate.
# Set-up: tank 0.4 m x 0.4 m; a vertical plate T = 0.02 m thick (2 particles at dp = 0.01; the
#   support 2h = 0.04 m spans the plate and a layer of fluid on each side), x = 0.19..0.21, clamped
#   everywhere (rigid); water H1 = 0.2 m on the left, H2 = 0.1 m on the right, hydrostatic start.
#   Artificial viscosity alpha = 0.1 damps the start-up transient.
# Reference: the net horizontal force on the plate is the hydrostatic difference
#   rho g (H1^2 - H2^2) / 2 = 147.15 N/m (towards +x); the levels stay apart (no particle changes
#   side).
# Tiers: CI (this file, 0.5 s, about 2 000 steps, seconds); finer: --set particles.dp=0.005
#   (plate 4 particles thick: no longer thin) or keep T = 2 dp by editing the plate box.
# Compare: --set "structures[0].thin=false" (the plain moving-wall treatment).
case:
  name: thin_plate_two_levels_2d
  description: rigid thin plate between two water levels
dim: 2
gravity: [0.0, -9.81]
particles:
  dp: 0.01
fluid:
  rho0: 1000.0
  u_ref: 2.0               # sqrt(2 g H1)
  viscosity: artificial
  alpha: 0.1
fluid_blocks:
  - name: left
    lo: [0.0, 0.0]
    hi: [0.19, 0.2]
  - name: right
    lo: [0.21, 0.0]
    hi: [0.4, 0.1]
walls:
  tanks:
    - name: tank
      lo: [0.0, 0.0]
      hi: [0.4, 0.4]
structures:
  - name: plate
    lo: [0.19, -0.04]
    hi: [0.21, 0.3]
    material: {model: saint_venant_kirchhoff, rho0: 1000.0, E: 1.0e6, nu: 0.3}
    clamps:
      - {lo: [0.1, -0.1], hi: [0.3, 0.4]}
time:
  end: 0.5
output:
  snapshot_every: 0.05
  diagnostics_every: 10
report:
  criteria:
    - name: net horizontal force on the plate within 3 % of rho g (H1^2 - H2^2)/2 = 147.15 N/m (t >= 0.25 s)
      kind: time_average
      column: fsi_force_x
      window: [0.25]
      target: 147.15
      tolerance: 0.03
      displacement: false
    - name: no fluid particle closer than 0.5 dp to the plate (min fluid-structure distance > 0.005 m)
      kind: column_min
      column: min_fs_distance
      limit: 0.005
