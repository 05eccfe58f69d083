"""CI tier of the FSI cases 3 and 4 (VALIDATION.md), on coarse versions that run in about a minute:
case 4's fluid load on the plate, and case 3's coupling staying stable with a light thin plate
(the multi-rate added-mass limit, fsi.added_mass_limit) without fluid entering the plate. Case 5's
CI tier (the gate and the collapse, before any contact) is exercised by the FSI smoke and moving
wall tests; its impact needs the full tier (see the case file)."""
import csv

import numpy as np
import pytest

from conftest import CASES, run_parsph

# case 3 at dp = 0.004: a 2-layer plate with the real one's bending stiffness and mass per area
# (T = 0.008 = 2 T_real: E / 8, rho / 2), centred where the real plate is
ROLLING_COARSE = ["--set", "particles.dp=0.004", "--set", "time.end=0.1",
                  "--set", "structures[0].lo=[0.3005, -0.02]", "--set", "structures[0].hi=[0.3085, 0.115]",
                  "--set", "structures[0].material.E=7.5e5", "--set", "structures[0].material.rho0=550.0",
                  "--set", "output.diagnostics_every=40"]


def diag(out):
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_hydrostatic_plate_coarse_fluid_load(tmp_path):
    """Case 4 at dp = 0.025 (the plate 2 particles thick, so thin-plate treated), 0.1 s: the
    vertical fluid force on the plate averaged over 0.05..0.1 s is the water's weight
    rho_f g H L = 19 620 N/m within 2 % (VALIDATION.md: fluid pressure on the plate within 2 % of
    rho_f g H; measured +0.74 %), and no fluid comes within 0.5 dp of the plate."""
    out = tmp_path / "run"
    assert run_parsph(CASES / "hydrostatic_plate_2d.yaml", "--out", out, "--quiet", "--set", "particles.dp=0.025",
                      "--set", "time.end=0.1") == 0
    d = diag(out)
    sel = d["time"] >= 0.05
    fy = d["fsi_force_y"][sel].mean()
    assert abs(fy / -19620.0 - 1) < 0.02, fy
    assert d["min_fs_distance"].min() > 0.5 * 0.025


def test_rolling_tank_coarse_stays_stable(tmp_path):
    """Case 3, coarse, 0.1 s of roll: with the added-mass limit the coupling force on the plate
    stays small (|F_x| < 20 N/m; measured below 1 N/m after start-up), no fluid enters the plate
    (min distance > 0.5 dp; measured 0.78 dp) and the fluid mass is conserved exactly."""
    out = tmp_path / "run"
    assert run_parsph(CASES / "rolling_tank_plate_2d.yaml", "--out", out, "--quiet", *ROLLING_COARSE) == 0
    d = diag(out)
    assert np.abs(d["fsi_force_x"][d["time"] > 0.01]).max() < 20.0
    assert d["min_fs_distance"].min() > 0.5 * 0.004
    assert np.all(d["mass_fluid"] == d["mass_fluid"][0])


@pytest.mark.slow
def test_rolling_tank_coarse_rings_up_without_the_added_mass_limit(tmp_path):
    """The same run with fsi.added_mass_limit = 0 (the fluid step at its CFL value, 3.3x the
    limited one): the held fluid force rings the light plate up (measured: |F_x| 260 N/m and fluid
    at 0.09 dp from the plate by 0.1 s). Shows the limit is needed, not merely harmless."""
    out = tmp_path / "run"
    assert run_parsph(CASES / "rolling_tank_plate_2d.yaml", "--out", out, "--quiet", *ROLLING_COARSE,
                      "--set", "fsi.added_mass_limit=0") in (0, 3)
    d = diag(out)
    assert np.abs(d["fsi_force_x"]).max() > 100.0 or d["min_fs_distance"].min() < 0.25 * 0.004
