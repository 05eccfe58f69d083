# Case 2: free oscillation of a cantilever plate (Gray, Monaghan & Swift 2001, CMAME), no gravity.
# Checks: TLSPH bending accuracy: period and first peak against thin-plate theory, energy
#   conservation, amplitude decay (VALIDATION.md case 2).
# Clamp: clamp_nodes: face. The plate's free part x in [0, L] is the lattice; the clamp condition
#   u = 0 sits on one layer of fixed nodes on the face x = 0 (parsph.particles.generate.
#   structure_points). VALIDATION.md describes the reference codes' clamp, a root (0.06 m,
#   SPHinXsys) held fixed inside a fixed base: that is clamp_nodes: fill, the comparison tier
#   below. Both converge to the same continuum; the face clamp has about half the error:
#   modal (cases/reference/cantilever_sph_modal.py --clamp fill face, no stabilisation), vs the
#   plane-strain continuum: fill +7.70 / +3.23 / +1.55 %, face +4.20 / +1.68 / +0.73 % at
#   H/dp = 5 / 10 / 20 (both first order in dp; K symmetric, all eigenvalues positive).
# Reference: omega = 24.731 rad/s, T = 0.2541 s, A = V_f c_K / omega = 0.02306 m (V_f = 0.01).
#   The plane-strain continuum the SPH plate converges to has T = 0.2551-0.2552 s (+0.41-0.45 %,
#   shear and rotary inertia at H/L = 0.1; cases/reference/cantilever_plane_strain_fe.py).
# Step: one rate evaluation per step since 2026-12-23 (Simulation._advance_structures; x2 faster).
#   The CI tier, H/dp = 10, 1 s, before -> after: T = 0.257821 s both, first peak 0.0229822 ->
#   0.0229821 m, energy drift 1.852 -> 1.854 %, decay 0.448 -> 0.449 %. The other figures below
#   were measured with the two-evaluation step; the change moves them by as little.
# Measured, H/dp = 10, 1 s (2026-12-14, 1 thread):
#   face, DHGC + RS (this file): T = 0.25782 s (+1.46 %), first peak -0.34 %, energy drift
#     1.85 %, decay over 3 periods 0.45 %: every criterion passes.
#   face, DHGC + RS, H/dp = 20 (full tier, 50 min here): T = 0.25620 s (+0.83 %: converges, the
#     H/dp = 20 error is below the H/dp = 10 one), first peak -0.52 %, energy drift 1.16 %, decay
#     0.26 %: every criterion passes.
#   face, DHGC + RS, H/dp = 40 (--set particles.dp=0.0005, 16 040 particles, 326 058 steps; 2026-12-23,
#     one evaluation per step, 1 rank x 2 threads, ~1 h 40 min of running here, shared): T = 0.255626 s
#     (+0.60 %), first peak -0.54 %, energy drift 0.78 %, decay 0.15 %: every criterion passes.
#     Convergence, H/dp = 10 / 20 / 40: T +1.46 / +0.83 / +0.60 % against the thin plate, about
#     +1.05 / +0.41 / +0.19 % against the plane-strain continuum (0.2551-0.2552 s): order ~1.2-1.4
#     (the clamp's, cantilever_sph_modal.py); energy drift 1.85 / 1.16 / 0.78 %, decay 0.45 / 0.26 /
#     0.15 %, first peak -0.34 / -0.52 / -0.54 %.
#   face, constant alpha = 5 + RS: T = 0.25619 s (+0.82 %), energy drift 2.56 % (FAILS 2 %);
#     at H/dp = 20: T = 0.25539 s (+0.51 %), drift 1.54 %.
#     DHGC-vs-constant still FAILS, at H/dp = 10 and 20: the discretisation is still softer
#     than the continuum (+1.7 / +0.7 % modal), and alpha = 5's stiffening (0.6 / 0.3 % more than
#     DHGC's in these runs) partly cancels that. Why DHGC stiffens less (2026-12-15): on this
#     smooth motion its ratio e^k / e^(k-N) is 1, i.e. DHGC is constant alpha = 1: modal
#     (cantilever_sph_modal.py --clamp face --alpha 0 1 5) 0.25943 / 0.25784 / 0.25621 s against
#     0.25782 s (DHGC + RS) and 0.25619 s (alpha 5 + RS) in time. DHGC would win only with an
#     unstabilised plate less than ~0.95 % above the thin-plate period (here 2.10 %); the bulk
#     plate alone rings 0.66 % slower at H/dp = 10 (free-free, plate_free_free_modal.py, 2nd order),
#     the rest is the clamp (slower); parsph.solid.stabilisation has the arithmetic.
#   mirror (--set structures[0].clamp_nodes=mirror, 2026-12-23: the root's particles within 4h of
#     x = 0 move as the odd image of the free part, parsph.solid.bodies), DHGC + RS, one evaluation
#     per step: T = 0.257061 s (+1.17 %; face +1.46 %), first peak -0.57 %, energy drift 1.48 %
#     (face 1.85 %), decay 0.44 %: every criterion passes. About +0.75 % against the continuum
#     (face +1.05 %). Modal (cantilever_sph_modal.py --clamp mirror): +0.93 % vs the continuum at
#     alpha 0 (face +1.68 %), +0.76 % at alpha 1 = the time-domain value; at H/dp = 5 +2.82 %
#     (face +4.20 %) with one spurious mode below the bending one (a mid-row zig-zag at the clamp
#     that the odd images do not pin; see that script). DHGC-vs-alpha-5 is unchanged in kind: the
#     unstabilised mirror plate is still +1.35 % above the thin plate (DHGC could win only below
#     ~0.95 %). H/dp = 20 / 40 mirror runs are not done.
#   fill (--set structures[0].clamp_nodes=fill), DHGC + RS: T = 0.2621 s (+3.15 %, FAILS 3 %);
#     the error sits at the clamp (root rotation ~4e-3 rad, 3.5 % of the tip deflection: the fits
#     of the particles within 2h of x = 0 straddle the root's jump in curvature).
#   fill, 0.6 s runs: no stabilisation 0.26338 s (the modal 0.26340 s: amplitude and the
#     crossing-based estimate add nothing), RS alone 0.26337 s, constant alpha = 5 + RS 0.26056 s.
#   Hourglass control without RS is unstable here (flutter, parsph check warns): energy
#     0.16 -> 70-90 J/m by t = 0.02 (DHGC) / 0.07 s (alpha 5).
#   F1st (--set structures[0].gradient=f1st, DHGC + RS kept, fill): 0.2805 s (+10.4 %); original
#     preset (F1st, nothing else, fill), 0.6 s: 0.2856 s (+12.4 %), first peak +9.8 %, hourglass
#     error up to 0.25 in a zig-zag at the root (enhanced: 0.010; parsph-post fields RUN_original
#     RUN_enhanced --field herr shows it side by side).
# Tiers: CI   (this file, H/dp = 10, ~1.5 min here)
#        full --set particles.dp=0.001 (H/dp = 20), --set particles.dp=0.0005 (H/dp = 40, ~1 h 40 min)
#        variant --set structures[0].initial_velocity.vf=0.05 (large amplitude)
#        comparison --set structures[0].hourglass.kind=constant (alpha = 5);
#                   --set structures[0].clamp_nodes=fill (the reference codes' clamp);
#                   --set structures[0].clamp_nodes=mirror (second-order clamp)
case:
  name: cantilever_plate_2d
  description: clamped plate released with its first bending mode, V_f = 0.01
