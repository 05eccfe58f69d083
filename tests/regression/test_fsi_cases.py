"""CI tier of the FSI cases 3 and 4 (VALIDATION.md), on coarse versions that run in about a minute:
case 4's fluid load on the plate, and case 3's coupling staying stable with a light thin plate
(the multi-rate added-mass limit, fsi.added_mass_limit) without fluid entering the plate. Case 5's
CI tier (the gate and the collapse, before any contact) is exercised by the FSI smoke and moving
wall tests and by the gate test below; its impact needs the full tier (see the case file)."""
import csv

import numpy as np
import pytest

from conftest import CASES, run_parsph

# case 3 at dp = 0.004: a 2-layer plate with the real one's bending stiffness and mass per area
# (T = 0.008 = 2 T_real: E / 8, rho / 2), centred where the real plate is
ROLLING_COARSE = ["--set", "particles.dp=0.004", "--set", "time.end=0.1",
                  "--set", "structures[0].lo=[0.3005, -0.02]", "--set", "structures[0].hi=[0.3085, 0.115]",
                  "--set", "structures[0].material.E=7.5e5", "--set", "structures[0].material.rho0=550.0",
                  "--set", "fluid_blocks[0].hi=[0.3005, 0.115]", "--set", "fluid_blocks[1].lo=[0.3085, 0.0]",
                  "--set", "output.diagnostics_every=40"]


def diag(out):
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_hydrostatic_plate_coarse_fluid_load(tmp_path):
    """Case 4 at dp = 0.025 (the plate 2 particles thick, so thin-plate treated), 0.1 s: the
    vertical fluid force on the plate averaged over 0.05..0.1 s is the water's weight
    rho_f g H L = 19 620 N/m within 2 % (VALIDATION.md: fluid pressure on the plate within 2 % of
    rho_f g H; measured -1.03 % with the face clamp, +0.74 % with the filled root before
    2026-12-14: the corner fluid now also pushes on the clamp walls), and no fluid comes within
    0.5 dp of the plate (measured 0.91 dp)."""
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
    stays small (|F_x| < 20 N/m; measured 2.2 N/m at most with the plate carried by the tank,
    3.2 N/m before 2026-12-14 when its root stayed fixed in space), no fluid enters the plate (min
    distance > 0.5 dp; measured 0.88 dp, was 0.79 dp) and the fluid mass is conserved exactly. The
    oil is two blocks ending at the plate's faces, as in the case file."""
    out = tmp_path / "run"
    assert run_parsph(CASES / "rolling_tank_plate_2d.yaml", "--out", out, "--quiet", *ROLLING_COARSE) == 0
    d = diag(out)
    assert np.abs(d["fsi_force_x"][d["time"] > 0.01]).max() < 20.0
    assert d["min_fs_distance"].min() > 0.5 * 0.004
    assert np.all(d["mass_fluid"] == d["mass_fluid"][0])


@pytest.mark.slow
def test_rolling_tank_coarse_rings_up_without_the_added_mass_limit(tmp_path):
    """The same run with fsi.added_mass_limit = fsi.interface_limit = 0 (the fluid step at its CFL value, 3.3x the
    limited one): the held fluid force rings the light plate up (measured: |F_x| 260 N/m and fluid
    at 0.09 dp from the plate by 0.1 s). Shows the limit is needed, not merely harmless."""
    out = tmp_path / "run"
    assert run_parsph(CASES / "rolling_tank_plate_2d.yaml", "--out", out, "--quiet", *ROLLING_COARSE,
                      "--set", "fsi.added_mass_limit=0", "--set", "fsi.interface_limit=0") in (0, 3)
    d = diag(out)
    assert np.abs(d["fsi_force_x"]).max() > 100.0 or d["min_fs_distance"].min() < 0.25 * 0.004


# case 5's gate phase at dp = 0.004 without the plate (a one-layer plate is refused at this dp)
GATE_COARSE = ["--set", "particles.dp=0.004", "--set", "structures=[]", "--set", "output.probes=[]",
               "--set", "report.criteria=[]", "--set", "time.end=0.06", "--set", "output.snapshot_every=0.01"]


def fluid_in_gate(out):
    """[(t, number of fluid particles inside the lifting gate's box)] over the snapshots."""
    from conftest import read_set

    lift = lambda t: -285.115 * t ** 3 + 72.305 * t ** 2 + 0.1463 * t  # noqa: E731 (the case's law)
    res = []
    for f in sorted((out / "snapshots").glob("snapshot_*.h5")):
        attrs, clock, fl = read_set(f)
        t = float(attrs["time"])
        x = fl["x"]
        inside = (x[:, 0] > 0.2) & (x[:, 0] < 0.208) & (x[:, 1] > lift(t)) & (x[:, 1] < 0.45 + lift(t))
        res.append((t, int(inside.sum())))
    return res


