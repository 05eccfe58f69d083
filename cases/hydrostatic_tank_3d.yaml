# Hydrostatic tank (3D): water at rest in a closed-bottom tank, depth H = 1 m, 0.5 x 0.5 m floor.
# Checks: the 3D counterpart of hydrostatic_tank_2d.yaml: wall layers on the floor and all four
#   side faces (Adami pressure extrapolation), hydrostatic-corrected density diffusion, EOS and
#   time integration keep water at rest with the right pressure, with the 3D kernel (21/(16 pi h^3)).
# Reference: VALIDATION.md "Hydrostatic tank": after 2 s the bottom pressure is within 1 % of
#   rho g H = 9810 Pa, max |v| < 1e-3 sqrt(g H) = 3.13e-3 m/s, no particle leaves the tank.
#   The floor is 0.5 x 0.5 m instead of the 2D tank's 1 m width: hydrostatics do not depend on it,
#   and it keeps the CI tier near a minute (the walls, 4 layers on five faces, are most particles).
#   At dp = 0.04 (the full tier) 0.5 m is 12.5 dp: the lattice fills 12 layers, a 0.48 x 0.48 m
#   floor (the run warns); the column's depth, 25 dp, is whole at every tier.
# Damping: as in 2D, Monaghan artificial viscosity alpha = 0.05 (water's nu = 1e-6 m^2/s cannot
#   damp the start-up surface and acoustic modes within 2 s). The criteria are about the state at rest.
# Gravity: not given, so the default for dim 3: (0, 0, -9.81).
# Start: generate.hydrostatic_column (since 2026-12-24): the hydrostatic density and the column
#   compressed to match it (m / rho is each particle's volume). The lattice start before it put the
#   bottom pressure 0.8-1 % high at every resolution (figures in brackets below).
# Tiers: CI   --set particles.dp=0.1    (H/dp = 10: 250 fluid + 2 300 wall particles, ~1.5 min here;
#             measured 2026-12-24: bottom pressure +1.19 % [+2.01 %], max |v| 5.5e-3 m/s: both miss
#             their bars, no leak)
#        H/dp = 20 --set particles.dp=0.05 (2 000 fluid + 6 200 wall particles, ~2 min on 2 threads;
#             measured 2026-12-24: bottom pressure +0.351 % [+1.053 %], max |v| 2.92e-3 m/s (bar
#             3.13e-3), no leak: all three pass; test_hydrostatic_tank_3d_h_dp_20, slow tier)
#        full (this file, H/dp = 25: 3 600 fluid + 8 800 wall particles, 5 539 steps, ~5 min here on
#             2 threads; measured 2026-12-24: bottom pressure 9 833.34 Pa, +0.238 % [+1.021 %; +0.988 %
#             with walls.continuity = wall], fit slope -9 817.0 Pa/m (-rho g = -9 810), max |v|
#             2.53e-3 m/s, no leak: all three criteria pass; test_hydrostatic_tank_3d_full_tier in
#             the slow tier)
#        fine --set particles.dp=0.02 (H/dp = 50, the 2D full tier's resolution: ~66 000 particles,
#             11 000 steps: hours here)
case:
  name: hydrostatic_tank_3d
  description: water column at rest in a closed-bottom 3D tank
dim: 3
particles:
  dp: 0.04
fluid:
  rho0: 1000.0
  u_ref: 4.43            # sqrt(2 g H)
  viscosity: artificial
  alpha: 0.05
  diffusion: fourtakas
fluid_blocks:
  - name: water
    lo: [0.0, 0.0, 0.0]
    hi: [0.5, 0.5, 1.0]
walls:
  tanks:
    - name: tank
      lo: [0.0, 0.0, 0.0]
      hi: [0.5, 0.5, 1.1]
time:
  end: 2.0
output:
  snapshot_every: 0.1
report:
  criteria:
    - name: bottom pressure within 1 % of rho g H
      kind: bottom_pressure
      bottom: 0.0
      window: [0.15, 0.35]
      rho: 1000.0
      g: 9.81
      depth: 1.0
      tolerance: 0.01
    - name: water at rest (max |v| < 1e-3 sqrt(g H))
      kind: max_speed
      limit: 3.13e-3
    - name: no particle leaves the tank
      kind: inside_box
      lo: [0.0, 0.0, 0.0]
      hi: [0.5, 0.5, 1.1]
