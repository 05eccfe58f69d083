# Hydrostatic tank (2D): water at rest in a tank, depth H = 1 m.
# Checks: wall boundary (Adami pressure extrapolation), hydrostatic-corrected density diffusion,
#   EOS and time integration keep water at rest with the right pressure.
# Reference: VALIDATION.md "Hydrostatic tank": after 2 s the bottom pressure is within 1 % of
#   rho g H = 9810 Pa, max |v| < 1e-3 sqrt(g H) = 3.13e-3 m/s, no particle leaves the tank.
# Damping: the start from rest leaves small free-surface and acoustic modes (the surface layer
#   lacks kernel support); water's nu = 1e-6 m^2/s cannot damp them within 2 s (max |v| stays at
#   2.3e-2 m/s with the laminar term at H/dp = 20), so this case uses Monaghan artificial viscosity
#   alpha = 0.05, as WCSPH hydrostatic tests commonly do. The criteria are about the state at rest.
# Start: generate.hydrostatic_column (2026-12-24): the hydrostatic density, the column compressed
#   to match it. Bottom pressure (fit of the criterion, 2 s), 1 thread: H/dp = 25 (dp = 0.04)
#   +0.010 %, H/dp = 50 (this file) +0.246 %, max |v| 0.99 mm/s; with --set walls.continuity=wall
#   -0.318 % at H/dp = 50. The lattice start before it (uncompressed, same densities): +0.82 / +1.016 %
#   (the full tier failed its 1 % bar; with walls.continuity = wall +0.79 %); m = rho dp^2 on the
#   lattice (consistent volumes, 0.25 % more water): +0.25 / +0.47 %.
# Tiers: CI   --set particles.dp=0.05   (H/dp = 20, ~15 s here)
#        full (this file, H/dp = 50, ~3 min here on 2 cores)
case:
  name: hydrostatic_tank_2d
  description: water column at rest in a closed-bottom tank
dim: 2
gravity: [0.0, -9.81]
particles:
  dp: 0.02
fluid:
  rho0: 1000.0
  u_ref: 4.43            # sqrt(2 g H)
  viscosity: artificial
  alpha: 0.05
  diffusion: fourtakas
fluid_blocks:
  - name: water
    lo: [0.0, 0.0]
    hi: [1.0, 1.0]
walls:
  tanks:
    - name: tank
      lo: [0.0, 0.0]
      hi: [1.0, 1.2]
time:
  end: 2.0
output:
  snapshot_every: 0.1
report:
  criteria:
    - name: bottom pressure within 1 % of rho g H
      kind: bottom_pressure
      bottom: 0.0
      window: [0.3, 0.7]
      rho: 1000.0
      g: 9.81
      depth: 1.0
      tolerance: 0.01
    - name: water at rest (max |v| < 1e-3 sqrt(g H))
      kind: max_speed
      limit: 3.13e-3
    - name: no particle leaves the tank
      kind: inside_box
      lo: [0.0, 0.0]
      hi: [1.0, 1.2]
