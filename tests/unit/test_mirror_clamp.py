"""Mirror clamps (clamp_nodes: mirror, parsph.solid.bodies): images, variational forces, accuracy.

The clamped particles within two kernel supports of the clamp face move as the odd image of the
free part, x_g = X_g - (x_m - X_m); the free particles' energy U = sum_free V0 psi(F) is the discrete
energy and the forces are -dU/dx by the chain rule. These tests check the images, that the forces
are that gradient (a missing or wrong-signed image transfer fails it), that the stiffness is
symmetric, and the physics the clamp is for: case 4's clamped-clamped plate (VALIDATION.md) deflects
closer to the plane-strain continuum than with the face clamp, converging at about second order.
"""
import sys

import numpy as np
import pytest

from conftest import CASES, REPO, newest, run_parsph
from parsph.config import ConfigError, load_case
from parsph.config.schema import Case
from parsph.io.writer import read_state
from parsph.particles import generate
from parsph.simulation import Simulation
from parsph.solid.linearise import simulation_rates

sys.path.insert(0, str(REPO / "cases" / "reference"))
import hydrostatic_plate_static as hps  # noqa: E402  (case 4's plate, load and Q9 continuum)

PLATE = """
case: {{name: mirror_plate}}
dim: 2
gravity: [0.0, {g}]
particles: {{dp: {dp}}}
structures:
  - name: plate
    lo: [-0.1, -0.05]
    hi: [1.1, 0.0]
    material: {{model: saint_venant_kirchhoff, rho0: 2700.0, E: 67.5e9, nu: 0.34}}
    clamp_nodes: {clamp}
    clamps:
      - {{lo: [-0.2, -0.1], hi: [0.0, 0.1]}}
      - {{lo: [1.0, -0.1], hi: [1.2, 0.1]}}
    gradient: f2nd
    hourglass: {{kind: none}}
    riemann: false
domain: {{lo: [-0.2, -0.3], hi: [1.2, 0.3]}}
time: {{end: 0.1}}
"""


