"""Validation tier: the full tiers of VALIDATION.md cases 1-5 (2D) and of the 3D cantilever, each
against its criteria. Hours each on 2 cores (a cluster node, or the runs as jobs/ first); never
in CI, which checks only that every tier below is a valid case (test_full_tiers_are_valid_cases).

  PARSPH_VALIDATION_DIR=/scratch/parsph_validation bash scripts/test.sh -m validation [-k case4]

Each run goes to ``$PARSPH_VALIDATION_DIR/<tier>`` (default: pytest's temporary directory, lost
afterwards) and is continued with ``--restart auto``: a command killed at a wall limit resumes
where it stopped when it is run again, a finished run (status.json: finished) is reused, and
parsph's progress goes to ``<tier>.log`` beside the run. So the runs can also be made as jobs
and only judged here: ``python tests/regression/test_validation_hours.py DIR`` prints one
``CASE=... OUT=DIR/<tier> jobs/chain.sh -n 4 jobs/cpu.sbatch -- --set ...`` line per tier. ``PARSPH_VALIDATION_RANKS`` (default 1) runs each through ``mpirun -n``;
``PARSPH_VALIDATION_THREADS`` sets numba threads per rank (default: the cores over the ranks).

What VALIDATION.md asks beyond a case file's own criteria is checked here: the H/dp = 20 period
error below the H/dp = 10 one and DHGC's below constant alpha = 5's (case 2), the refinement
agreements of cases 3 and 5, the divergence ratio of case 5 against its run without VEM + HPDC.
Known misses are ``xfail(strict=True)`` with the measured value, as in the CI tier. Case 4's
single-rate comparison (sub-cycling changes w_mid by < 1 %) runs at the CI tier's resolution (4
across, 0.2 s): one common step (the plate's) takes 37x the sub-cycled run's steps, 1 h 41 min here
at 4 across (measured 2026-12-24: w_mid changes by 0.0002 %), days at 10 across.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

if __name__ == "__main__":  # run as a script: conftest lives in tests/
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from conftest import CASES, REPO, report  # noqa: E402

# tier: (case file, --set list). Runs that criteria compare share a parent folder, named as the
# criteria's ``other`` paths expect (case 1: ../spinning_square_2d_original).
FULL_TIERS = {
    # case 1: the enhanced model and the original one at L/40 and L/100
    "case1_L40/spinning_square_2d": ("spinning_square_2d.yaml", ["particles.dp=0.025"]),
    "case1_L40/spinning_square_2d_original": ("spinning_square_2d.yaml",
                                              ["particles.dp=0.025", "structures[0].preset=original"]),
    "case1_L100/spinning_square_2d": ("spinning_square_2d.yaml", ["particles.dp=0.01"]),
    "case1_L100/spinning_square_2d_original": ("spinning_square_2d.yaml",
                                               ["particles.dp=0.01", "structures[0].preset=original"]),
    # case 2: H/dp = 10 (the file, 1 s), 20 and 40
    "case2/cantilever_H10": ("cantilever_plate_2d.yaml", []),
    "case2/cantilever_H20": ("cantilever_plate_2d.yaml", ["particles.dp=0.001"]),
    "case2/cantilever_H40": ("cantilever_plate_2d.yaml", ["particles.dp=0.0005"]),
    "case2/cantilever_H10_alpha5": ("cantilever_plate_2d.yaml", ["structures[0].hourglass.kind=constant",
                                                                 "structures[0].hourglass.alpha=5.0"]),
    # case 3: 5 s at dp = 0.002 (the file) and dp = 0.001 (refinement)
    "case3/rolling_tank": ("rolling_tank_plate_2d.yaml", []),
    "case3/rolling_tank_fine": ("rolling_tank_plate_2d.yaml", ["particles.dp=0.001"]),
    # case 4: 10 particles across the plate (5 % bar) and 5 across (10 %: by_dp), 1 s
    "case4/hydrostatic_plate_10": ("hydrostatic_plate_2d.yaml",
                                   ["particles.dp=0.005", "time.end=1.0", "report.criteria[0].window=[0.5]"]),
    "case4/hydrostatic_plate_5": ("hydrostatic_plate_2d.yaml",
                                  ["particles.dp=0.01", "time.end=1.0", "report.criteria[0].window=[0.5]"]),
    # case 4's sub-cycling against one common step, at 4 across (the file as is, 0.2 s); the single-rate
    # run takes ~37x more steps, so its diagnostics rows are thinned to the sub-cycled run's spacing
    "case4/hydrostatic_plate_4": ("hydrostatic_plate_2d.yaml", []),
    "case4/hydrostatic_plate_4_single_rate": ("hydrostatic_plate_2d.yaml",
                                              ["fsi.subcycling=false", "output.diagnostics_every=400"]),
    # case 5: dp = 0.002 (the file, 1 s), dp = 0.001 (refinement), and without VEM + HPDC
    "case5/dam_break_plate": ("dam_break_elastic_plate_2d.yaml", []),
    "case5/dam_break_plate_fine": ("dam_break_elastic_plate_2d.yaml", ["particles.dp=0.001"]),
    "case5/dam_break_plate_plain": ("dam_break_elastic_plate_2d.yaml", ["fluid.vem=false", "fluid.hpdc=false"]),
    # case 2 in 3D: H/dp = 8, 1 s
    "cantilever_3d/cantilever_H8": ("cantilever_plate_3d.yaml", ["particles.dp=0.0025"]),
}


def job_lines(base: str) -> list[str]:
    """One jobs/chain.sh command per tier (jobs/README.md): CASE and OUT, the tier's --set list."""
    import shlex

    out = []
    for tier, (case, sets) in FULL_TIERS.items():
        args = " ".join(f"--set {shlex.quote(x)}" for x in sets)
        out.append(f"CASE=cases/{case} OUT={shlex.quote(str(Path(base) / tier))} jobs/chain.sh -n 4 jobs/cpu.sbatch"
                   + (f" -- {args}" if args else ""))
    return out