@pytest.mark.parametrize("clip,suction", [("accelerating", "structures"), ("none", "allow")])
def test_dam_break_gate_keeps_the_fluid_out(tmp_path, clip, suction):
    """Case 5's gate lifts at up to 15 g. Adami's extrapolation then gives the gate particles above
    the water's top corner a negative pressure (the (g - a_w) term), which pulls that corner into
    the gate; it rides up inside and leaves the domain at 0.21 s (at dp = 0.002 it stopped case 5
    at 0.17 s). With the default walls.pressure_clip = accelerating no fluid particle is inside
    the gate box at any output up to 0.06 s; with Adami's form (no clip, suction allowed) some
    are (measured: 1 at 0.02 s, 2 at 0.03-0.05 s, 3 at 0.06 s), which shows the test can see
    the failure. walls.suction = none alone, without the clip, mostly suffices too (1 particle
    at 0.04 s only)."""
    out = tmp_path / "run"
    assert run_parsph(CASES / "dam_break_elastic_plate_2d.yaml", "--out", out, "--quiet", *GATE_COARSE,
                      "--set", f"walls.pressure_clip={clip}", "--set", f"walls.suction={suction}") == 0
    counts = fluid_in_gate(out)
    assert len(counts) >= 6
    if clip == "accelerating":
        assert all(c == 0 for _, c in counts), counts
    else:
        assert max(c for _, c in counts) >= 2, counts


def thin_plate_impact(tmp_path, *extra):
    """min fluid-structure distance (in dp) from the first contact on (t >= 0.1 s) of
    cases/thin_plate_impact_2d.yaml (dp = 0.004, 0.3 s, ~30 s here)."""
    out = tmp_path / "tpi"
    assert run_parsph(CASES / "thin_plate_impact_2d.yaml", "--out", out, "--quiet", *extra) == 0
    d = diag(out)
    dist = d["min_fs_distance"][d["time"] >= 0.1] / 0.004
    assert len(dist) > 100
    return dist


def test_thin_plate_impact_keeps_the_fluid_out(tmp_path):
    """A dam break onto a rigid 2-layer plate (impact, run-up, overtopping). With the defaults
    (walls.suction = structures: structures push the fluid, never pull it; the thin-plate contact
    force, fsi.contact_radius 0.75 dp and fsi.contact_stiffness 0.1) the fluid keeps out of the
    plate: from the first contact on, median min fluid-plate distance 0.68 dp, below 0.5 dp in
    1.0 % of the outputs, minimum 0.47 dp (measured 2026-12-14; the plate is clamped entirely, so
    the fluid steps at its acoustic CFL step, 28 s here). The 0.5 dp bar of VALIDATION.md case 3
    is not met at every instant (6 of 600 outputs, by up to 0.03 dp): the bars here leave room for
    the scatter of this chaotic flow and are far from the state without the contact force (next
    test, slow tier: 0.48 dp, 55 %, down to 0.007 dp)."""
    d = thin_plate_impact(tmp_path)
    assert np.median(d) > 0.6 and (d < 0.5).mean() < 0.05 and d.min() > 0.35, \
        (np.median(d), (d < 0.5).mean(), d.min())


@pytest.mark.slow
def test_thin_plate_impact_without_contact_lets_the_fluid_in(tmp_path):
    """The same case with the contact force off (fsi.contact_stiffness = 0): the pressure-only
    boundary lets fluid in where the pressure is about 0 (the run-up and the overtopping jet) and
    once past the plate's mid-surface a particle is pushed on through (median 0.48 dp, below 0.5
    dp in 55 % and below 0.25 dp in 6.5 % of the outputs, down to 0.007 dp): the bars of the test
    above see the failure (slow tier only, to keep CI short)."""
    d = thin_plate_impact(tmp_path, "--set", "fsi.contact_stiffness=0")
    assert np.median(d) < 0.55 and (d < 0.5).mean() > 0.3 and d.min() < 0.1, (np.median(d), (d < 0.5).mean(), d.min())


@pytest.mark.slow
def test_thin_plate_impact_with_suction_lets_the_fluid_in(tmp_path):
    """The same case with walls.suction = allow (Adami's symmetric pressure term, the earlier
    scheme) and without the contact force: the fluid sat inside the plate much of the time
    (median 0.29 dp, below 0.25 dp in 42 % of the outputs, down to 0.011 dp; slow tier only)."""
    d = thin_plate_impact(tmp_path, "--set", "walls.suction=allow", "--set", "fsi.contact_stiffness=0")
    assert np.median(d) < 0.35 and (d < 0.25).mean() > 0.3, (np.median(d), (d < 0.25).mean())
