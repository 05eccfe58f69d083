# Case 4: hydrostatic water column on an elastic plate (Fourey et al. 2017, CPC), VALIDATION.md.
# Checks: fluid-structure coupling (structure particles as moving walls, equal and opposite pair
#   forces), multi-rate stepping (the aluminium plate's c_p = 6 200 m/s is ~100x the fluid's
#   sound speed: the plate sub-cycles ~100 steps per fluid step), static deflection of TLSPH.
# Set-up: water 1.0 m wide, H = 2.0 m, between two fixed walls, on an aluminium plate
#   L = 1.0 m x 0.05 m clamped at both ends (the plate runs on 0.1 m into clamped regions under
#   the side walls). Starts hydrostatic with an undeformed plate: the plate and the column ring
#   and are damped by the fluid's artificial viscosity (alpha = 0.05, as in the hydrostatic
#   tank) and the plate's RS; the criteria average over the second half of the run.
# Reference: w_mid = -0.0026 g (rho_f H + rho_s h) L^4 / D, D = E h^3 / (12 (1 - nu^2)):
#   -6.85e-5 m; fluid pressure on the plate rho_f g H = 19 620 Pa.
# The plate alone (cases/reference/hydrostatic_plate_static.py, 2026-12-14: static, no fluid, the
#   same load as a body force): the plane-strain continuum deflects +2.8 % more than the thin-plate
#   formula (shear, L/h = 20), the linearised SPH plate with the filled root (clamp_nodes: fill)
#   +26.4 % at 4 across and +9.9 % at 10 across (first order in dp: the clamps, as in case 2).
#   The face clamp (clamp_nodes: face, case 2's; this file since 2026-12-14) gives +16.0 % /
#   +6.3 % statically (--clamp face): still above 5 % at 10 across, so the full tier's 5 %
#   criterion cannot pass on the structure alone, whatever the coupling does. At 5 across
#   (--hdp 5): face +12.1 %, fill +20.2 %, so the 10 %-at-5 criterion cannot pass either.
#   CI tier (4 across, 0.2 s, same code, 2026-12-14): mean deflection over t >= 0.1 s / its
#   range / min fluid-structure distance / mean F_y on the plate:
#     face (this file): -7.771e-5 m, +13.4 % / -7.97e-5 .. -7.51e-5 / 0.89 dp / -19 435 N/m (-0.9 %)
#     fill:             -8.485e-5 m, +23.9 % / -8.76e-5 .. -8.15e-5 / 1.00 dp / -19 590 N/m
#     face before its clamped part stood as walls for the fluid (generate.clamp_walls): +13.3 %,
#       but the plate rang ~7x more (-9.39e-5 .. -5.98e-5, drift 29 %) and fluid came to 0.63 dp:
#       the fluid in the corners at x = 0 and L had no boundary where the root used to be.
#   With face, F_y on the plate is 0.9 % below the water's weight: the corner fluid also pushes
#   on the clamp walls, which are not structure.
#   DHGC is constant alpha = 1 here (2026-12-15: every plate particle 1.000 +- 0.005 from 0.02 s;
#   its ratio e^k / e^(k-N) is 1 for a steady error, parsph.solid.stabilisation), and the CI
#   tier's -7.771e-5 m (+13.4 %) is the static plate at alpha = 1 (+13.2 %;
#   hydrostatic_plate_static.py --clamp face --alpha 0 1 5: +16.0 / +13.2 / +9.2 %). At 10 across
#   the static values are +6.33 / +5.09 / +3.70 %, so the full tier is expected near +5.1 %
#   against its 5 % bar (not run: hours here). The plate's bulk converges at second order
#   (cases/reference/plate_free_free_modal.py); the clamp's part converges at order ~1.5.
# Tiers: CI   (this file, dp = 0.0125: 4 particles across the plate, 0.2 s; the criteria average
#             over t >= 0.1 s; at 4 across they report, the full tier judges)
#        full --set particles.dp=0.005 --set time.end=1.0 --set "report.criteria[0].window=[0.5]"
#             (10 across, criterion 5 %; ~2.1 h here on 1 rank x 2 threads, 0.70 M particle-steps/s, since
#             the one-evaluation structure sub-steps of 2026-12-15, session 18). Run 2026-12-15 (session
#             18, 1 rank x 2 threads, stopped by --max-wall at t = 0.920 s of 1.0: the session's end):
#             mean deflection over 0.5..0.920 s -7.2103e-5 m, **+5.26 %: FAILS the 5 % bar** (range
#             -7.40e-5 .. -7.00e-5 m; 0.1-s windows from 0.1 s +5.31 / +5.01 / +5.34 / +5.67 / +5.32 /
#             +5.02 / +5.33 / +5.62 %: the column's slow oscillation); drift over the last 0.1 s
#             0.31 % (passes 2 %); mean F_y over t >= 0.5 s -19 529 N/m, -0.46 % of the water's weight
#             (passes 2 %); closest fluid 0.89 dp; fluid mass exact. The miss is the plate's own
#             (the static SPH plate at alpha = 1: +5.09 %, above): the clamp, first order in dp.
#             Rerun 2026-12-23: the static plate at alpha = 1 gives -7.2099e-5 m, the FSI run's mean
#             -7.2103e-5 m within 0.006 %: the coupling adds nothing measurable to the miss.
#        single-rate comparison: --set fsi.subcycling=false (one common step, the plate's: 8.06e-7 s
#             against the sub-cycled fluid step of 2.95e-5 s). At 4 across, 0.2 s (2026-12-24, the
#             mirror clamp; 248 128 steps, 1 h 41 min on 1 rank x 2 threads against 6 773 steps, 9 min at
#             1 thread for the sub-cycled run): mean deflection over t >= 0.1 s -7.67967e-5 m single-rate,
#             -7.67969e-5 m sub-cycled: **sub-cycling changes w_mid by 0.0002 % (VALIDATION.md: < 1 %)**;
#             mean F_y over t >= 0.1 s -19 591.26 / -19 591.33 N/m; closest fluid 0.01246 m both; the
#             start-up's first swing -1.2913e-4 / -1.3055e-4 m (1.1 %; the largest difference of the
#             histories, 2.9e-6 m at t = 5 ms, shrinks to 0.15 % of w_mid after 0.1 s). Judged by
#             tests/regression/test_validation_hours.py (-m validation); 10 across would take days here.
# Clamp: clamp_nodes: mirror since 2026-12-23 (parsph.solid.bodies: fill's lattice, the clamped
#   particles within 4h of x = 0 and L moved as the odd image of the free plate, variational).
#   The static plate (hydrostatic_plate_static.py --clamp mirror) against the thin plate at alpha 0
#   / 1: H/dp = 4 +13.06 / +12.03 %, 5 +9.27 / +8.73 %, 10 +4.72 / +4.47 % (face +16.01 / +13.24,
#   +12.07 / +9.82, +6.33 / +5.09 %); against the continuum +9.9 / +6.2 / +1.8 % at 4 / 5 / 10,
#   about second order (face ~1.5). The face-clamp figures above are the history.
#   CI tier with mirror (4 across, 0.2 s, 2026-12-23): mean deflection over t >= 0.1 s -7.680e-5 m
#   (+12.11 %; face +13.4 %), drift 2.5 % (report only at 4 across), mean F_y -19 592 N/m (-0.14 %;
#   face -0.9 %: the corner fluid pushes on the structure's root again, as with fill), closest
#   fluid 1.00 dp (face 0.89). With the compressed hydrostatic start (generate.hydrostatic_column,
#   2026-12-24; every other figure in this header ran on the lattice start): -7.6699e-5 m
#   (+11.97 %), drift 2.51 % (4 min 24 s on 1 rank x 2 threads): the deflection 0.13 % smaller.
#   5 across, 1 s (--set particles.dp=0.01 --set time.end=1.0 --set "report.criteria[0].window=[0.5]";
#   25 200 particles, 37 862 fluid steps, ~30 min on 1 rank x 2 threads; 2026-12-23): mean deflection
#   over 0.5..1.0 s -7.4642e-5 m, **+8.97 %: PASSES VALIDATION.md's 10 % at 5 across** (the report
#   applies the 10 % at dp = 0.01 itself since 2026-12-24: by_dp in the criterion below); the
#   static plate at alpha 1 -7.4596e-5 m, the FSI mean within 0.06 % of it; range -7.60e-5 ..
#   -7.32e-5 m; 0.1-s windows from 0.1 s +8.87 / +8.67 / +9.07 / +9.30 / +8.91 / +8.66 / +9.02 /
#   +9.29 / +8.95 % (the column's slow oscillation); drift over the last 0.1 s 0.60 % (passes);
#   mean F_y over t >= 0.5 s -19 618 N/m, -0.008 % of the water's weight (passes 2 %); closest
#   fluid 1.00 dp; fluid mass exact.
#   10 across (the full tier) with mirror, 1 s (2026-12-24; 100 800 particles, 53 500 fluid steps, 1 rank x
#   1-2 threads over two sessions, stopped 4 times and continued with --restart auto): mean deflection
#   over 0.5..1.0 s -7.1726e-5 m, **+4.71 %: PASSES the 5 % bar** (face: +5.26 %, failed);
#   static plate at alpha 1 +4.47 %; range -7.36e-5 .. -6.96e-5 m; 0.1-s windows from 0.1 s
#   +4.65 / +4.40 / +4.75 / +5.06 / +4.68 / +4.38 / +4.72 / +5.03 / +4.74 %; drift over the last 0.1 s 0.81 % (passes 2 %);
#   mean F_y over t >= 0.5 s -0.004 % of the water's weight (passes 2 %); closest fluid 1.00 dp;
#   fluid mass exact.
case:
  name: hydrostatic_plate_2d
  description: water column at rest on a clamped aluminium plate
