"""parsph-post report: the fluid–structure criterion kinds on synthetic runs.

time_average, drift, dominant_frequency, first_exceed, extremum_sign, recovery, column_min,
refinement_agreement, ratio_to_run_mean (VALIDATION.md cases 3, 4 and 5): each on a
diagnostics.csv with a known answer, passing and failing, plus the parameter errors.
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_post_synthetic as syn  # noqa: E402

from parsph_post import Run, criteria  # noqa: E402
from parsph_post.cli import main  # noqa: E402
from parsph_post.reader import PostError  # noqa: E402

W_MID = -6.85e-5          # case 4 mid-span deflection [m]
F_SLOSH = 1.0 / 1.214     # case 3 roll frequency [Hz]


def _csv(cols: dict) -> str:
    names = list(cols)
    n = len(np.asarray(cols[names[0]]))
    lines = [",".join(names)]
    for i in range(n):
        lines.append(",".join("%.17g" % float(np.asarray(cols[c])[i]) for c in names))
    return "\n".join(lines) + "\n"


def _run(tmp_path, crits, diag=None, name="run", status=None):
    crits = [crits] if isinstance(crits, dict) else list(crits)
    config = {"case": {"name": name}, "report": {"criteria": crits}}
    return syn.write_run(tmp_path / name, [], config=config, status=status,
                         diagnostics=None if diag is None else _csv(diag))


def _eval(run_dir):
    run = Run(run_dir)
    checked = criteria.check_criteria(run.config["report"]["criteria"])
    return [criteria.evaluate(run, c, series=True) for c in checked]


def _one(tmp_path, crit, diag=None, **kw):
    return _eval(_run(tmp_path, crit, diag, **kw))[0]


def _other(tmp_path, diag, name="other", status=None):
    """A second run (no criteria) next to the first one."""
    return syn.write_run(tmp_path / name, [], config={"case": {"name": name}}, status=status,
                         diagnostics=None if diag is None else _csv(diag))


def _bad(entry):
    with pytest.raises(PostError) as exc:
        criteria.check_criteria([dict(entry, name="x")])
    return str(exc.value)


# ------------------------------------------------------------------ time_average

AVG = {"name": "w_mid", "kind": "time_average", "column": "mid_y", "window": [0.5, 1.0], "target": W_MID,
       "tolerance": 0.05}


def _uneven_ramp(c, y0=0.3):
    """mid_y = y0 + c t on rows dense in 0..0.6 s, sparse after: a row average over 0.5..1 s is
    (0.5 + 0.6) / 2-ish weighted, the time-weighted mean is exactly 0.75 c."""
    t = np.concatenate([np.linspace(0.0, 0.6, 121), np.linspace(0.6, 1.0, 9)[1:]])
    return {"time": t, "mid_y": y0 + c * t}


def test_time_average_is_time_weighted_and_passes(tmp_path):
    c = 1.02 * W_MID / 0.75  # mean over 0.5..1 s is 1.02 W_MID
    d = _uneven_ramp(c)
    r = _one(tmp_path, AVG, d)
    assert r.passed and r.target == W_MID
    assert r.value == pytest.approx(1.02 * W_MID, rel=1e-12)
    assert "over t = 0.5..1 s" in r.detail and "+2.00 %" in r.detail and "vs target -6.85e-05" in r.detail
    sel = (d["time"] >= 0.5) & (d["time"] <= 1.0)
    row_mean = float(np.mean(d["mid_y"][sel] - 0.3))  # what an unweighted mean would give: 6 % off
    assert abs(row_mean / W_MID - 1) > 0.05


def test_time_average_interpolates_window_ends_and_defaults_to_end(tmp_path):
    c = W_MID / 0.75
    r = _one(tmp_path, dict(AVG, window=[0.5]), _uneven_ramp(c), name="open")
    assert r.passed and r.value == pytest.approx(W_MID, rel=1e-12)
    # window ends between rows: mean of c t over 0.53..0.97 s = 0.75 c
    r = _one(tmp_path, dict(AVG, window=[0.53, 0.97]), _uneven_ramp(c), name="between")
    assert r.value == pytest.approx(W_MID, rel=1e-12) and "0.53..0.97 s" in r.detail


def test_time_average_off_target_fails_and_displacement_false(tmp_path):
    r = _one(tmp_path, AVG, _uneven_ramp(1.06 * W_MID / 0.75), name="off")
    assert not r.passed and r.value == pytest.approx(1.06 * W_MID, rel=1e-12) and "+6.00 %" in r.detail
    # displacement: false averages q itself: 0.3 + W_MID
    r = _one(tmp_path, dict(AVG, target=0.3 + W_MID, tolerance=1e-6, displacement=False),
             _uneven_ramp(W_MID / 0.75), name="raw")
    assert r.passed and r.value == pytest.approx(0.3 + W_MID, rel=1e-12) and "mean mid_y =" in r.detail


def test_time_average_short_or_non_finite_fails(tmp_path):
    d = _uneven_ramp(W_MID / 0.75)
    r = _one(tmp_path, dict(AVG, window=[0.5, 1.5]), d, name="short")
    assert not r.passed and r.value is None and "ends before the window end" in r.detail and "run longer" in r.detail
    d2 = dict(d, mid_y=d["mid_y"].copy())
    d2["mid_y"][-2] = np.nan
    r = _one(tmp_path, AVG, d2, name="nan")
    assert not r.passed and r.value is None and "non-finite" in r.detail
    d3 = dict(d, mid_y=d["mid_y"].copy())
    d3["mid_y"][10] = np.nan  # t = 0.05 s, outside the window (but not the first row)
    r = _one(tmp_path, AVG, d3, name="nan_outside")
    assert r.passed
    # a last row a little short of the window end (less than one row spacing) is accepted, clipped
    r = _one(tmp_path, dict(AVG, window=[0.5, 1.004]), d, name="clip")
    assert r.passed and "clipped" in r.detail


def test_time_average_time_not_increasing_is_an_error(tmp_path, capsys):
    d = {"time": np.array([0.0, 0.5, 0.4, 1.0]), "mid_y": np.zeros(4)}
    run = _run(tmp_path, AVG, d)
    assert main(["report", str(run)]) == 2
    assert "not increasing" in capsys.readouterr().err


def test_by_dp_parameters_follow_the_runs_spacing(tmp_path, capsys):
    """VALIDATION.md case 4: 5 % with 10 particles across the plate, 10 % at 5. The same +8 %
    mean passes at dp = 0.01 (the by_dp entry's 10 %, also when the spacing is written 1e-2 or
    computed), fails at dp = 0.005 and with no particles.dp (the criterion's own 5 %)."""
    crit = dict(AVG, by_dp=[{"dp": 0.01, "tolerance": 0.1}, {"dp": 0.0125, "informational": True}])
    d = _uneven_ramp(1.08 * W_MID / 0.75)
    out = {}
    for name, dp in (("dp01", 0.01), ("dp01_str", "1e-2"), ("dp01_sum", 0.1 / 10), ("dp005", 0.005),
                     ("dp0125", 0.0125), ("none", None)):
        config = {"case": {"name": name}, "report": {"criteria": [crit]}}
        if dp is not None:
            config["particles"] = {"dp": dp}
        run = syn.write_run(tmp_path / name, [], config=config, diagnostics=_csv(d))
        code = main(["report", str(run)])
        capsys.readouterr()
        row = json.loads((run / "report.json").read_text())["criteria"][0]
        out[name] = (code, row)
    for name in ("dp01", "dp01_str", "dp01_sum"):
        code, row = out[name]
        assert code == 0 and row["passed"] and row["target"] == W_MID and row["resolution"] == 0.01, (name, row)
        assert "tolerance 10.00%" in row["detail"], row
        assert "[by_dp: the parameters for dp = 0.01]" in row["detail"]
    for name in ("dp005", "none"):
        code, row = out[name]
        assert code == 1 and not row["passed"] and row["resolution"] is None and "by_dp" not in row["detail"], row
    code, row = out["dp0125"]  # informational at that spacing: reported, never fails the report
    assert code == 0 and not row["passed"] and row["informational"] and row["resolution"] == 0.0125, row
    # every entry is checked, whatever the run's spacing
    assert "by_dp (dp = 0.01): tolerance: expected a number >= 0" in _bad(dict(AVG, by_dp=[{"dp": 0.01, "tolerance": -1}]))
    assert "by_dp[0] (dp = 0.01): unknown parameter 'tolerence'" in _bad(dict(AVG, by_dp=[{"dp": 0.01, "tolerence": 0.1}]))
    assert "by_dp[0] (dp = 0.01): names no parameter" in _bad(dict(AVG, by_dp=[{"dp": 0.01}]))
    assert "by_dp[1]: dp = 0.01 is listed twice" in _bad(dict(AVG, by_dp=[{"dp": 0.01, "tolerance": 0.1},
                                                                          {"dp": 1e-2, "tolerance": 0.2}]))
    assert "by_dp[0]: expected a mapping with 'dp'" in _bad(dict(AVG, by_dp=[{"tolerance": 0.1}]))
    assert "by_dp: expected a list of mappings" in _bad(dict(AVG, by_dp={"dp": 0.01}))
    assert "dp: expected a positive number" in _bad(dict(AVG, by_dp=[{"dp": 0, "tolerance": 0.1}]))
    assert "informational: expected true or false" in _bad(dict(AVG, by_dp=[{"dp": 0.01, "informational": 1}]))


# ------------------------------------------------------------------ drift

DRIFT = {"name": "drift", "kind": "drift", "column": "mid_y", "interval": 0.1, "tolerance": 0.02}


def test_drift_of_a_settling_deflection(tmp_path):
    t = np.linspace(0.0, 1.0, 201)  # 0.005 s rows: t_end - 0.1 = 0.9 s is a row
    q = 0.2 + W_MID * (1.0 - np.exp(-t / 0.1))
    r = _one(tmp_path, DRIFT, {"time": t, "mid_y": q})
    expect = (math.exp(-9.0) - math.exp(-10.0)) / (1.0 - math.exp(-10.0))
    assert r.passed and r.target == 0.02 and r.value == pytest.approx(expect, rel=1e-6)
    # slow settling (time constant 0.5 s): e^-1.8 - e^-2 over 1 - e^-2 = 3.9 %
    q = 0.2 + W_MID * (1.0 - np.exp(-t / 0.5))
    r = _one(tmp_path, DRIFT, {"time": t, "mid_y": q}, name="slow")
    expect = (math.exp(-1.8) - math.exp(-2.0)) / (1.0 - math.exp(-2.0))
    assert not r.passed and r.value == pytest.approx(expect, rel=1e-6) and "tolerance 2.00%" in r.detail


def test_drift_interpolates_and_short_or_zero_fails(tmp_path):
    t = np.linspace(0.0, 1.0, 11)  # rows every 0.1 s; t_end - 0.15 = 0.85 s is between rows
    q = 1.0 + 0.01 * t            # linear: d(1) = 0.01, d(0.85) = 0.0085 exactly
    r = _one(tmp_path, dict(DRIFT, interval=0.15, tolerance=0.2), {"time": t, "mid_y": q})
    assert r.passed and r.value == pytest.approx(0.15, rel=1e-9) and "0.85 s (interpolated)" in r.detail
    r = _one(tmp_path, dict(DRIFT, interval=0.15, tolerance=0.14), {"time": t, "mid_y": q}, name="strict")
    assert not r.passed and r.value == pytest.approx(0.15, rel=1e-9)
    r = _one(tmp_path, dict(DRIFT, interval=2.0), {"time": t, "mid_y": q}, name="short")
    assert not r.passed and r.value is None and "shorter than interval" in r.detail
    r = _one(tmp_path, DRIFT, {"time": t, "mid_y": np.ones(11)}, name="zero")
    assert not r.passed and math.isnan(r.value) and "undefined" in r.detail


# ------------------------------------------------------------------ dominant_frequency

FREQ = {"name": "f_tip", "kind": "dominant_frequency", "column": "tip_x", "frequency": F_SLOSH,
        "tolerance": 0.02, "t_min": 1.5, "t_max": 5.0}


def _sloshing(seed, f=F_SLOSH, n=2001, jitter=False):
    """Case-3-like tip signal over 0..5 s: a sine of 10 mm at f, 5 % noise, a 30 % second
    harmonic, a decaying 3.6 Hz plate mode and a decaying offset."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 5.0, n)
    if jitter:
        t[1:-1] += rng.uniform(-0.3, 0.3, n - 2) * (t[1] - t[0])
    ph = rng.uniform(0.0, 2 * np.pi)
    q = (0.3 + 0.01 * np.sin(2 * np.pi * f * t + ph) + 0.003 * np.sin(4 * np.pi * f * t + 1.0)
         + 0.008 * np.exp(-t / 0.8) * np.sin(2 * np.pi * 3.6 * t) + 0.005 * np.exp(-t / 1.0)
         + 0.0005 * rng.standard_normal(n))
    return {"time": t, "tip_x": q}


def test_dominant_frequency_is_accurate_to_0_2_percent(tmp_path):
    for seed in (1, 2):
        r = _one(tmp_path, FREQ, _sloshing(seed), name=f"s{seed}")
        assert r.passed and r.target == F_SLOSH
        assert abs(r.value / F_SLOSH - 1) < 0.002, (seed, r.value)
        assert "over t = 1.5..5 s" in r.detail and "3 harmonic(s)" in r.detail
    # unevenly spaced rows
    r = _one(tmp_path, FREQ, _sloshing(3, jitter=True), name="jitter")
    assert abs(r.value / F_SLOSH - 1) < 0.002


def test_dominant_frequency_exact_for_a_pure_sine_and_fails_when_off(tmp_path):
    t = np.linspace(1.5, 5.0, 700)
    d = {"time": t, "tip_x": 0.02 * np.cos(2 * np.pi * 0.8 * t + 0.3)}
    r = _one(tmp_path, dict(FREQ, harmonics=1), d, name="pure")
    assert r.value == pytest.approx(0.8, rel=1e-7)
    assert not r.passed and "error -2.88 %" in r.detail  # 0.8 Hz vs 0.8237 Hz
    r = _one(tmp_path, FREQ, _sloshing(4, f=1.03 * F_SLOSH), name="off")
    assert not r.passed and abs(r.value / (1.03 * F_SLOSH) - 1) < 0.002


def test_dominant_frequency_window_problems_fail(tmp_path):
    r = _one(tmp_path, dict(FREQ, t_max=6.0), _sloshing(1), name="short")
    assert not r.passed and r.value is None and "run longer" in r.detail
    t = np.linspace(0.0, 5.0, 6)
    r = _one(tmp_path, FREQ, {"time": t, "tip_x": np.sin(t)}, name="few")
    assert not r.passed and "too few" in r.detail
    t = np.linspace(0.0, 5.0, 501)
    r = _one(tmp_path, FREQ, {"time": t, "tip_x": 0.1 + 0.01 * t}, name="line")
    assert not r.passed and r.value is None and "no oscillation" in r.detail


# ------------------------------------------------------------------ first_exceed

CONTACT = {"name": "contact", "kind": "first_exceed", "columns": ["fsi_force_x", "fsi_force_y"],
           "threshold": 0.5, "t_lo": 0.12, "t_hi": 0.25}


def _force(t_contact, t=None):
    """|force| = 50 (t - t_contact) after contact (3:4:5 split): exceeds 0.5 at t_contact + 0.01."""
    t = np.arange(0.0, 1.0, 0.003) if t is None else t
    m = 50.0 * np.clip(t - t_contact, 0.0, None)
    return {"time": t, "fsi_force_x": 0.6 * m, "fsi_force_y": -0.8 * m}


def test_first_exceed_interpolated_time_inside_the_range(tmp_path):
    r = _one(tmp_path, CONTACT, _force(0.15))
    assert r.passed and r.target == [0.12, 0.25]
    assert r.value == pytest.approx(0.16, abs=1e-9)
    assert "|(fsi_force_x, fsi_force_y)| first exceeds 0.5 at t = 0.16 s" in r.detail


def test_first_exceed_too_early_too_late_never(tmp_path):
    r = _one(tmp_path, CONTACT, _force(0.05), name="early")
    assert not r.passed and r.value == pytest.approx(0.06, abs=1e-9) and "too early" in r.detail
    r = _one(tmp_path, CONTACT, _force(0.3), name="late")
    assert not r.passed and r.value == pytest.approx(0.31, abs=1e-9) and "too late" in r.detail
    r = _one(tmp_path, CONTACT, _force(0.995), name="never")
    assert not r.passed and r.value is None and "never exceeds 0.5" in r.detail
    # one column: |q|
    d = _force(0.15)
    r = _one(tmp_path, dict(CONTACT, columns="fsi_force_y", threshold=0.4), d, name="one")
    assert r.passed and r.value == pytest.approx(0.16, abs=1e-9) and "|fsi_force_y|" in r.detail


def test_first_exceed_non_finite_before_contact_fails(tmp_path):
    d = _force(0.15)
    d["fsi_force_x"][10] = np.nan
    r = _one(tmp_path, CONTACT, d)
    assert not r.passed and r.value is None and "non-finite" in r.detail
    d = _force(0.15)
    d["fsi_force_x"][-1] = np.inf  # after the contact: no matter
    r = _one(tmp_path, CONTACT, d, name="late_inf")
    assert r.passed and r.value == pytest.approx(0.16, abs=1e-9)


# ------------------------------------------------------------------ extremum_sign

IMPACT = {"name": "tip_downstream", "kind": "extremum_sign", "column": "tip_x", "window": [0.15, 0.35], "sign": 1}


def _impact():
    """tip_x = 0.6 + bump(+2 mm at 0.25 s) - dip(-3 mm at 0.5 s)."""
    t = np.linspace(0.0, 1.0, 1001)
    q = 0.6 + 0.002 * np.exp(-((t - 0.25) / 0.03) ** 2) - 0.003 * np.exp(-((t - 0.5) / 0.03) ** 2)
    return {"time": t, "tip_x": q}


def test_extremum_sign_in_the_window(tmp_path):
    r = _one(tmp_path, IMPACT, _impact())
    assert r.passed and r.target == 1 and r.value == pytest.approx(0.002, rel=1e-6)
    assert "at t = 0.25 s, positive (required positive;" in r.detail
    r = _one(tmp_path, dict(IMPACT, sign=-1), _impact(), name="neg")
    assert not r.passed and "required negative" in r.detail
    r = _one(tmp_path, dict(IMPACT, window=[0.15, 0.6]), _impact(), name="wide")  # the dip is larger
    assert not r.passed and r.value == pytest.approx(-0.003, rel=1e-6)


def test_extremum_sign_displacement_and_empty_window(tmp_path):
    d = _impact()
    # q itself is about +0.6 everywhere: with displacement false the largest |q| is positive
    r = _one(tmp_path, dict(IMPACT, window=[0.4, 0.6], sign=1, displacement=False), d, name="raw")
    assert r.passed and r.value == pytest.approx(0.6, abs=1e-3)
    r = _one(tmp_path, dict(IMPACT, window=[0.4, 0.6], sign=1), d, name="disp")
    assert not r.passed and r.value == pytest.approx(-0.003, rel=1e-6)
    r = _one(tmp_path, dict(IMPACT, window=[2.0, 3.0]), d, name="empty")
    assert not r.passed and r.value is None and "no diagnostics row" in r.detail
    r = _one(tmp_path, IMPACT, {"time": d["time"], "tip_x": np.full(d["time"].size, 0.6)}, name="still")
    assert not r.passed and r.value == 0.0 and "zero" in r.detail


# ------------------------------------------------------------------ recovery

RECOVERY = {"name": "recovers", "kind": "recovery", "column": "tip_x", "window": [0.12, 0.4], "sign": 1}


def _tip(after, t=None):
    """tip_x = 0.6 + d: a rise to d = 0.02 m at t = 0.25 s (half a cosine bell from 0.15 s), then
    ``after(tau)`` (tau = t - 0.25, d at tau = 0 must be 0.02)."""
    t = np.linspace(0.0, 1.0, 2001) if t is None else t
    tau = t - 0.25
    rise = 0.01 * (1.0 - np.cos(np.pi * np.clip((t - 0.15) / 0.1, 0.0, 1.0)))
    return {"time": t, "tip_x": 0.6 + np.where(tau <= 0.0, rise, after(np.maximum(tau, 0.0)))}


def test_recovery_of_a_damped_oscillation_about_a_deflected_mean(tmp_path):
    """The plate springs back about a mean still pushed downstream (0.008 m) and rings at 10 Hz,
    decaying: recovery r = (0.02 - lowest) / 0.02 and the turning points of the cosine."""
    ring = lambda tau: 0.008 + 0.012 * np.cos(2 * np.pi * 10 * tau) * np.exp(-tau / 0.2)  # noqa: E731
    r = _one(tmp_path, RECOVERY, _tip(ring))
    lowest = min(ring(np.linspace(0.0, 0.75, 200001)))
    assert r.passed and r.target == [0.3, 2]
    assert r.value[0] == pytest.approx((0.02 - lowest) / 0.02, rel=1e-3)
    # a turning point every half period while the swing (2 x 0.012 exp(-tau/0.2)) exceeds 0.1 x 0.02:
    # exp(-tau/0.2) > 1/12 until tau = 0.497 s, about 10 half periods (the last one decides on the band)
    assert 9 <= r.value[1] <= 11
    assert "peak d = tip_x - tip_x(t0) = 0.02 at t = 0.25 s" in r.detail
    # the same motion upstream, with sign -1
    mirror = _tip(ring)
    mirror["tip_x"] = 1.2 - mirror["tip_x"]
    r = _one(tmp_path, dict(RECOVERY, sign=-1), mirror, name="mirror")
    assert r.passed and r.value[0] == pytest.approx((0.02 - lowest) / 0.02, rel=1e-3)


def test_recovery_fails_without_recovery_or_without_oscillation(tmp_path):
    # stays deflected, with a 1 % jitter (below the swing): neither recovery nor turning points
    stay = lambda tau: 0.02 - 0.0002 * np.sin(2 * np.pi * 40 * tau) ** 2  # noqa: E731
    r = _one(tmp_path, RECOVERY, _tip(stay), name="stay")
    assert not r.passed and r.value[0] == pytest.approx(0.01, rel=1e-2) and r.value[1] == 0  # sampled: 0.00996
    # creeps back without swinging: recovery but no oscillation
    creep = lambda tau: 0.02 * np.exp(-tau / 0.1)  # noqa: E731
    r = _one(tmp_path, RECOVERY, _tip(creep), name="creep")
    assert not r.passed and r.value[0] > 0.99 and r.value[1] == 0
    # a single spring-back that swings forward once: one turning point (the trough), 2 required
    once = lambda tau: 0.01 + 0.01 * np.cos(2 * np.pi * 5 * np.minimum(tau, 0.2))  # noqa: E731
    r = _one(tmp_path, RECOVERY, _tip(once), name="once")
    assert not r.passed and r.value == [pytest.approx(1.0), 1]
    r = _one(tmp_path, dict(RECOVERY, turns=1), _tip(once), name="once_enough")
    assert r.passed
    # the run ends at the peak; the peak has the wrong sign; no row in the window
    d = _tip(stay, t=np.linspace(0.0, 0.25, 501))
    r = _one(tmp_path, RECOVERY, d, name="short")
    assert not r.passed and "the run ends before any recovery" in r.detail
    r = _one(tmp_path, dict(RECOVERY, sign=-1), _tip(stay), name="wrong_sign")
    assert not r.passed and r.value is None and "no positive peak" in r.detail
    r = _one(tmp_path, dict(RECOVERY, window=[2.0, 3.0]), _tip(stay), name="empty")
    assert not r.passed and r.value is None and "no diagnostics row" in r.detail
    d = _tip(lambda tau: 0.02 * np.cos(2 * np.pi * 10 * tau))
    d["tip_x"][1500] = np.nan
    r = _one(tmp_path, RECOVERY, d, name="nan")
    assert not r.passed and r.value is None and "non-finite" in r.detail


def test_recovery_parameters():
    assert "recover: expected a fraction in (0, 1]" in _bad(dict(RECOVERY, recover=0.0))
    assert "swing: expected a fraction in (0, 1]" in _bad(dict(RECOVERY, swing=1.5))
    assert "turns: expected a whole number >= 1" in _bad(dict(RECOVERY, turns=0))
    assert "missing parameter 'sign'" in _bad({k: v for k, v in RECOVERY.items() if k != "sign"})


# ------------------------------------------------------------------ column_min

GAP = {"name": "gap", "kind": "column_min", "column": "fsi_min_distance", "limit": 0.001}


def test_column_min_passes_above_and_fails_at_or_below_the_limit(tmp_path):
    diag = lambda g: {"time": np.arange(len(g)) * 0.01, "fsi_min_distance": np.array(g)}
    r = _one(tmp_path, GAP, diag([0.004, 0.0011, 0.002]))
    assert r.passed and r.value == 0.0011 and r.target == 0.001 and "at t = 0.01 s" in r.detail
    r = _one(tmp_path, GAP, diag([0.004, 0.0009, 0.002]), name="below")
    assert not r.passed and r.value == 0.0009
    r = _one(tmp_path, GAP, diag([0.004, 0.001]), name="equal")
    assert not r.passed
    r = _one(tmp_path, GAP, diag([0.004, np.nan]), name="nan")
    assert not r.passed and r.value == -math.inf and "non-finite" in r.detail


# ------------------------------------------------------------------ refinement_agreement

T0 = 0.4


def _osc(amps, n=400, y0=0.1):
    """tip_x = y0 + A_k sin(2 pi t/T0) with amplitude amps[k] in half-cycle k (peaks on rows)."""
    k = np.arange(len(amps) * n // 2 + 1)
    t = k * T0 / n
    half = np.minimum(k // (n // 2), len(amps) - 1)
    return {"time": t, "tip_x": y0 + np.asarray(amps)[half] * np.sin(2 * np.pi * k / n)}


REF = {"name": "refine", "kind": "refinement_agreement", "other": "../other", "column": "tip_x",
       "quantity": "first_peak", "tolerance": 0.1}


def test_refinement_first_peak(tmp_path):
    _other(tmp_path, _osc([0.02, 0.018, 0.016]))
    r = _one(tmp_path, REF, _osc([0.021, 0.015, 0.012]))
    assert r.passed and r.target == 0.1 and r.value == pytest.approx(0.05, rel=1e-9)
    assert "first peak: 0.021 at t = 0.1 s vs 0.02 at t = 0.1 s (+5.00 %)" in r.detail
    assert f"vs other run ({tmp_path / 'other'})" in r.detail and len(r.series.lines) == 4
    r = _one(tmp_path, REF, _osc([0.023, 0.015]), name="big")
    assert not r.passed and r.value == pytest.approx(0.15, rel=1e-9)
    r = _one(tmp_path, REF, _osc([-0.02, -0.015]), name="opposite")  # same |d|, other direction
    assert not r.passed and r.value == pytest.approx(2.0, rel=1e-9)


def test_refinement_extrema_of_cycles(tmp_path):
    amps = [0.01, 0.012, 0.014, 0.016, 0.018, 0.02, 0.022, 0.024, 0.025, 0.025]  # extrema alternate in sign
    _other(tmp_path, _osc(amps))
    mine = list(amps)
    mine[5] = 1.08 * amps[5]       # cycle 3, second extremum: 8 % off
    mine[0] = 2.0 * amps[0]        # cycle 1 is not compared
    crit = dict(REF, quantity="extrema", cycles=[2, 4])
    r = _one(tmp_path, crit, _osc(mine))
    assert r.passed and r.value == pytest.approx(0.08, rel=1e-9)
    assert r.detail.count(" vs ") == 7 and "cycle 3 second extremum: -0.0216" in r.detail
    mine[7] = 0.88 * amps[7]        # cycle 4, second extremum: 12 % off
    r = _one(tmp_path, crit, _osc(mine), name="off")
    assert not r.passed and r.value == pytest.approx(0.12, rel=1e-9)
    # this run too short for cycle 4 (8 excursions complete needed, it has 6)
    r = _one(tmp_path, crit, _osc(amps[:7]), name="short")
    assert not r.passed and r.value is None and "this run" in r.detail and "run longer" in r.detail


def test_agreement_of_the_mean_over_a_window(tmp_path):
    """quantity mean: the time-weighted mean of d = q - q(t0) over the window in both runs (case
    4's sub-cycled against single-rate deflection); an open end is this run's last row."""
    t = np.linspace(0.0, 0.2, 401)
    ring = np.exp(-t / 0.02) * np.cos(2 * np.pi * 50 * t)
    _other(tmp_path, {"time": t, "mid_y": 0.5 + W_MID * (1 - ring)}, name="single")  # mean d ~ W_MID after 0.1 s
    crit = {"name": "sub", "kind": "refinement_agreement", "other": "../single", "column": "mid_y",
            "quantity": "mean", "window": [0.1], "tolerance": 0.01}
    r = _one(tmp_path, crit, {"time": t, "mid_y": 0.5 + 1.005 * W_MID * (1 - ring)})
    assert r.passed and r.value == pytest.approx(0.005, rel=1e-6), r.detail
    assert "mean over t = 0.1..0.2 s" in r.detail and "(-0.50 %)" in r.detail and " at t = " not in r.detail
    r = _one(tmp_path, crit, {"time": t, "mid_y": 0.5 + 0.98 * W_MID * (1 - ring)}, name="off")
    assert not r.passed and r.value == pytest.approx(0.02, rel=1e-6)
    # the ringing before 0.1 s is outside the window: a different start-up does not count
    other_start = np.where(t > 0.1, ring, np.exp(-t / 0.01) * np.cos(2 * np.pi * 80 * t))
    r = _one(tmp_path, crit, {"time": t, "mid_y": 0.5 + W_MID * (1 - other_start)}, name="start")
    assert r.passed and r.value < 1e-3, r.detail
    # the other run ends before this one's window end: not covered, a failure that says so
    _other(tmp_path, {"time": t[:300], "mid_y": 0.5 + W_MID * (1 - ring[:300])}, name="short")
    r = _one(tmp_path, dict(crit, other="../short"), {"time": t, "mid_y": 0.5 + W_MID * (1 - ring)}, name="vsshort")
    assert not r.passed and r.value is None and "other run" in r.detail and "window end" in r.detail


def test_refinement_missing_other_run_fails_with_the_command(tmp_path, capsys):
    cmd = "parsph run cases/rolling_tank_2d.yaml --out out/rolling_tank_2d_fine --set dp=0.001"
    run = _run(tmp_path, dict(REF, other="../fine", command=cmd), _osc([0.02, 0.018]))
    r = _eval(run)[0]
    assert not r.passed and r.value is None and "does not exist" in r.detail and cmd in r.detail
    assert main(["report", str(run)]) == 1  # a failure, not an error
    assert "Traceback" not in capsys.readouterr().err
    r = _one(tmp_path, dict(REF, other="../fine"), _osc([0.02, 0.018]), name="nocmd")
    assert not r.passed and "parsph run <case file> --out" in r.detail
    _other(tmp_path, None, name="empty")
    r = _one(tmp_path, dict(REF, other="../empty"), _osc([0.02, 0.018]), name="nodiag")
    assert not r.passed and "no diagnostics.csv" in r.detail
    failed = {"state": "failed", "exit_code": 3, "step": 5, "time": 0.1, "message": "non-finite position"}
    _other(tmp_path, _osc([0.02, 0.018]), name="dead", status=failed)
    r = _one(tmp_path, dict(REF, other="../dead"), _osc([0.02, 0.018]), name="vsdead")
    assert not r.passed and "failed: non-finite position" in r.detail


# ------------------------------------------------------------------ ratio_to_run_mean

DIV = {"name": "div", "kind": "ratio_to_run_mean", "other": "../plain", "column": "div_rms",
       "statistic": "rms", "min_ratio": 5.0, "window": [0.2]}


def _div(a, spike=0.0):
    """div_rms = a sin(20 pi t) over 0..1 s (RMS a/sqrt 2 over whole periods), plus a spike before 0.2 s."""
    t = np.linspace(0.0, 1.0, 1001)
    return {"time": t, "div_rms": a * np.sin(20 * np.pi * t) + spike * (t < 0.1)}


def test_ratio_to_run_mean_rms_and_window(tmp_path):
    _other(tmp_path, _div(0.06), name="plain")
    r = _one(tmp_path, DIV, _div(0.01, spike=1.0))  # the spike is outside the window
    assert r.passed and r.target == 5.0 and r.value == pytest.approx(6.0, rel=1e-9)
    assert "rms div_rms" in r.detail and "ratio 6" in r.detail and "over t = 0.2..1 s" in r.detail
    r = _one(tmp_path, dict(DIV, window=None), _div(0.01, spike=1.0), name="all")
    assert not r.passed  # the spike counts over all rows
    _other(tmp_path, _div(0.04), name="plain4")
    r = _one(tmp_path, dict(DIV, other="../plain4"), _div(0.01), name="low")
    assert not r.passed and r.value == pytest.approx(4.0, rel=1e-9)


def test_ratio_to_run_mean_mean_statistic(tmp_path):
    t = np.linspace(0.0, 1.0, 101)
    _other(tmp_path, {"time": t, "div_rms": 0.6 * t}, name="plain")       # mean over 0.2..1: 0.36
    r = _one(tmp_path, dict(DIV, statistic="mean"), {"time": t, "div_rms": 0.1 * t})  # 0.06
    assert r.value == pytest.approx(6.0, rel=1e-9) and r.passed and "mean div_rms" in r.detail


def test_ratio_to_run_mean_other_run_failed_missing_or_short(tmp_path, capsys):
    failed = {"state": "failed", "exit_code": 3, "step": 50, "time": 0.3, "message": "non-finite density"}
    _other(tmp_path, _div(0.001), name="plain", status=failed)
    r = _one(tmp_path, DIV, _div(0.01))
    assert r.passed and r.value == math.inf and "failed (blew up)" in r.detail
    d = _div(0.06)
    d["div_rms"][-5:] = np.nan
    _other(tmp_path, d, name="nan")
    r = _one(tmp_path, dict(DIV, other="../nan"), _div(0.01), name="vsnan")
    assert r.passed and r.value == math.inf and "blew up" in r.detail
    d = _div(0.06)
    _other(tmp_path, {"time": d["time"][:500], "div_rms": d["div_rms"][:500]}, name="half")
    r = _one(tmp_path, dict(DIV, other="../half"), _div(0.01), name="vshalf")
    assert not r.passed and r.value is None and "ends before the window end" in r.detail
    cmd = "parsph run cases/dambreak_plate_2d.yaml --out out/plain --set fluid.vem=false"
    run = _run(tmp_path, dict(DIV, other="../missing", command=cmd), _div(0.01), name="vsmissing")
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and cmd in err and "Traceback" not in err


# ------------------------------------------------------------------ parameters, CLI, plots

def test_invalid_fsi_parameters_are_listed():
    bad = [{"name": "a", "kind": "time_average", "column": "mid_y", "window": [1.0, 0.5], "target": W_MID,
            "tolerance": 0.05},
           {"name": "b", "kind": "time_average", "column": "mid_y", "window": [0.5], "target": 0, "tolerance": 0.05},
           {"name": "c", "kind": "drift", "column": "mid_y", "interval": 0.0, "tolerance": 0.02},
           {"name": "d", "kind": "dominant_frequency", "column": "tip_x", "frequency": 0.82, "tolerance": 0.02,
            "t_min": 5.0, "t_max": 1.5},
           {"name": "e", "kind": "first_exceed", "columns": [], "threshold": 1.0, "t_lo": 0.1, "t_hi": 0.2},
           {"name": "f", "kind": "first_exceed", "columns": "fx", "threshold": 1.0, "t_lo": 0.3, "t_hi": 0.2},
           {"name": "g", "kind": "extremum_sign", "column": "tip_x", "window": [0.1, 0.2], "sign": 0},
           {"name": "h", "kind": "column_min", "column": "gap"},
           {"name": "i", "kind": "refinement_agreement", "other": "../o", "column": "tip_x", "quantity": "extrema",
            "tolerance": 0.1},
           {"name": "j", "kind": "refinement_agreement", "other": "../o", "column": "tip_x", "quantity": "mean",
            "tolerance": 0.1},
           {"name": "j2", "kind": "refinement_agreement", "other": "../o", "column": "tip_x", "quantity": "median",
            "tolerance": 0.1},
           {"name": "j3", "kind": "refinement_agreement", "other": "../o", "column": "tip_x",
            "quantity": "first_peak", "window": [0.5], "tolerance": 0.1},
           {"name": "k", "kind": "refinement_agreement", "other": "../o", "column": "tip_x",
            "quantity": "first_peak", "cycles": [2, 4], "tolerance": 0.1},
           {"name": "l", "kind": "refinement_agreement", "other": "../o", "column": "tip_x", "quantity": "extrema",
            "cycles": [4, 2], "tolerance": 0.1},
           {"name": "m", "kind": "ratio_to_run_mean", "other": "../o", "column": "div", "min_ratio": 5.0,
            "statistic": "max"},
           {"name": "n", "kind": "time_average", "column": "mid_y", "window": [0.5], "target": W_MID,
            "tolerance": 0.05, "displacement": "yes", "windw": [0.5]},
           {"name": "o", "kind": "dominant_frequency", "column": "tip_x", "frequency": 0.82, "tolerance": 0.02,
            "harmonics": 0}]
    with pytest.raises(PostError) as exc:
        criteria.check_criteria(bad)
    msg = str(exc.value)
    assert "'a'): window: expected [t0, t1] with t0 < t1" in msg
    assert "'b'): target: expected a non-zero number" in msg
    assert "'c'): interval: expected a positive number" in msg
    assert "'d'): t_min = 5 must not be larger than t_max = 1.5" in msg
    assert "'e'): columns: expected a column name" in msg
    assert "'f'): t_lo = 0.3 must not be larger than t_hi = 0.2" in msg
    assert "'g'): sign: expected +1 (positive) or -1 (negative)" in msg
    assert "'h'): missing parameter 'limit'" in msg
    assert "'i'): quantity extrema needs the parameter 'cycles'" in msg
    assert "'j'): quantity mean needs the parameter 'window'" in msg
    assert "'j2'): quantity: expected one of first_peak, extrema, mean" in msg
    assert "'j3'): window is used with quantity mean only (quantity is first_peak)" in msg
    assert "'k'): cycles is used with quantity extrema only (quantity is first_peak)" in msg
    assert "'l'): cycles: expected [first, last] with first <= last" in msg
    assert "'m'): statistic: expected one of mean, rms" in msg
    assert "'n'): displacement: expected true or false" in msg and "unknown parameter 'windw'" in msg
    assert "'o'): harmonics: expected a whole number >= 1" in msg
    ok = criteria.check_criteria([
        {"name": "p", "kind": "time_average", "column": "mid_y", "window": 0.5, "target": "-6.85e-5",
         "tolerance": "5e-2"},
        {"name": "q", "kind": "extremum_sign", "column": "tip_x", "window": [0.1, 0.2], "sign": -1.0}])
    assert ok[0]["params"] == {"column": "mid_y", "window": [0.5, None], "target": -6.85e-5, "tolerance": 0.05,
                               "displacement": True}
    assert ok[1]["params"]["sign"] == -1
    assert _bad({"kind": "ratio_to_run_mean", "other": "../o", "column": "div", "min_ratio": 5.0,
                 "window": "start"}).count("window: expected a start time") == 1


def test_report_and_plot_of_a_plate_like_run(tmp_path, capsys):
    t = np.linspace(0.0, 1.0, 2001)
    d = {"time": t,
         "mid_y": 0.2 + W_MID * (1.0 - np.exp(-t / 0.05) * np.cos(2 * np.pi * 20 * t)),
         "tip_x": 0.6 + 0.002 * np.sin(2 * np.pi * 3.0 * t),
         "fsi_force_x": 50.0 * np.clip(t - 0.15, 0.0, None), "fsi_force_y": np.zeros(t.size),
         "fsi_min_distance": np.full(t.size, 0.002), "div_rms": np.full(t.size, 0.01)}
    _other(tmp_path, dict(d, div_rms=np.full(t.size, 0.08)), name="plain")
    crits = [{"name": "w_mid", "kind": "time_average", "column": "mid_y", "window": [0.5, 1.0], "target": W_MID,
              "tolerance": 0.05},
             {"name": "no_drift", "kind": "drift", "column": "mid_y", "interval": 0.1, "tolerance": 0.02},
             {"name": "f_tip", "kind": "dominant_frequency", "column": "tip_x", "frequency": 3.0, "tolerance": 0.02},
             {"name": "contact", "kind": "first_exceed", "columns": ["fsi_force_x", "fsi_force_y"], "threshold": 0.5,
              "t_lo": 0.12, "t_hi": 0.25},
             {"name": "downstream", "kind": "extremum_sign", "column": "tip_x", "window": [0.0, 0.2], "sign": 1},
             {"name": "gap", "kind": "column_min", "column": "fsi_min_distance", "limit": 0.001},
             {"name": "refine", "kind": "refinement_agreement", "other": "../plain", "column": "tip_x",
              "quantity": "extrema", "cycles": [1, 2], "tolerance": 0.1},
             {"name": "vem", "kind": "ratio_to_run_mean", "other": "../plain", "column": "div_rms",
              "statistic": "rms", "min_ratio": 5.0}]
    run = _run(tmp_path, crits, d)
    assert main(["report", str(run)]) == 0
    rep = json.loads((run / "report.json").read_text())
    assert rep["passed"] is True and [r["name"] for r in rep["criteria"]] == [c["name"] for c in crits]
    assert rep["criteria"][3]["target"] == [0.12, 0.25]
    capsys.readouterr()
    assert main(["plot", str(run)]) == 0
    printed = capsys.readouterr().out.split()
    assert [Path(p).name for p in printed[:len(crits)]] == [c["name"] + ".png" for c in crits]
    for p in printed:
        assert Path(p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
