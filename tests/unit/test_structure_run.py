"""Structure runs through the whole time loop: conservation, restart equivalence, presets."""
import csv

import numpy as np
import pytest

from conftest import CASES, newest, run_parsph, two_evaluation_steps
from parsph.config.load import load_case
from parsph.config.schema import Case
from parsph.io.writer import read_state
from parsph.particles.fields import SOLID, STATE_FIELDS
from parsph.simulation import Simulation


def rows(out):
    with open(out / "diagnostics.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("preset", ["enhanced", "original"])
def test_spinning_square_conserves_momenta(tmp_path, preset):
    """Free body without gravity: linear momentum stays at round-off, angular momentum within
    1e-4 over 0.05 s, energy never grows (coarse 10 x 10 square)."""
    out = tmp_path / preset
    assert run_parsph(CASES / "spinning_square_2d.yaml", "--out", out, "--quiet", "--set", "particles.dp=0.1",
                      "--set", "time.end=0.05", "--set", f"structures[0].preset={preset}") == 0
    r = rows(out)
    H0 = float(r[0]["angular_momentum"])
    E0 = float(r[0]["solid_kinetic_energy"]) + float(r[0]["strain_energy"])
    pscale = abs(H0)  # kg m^2/s over a 1 m body: momentum scale
    for row in r:
        assert abs(float(row["solid_momentum_x"])) < 1e-10 * pscale
        assert abs(float(row["solid_momentum_y"])) < 1e-10 * pscale
        assert abs(float(row["angular_momentum"]) - H0) < 1e-4 * abs(H0)
        assert float(row["solid_kinetic_energy"]) + float(row["strain_energy"]) <= E0 * (1 + 1e-3)


def test_structure_restart_is_bitwise(tmp_path):
    """The cantilever (DHGC history, clamps, probes) stopped and continued equals the straight run."""
    args = ["--quiet", "--set", "particles.dp=0.005", "--set", "time.end=0.01"]
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_parsph(CASES / "cantilever_plate_2d.yaml", "--out", full, *args) == 0
    assert run_parsph(CASES / "cantilever_plate_2d.yaml", "--out", part, *args, "--set", "time.max_steps=77") == 75
    assert run_parsph(CASES / "cantilever_plate_2d.yaml", "--out", part, *args, "--restart", "auto") == 0
    _, ca, sa = read_state(str(newest(full)))
    _, cb, sb = read_state(str(newest(part)))
    assert ca["step"] == cb["step"] and ca["dhgc_k"] == cb["dhgc_k"] > 77
    for f in STATE_FIELDS:
        if f in sa["solid"]:
            assert np.array_equal(sa["solid"][f], sb["solid"][f]), f
    assert (full / "diagnostics.csv").read_text() == (part / "diagnostics.csv").read_text()


@pytest.mark.parametrize("clamp, n_fixed", [("fill", 12 * 4), ("face", 4)])
def test_clamped_root_stays_and_tip_moves(tmp_path, clamp, n_fixed):
    """fill: the 0.06 m root / 0.005 m x 4 layers held fixed; face: 4 nodes on x = 0."""
    out = tmp_path / "c"
    assert run_parsph(CASES / "cantilever_plate_2d.yaml", "--out", out, "--quiet", "--set", "particles.dp=0.005",
                      "--set", "time.end=0.02", "--set", f"structures[0].clamp_nodes={clamp}") == 0
    _, _, s = read_state(str(newest(out)))
    sol = s["solid"]
    fixed = sol["fixed"] == 1
    assert fixed.sum() == n_fixed
    assert (sol["X"][fixed, 0] <= 0.0).all() and (sol["X"][~fixed, 0] > 0.0).all()
    assert np.array_equal(sol["x"][fixed], sol["X"][fixed])
    r = rows(out)
    assert float(r[-1]["tip_y"]) - float(r[0]["tip_y"]) > 1e-4  # the first-mode velocity lifts the tip


def _cantilever_state(tmp_path, monkeypatch, old, *sets, t_end=0.03):
    """The coarse cantilever (H/dp = 4) after t_end: displacement and velocity in global-id order,
    and the number of structure rate evaluations."""
    case = load_case(CASES / "cantilever_plate_2d.yaml", Case, ["particles.dp=0.005", *sets])
    sim = Simulation(case, str(tmp_path / "run"))
    if old:
        two_evaluation_steps(monkeypatch, sim)
    calls = [0]
    first_pass = sim.bodies.first_pass

    def counted(*a, **k):
        calls[0] += 1
        return first_pass(*a, **k)

    monkeypatch.setattr(sim.bodies, "first_pass", counted)
    while sim.t < t_end - 1e-12:
        sim.advance()
    monkeypatch.undo()
    s = sim.store
    sol = np.flatnonzero(s.ptype[: s.n_owned] == SOLID)
    order = sol[np.argsort(s.gid[sol])]
    return s.x[order] - s.X[order], s.v[order].copy(), calls[0], sim.step


@pytest.mark.parametrize("hourglass", ["none", "constant"])
def test_structure_step_needs_one_evaluation(tmp_path, monkeypatch, hourglass):
    """A run without fluid steps its structures with the sub-step of the FSI runs (one evaluation,
    at x* = x^n + dt/2 v^n, v* = v^n: Simulation._advance_structures). Without RS, the one
    velocity-dependent force, and with a constant alpha the start evaluation of the fluid's
    predictor-corrector changes nothing: the cantilever after 0.03 s is the two-evaluation step's bit
    for bit, with half the evaluations."""
    sets = ("structures[0].riemann=false", f"structures[0].hourglass.kind={hourglass}",
            "structures[0].hourglass.alpha=1")
    u1, v1, n1, steps = _cantilever_state(tmp_path / "one", monkeypatch, False, *sets)
    u2, v2, n2, _ = _cantilever_state(tmp_path / "two", monkeypatch, True, *sets)
    assert np.abs(u1).max() > 1e-4  # the first-mode velocity has bent the plate
    assert n1 == steps and n2 == 2 * steps
    assert np.array_equal(u1, u2) and np.array_equal(v1, v2)


def test_structure_step_with_rs_and_dhgc_stays_with_two_evaluations(tmp_path, monkeypatch):
    """With the enhanced model RS sees v^n instead of v^n + dt/2 a^n and DHGC samples its error at
    the midpoint: over 0.15 s (0.6 periods, past the first peak) the coarse cantilever's
    displacement field stays within 0.05 % (of its largest value) of the two-evaluation steps'
    (measured 2026-12-23: 0.0069 %; 0.027 % after 0.5 s)."""
    u1, _, _, _ = _cantilever_state(tmp_path / "one", monkeypatch, False, t_end=0.15)
    u2, _, _, _ = _cantilever_state(tmp_path / "two", monkeypatch, True, t_end=0.15)
    scale = np.abs(u2).max()
    assert scale > 1e-3
    assert not np.array_equal(u1, u2)  # RS does see the changed velocity
    assert np.abs(u1 - u2).max() < 5e-4 * scale, np.abs(u1 - u2).max() / scale
