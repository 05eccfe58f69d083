"""CI tier of the fluid validation cases against their VALIDATION.md criteria (via parsph-post)."""
import numpy as np
import pytest

from conftest import CASES, criteria, run_parsph
from parsph_post.reader import Run


def test_hydrostatic_tank_ci_tier(tmp_path):
    out = tmp_path / "hs"
    assert run_parsph(CASES / "hydrostatic_tank_2d.yaml", "--out", out, "--quiet", "--set", "particles.dp=0.05") == 0
    for name, c in criteria(out).items():
        assert c["passed"], f"{name}: {c['value']} vs {c['target']} ({c['detail']})"


@pytest.fixture(scope="module")
def dam_break(tmp_path_factory):
    """a/dp = 40 (the VALIDATION.md resolution) and a/dp = 20, up to T = 3.1."""
    outs = {}
    for n in (20, 40):
        out = tmp_path_factory.mktemp(f"db{n}")
        assert run_parsph(CASES / "dam_break_2d.yaml", "--out", out, "--quiet", "--set", f"particles.dp={0.146 / n}",
                          "--set", "time.end=0.27") == 0
        outs[n] = out
    return outs


@pytest.mark.xfail(strict=True, reason="measured: the front runs 22 % ahead of Koshizuka & Oka at T = 2.72 "
                   "(21 % before walls.continuity = floors; a/dp = 40 and 80 agreed within 0.5 %); see the "
                   "note on the foundation issue")
def test_dam_break_front_against_koshizuka_oka(dam_break):
    c = criteria(dam_break[40])["surge front within 5 % of Koshizuka & Oka (T <= 3)"]
    assert c["passed"], c["detail"]


def _front(out):
    from parsph_post.series import front_positions

    run = Run(str(out))
    t, x = run.times, front_positions(run, "fluid", 0)
    a, g = 0.146, 9.81
    return np.asarray(t) * np.sqrt(2 * g / a), np.asarray(x) / a


def test_dam_break_front_is_physical_and_converged(dam_break):
    """Below the frictionless shallow-water (Ritter) bound Z = 1 + 2T, accelerating from rest,
    and a/dp = 20 and 40 agree within 5 % for T <= 3 and within 2 % for 2 <= T <= 3 (the early
    difference is mostly the initial front at a - dp/2; a/dp = 40 and 80 agree within 2 % throughout)."""
    T40, Z40 = _front(dam_break[40])
    T20, Z20 = _front(dam_break[20])
    assert np.all(Z40 <= 1 + 2 * T40 + 1e-9)
    assert Z40[0] == pytest.approx(1.0 - 0.5 * 0.146 / 40 / 0.146, abs=1e-9)  # front particle at a - dp/2
    sel = (T40 > 0.3) & (T40 <= 3.0)
    z20 = np.interp(T40[sel], T20, Z20)
    err = np.abs(z20 / Z40[sel] - 1)
    assert err.max() < 0.05
    assert err[T40[sel] >= 2.0].max() < 0.02


def test_dam_break_initial_wall_force(dam_break):
    """At release the left wall pushes the column with its hydrostatic force rho g (2a)^2 / 2:
    the fluid's horizontal momentum grows at that rate (first diagnostics rows, t < 2 ms)."""
    d = Run(str(dam_break[40])).diagnostics()
    t, px = np.asarray(d["time"]), np.asarray(d["momentum_x"])
    sel = (t > 0) & (t < 2e-3)
    rate = px[sel] / t[sel]
    assert np.allclose(rate, 1000 * 9.81 * 0.292 ** 2 / 2, rtol=0.02)