# ------------------------------------------------------------------ CI: the tiers are valid cases

@pytest.mark.parametrize("tier", list(FULL_TIERS))
def test_full_tiers_are_valid_cases(tier):
    """Every tier loads and validates as `parsph check` would (its --set keys exist, its report
    criteria are well formed at its dp), so the commands of the validation tier stay runnable."""
    from parsph.config import load_case
    from parsph.config.schema import Case

    case, sets = FULL_TIERS[tier]
    c = load_case(CASES / case, Case, sets)
    assert c.report.criteria, f"{tier}: no criteria to judge"


def test_job_lines_name_every_tier():
    """The printed job commands (this file as a script) carry each tier's case, folder and sets."""
    lines = job_lines("/scratch/v")
    assert len(lines) == len(FULL_TIERS)
    for line, (tier, (case, sets)) in zip(lines, FULL_TIERS.items()):
        assert line.startswith(f"CASE=cases/{case} OUT=/scratch/v/{tier} jobs/chain.sh -n 4 jobs/cpu.sbatch")
        assert line.count("--set ") == len(sets) and (" -- --set " in line) == bool(sets)
    assert "--set 'report.criteria[0].window=[0.5]'" in lines[list(FULL_TIERS).index("case4/hydrostatic_plate_10")]


# ------------------------------------------------------------------ the validation tier (hours)

def _finished(out: Path) -> bool:
    try:
        return json.loads((out / "status.json").read_text()).get("state") == "finished"
    except (OSError, ValueError):
        return False


