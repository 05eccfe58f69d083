"""Structure runs through the whole time loop: conservation, restart equivalence, presets."""
import csv

import numpy as np
import pytest

from conftest import CASES, newest, run_parsph
from parsph.io.writer import read_state
from parsph.particles.fields import STATE_FIELDS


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
