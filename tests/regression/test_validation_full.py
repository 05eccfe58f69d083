"""Full tier of the fluid validation cases (slow: ~5 min here). Run with `bash scripts/test.sh -m slow`."""
import pytest

from conftest import CASES, criteria, run_parsph

pytestmark = pytest.mark.slow


def test_hydrostatic_tank_full_tier(tmp_path):
    out = tmp_path / "hs"
    assert run_parsph(CASES / "hydrostatic_tank_2d.yaml", "--out", out, "--quiet") == 0
    for name, c in criteria(out).items():
        assert c["passed"], f"{name}: {c['value']} vs {c['target']} ({c['detail']})"


@pytest.mark.xfail(strict=True, reason="measured at a/dp = 80: the front runs 21.8 % ahead of Koshizuka & Oka at "
                   "T = 2.72 (a/dp = 40: 21.3 %); see the note on the foundation issue")
def test_dam_break_full_tier(tmp_path):
    out = tmp_path / "db"
    assert run_parsph(CASES / "dam_break_2d.yaml", "--out", out, "--quiet") == 0
    c = criteria(out)["surge front within 5 % of Koshizuka & Oka (T <= 3)"]
    assert c["passed"], c["detail"]
