"""The 3D cases (issue #6) against their criteria via parsph-post, like test_structure_cases.py.

Cheap CI tiers run by default; the tiers that need minutes here on 2 shared cores are marked
``slow`` (``bash scripts/test.sh -m slow``), the 2-rank check ``two_ranks``. Case files, tiers and
runtimes: the headers of cases/*_3d.yaml.
"""
import csv
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import CASES, criteria, newest, run_parsph
from parsph.io.writer import read_state
from parsph.particles.fields import STATE_FIELDS

TANK = CASES / "hydrostatic_tank_3d.yaml"
CANTILEVER = CASES / "cantilever_plate_3d.yaml"
DAM = CASES / "dam_break_elastic_plate_3d.yaml"

# the very coarse CI tier of the 3D dam break (header of the case file): dp = 0.02, the plate two
# particles (0.04 m) thick with the 4 mm plate's bending stiffness and mass per area, gate 4 dp
DAM_CI = ["--set", "particles.dp=0.02", "--set", "walls.boxes[0].hi=[0.28,0.2,0.45]",
          "--set", "structures[0].lo=[0.56,0.0,-0.04]", "--set", "structures[0].clamps[0].lo=[0.54,-0.01,-0.05]",
          "--set", "structures[0].material.E=12000", "--set", "structures[0].material.rho0=116.154",
          "--set", "output.probes[0].point=[0.58,0.1,0.09]"]


def rows(out):
    with open(out / "diagnostics.csv") as f:
        return list(csv.DictReader(f))


def col(r, name):
    return np.array([float(x[name]) for x in r])


# ------------------------------------------------------------------------- hydrostatic tank

@pytest.fixture(scope="module")
def tank_ci(tmp_path_factory):
    """The CI tier: H/dp = 10, 2 s (~1.5 min here on a loaded machine)."""
    out = tmp_path_factory.mktemp("tank3d") / "run"
    assert run_parsph(TANK, "--out", out, "--quiet", "--set", "particles.dp=0.1") == 0
    return out


def test_hydrostatic_tank_3d_ci_tier_contained(tank_ci):
    """What the CI tier meets: no particle leaves the tank and the fluid mass is conserved to the
    last bit."""
    c = criteria(tank_ci)
    name = "no particle leaves the tank"
    assert c[name]["passed"], c[name]["detail"]
    m = col(rows(tank_ci), "mass_fluid")
    assert np.all(m == m[0])


@pytest.mark.xfail(strict=True, reason="measured at H/dp = 10 (dp = 0.1), 2 s, since the compressed hydrostatic "
                   "start (2026-12-24): slope of the bottom-pressure fit -9 707.6 Pa/m, -1.04 % against -rho g "
                   "(the surface layer, 1 of 10, sits ~470 Pa above hydrostatic and tilts the fit; the 56 particles "
                   "more than 2h below the surface: -9 942.5, +1.02 % against their own rho g); it was within "
                   "1 % before; the full tier (H/dp = 25): -9 817.0 Pa/m, -0.07 %")
def test_hydrostatic_tank_3d_ci_tier_pressure_slope(tank_ci):
    """The pressure increases with depth at rho g within 1 % (slope of the bottom-pressure fit)."""
    import re
    c = criteria(tank_ci)
    slope = float(re.search(r"slope (-?[0-9.]+) Pa/m", c["bottom pressure within 1 % of rho g H"]["detail"]).group(1))
    assert slope == pytest.approx(-1000.0 * 9.81, rel=0.01)


@pytest.mark.xfail(strict=True, reason="measured at H/dp = 10 (dp = 0.1), 2 s: bottom pressure 9 927.2 Pa, +1.19 % "
                   "(bar 1 %; +2.01 % before the compressed hydrostatic start of 2026-12-24), max |v| = 5.5e-3 m/s "
                   "(bar 3.13e-3); at H/dp = 25 (the full tier) all three pass")
def test_hydrostatic_tank_3d_ci_tier_criteria(tank_ci):
    for name, c in criteria(tank_ci).items():
        assert c["passed"], f"{name}: {c['value']} vs {c['target']} ({c['detail']})"


@pytest.mark.slow
def test_hydrostatic_tank_3d_h_dp_20(tmp_path):
    """H/dp = 20 (dp = 0.05), 2 s. Before the compressed hydrostatic start (2026-12-24) the bottom
    pressure was 9 913 Pa, +1.053 % (bar 1 %), max |v| 2.97e-3 m/s."""
    out = tmp_path / "hs3"
    assert run_parsph(TANK, "--out", out, "--quiet", "--set", "particles.dp=0.05") == 0
    for name, c in criteria(out).items():
        assert c["passed"], f"{name}: {c['value']} vs {c['target']} ({c['detail']})"