def _runner(base: Path, ranks: int, threads: int):
    """run(tier) -> its output folder, made or continued by parsph (reused when finished)."""

    def run(tier: str) -> Path:
        case, sets = FULL_TIERS[tier]
        out = base / tier
        made_by = out.parent / f"{out.name}.tier.json"  # what made the run (absent for a job's run)
        what = {"case": case, "sets": sets}
        if _finished(out):
            if made_by.is_file() and json.loads(made_by.read_text()) != what:
                pytest.fail(f"{tier}: {out} was made as {made_by.read_text()}, the tier is now {what}: delete "
                            "the folder to rerun it")
            return out
        out.parent.mkdir(parents=True, exist_ok=True)
        made_by.write_text(json.dumps(what))
        cmd = [sys.executable, "-m", "parsph", "run", str(CASES / case), "--out", str(out), "--restart", "auto",
               "--threads", str(threads)]
        for s in sets:
            cmd += ["--set", s]
        if ranks > 1:
            mpirun = shutil.which("mpirun") or shutil.which("mpiexec")
            assert mpirun, "PARSPH_VALIDATION_RANKS > 1 needs mpirun on PATH"
            cmd = [mpirun, "-n", str(ranks)] + cmd
        env = dict(os.environ, PYTHONPATH=str(REPO))
        log = out.parent / f"{out.name}.log"  # parsph's progress, appended run after run
        with open(log, "a") as f:
            r = subprocess.run(cmd, env=env, cwd=str(REPO), stdout=f, stderr=subprocess.STDOUT)
        assert r.returncode == 0, (f"{tier}: parsph exited {r.returncode} (75: incomplete, run the tier again to "
                                   f"continue it); see {log}")
        return out

    return run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = os.environ.get("PARSPH_VALIDATION_DIR")
    base = Path(base) if base else tmp_path_factory.mktemp("validation")
    ranks = int(os.environ.get("PARSPH_VALIDATION_RANKS", "1"))
    threads = int(os.environ.get("PARSPH_VALIDATION_THREADS", str(max(1, (os.cpu_count() or 1) // ranks))))
    return _runner(base, ranks, threads)


def test_the_runner_continues_and_reuses_runs(tmp_path, monkeypatch):
    """The harness itself, on the smoke case (seconds): a run stopped by time.max_steps fails the
    test naming exit 75 and its log; run again without the limit it continues from its checkpoint
    (--restart auto) to the end; once finished it is reused, not run again, unless the tier's
    sets changed (then a clear failure); then judged."""
    crit = "report.criteria=[{name: bounded, kind: max_speed, limit: 100.0}]"
    monkeypatch.setitem(FULL_TIERS, "t/smoke", ("smoke_2d.yaml", ["time.end=0.004", "time.max_steps=3", crit]))
    run = _runner(tmp_path, 1, 1)
    with pytest.raises(AssertionError, match="exited 75"):
        run("t/smoke")
    log = tmp_path / "t" / "smoke.log"
    assert "no checkpoint in" in log.read_text() and "--restart auto" in log.read_text()
    monkeypatch.setitem(FULL_TIERS, "t/smoke", ("smoke_2d.yaml", ["time.end=0.004", crit]))
    out = run("t/smoke")
    assert _finished(out) and "restarting from" in log.read_text()
    stamp = (out / "status.json").stat().st_mtime_ns
    assert run("t/smoke") == out and (out / "status.json").stat().st_mtime_ns == stamp  # reused
    monkeypatch.setitem(FULL_TIERS, "t/smoke", ("smoke_2d.yaml", ["time.end=0.005", crit]))
    with pytest.raises(pytest.fail.Exception, match="delete the folder to rerun it"):
        run("t/smoke")  # the tier changed: not reused
    monkeypatch.setitem(FULL_TIERS, "t/smoke", ("smoke_2d.yaml", ["time.end=0.004", crit]))
    assert _all_pass(out)["bounded"]["passed"]  # its criteria are judged


def _report(out: Path) -> dict:
    """The run's report rows by name, also written to its report.json (for whoever reads the
    validation folder afterwards)."""
    rep = report(out)
    (out / "report.json").write_text(json.dumps(rep, indent=1))
    return {c["name"]: c for c in rep["criteria"]}


def _all_pass(out: Path):
    rows = _report(out)
    failed = {n: f"{c['value']} vs {c['target']}: {c['detail']}" for n, c in rows.items()
              if not c["passed"] and not c["informational"]}
    assert not failed, failed
    return rows


def _extra(run_dir: Path, entry: dict):
    """One criterion that is not in the case file, evaluated on ``run_dir`` (parsph_post)."""
    from parsph_post import Run, criteria

    (checked,) = criteria.check_criteria([entry])
    return criteria.evaluate(Run(str(run_dir)), checked)


@pytest.mark.parametrize("res", ["L40", "L100"])
@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case1_spinning_square(runs, res):
    """Every case-1 criterion with the enhanced model, the original model's hourglass error at
    least 2x larger (the case's ratio_to_run criterion reads the original run next to it)."""
    runs(f"case1_{res}/spinning_square_2d_original")
    _all_pass(runs(f"case1_{res}/spinning_square_2d"))


@pytest.mark.parametrize("res", ["H10", "H20", "H40"])
@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case2_cantilever(runs, res):
    """Measured here (the file's face clamp): H/dp = 10 period +1.46 %, H/dp = 40 +0.60 %; every
    criterion passes at both."""
    _all_pass(runs(f"case2/cantilever_{res}"))


@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case2_period_converges(runs):
    """VALIDATION.md: the H/dp = 20 period error smaller than the H/dp = 10 one."""
    err = {}
    for res in ("H10", "H20"):
        row = _report(runs(f"case2/cantilever_{res}"))["period within 3 % of 0.2541 s"]
        err[res] = abs(row["value"] / row["target"] - 1.0)
    assert err["H20"] < err["H10"], err


@pytest.mark.validation
@pytest.mark.timeout(0)
@pytest.mark.xfail(strict=True, reason="measured (face clamp, H/dp = 10, 1 s): DHGC + RS T = 0.25782 s (+1.46 %), "
                   "constant alpha = 5 + RS 0.25619 s (+0.82 %); at H/dp = 20 +0.83 / +0.51 %. The plate is softer "
                   "than the thin plate, alpha = 5's stiffening partly cancels that, DHGC is alpha = 1 on this smooth "
                   "motion (cases/cantilever_plate_2d.yaml header, parsph.solid.stabilisation)")
def test_case2_dhgc_period_error_below_constant_alpha_5(runs):
    """VALIDATION.md: DHGC's period error smaller than constant alpha = 5's (which over-stiffens)."""
    err = {}
    for tier in ("case2/cantilever_H10", "case2/cantilever_H10_alpha5"):
        row = _report(runs(tier))["period within 3 % of 0.2541 s"]
        err[tier] = abs(row["value"] / row["target"] - 1.0)
    assert err["case2/cantilever_H10"] < err["case2/cantilever_H10_alpha5"], err


@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case3_rolling_tank(runs):
    """Tip frequency over 1.5-5 s and the 0.5 dp distance; not run to 5 s here (to 2.70 s,
    2026-12-25: every output above 0.5 dp, min 0.601 dp; frequency over 1.5-2.70 s 1.290 Hz,
    fails; the case header)."""
    _all_pass(runs("case3/rolling_tank"))


@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case3_refinement(runs):
    """dp and dp/2: the fine run's own criteria (0.5 dp is 0.0005 m there: by_dp), and the
    tip-deflection extrema of cycles 2-4 agree within 10 %."""
    coarse = runs("case3/rolling_tank")
    fine = runs("case3/rolling_tank_fine")
    _all_pass(fine)
    r = _extra(fine, {"name": "refinement", "kind": "refinement_agreement", "other": str(coarse),
                      "column": "tip_tank_x", "quantity": "extrema", "cycles": [2, 4], "tolerance": 0.10})
    assert r.passed, r.detail


@pytest.mark.parametrize("across", ["10", "5"])
@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case4_hydrostatic_plate(runs, across):
    """Measured here with the mirror clamp, 1 s: 5 across +8.97 % (10 % bar), drift 0.60 %; 10
    across +4.71 % (5 % bar), drift 0.81 %."""
    _all_pass(runs(f"case4/hydrostatic_plate_{across}"))


@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case4_subcycling_changes_the_deflection_below_1_percent(runs):
    """VALIDATION.md: sub-cycling the plate changes w_mid by < 1 %: the mean mid-span deflection
    over t >= 0.1 s (the window of the case's criterion) of the sub-cycled run against the run with
    one common step, at 4 across. Measured 2026-12-24: -7.67969e-5 m sub-cycled, -7.67967e-5 m
    single-rate (0.0002 %)."""
    sub = runs("case4/hydrostatic_plate_4")
    single = runs("case4/hydrostatic_plate_4_single_rate")
    r = _extra(sub, {"name": "sub-cycling", "kind": "refinement_agreement", "other": str(single),
                     "column": "mid_y", "quantity": "mean", "window": [0.1], "tolerance": 0.01})
    assert r.passed, r.detail


@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case5_dam_break_plate(runs):
    _all_pass(runs("case5/dam_break_plate"))


@pytest.mark.validation
@pytest.mark.timeout(0)
def test_case5_refinement(runs):
    """dp = 0.002 and 0.001: the first tip peak agrees within 10 %."""
    coarse = runs("case5/dam_break_plate")
    fine = runs("case5/dam_break_plate_fine")
    _all_pass(fine)
    r = _extra(fine, {"name": "refinement", "kind": "refinement_agreement", "other": str(coarse),
                      "column": "tip_x", "quantity": "first_peak", "tolerance": 0.10})
    assert r.passed, r.detail


@pytest.mark.validation
@pytest.mark.timeout(0)
@pytest.mark.xfail(strict=True, reason="measured on the 2D case (dp = 0.002, 2026-12-15/16, to 0.3 s): RMS velocity "
                   "divergence without VEM + HPDC / with them 1.20 over 0.1-0.2 s, 1.26 from 0.14 s (bar 5x); see "
                   "the case file's header and the FSI issue's notes")
def test_case5_divergence_control(runs):
    """VALIDATION.md: the VEM + HPDC run's RMS velocity divergence at least 5x below the run's
    without them, over the whole run."""
    vem = runs("case5/dam_break_plate")
    plain = runs("case5/dam_break_plate_plain")
    r = _extra(vem, {"name": "divergence", "kind": "ratio_to_run_mean", "other": str(plain), "column": "div_rms",
                     "min_ratio": 5.0, "statistic": "rms"})
    assert r.passed, r.detail


@pytest.mark.validation
@pytest.mark.timeout(0)
def test_cantilever_3d_H8(runs):
    """Measured here (2026-12-23): period +0.914 %, first peak -0.933 %, energy within 1.836 %,
    decay 0.461 %."""
    _all_pass(runs("cantilever_3d/cantilever_H8"))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python tests/regression/test_validation_hours.py DIR  (prints one job command per tier)")
    print("\n".join(job_lines(sys.argv[1])))