dim: 2
gravity: [0.0, -9.81]
particles:
  dp: 0.0125
fluid:
  rho0: 1000.0
  u_ref: 6.26            # sqrt(2 g H)
  viscosity: artificial
  alpha: 0.05
fluid_blocks:
  - name: water
    lo: [0.0, 0.0]
    hi: [1.0, 2.0]
walls:
  boxes:
    - name: left_wall
      lo: [-0.1, 0.0]
      hi: [0.0, 2.3]
    - name: right_wall
      lo: [1.0, 0.0]
      hi: [1.1, 2.3]
structures:
  - name: plate
    lo: [-0.1, -0.05]
    hi: [1.1, 0.0]
    material: {model: saint_venant_kirchhoff, rho0: 2700.0, E: 67.5e9, nu: 0.34}
    clamp_nodes: mirror  # the clamped ends within 4h of x = 0 and L move as the odd images of the free plate
    clamps:
      - {lo: [-0.2, -0.1], hi: [0.0, 0.1]}
      - {lo: [1.0, -0.1], hi: [1.2, 0.1]}
domain:
  lo: [-0.2, -0.3]
  hi: [1.2, 2.6]
time:
  end: 0.2
parallel:
  # slabs across the plate (x), not along the domain's longest axis (y): the sub-cycled plate is
  # most of the work (~116 plate sub-steps per fluid step at 10 across), and cuts along y leave
  # it on one rank. Full tier on 2 ranks (2026-12-15): 0.314 M particle-steps/s with y, 0.503
  # with x (x1.60); results do not depend on the cuts.
  axis: 0
output:
  snapshot_every: 0.01
  diagnostics_every: 10
  probes:
    - {name: mid, point: [0.5, -0.025], set: solid}
report:
  criteria:
    - name: mid-span deflection over the second half within 5 % of -6.85e-5 m (10 across; 10 % at 5)
      kind: time_average
      column: mid_y
      window: [0.1]
      target: -6.85e-5
      tolerance: 0.05
      by_dp: [{dp: 0.01, tolerance: 0.1}]  # VALIDATION.md: 10 % with 5 particles across the plate
    - name: no drift of the deflection over the last 0.1 s (< 2 %)
      kind: drift
      column: mid_y
      interval: 0.1
      tolerance: 0.02