@pytest.mark.slow
def test_hydrostatic_tank_3d_full_tier(tmp_path):
    """The case file as is (H/dp = 25, 2 s; ~4.5 min on an idle core). Measured 2026-12-24 (the
    compressed hydrostatic start, generate.hydrostatic_column): bottom pressure 9 833.3 Pa,
    +0.238 % (bar 1 %), max |v| 2.53e-3 m/s (bar 3.13e-3), no leak. Before it, with the lattice
    start, 9 910.20 Pa (+1.021 %, walls.continuity = floors) / 9 906.95 Pa (+0.988 %, wall): the
    0.8-1 % the inconsistent volumes put on the pressure gradient."""
    out = tmp_path / "hs3_full"
    assert run_parsph(TANK, "--out", out, "--quiet") == 0
    for name, c in criteria(out).items():
        assert c["passed"], f"{name}: {c['value']} vs {c['target']} ({c['detail']})"


# ------------------------------------------------------------------------- cantilever

def test_cantilever_3d_start(tmp_path):
    """The cheap part of the CI tier: 0.03 s of the 3D cantilever (H/dp = 4). The clamped root
    stays put, the first-mode velocity lifts the tip along z at about v_tip = V_f c_K, the plate
    stays symmetric across its width (no y momentum), KE + strain energy only decreases, by
    less than 1 % (measured 0.81 % with the face clamp, 0.76 % with the filled root; 1.81 % over
    the whole CI tier, bar 2 % over 1 s)."""
    out = tmp_path / "c3"
    assert run_parsph(CANTILEVER, "--out", out, "--quiet", "--set", "time.end=0.03") == 0
    _, _, s = read_state(str(newest(out)))
    sol = s["solid"]
    fixed = sol["fixed"] == 1
    assert fixed.sum() == 8 * 4  # the face clamp: 8 across x 4 through, on x = 0
    assert np.all(sol["X"][fixed, 0] == 0.0) and np.all(sol["X"][~fixed, 0] > 0.0)
    assert np.array_equal(sol["x"][fixed], sol["X"][fixed])
    r = rows(out)
    t, z = col(r, "time"), col(r, "tip_z")
    v_tip = 0.01 * 57.0266
    early = (t > 0) & (t < 0.01)
    np.testing.assert_allclose((z[early] - z[0]) / t[early], v_tip, rtol=0.05)
    assert z[-1] - z[0] > 0.5 * v_tip * 0.03
    # symmetric across the width: no net momentum along y
    scale = np.abs(col(r, "solid_momentum_z")).max()
    assert np.abs(col(r, "solid_momentum_y")).max() < 1e-10 * scale
    e = col(r, "solid_kinetic_energy") + col(r, "strain_energy")
    assert np.all(np.diff(e) <= 1e-12 * e[0])                 # DHGC + RS only dissipate
    assert np.abs(e / e[0] - 1).max() < 1e-2                    # measured: -0.81 % at 0.03 s


@pytest.fixture(scope="module")
def cantilever_ci(tmp_path_factory):
    """The CI tier: H/dp = 4, V_f = 0.01, 0.45 s (1.6 periods)."""
    out = tmp_path_factory.mktemp("cantilever3d") / "run"
    assert run_parsph(CANTILEVER, "--out", out, "--quiet", "--set", "time.end=0.45") == 0
    return criteria(out)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured at H/dp = 4 (CI tier, 0.45 s, face clamp): period 0.28763 s, "
                   "+3.87 % against the beam value 0.2769 s (bar 3 %; the filled root: +8.8 %); 4 particles through "
                   "the thickness, one kernel support: under-resolved (the 2D case is +1.46 % at H/dp = 10). H/dp = 8 "
                   "(--set particles.dp=0.0025, 1 h 40 min here, 2026-12-14) passes: +0.92 %")
def test_cantilever_3d_ci_tier_period(cantilever_ci):
    c = cantilever_ci["period within 3 % of 0.2769 s (beam, E)"]
    assert c["passed"], f"{c['value']} ({c['detail']})"


@pytest.mark.slow
def test_cantilever_3d_ci_tier_first_peak(cantilever_ci):
    """Measured: 0.025340 m, +0.84 % (bar 5 %; the filled root: +4.5 %)."""
    c = cantilever_ci["first peak within 5 % of 0.02513 m"]
    assert c["passed"], f"{c['value']} ({c['detail']})"


# ------------------------------------------------------------------------- dam break

def test_dam_break_3d_ci_tier_gate_and_collapse(tmp_path):
    """The very coarse CI tier up to 0.05 s (175 steps, 20 376 particles; ~1 min on an idle
    machine, 5 min here under load): the gate rises by its polynomial law h(0.05) = 0.1524 m,
    the column moves towards the opening, fluid mass is conserved, nothing leaves the
    tank (to dp/2), and the plate has not been touched yet (no coupling force)."""
    out = tmp_path / "db3"
    assert run_parsph(DAM, "--out", out, "--quiet", *DAM_CI, "--set", "time.end=0.05") == 0
    _, clock, s = read_state(str(newest(out)))
    wall = s["wall"]
    gate = wall["x"][(wall["x"][:, 0] > 0.2) & (wall["x"][:, 0] < 0.28)]
    gate = gate[(gate[:, 2] > 0.0) & (gate[:, 1] > 0.0) & (gate[:, 1] < 0.2)]
    lift = -285.115 * 0.05 ** 3 + 72.305 * 0.05 ** 2 + 0.1463 * 0.05
    assert gate[:, 2].min() == pytest.approx(0.01 + lift, abs=1e-9)
    fl = s["fluid"]["x"]
    assert fl[:, 0].max() > 0.2                             # the column moves towards the opening (0.19 at t = 0)
    # inside the tank up to dp/2 (a particle centre within half a spacing of a wall face is still
    # held by it; measured: one particle 7.2 mm below the floor, under the gate's lower edge)
    assert np.all((fl >= -0.01) & (fl <= [0.81, 0.21, 0.61]))
    r = rows(out)
    m = col(r, "mass_fluid")
    assert np.all(m == m[0])
    assert np.abs(col(r, "fsi_force_x")).max() < 0.1