def plate(tmp_path, hdp, clamp, g=0.0, name="p"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(PLATE.format(dp=hps.T / hdp, clamp=clamp, g=g))
    return Simulation(load_case(path, Case), str(tmp_path / name))


def test_images_are_the_free_lattice_reflected_across_the_faces():
    spec = load_case(CASES / "cantilever_plate_2d.yaml", Case, ["structures[0].clamp_nodes=mirror"]).structures[0]
    dp = 0.002
    x = generate.structure_points(spec, dp)
    fix = generate.clamped(x, spec.clamps)
    img, depth = generate.mirror_images(spec, x[fix], dp)
    assert np.allclose(img[:, 0], -x[fix, 0]) and np.array_equal(img[:, 1], x[fix, 1])  # the face is x = 0
    assert np.allclose(depth, -x[fix, 0]) and depth.min() == pytest.approx(dp / 2)
    near = depth < 8 * dp  # 4h
    free = {tuple(np.rint(p / (dp / 2)).astype(int)) for p in x[~fix]}
    assert all(tuple(np.rint(p / (dp / 2)).astype(int)) in free for p in img[near])


def test_mirror_clamp_config_errors():
    base = CASES / "cantilever_plate_2d.yaml"
    for sets, words in [
        (["structures[0].hi=[0.01,0.01]"], "must reach at least 0.016 m beyond each clamp face"),
        (["structures[0].clamped_to=tank"], "mirror clamps are fixed in space"),
        (["structures[0].clamps=[{lo: [-0.07, -0.02], hi: [0.0, 0.005]}]"], "structures[0].clamps[0]"),
    ]:
        with pytest.raises(ConfigError) as ei:
            load_case(base, Case, ["structures[0].clamp_nodes=mirror", *sets])
        assert words in str(ei.value), str(ei.value)


def test_images_follow_the_free_part(tmp_path):
    """After a run the clamped particles within 4h of the face carry minus their image's
    displacement; the deeper ones stay at rest (the root is 0.06 m, 4h = 0.04 m)."""
    out = tmp_path / "c"
    assert run_parsph(CASES / "cantilever_plate_2d.yaml", "--out", out, "--quiet", "--set", "particles.dp=0.005",
                      "--set", "time.end=0.02", "--set", "structures[0].clamp_nodes=mirror") == 0
    _, _, s = read_state(str(newest(out)))
    sol = s["solid"]
    X, x, v = sol["X"], sol["x"], sol["v"]
    fixed = sol["fixed"] == 1
    assert fixed.sum() == 12 * 4 and (X[fixed, 0] < 0).all()
    key = {tuple(np.rint(p / 0.0025).astype(int)): i for i, p in enumerate(X)}
    moved = 0
    for gi in np.flatnonzero(fixed):
        mi = key.get(tuple(np.rint(X[gi] * [-1, 1] / 0.0025).astype(int)))
        assert mi is not None
        # the checkpoint holds the state after the step; the images were set at its evaluation, so
        # compare with a tolerance of the last step's motion
        if -X[gi, 0] < 4 * 0.01:  # the band, 4h
            u_m = x[mi] - X[mi]
            assert np.allclose(x[gi] - X[gi], -u_m, atol=1e-3 * np.abs(x - X).max())
            moved += int(np.abs(u_m).max() > 0)
        else:
            assert np.array_equal(x[gi], X[gi]) and not v[gi].any()
    assert moved > 0


def test_mirror_forces_are_minus_the_energy_gradient(tmp_path):
    """m a = -dU/dx for U = sum over the free particles of V0 psi(F), F seeing the images: the
    directional derivative of U along a random displacement equals -sum m a . d (central
    differences about a bent state). Checks the image transfer m_m a_m -= m_g a_g."""
    sim = plate(tmp_path, 4, "mirror")
    s = sim.store
    free, accel = simulation_rates(sim)  # the free rows in gid order, the solver's a(x) of them
    X = s.X[free].copy()
    rng = np.random.default_rng(3)
    bend = np.zeros_like(X)
    bend[:, 1] = -1e-3 * np.sin(np.pi * X[:, 0]) ** 2  # a clamped-clamped shape, 1 mm
    # a random displacement of the particles next to the faces, where the images act
    d = rng.standard_normal(X.shape) * (np.minimum(X[:, 0], 1.0 - X[:, 0]) < 0.05)[:, None]

    def energy(xf):
        s.x[free] = xf
        sim.structure_rates()
        return sim.bodies.energies(s)["strain"]

    x0 = X + bend
    a = accel(x0)
    eps = 1e-8  # the truncation error is ~3e-5 at 1e-6 (random d excites the stiffest modes), 3e-9 here
    dU = (energy(x0 + eps * d) - energy(x0 - eps * d)) / (2 * eps)
    work = -float((s.m[free, None] * a * d).sum())
    assert dU != 0.0
    assert work == pytest.approx(dU, rel=1e-6)
    # the same without the transfer to the images (the forces of the fill clamp's kinematics with
    # P_g = 0) is not the gradient: the test can tell
    sim.bodies.list[0].mir_m = sim.bodies.list[0].mir_m[:0]
    sim.bodies.list[0].mir_g = sim.bodies.list[0].mir_g[:0]
    a_wrong = accel(x0)
    wrong = -float((s.m[free, None] * a_wrong * d).sum())
    assert abs(wrong / dU - 1) > 1e-3, wrong / dU - 1


def test_mirror_clamp_plate_converges_to_the_continuum():
    """Case 4's plate (L/h = 20, clamped both ends, F2nd, no stabilisation), statically
    (hydrostatic_plate_static.sph_static: the solver's rates, linearised): against the
    plane-strain continuum (Q9 80 x 4) the mirror clamp misses less than the face clamp at 4
    particles across and converges at order >= 1.7 from 4 to 6 across (measured 2026-12-23: face
    +12.8 %, mirror +9.9 % at 4, +4.4 % at 6: order 2.0); its stiffness is symmetric (variational)."""
    w_cont = hps.fe_deflection(80, 4)
    w_face, _ = hps.sph_static(4, "face")
    w4, asym4 = hps.sph_static(4, "mirror")
    w6, asym6 = hps.sph_static(6, "mirror")
    e_face, e4, e6 = (w / w_cont - 1 for w in (w_face, w4, w6))
    assert asym4 < 1e-6 and asym6 < 1e-6
    assert 0 < e4 < e_face
    assert 0 < e6 < e4
    assert np.log(e4 / e6) / np.log(6 / 4) > 1.7, (e_face, e4, e6)


def test_mirror_forces_are_minus_the_energy_gradient_3d(tmp_path):
    """The same check on the 3D cantilever (H/dp = 4, a plate of width 2H clamped at x = 0): the
    3D images and the 3D transfer (9-term F2nd)."""
    case = load_case(CASES / "cantilever_plate_3d.yaml", Case,
                     ["structures[0].clamp_nodes=mirror", "structures[0].hourglass.kind=none",
                      "structures[0].riemann=false"])
    sim = Simulation(case, str(tmp_path / "c3"))
    s = sim.store
    free, accel = simulation_rates(sim)
    X = s.X[free].copy()
    assert sim.bodies.list[0].mir_g.size > 0
    rng = np.random.default_rng(5)
    x0 = X.copy()
    x0[:, 2] += 0.02 * (X[:, 0] / 0.2) ** 2  # bent about the clamp, 2 cm at the tip
    d = rng.standard_normal(X.shape) * (X[:, 0] < 0.02)[:, None]  # next to the face (4h = 0.02 m)

    def energy(xf):
        s.x[free] = xf
        sim.structure_rates()
        return sim.bodies.energies(s)["strain"]

    a = accel(x0)
    eps = 1e-9
    dU = (energy(x0 + eps * d) - energy(x0 - eps * d)) / (2 * eps)
    work = -float((s.m[free, None] * a * d).sum())
    assert dU != 0.0
    assert work == pytest.approx(dU, rel=1e-6)
