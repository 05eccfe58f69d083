"""parsph-post report: criterion kinds on synthetic runs, report.json, exit codes, errors."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_post_synthetic as syn  # noqa: E402

from parsph_post import criteria  # noqa: E402
from parsph_post.cli import main  # noqa: E402

RHO, G, H, DP = 1000.0, 9.81, 1.0, 0.05


def _hydrostatic_run(tmp_path, scale=1.0, stray=False, name="run"):
    x = syn.lattice((0, 0), (2.0, H), DP)
    p = scale * RHO * G * (H - x[:, 1])
    v = np.full_like(x, 1e-4)
    frames = [(0.0, {"fluid": syn.fluid_set(x, RHO, DP, p=p)}),
              (2.0, {"fluid": syn.fluid_set(x + ([0.0, 0.3] if stray else 0.0), RHO, DP, p=p, v=v)})]
    config = {"case": {"name": "hydrostatic"}, "report": {"criteria": [
        {"name": "bottom_pressure", "kind": "bottom_pressure", "bottom": 0.0, "rho": RHO, "g": G,
         "depth": H, "tolerance": 0.01, "at": "last"},
        {"name": "flat_surface", "kind": "max_speed", "limit": 1e-3 * math.sqrt(G * H)},
        {"name": "in_tank", "kind": "inside_box", "lo": [0.0, 0.0], "hi": [2.0, 1.2]},
        {"name": "very_still", "kind": "max_speed", "limit": 1e-5, "informational": True},
    ]}}
    return syn.write_run(tmp_path / name, frames, config=config, dp=DP)


def test_bottom_pressure_passes_on_hydrostatic_lattice_and_report_json(tmp_path, capsys):
    run = _hydrostatic_run(tmp_path)
    assert main(["report", str(run)]) == 0
    out = capsys.readouterr().out
    assert "bottom_pressure" in out and "PASSED" in out
    rep = json.loads((run / "report.json").read_text())
    assert rep["case"] == "hydrostatic" and rep["passed"] is True
    rows = {r["name"]: r for r in rep["criteria"]}
    assert list(rows) == ["bottom_pressure", "flat_surface", "in_tank", "very_still"]
    for r in rows.values():
        assert set(r) == {"name", "kind", "value", "target", "passed", "informational", "detail", "resolution"}
        assert r["resolution"] is None  # no by_dp entries
    b = rows["bottom_pressure"]
    assert b["kind"] == "bottom_pressure" and b["passed"] is True and b["informational"] is False
    assert b["target"] == pytest.approx(RHO * G * H)
    assert b["value"] == pytest.approx(RHO * G * H, rel=1e-9)
    assert rows["flat_surface"]["value"] == pytest.approx(1e-4 * math.sqrt(2))
    assert rows["in_tank"]["value"] == 0 and rows["in_tank"]["target"] == 0
    # informational: failed, stored, does not fail the report
    assert rows["very_still"]["passed"] is False and rows["very_still"]["informational"] is True


def test_report_says_when_the_run_did_not_finish(tmp_path, capsys):
    """A run stopped before time.end (--max-wall: status 'incomplete') is reported with a note
    under the table and its state in report.json; the criteria still judge the data there is."""
    run = _hydrostatic_run(tmp_path)
    assert main(["report", str(run)]) == 0
    out = capsys.readouterr().out
    assert "not finished" not in out
    assert json.loads((run / "report.json").read_text())["run"]["state"] == "finished"
    cfg = run / "config_resolved.yaml"
    cfg.write_text(cfg.read_text() + "time:\n  end: 5.0\n")
    (run / "status.json").write_text(json.dumps({"state": "incomplete", "exit_code": 75, "step": 20,
                                                 "time": 2.0, "message": "SIGTERM"}))
    assert main(["report", str(run)]) == 0
    out = capsys.readouterr().out
    assert "note: the run is not finished: status.json says 'incomplete' at t = 2 s of time.end = 5 s (SIGTERM)" in out
    rep = json.loads((run / "report.json").read_text())
    assert rep["run"] == {"state": "incomplete", "time": 2.0, "time_end": 5.0, "message": "SIGTERM"}
    assert rep["passed"] is True


def test_bottom_pressure_fails_when_pressure_scaled(tmp_path):
    run = _hydrostatic_run(tmp_path, scale=1.05)
    assert main(["report", str(run)]) == 1
    rep = json.loads((run / "report.json").read_text())
    b = rep["criteria"][0]
    assert rep["passed"] is False and b["passed"] is False
    assert b["value"] == pytest.approx(1.05 * RHO * G * H, rel=1e-9)
    assert "relative error 5.000%" in b["detail"]


def test_inside_box_counts_particles_outside(tmp_path):
    run = _hydrostatic_run(tmp_path, stray=True)
    assert main(["report", str(run)]) == 1
    rows = {r["name"]: r for r in json.loads((run / "report.json").read_text())["criteria"]}
    n_top = int(round(2.0 / DP))  # rows with y + 0.3 > 1.2: y = 0.925, 0.975
    assert rows["in_tank"]["value"] == 2 * n_top and rows["in_tank"]["passed"] is False


# ------------------------------------------------------------------ front_position

KO = "# Koshizuka & Oka style\n# T = t sqrt(2g/L)\nT,Z\n0.0,1.000\n0.381,1.111\n0.769,1.252\n1.153,1.505\n" \
     "1.537,1.892\n1.935,2.241\n2.323,2.615\n2.719,3.003\n3.096,3.624\n"
MM = "# Martin & Moyce style\nseries,T,Z\nsmall,0.849,1.245\nsmall,1.212,1.443\nbig,0.832,1.217\nbig,1.219,1.474\n"
A = 0.146


def _dambreak_run(tmp_path, factor=1.0, T_end=3.2, splash=False, extra=None, name="db"):
    """Snapshots whose front is at Z = factor * (reference, linearly interpolated in T);
    ``factor`` is a number or a function of T."""
    ref = tmp_path / "ko.csv"
    ref.write_text(KO)
    (tmp_path / "mm.csv").write_text(MM)
    tab = np.array([[float(c) for c in line.split(",")] for line in KO.splitlines()[3:]])
    T_ref, Z_ref = tab[:, 0], tab[:, 1]
    scale = math.sqrt(2 * G / A)
    T_snap = np.union1d(np.linspace(0.0, T_end, 12), T_ref[T_ref <= T_end])
    frames = []
    for k, T in enumerate(T_snap):
        Z = (factor(T) if callable(factor) else factor) * np.interp(T, T_ref, Z_ref)
        xs = [[0.01, 0.2], [0.5 * A, 0.05], [A * Z, 0.004]]
        if splash:
            xs.append([A * Z + 0.1, 0.2])  # a droplet ahead of the front, above the floor band
        x = np.array(xs)
        frames.append((T / scale, {"fluid": {"gid": np.arange(len(x)), "x": x}}))
    crit = {"name": "front_ko", "kind": "front_position", "origin": 0.0, "length": A, "g": G,
            "reference": str(ref), "t_max": 3.0, "tolerance": 0.05}
    crit.update(extra or {})
    config = {"case": {"name": "dambreak"}, "report": {"criteria": [crit]}}
    return syn.write_run(tmp_path / name, frames, config=config, dp=0.01)


def test_front_position_follows_reference_passes(tmp_path):
    run = _dambreak_run(tmp_path)
    assert main(["report", str(run)]) == 0
    r = json.loads((run / "report.json").read_text())["criteria"][0]
    assert r["passed"] is True and r["value"] < 1e-9 and r["target"] == 0.05
    assert "T 0.381" in r["detail"] and "T 3.096" not in r["detail"]  # t_max 3.0 excludes it
    assert "T 0:" not in r["detail"]  # T = 0 is skipped


def test_front_position_ten_percent_ahead_fails(tmp_path):
    run = _dambreak_run(tmp_path, factor=1.1)
    assert main(["report", str(run)]) == 1
    r = json.loads((run / "report.json").read_text())["criteria"][0]
    assert r["passed"] is False and r["value"] == pytest.approx(0.1, rel=1e-9)
    assert "(+10.0%)" in r["detail"]


def test_front_position_value_is_worst_point(tmp_path):
    # only the snapshot at the reference point T = 1.537 is 8 % ahead: value 0.08, still failing
    run = _dambreak_run(tmp_path, factor=lambda T: 1.08 if abs(T - 1.537) < 1e-12 else 1.0)
    assert main(["report", str(run)]) == 1
    r = json.loads((run / "report.json").read_text())["criteria"][0]
    assert r["value"] == pytest.approx(0.08, rel=1e-9)
    assert "T 1.537: 2.043 vs 1.892 (+8.0%)" in r["detail"] and "T 1.153: 1.505 vs 1.505 (+0.0%)" in r["detail"]


def test_front_position_floor_ignores_splash(tmp_path):
    run = _dambreak_run(tmp_path, splash=True, name="splash")
    assert main(["report", str(run)]) == 1
    run = _dambreak_run(tmp_path, splash=True, name="splash_floor", extra={"floor": 0.05})
    assert main(["report", str(run)]) == 0


def test_front_position_outside_simulated_range_fails(tmp_path):
    run = _dambreak_run(tmp_path, T_end=2.0)
    assert main(["report", str(run)]) == 1
    r = json.loads((run / "report.json").read_text())["criteria"][0]
    assert r["passed"] is False and "outside the simulated range" in r["detail"] and "T 2.323" in r["detail"]


def test_front_position_series_selection(tmp_path, capsys):
    run = _dambreak_run(tmp_path, extra={"reference": "../mm.csv"})  # relative to DIR
    assert main(["report", str(run)]) == 2
    assert "choose one with the parameter 'series'" in capsys.readouterr().err
    run = _dambreak_run(tmp_path, name="db2", extra={"reference": "../mm.csv", "series": "big"})
    main(["report", str(run)])
    r = json.loads((run / "report.json").read_text())["criteria"][0]
    assert "T 0.832" in r["detail"] and "T 0.849" not in r["detail"]


# ------------------------------------------------------------------ errors


def test_unknown_kind_and_missing_param_exit_2_listing_all(tmp_path, capsys):
    run = _hydrostatic_run(tmp_path)
    cfg_path = run / "config_resolved.yaml"
    import yaml
    cfg = yaml.safe_load(cfg_path.read_text())
    cfg["report"]["criteria"] = [
        {"name": "typo", "kind": "bottom_presure", "rho": 1000.0},
        {"name": "no_limit", "kind": "max_speed"},
        {"name": "extra", "kind": "max_speed", "limit": 1.0, "limt": 2.0},
    ]
    cfg_path.write_text(yaml.safe_dump(cfg))
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err
    assert "'typo'" in err and "unknown kind 'bottom_presure'" in err
    assert "'no_limit'" in err and "missing parameter 'limit'" in err
    assert "'extra'" in err and "unknown parameter 'limt'" in err
    assert "Traceback" not in err
    assert not (run / "report.json").exists()


def test_missing_dir_exit_2_without_traceback(tmp_path, capsys):
    missing = str(tmp_path / "missing")
    for args in (["report", missing], ["probe", missing, "--field", "p", "--point", "0", "0"]):
        proc = subprocess.run([sys.executable, "-m", "parsph_post.cli", *args], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr
        assert proc.stderr.strip().count("\n") == 0 and "run directory not found" in proc.stderr
    for cmd in ("info", "xdmf", "plot"):
        assert main([cmd, missing]) == 2
        err = capsys.readouterr().err
        assert err.startswith("parsph-post: error: run directory not found") and err.count("\n") == 1
    assert main(["report"]) == 2  # usage error
    assert "parsph-post report" in capsys.readouterr().err


def test_every_parameter_is_documented():
    for kind, spec in criteria.KINDS.items():
        doc = spec.fn.__doc__
        for name in spec.params:
            assert f"\n      {name} " in doc, (kind, name)


def test_plot_writes_criterion_and_diagnostics_pngs(tmp_path, capsys):
    run = _dambreak_run(tmp_path)
    (run / "diagnostics.csv").write_text("step,time,dt,kinetic_energy,potential_energy,max_speed\n"
                                         "0,0.0,1e-3,0.0,10.0,0.0\n10,0.01,1e-3,1.0,9.0,0.5\n")
    assert main(["plot", str(run)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(run / "plots" / "front_ko.png"), str(run / "plots" / "diagnostics.png")]
    for p in printed:
        assert Path(p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
