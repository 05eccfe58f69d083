# FSI smoke case (2D): a tiny dam break onto a soft elastic plate, seconds long. For tests.
# Checks nothing physical by itself: the test suite uses it for the coupling-force balance,
# 1-rank = 2-rank bitwise equality (the plate straddles the slab cut), restarts and sub-cycling.
# Expected runtime here: a few seconds after compilation (about 800 particles).
case:
  name: fsi_smoke_2d
  description: tiny dam break onto an elastic plate, for tests
dim: 2
particles:
  dp: 0.01
fluid:
  u_ref: 2.0
  viscosity: artificial
  alpha: 0.05
fluid_blocks:
  - name: column
    lo: [0.0, 0.0]
    hi: [0.1, 0.2]
walls:
  tanks:
    - name: tank
      lo: [0.0, 0.0]
      hi: [0.3, 0.3]
structures:
  - name: plate
    lo: [0.14, -0.04]
    hi: [0.18, 0.1]
    material: {model: saint_venant_kirchhoff, rho0: 1100.0, E: 2.0e5, nu: 0.4}
    clamps:
      - {lo: [0.1, -0.05], hi: [0.2, 0.0]}
time:
  end: 0.06
output:
  snapshot_every: 0.01
  diagnostics_every: 5
  progress_every: 2.0
  probes:
    - {name: tip, point: [0.16, 0.1], set: solid}
health:
  every: 10
