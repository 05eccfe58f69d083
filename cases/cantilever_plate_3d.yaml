# Case 2 in 3D: free oscillation of a cantilever plate of finite width (Gray, Monaghan & Swift
#   2001, CMAME; VALIDATION.md case 2), no gravity.
# Checks: TLSPH bending in 3D (F2nd with the 9-term basis, DHGC, RS): period and first peak of
#   the tip against beam theory, energy conservation.
# Set-up: the 2D case's plate (free length L = 0.2 m along x, thickness H = 0.02 m along z, root
#   0.06 m clamped in a fixed base (clamp_nodes: face: fixed nodes on the face x = 0, see the 2D
#   case's header), SVK, rho = 1000, E = 2 MPa, nu = 0.3975) with a width
#   b = 2 H = 0.04 m along y and free side faces; first-mode initial velocity
#   v_z = V_f c_K f(x)/f(L), V_f = 0.01, c_K = 57.03 m/s (as in 2D, along the last axis).
#   Width: 2 H, the narrow end of 2-4 H, so that the plate is a beam (b/L = 0.2) and the CI tier
#   stays small (8 particles across at H/dp = 4).
# Reference (which modulus): a plate with free sides carries its bending stress uniaxially
#   (sigma_yy = 0 across the width: plane stress in the x-z plane), so the bending stiffness is
#   E I (Euler-Bernoulli), not the plane-strain E I / (1 - nu^2) of the 2D case (an infinitely
#   wide plate). For free sides this holds exactly in linear plate theory under uniform bending
#   (the sections curve anticlastically, w = -kappa/2 (x^2 - nu y^2), M = E I kappa); only the
#   clamp, which forbids the anticlastic curvature at the root, stiffens a boundary layer about
#   b long there (estimate: period at most ~1-2 % shorter for b/L = 0.2, since about a quarter of the
#   first mode's strain energy sits in the first 10 % of L); shear and rotary inertia lengthen it
#   by ~0.5-1 % at L/H = 10. So the target is the beam value:
#     omega^2 = E H^2 k^4 / (12 rho), k = 1.875/L: omega = 22.693 rad/s, T = 0.2769 s,
#     A = V_f c_K / omega = 0.02513 m.
#   (The plane-strain plate value, T = 0.2541 s, lies 8.2 % below: the 3 % criterion tells them apart.)
# Tiers: CI   --set time.end=0.45 (H/dp = 4: 40 x 8 x 4 + 32 face nodes = 1 312 particles, 14 700 steps, 1.6 periods;
#             ~20 min here on a loaded machine, 3.5 min of CPU). Measured (0.45 s), with the face
#             clamp (clamp_nodes: face, as the 2D case; 2026-12-14): period 0.28763 s, +3.87 %
#             (FAILS the 3 % bar: 4 particles through the thickness is one kernel support,
#             under-resolved), first peak 0.025340 m, +0.84 % (passes), KE + strain energy within
#             1.81 %. With the filled root (--set structures[0].clamp_nodes=fill): period 0.3012 s,
#             +8.8 %, first peak 0.02626 m, +4.5 %, energy within 1.74 %.
#             One rate evaluation per step since 2026-12-23 (Simulation._advance_structures): the
#             same 0.45 s gives period 0.287628 s (+3.874 %), first peak 0.0253401 m (+0.836 %),
#             energy within 1.817 %, in 2 min 21 s here (1 thread, beside a 2-thread run).
#             H/dp = 8 runs at 0.233 M particle-steps/s on 1 rank x 2 threads (quiet): 1 s in ~45 min.
#        full --set particles.dp=0.0025 (H/dp = 8, 13 000 particles, 1 s: the validated tier, every
#             criterion passes, below; ~45 min on 1 rank x 2 threads on a quiet machine); this file as
#             is (H/dp = 4, 1 s) is a resolution study (period +3.87 %: fails 3 %), 0.002 (H/dp = 10,
#             the 2D CI resolution, 26 000 particles) one for a cluster. Measured at H/dp = 8 over 0.45 s (2026-12-14,
#             1 thread, 29 351 steps, 1 h 40 min on a shared core): period 0.27944 s, +0.92 %
#             (PASSES 3 %; H/dp = 4: +3.87 %, so about second order between them), first peak
#             0.024896 m, -0.93 % (passes), KE + strain energy within 1.28 % (passes); the decay
#             over 3 periods needs the 1 s run: run 2026-12-23 (--threads 2 --set particles.dp=0.0025,
#             one evaluation per step, 65 217 steps, stopped once and continued with --restart auto,
#             ~1 h 35 min of running beside other work): period 0.279431 s (+0.914 %), first peak
#             0.0248955 m (-0.933 %), KE + strain energy within 1.836 % (2 % bar: the 0.45-s value was
#             1.28 %; the drift grows through the run), decay over 3 periods 0.461 %: every
#             criterion passes at H/dp = 8 over 1 s.
case:
  name: cantilever_plate_3d
  description: clamped plate of width 2H released with its first bending mode, V_f = 0.01
dim: 3
gravity: [0.0, 0.0, 0.0]
particles:
  dp: 0.005
structures:
  - name: plate
    lo: [-0.06, -0.02, -0.01]
    hi: [0.2, 0.02, 0.01]
    material: {model: saint_venant_kirchhoff, rho0: 1000.0, E: 2.0e6, nu: 0.3975}
    clamp_nodes: face
    clamps:
      - {lo: [-0.07, -0.03, -0.02], hi: [0.0, 0.03, 0.02]}
    initial_velocity: {kind: cantilever_mode, vf: 0.01, root: 0.0, length: 0.2, axis: 0}
domain:
  lo: [-0.1, -0.05, -0.15]
  hi: [0.3, 0.05, 0.15]
time:
  end: 1.0
output:
  snapshot_every: 0.02
  diagnostics_every: 20
  probes:
    - {name: tip, point: [0.2, 0.001, 0.001], set: solid}
report:
  criteria:
    - name: period within 3 % of 0.2769 s (beam, E)
      kind: oscillation_period
      column: tip_z
      period: 0.2769
      tolerance: 0.03
    - name: first peak within 5 % of 0.02513 m
      kind: oscillation_amplitude
      column: tip_z
      amplitude: 0.02513
      tolerance: 0.05
    - name: KE + strain energy drift below 2 % over the run
      kind: conserved_quantity
      columns: [solid_kinetic_energy, strain_energy]
      tolerance: 0.02
    - name: amplitude decay over 3 periods below 5 %
      kind: amplitude_decay
      column: tip_z
      periods: 3
      tolerance: 0.05