dim: 2
gravity: [0.0, 0.0]
particles:
  dp: 0.002
structures:
  - name: plate
    lo: [-0.06, -0.01]
    hi: [0.2, 0.01]
    material: {model: saint_venant_kirchhoff, rho0: 1000.0, E: 2.0e6, nu: 0.3975}
    clamp_nodes: face
    clamps:
      - {lo: [-0.07, -0.02], hi: [0.0, 0.02]}
    initial_velocity: {kind: cantilever_mode, vf: 0.01, root: 0.0, length: 0.2, axis: 0}
domain:
  lo: [-0.1, -0.15]
  hi: [0.3, 0.15]
time:
  end: 1.0
output:
  snapshot_every: 0.02
  diagnostics_every: 20
  probes:
    - {name: tip, point: [0.2, 0.001], set: solid}
report:
  criteria:
    - name: period within 3 % of 0.2541 s
      kind: oscillation_period
      column: tip_y
      period: 0.2541
      tolerance: 0.03
    - name: first peak within 5 % of 0.02306 m
      kind: oscillation_amplitude
      column: tip_y
      amplitude: 0.02306
      tolerance: 0.05
    - name: KE + strain energy drift below 2 % over the run
      kind: conserved_quantity
      columns: [solid_kinetic_energy, strain_energy]
      tolerance: 0.02
    - name: amplitude decay over 3 periods below 5 %
      kind: amplitude_decay
      column: tip_y
      periods: 3
      tolerance: 0.05
