"""CI tier of structure cases 1 and 2 against their VALIDATION.md criteria (via parsph-post)."""
import pytest

from conftest import CASES, criteria, run_parsph


def test_spinning_square_ci_tier(tmp_path):
    """dp = L/20, omega0 = 50 rad/s, 0.5 s: every criterion, including the comparison with the
    original model (F1st, no hourglass control, no RS) run on the same case."""
    case = CASES / "spinning_square_2d.yaml"
    out = tmp_path / "spinning_square_2d"
    assert run_parsph(case, "--out", out, "--quiet") == 0
    assert run_parsph(case, "--out", tmp_path / "spinning_square_2d_original", "--quiet",
                      "--set", "structures[0].preset=original") in (0, 3)  # 3: it may blow up
    for name, c in criteria(out).items():
        assert c["passed"], f"{name}: {c['value']} vs {c['target']} ({c['detail']})"


@pytest.fixture(scope="module")
def cantilever(tmp_path_factory):
    """H/dp = 10, V_f = 0.01, 0.45 s (1.8 periods)."""
    out = tmp_path_factory.mktemp("cantilever") / "run"
    assert run_parsph(CASES / "cantilever_plate_2d.yaml", "--out", out, "--quiet", "--set", "time.end=0.45") == 0
    return criteria(out)


def test_cantilever_ci_tier_first_peak(cantilever):
    c = cantilever["first peak within 5 % of 0.02306 m"]
    assert c["passed"], f"{c['value']} ({c['detail']})"


def test_cantilever_ci_tier_period(cantilever):
    """Face clamp, H/dp = 10: +1.46 % over 1 s (the filled root, clamp_nodes: fill: +3.15 %, fails)."""
    c = cantilever["period within 3 % of 0.2541 s"]
    assert c["passed"], f"{c['value']} ({c['detail']})"