@pytest.fixture(scope="module")
def dam_ci(tmp_path_factory):
    """The CI tier through the first impact and the plate's recovery, 0.5 s."""
    out = tmp_path_factory.mktemp("dam3d") / "run"
    return run_parsph(DAM, "--out", out, "--quiet", *DAM_CI, "--set", "time.end=0.5"), out


@pytest.mark.slow
@pytest.mark.timeout(5400)  # the run is the module fixture's, inside this test's time
def test_dam_break_3d_ci_tier_first_impact(dam_ci):
    """The case's criteria through the first impact and after it at the CI tier (0.5 s, 45 min on
    2 ranks here). Measured 2026-12-24 with the case's walls.guard = reflect, on 2 ranks (the same
    state as 1 rank): contact 0.1854 s, turning points +0.0852 m at 0.258 s, +0.0724 m at 0.316 s,
    +0.0863 m at 0.332 s (the largest), recovery r = 0.571 by 0.5 s with 2 turning points; no
    stray. Without the guard, on the compressed hydrostatic start, the health check stopped the
    run at 0.396 s (fluid films leaking into the side and end walls, 2 strays; r = 0.212 by then).
    Measured 2026-12-15 on the lattice start, without the guard:
    contact 0.1869 s, first tip peak +0.0887 m at 0.283 s, then the plate rings about a deflected
    mean (turning points 0.0749 m at 0.295 s, 0.0867 at 0.324 s, ...) and gives back 21 % of the
    peak by 0.4 s (the recovery criterion's 30 % is not reached by then: hence 0.5 s), 33 % by
    0.45 s. History: before the wall pressure clip (walls.pressure_clip) the run stopped at
    t = 0.179 s: a fluid particle carried up by the accelerating gate left the domain. Measured with the clip
    (2026-12-14): first contact t = 0.1720 s (window 0.12-0.25 s), tip displacement positive,
    +0.090 m (the coarse tier's equivalent plate, E = 12 kPa, bends far). With the thin-plate
    contact force (the default since), to 0.261 s: contact 0.1727 s, first tip peak +0.0960 m at
    0.253 s."""
    rc, out = dam_ci
    assert rc == 0, f"exit code {rc}"
    for name, c in criteria(out).items():
        assert c["passed"], f"{name}: {c['value']} vs {c['target']} ({c['detail']})"
    r = rows(out)
    assert float(r[-1]["time"]) > 0.499  # the last diagnostics row (every 20 steps) before 0.5 s
    assert int(float(r[-1]["n_stray"])) == 0 and int(float(r[-1]["n_outflow"])) == 0, r[-1]
    m = col(r, "mass_fluid")
    assert np.abs(m - m[0]).max() <= 1e-12 * m[0]


@pytest.mark.two_ranks
@pytest.mark.skipif(shutil.which("mpiexec") is None, reason="mpiexec not on PATH")
def test_dam_break_3d_two_ranks_bitwise_equal_one_rank(tmp_path):
    """3D halo exchange and migration (fluid, walls, moving gate, structure ghosts): 30 steps of
    the CI tier on 2 ranks, slabs along x, equal the 1-rank run to the last bit."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    env.pop("PARSPH_NO_MPI", None)
    args = [str(DAM), *DAM_CI, "--set", "time.max_steps=30", "--set", "parallel.axis=0",
            "--set", "parallel.imbalance=1.02", "--set", "parallel.balance=count", "--quiet"]
    outs = {}
    for ranks in (1, 2):
        out = tmp_path / f"r{ranks}"
        cmd = [sys.executable, "-m", "parsph", "run", *args, "--out", str(out)]
        if ranks > 1:
            cmd = [shutil.which("mpiexec"), "-n", "2"] + cmd
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
        assert r.returncode == 75, r.stdout + r.stderr
        outs[ranks] = newest(out)
    _, ca, sa = read_state(str(outs[1]))
    _, cb, sb = read_state(str(outs[2]))
    assert ca["step"] == cb["step"] == 30 and ca["time"] == cb["time"]
    for name in sa:
        for f in STATE_FIELDS:
            if f in sa[name]:
                assert np.array_equal(sa[name][f], sb[name][f]), f"{name}.{f} differs"
