"""Restart equivalence (bitwise), determinism, run control, health check."""
import json
import os
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import newest, read_set, run_parsph
from parsph.particles.fields import STATE_FIELDS


def state(path):
    attrs, clock, sets = __import__("parsph.io.writer", fromlist=["read_state"]).read_state(str(path))
    return clock, sets


def assert_same_state(a, b):
    ca, sa = state(a)
    cb, sb = state(b)
    assert ca["step"] == cb["step"] and ca["time"] == cb["time"]
    for s in sa:
        for f in STATE_FIELDS:
            if f in sa[s]:
                assert np.array_equal(sa[s][f], sb[s][f]), f"{s}.{f} differs"


def test_two_runs_and_thread_counts_are_bitwise_identical(tmp_path, smoke_case):
    outs = []
    for k, th in enumerate((2, 2, 1)):
        out = tmp_path / f"r{k}"
        assert run_parsph(smoke_case, "--out", out, "--quiet", "--threads", th, "--set", "time.end=0.03") == 0
        outs.append(newest(out))
    assert_same_state(outs[0], outs[1])
    assert_same_state(outs[0], outs[2])


def test_restart_continues_bitwise_identically(tmp_path, smoke_case):
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_parsph(smoke_case, "--out", full, "--quiet") == 0
    # stop after 60 steps (exit 75, checkpoint), then continue to the end
    assert run_parsph(smoke_case, "--out", part, "--quiet", "--set", "time.max_steps=60") == 75
    st = json.loads((part / "status.json").read_text())
    assert st["state"] == "incomplete" and st["step"] == 60
    assert run_parsph(smoke_case, "--out", part, "--quiet", "--restart", "auto") == 0
    assert_same_state(newest(full), newest(part))
    # the snapshot series and the diagnostics are the same too
    fa = sorted((full / "snapshots").glob("*.h5"))
    fb = sorted((part / "snapshots").glob("*.h5"))
    assert [f.name for f in fa] == [f.name for f in fb]
    _, _, la = read_set(fa[-1])
    _, _, lb = read_set(fb[-1])
    assert np.array_equal(la["x"], lb["x"]) and np.array_equal(la["p"], lb["p"])
    assert (full / "diagnostics.csv").read_text() == (part / "diagnostics.csv").read_text()


def test_status_follows_the_outputs_of_a_running_run(tmp_path, smoke_case, monkeypatch):
    """While a run goes, status.json carries the step and time of its newest output (snapshot or
    checkpoint), so a run killed without a word shows where its outputs end; a run stopped by an
    internal error is marked failed and keeps them."""
    from parsph.simulation import Simulation

    seen = []
    write = Simulation.write_status

    def spy(self, state, code, message=""):
        write(self, state, code, message)
        seen.append(json.loads((Path(self.out) / "status.json").read_text()))

    monkeypatch.setattr(Simulation, "write_status", spy)
    monkeypatch.setenv("PARSPH_FAULT", "0:45")
    out = tmp_path / "k"
    assert run_parsph(smoke_case, "--out", out, "--quiet", "--set", "output.snapshot_every=0.001") == 1
    snaps = sorted((out / "snapshots").glob("*.h5"))
    attrs = [read_set(p)[0] for p in snaps]  # a snapshot's attributes carry its step and time
    running = [(st["step"], st["time"]) for st in seen if st["state"] == "running"]
    assert running[0] == (0, 0.0) and len(snaps) > 3
    assert running[1:] == [(int(a["step"]), float(a["time"])) for a in attrs[1:]]  # one per snapshot
    st = json.loads((out / "status.json").read_text())
    assert st["state"] == "failed" and "fault injected by PARSPH_FAULT on rank 0 at step 45" in st["message"]
    assert (st["step"], st["time"]) == running[-1] and st["step"] < 45


def test_progress_counts_the_particles_left(tmp_path, smoke_case, capsys):
    """A wall group removed during the run (a gate, motions.until) leaves the progress lines' N."""
    out = tmp_path / "g"
    door = ["--set", "walls.boxes=[{name: door, lo: [0.3, 0.0], hi: [0.34, 0.2]}]",
            "--set", "walls.motions=[{group: door, kind: translation, displacement: ['0', '0'], until: 0.01}]",
            "--set", "output.progress_every=0", "--set", "time.end=0.02"]
    assert run_parsph(smoke_case, "--out", out, *door) == 0
    text = capsys.readouterr()
    lines = [ln for ln in (text.out + text.err).splitlines() if ln.startswith("t = ") and "  N = " in ln]
    n = [int(ln.split("  N = ")[1].split()[0]) for ln in lines]
    (start,) = [ln for ln in (text.out + text.err).splitlines() if ln.startswith("case 'smoke_2d'")]
    n0 = int(start.split(": 2D, ")[1].split()[0])
    assert len(n) > 10 and n[0] == n0 and n[-1] == n0 - 2 * 10, (n0, n[0], n[-1])  # the door: 2 x 10 at dp


def test_restart_auto_without_checkpoint_starts_fresh_and_stop_file(tmp_path, smoke_case):
    out = tmp_path / "r"
    out.mkdir()
    (out / "STOP").write_text("")
    # a STOP file left from an earlier job is cleared by --restart; a new one stops the run
    assert run_parsph(smoke_case, "--out", out, "--quiet", "--restart", "auto", "--set", "time.end=0.01") == 0
    assert not (out / "STOP").exists()


def test_non_finite_positions_stop_before_the_neighbour_search(tmp_path, smoke_case):
    """A NaN position gives a garbage cell key, and the cell sort then writes out of bounds (a
    segfault, seen with a one-layer plate). The rebuild checks the positions first and raises the
    health check's message, which the run loop turns into exit 3 like any health failure."""
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.simulation import HealthError, Simulation

    sim = Simulation(load_case(smoke_case, Case, []), str(tmp_path / "run"))
    k = int(np.flatnonzero(sim.store.ptype[: sim.store.n_owned] == 0)[5])  # a fluid particle
    gid = int(sim.store.gid[k])
    sim.store.x[k, 1] = np.nan
    with pytest.raises(HealthError, match=rf"non-finite x; first: set 'fluid', gid {gid},"):
        sim.build_neighbours()


def test_health_check_stops_an_unstable_run(tmp_path, smoke_case, capsys):
    # with the defaults (health.outflow, health.stray = remove) the exploding fluid's fast
    # particles are removed as strays and the stray cap stops the run, in the health check's words
    rc = run_parsph(smoke_case, "--out", tmp_path / "bad0", "--quiet", "--set", "time.dt_fixed=0.004")
    err = capsys.readouterr().err
    assert rc == 3 and "health check failed at step" in err and "health.max_stray" in err and "unstable" in err
    assert "set 'fluid', gid" in err and "Traceback" not in err
    out = tmp_path / "bad"
    rc = run_parsph(smoke_case, "--out", out, "--quiet", "--set", "time.dt_fixed=0.004", "--set", "health.outflow=stop",
                    "--set", "health.stray=stop")
    assert rc == 3
    err = capsys.readouterr().err
    assert "health check failed at step" in err and "set 'fluid', gid" in err and "Traceback" not in err
    st = json.loads((out / "status.json").read_text())
    assert st["state"] == "failed" and st["exit_code"] == 3
    with h5py.File(out / "failure_state.h5") as f:
        assert f.attrs["kind"] == "failure"
        assert not np.all(np.isfinite(f["sets/fluid/rho"][...]) & (f["sets/fluid/rho"][...] > 0))


ROLLING_TANK = """
case: {name: rolling_tank_restart, description: "a small rolling tank, for the moving-wall restart"}
dim: 2
particles: {dp: 0.01}
fluid: {u_ref: 1.5}
fluid_blocks:
  - {name: water, lo: [0.0, 0.0], hi: [0.3, 0.06]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0], hi: [0.3, 0.15], open_top: false}
  motions:
    - {group: tank, kind: rotation, angle: "8 * sin(2 * pi * t / 0.5)", unit: deg, center: [0.15, 0.0]}
time: {end: 0.06}
output: {snapshot_every: 0.03, diagnostics_every: 5}
"""


def test_moving_wall_restart_is_bitwise(tmp_path):
    """A moving wall's pose is motion(X, t) from its reference position X, so X must travel in the
    checkpoint: without it the restarted tank collapsed onto the origin and the run blew up within
    ten steps (case 3's 5 s run, found at t = 1.27 s)."""
    case = tmp_path / "rolling_tank.yaml"
    case.write_text(ROLLING_TANK)
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_parsph(case, "--out", full, "--quiet") == 0
    assert run_parsph(case, "--out", part, "--quiet", "--set", "time.max_steps=80") == 75
    _, sets = state(newest(part))
    x0 = sets["wall"]["X"]
    assert np.ptp(x0[:, 0]) > 0.3 and not np.array_equal(x0, sets["wall"]["x"])  # rolled away from X
    assert run_parsph(case, "--out", part, "--quiet", "--restart", "auto") == 0
    assert_same_state(newest(full), newest(part))
    assert (full / "diagnostics.csv").read_text() == (part / "diagnostics.csv").read_text()


def test_restart_from_a_checkpoint_without_wall_reference_positions(tmp_path):
    """Checkpoints written before walls carried X (parsph <= 6f81cc7) still restart bitwise: the
    walls' reference positions are regenerated from the case file."""
    case = tmp_path / "rolling_tank.yaml"
    case.write_text(ROLLING_TANK)
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_parsph(case, "--out", full, "--quiet") == 0
    assert run_parsph(case, "--out", part, "--quiet", "--set", "time.max_steps=80") == 75
    with h5py.File(newest(part), "r+") as f:
        del f["sets/wall/X"]
    assert run_parsph(case, "--out", part, "--quiet", "--restart", "auto") == 0
    assert_same_state(newest(full), newest(part))


def test_a_list_build_between_predictor_and_corrector_keeps_the_walls_mid_step_pose(tmp_path):
    """The corrector's rates must see a moving wall at t + dt/2 (where the predictor put it), also
    when the displacement check rebuilds the neighbour list in between: the build re-applies the
    pose last applied (it used the step's start time t before 2026-12-14, moving the tank back by
    half a step for those rates)."""
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.particles.fields import WALL
    from parsph.simulation import Simulation

    path = tmp_path / "rolling_tank.yaml"
    path.write_text(ROLLING_TANK)
    sim = Simulation(load_case(path, Case), str(tmp_path / "out"))
    for _ in range(3):
        sim.advance()
    s = sim.store
    t_mid = sim.t + 0.5 * sim.dt
    sim._apply_motions(t_mid)  # as the predictor does
    expected = s.x[s.ptype == WALL].copy()
    sim.skin_limit = -1.0  # force the build the displacement check would trigger
    builds = sim.builds
    sim.ensure_neighbours()
    assert sim.builds == builds + 1
    walls = s.ptype == WALL
    order = np.argsort(s.gid[walls])
    motion, lo, hi, _ = sim.motions[0]
    x = np.empty((hi - lo, 2))
    motion.apply(s.X[walls][order], t_mid, x)
    assert np.array_equal(s.x[walls][order], x)
    assert np.abs(np.sort(expected, axis=0) - np.sort(s.x[walls], axis=0)).max() < 1e-12


def test_progress_eta_follows_the_current_step():
    """The ETA counts the steps left at the current dt at the recent wall time per step: after an
    FSI run's step drops 20x at contact, it is 12x the estimate an average since the start gives."""
    from parsph.log import Log, Progress

    lines = []
    log = Log(quiet=True)
    log.info = lines.append
    p = Progress(log, every=0.0, t_end=1.0, n_particles=10, step0=0, window=15.0)
    p.marks = [(0.0, 0)]
    # 100 steps of 1e-3 s in 10 s: 900 steps left at 0.1 s each
    assert p.eta(0.1, 100, 1e-3, 10.0) == pytest.approx(90.0)
    p.marks = [(0.0, 0), (10.0, 100)]
    # the step drops to 5e-5 s: the next 100 steps (another 10 s) reach t = 0.105; 19 900 steps left
    eta = p.eta(0.105, 200, 5e-5, 20.0)
    assert eta == pytest.approx(0.895 / 5e-5 * 0.1)
    average = 20.0 * (1 - 0.105) / 0.105  # the old estimate: elapsed x remaining / done fraction
    assert eta > 10 * average
    assert p.eta(1.0, 300, 5e-5, 30.0) == 0.0
    p.marks = [(20.0, 200)]
    assert p.eta(0.5, 200, 5e-5, 30.0) == float("inf")  # no step since the last line
    p.update(0.2, 300, 5e-5, force=True)
    assert len(lines) == 1 and "ETA" in lines[0] and p.marks[-1][1] == 300


def test_progress_eta_averages_the_window_and_forgets_compilation():
    """Lines every 5 s whose intervals alternate 8 and 12 steps (output writes, list builds): the
    ETA over the 60-s window stays within 5 % of the true 10 steps per 5 s, where one interval's
    rate swings it by +-20 %; a first interval of 50 s of compilation for 10 steps is forgotten
    once it has left the window."""
    from parsph.log import Log, Progress

    def run(window):
        p = Progress(Log(quiet=True), every=5.0, t_end=1.0, n_particles=1, step0=0, window=window)
        now, step = 50.0, 10
        p.marks = [(0.0, 0), (now, step)]  # the first line: compilation
        dt, ratios = 1e-4, []
        for k in range(30):
            now += 5.0
            step += 8 if k % 2 else 12
            t = step * dt
            true_eta = (1.0 - t) / dt * 0.5  # 0.5 s per step on average
            ratios.append(p.eta(t, step, dt, now) / true_eta)
            p.mark(now, step)
        return ratios

    windowed, one_line = run(Progress.WINDOW), run(5.0)
    assert windowed[0] > 3  # the window still holds the compilation
    assert all(abs(r - 1) < 0.05 for r in windowed[13:]), windowed
    assert max(abs(r - 1) for r in one_line[1:]) > 0.15  # one interval's rate: the old estimate


# the smoke dam break in a brim-full tank (0.4 x 0.3 m, water 0.2 x 0.3 m): the run-up on the
# right wall spills over it, and the spilled water falls out of the domain (lo y = -0.1, the wall
# layers reach -0.08) from t = 0.48 s: six particles by 0.6 s, like a splash over an open tank's
# wall. (In a 0.5 m tank two particles went out at 0.55-0.57 s with the lattice start; the
# compressed hydrostatic start of 2026-12-24, 0.6 mm lower, spills none there.)
SPLASH = ["--set", "walls.tanks[0].hi=[0.4, 0.3]", "--set", "fluid_blocks[0].hi=[0.2, 0.3]",
          "--set", "domain.lo=[-0.1, -0.1]", "--set", "domain.hi=[0.7, 1.0]", "--set", "time.end=0.6"]


def _diag(out):
    import csv

    with open(out / "diagnostics.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_fluid_leaving_the_domain_is_removed_logged_and_counted(tmp_path, smoke_case, capsys):
    """health.outflow = remove (the default): the particles that fall out of the domain are
    removed at step starts, each removal is logged with the first particle, the diagnostics count
    them (n_fluid + n_outflow stays the initial count, the mass goes with them) and so does the
    checkpoint; the run completes. None is removed before it has left the domain."""
    out = tmp_path / "splash"
    rc = run_parsph(smoke_case, "--out", out, *SPLASH, "--set", "health.max_outflow=0.05")
    cap = capsys.readouterr()
    assert rc == 0, cap.err[-2000:]
    log = cap.out + cap.err
    lines = [ln for ln in log.splitlines() if "left the domain" in ln]
    rows = _diag(out)
    n0, gone = int(rows[0]["n_fluid"]), int(rows[-1]["n_outflow"])
    assert gone >= 1 and lines and "were removed (first gid" in lines[0]
    assert sum(int(ln.split(": ")[1].split()[0]) for ln in lines) == gone
    for r in rows:
        assert int(r["n_fluid"]) + int(r["n_outflow"]) == n0
    m0, m1 = float(rows[0]["mass_fluid"]), float(rows[-1]["mass_fluid"])
    np.testing.assert_allclose(m1, m0 * (n0 - gone) / n0, rtol=1e-12)  # equal particle masses
    for ln in lines:  # each was outside the domain box [-0.1, 0.7] x [-0.1, 1.0] when removed
        x = [float(q) for q in ln.split("at x = [")[1].split("]")[0].split(",")]
        assert x[0] < -0.1 or x[0] > 0.7 or x[1] < -0.1 or x[1] > 1.0
    clock, sets = state(newest(out))
    assert clock["n_outflow"] == gone and len(sets["fluid"]["gid"]) == n0 - gone


def test_more_outflow_than_max_outflow_stops_the_run_as_a_leak(tmp_path, smoke_case, capsys):
    out = tmp_path / "leak"
    rc = run_parsph(smoke_case, "--out", out, "--quiet", *SPLASH)  # 2 of 150 > health.max_outflow 0.01
    err = capsys.readouterr().err
    assert rc == 3 and "health check failed at step" in err and "2 of 150 fluid particles" in err
    assert "health.max_outflow = 0.01" in err
    assert "Traceback" not in err
    assert json.loads((out / "status.json").read_text())["state"] == "failed"


def test_a_stray_fluid_particle_is_removed_and_many_stop_the_run(tmp_path, smoke_case, capsys):
    """health.stray = remove (the default): a fluid particle faster than the sound speed (here
    given 1.5 c_f by hand) is not a failure at the health check; it is removed at the next step
    start, logged with its gid, counted (n_stray, in the diagnostics and the checkpoint clock),
    and the run goes on; more than health.max_stray of the fluid so removed stops the run as
    unstable; a density beyond health.stray_density of rho0 marks a stray too. health.stray = stop
    keeps the strict check."""
    from parsph.config.load import load_case
    from parsph.config.schema import Case
    from parsph.simulation import HealthError, Simulation

    case = load_case(smoke_case, Case, ["health.max_stray=0.02"])  # 4 of the smoke case's 200 fluid
    sim = Simulation(case, str(tmp_path / "run"))
    s = sim.store
    fluid = np.flatnonzero(s.ptype[: s.n_owned] == 0)
    k = int(fluid[7])
    gid = int(s.gid[k])
    s.v[k] = [1.5 * sim.c0, 0.0]
    n0 = len(fluid)
    assert sim.health_check() is None and sim._outflow_pending
    sim.advance()
    err = capsys.readouterr().err
    assert "1 stray fluid particle(s) (faster than" in err and f"first gid {gid}" in err
    assert sim.n_stray == 1 and gid not in set(s.gid[: s.n_owned].tolist())
    assert int((sim.store.ptype[: sim.store.n_owned] == 0).sum()) == n0 - 1
    assert sim.diagnostics()["n_stray"] == 1
    os.makedirs(tmp_path / "run" / "checkpoints")
    sim.write_checkpoint()
    clock, _ = state(newest(tmp_path / "run"))
    assert clock["n_stray"] == 1
    sim.advance()  # nothing pending: nothing removed
    assert sim.n_stray == 1
    # a particle alone in a void: density 0.5 rho0 (health.stray_density 0.3) is a stray too
    j = int(np.flatnonzero(sim.store.ptype[: sim.store.n_owned] == 0)[11])
    sim.store.rho[j] = 0.5 * sim.rho0
    gj = int(sim.store.gid[j])
    assert sim.health_check() is None
    sim.advance()
    assert sim.n_stray == 2 and gj not in set(sim.store.gid[: sim.store.n_owned].tolist())
    # 5 at once (5 of 200 > 0.02): the removal stops the run
    sim2 = Simulation(case, str(tmp_path / "run2"))
    f2 = np.flatnonzero(sim2.store.ptype[: sim2.store.n_owned] == 0)
    sim2.store.v[f2[:5]] = [1.5 * sim2.c0, 0.0]
    assert sim2.health_check() is None
    with pytest.raises(HealthError, match=r"5 of 200 fluid particles .* health.max_stray = 0.02: unstable"):
        sim2.advance()
    strict = Simulation(load_case(smoke_case, Case, ["health.stray=stop"]), str(tmp_path / "run3"))
    strict.store.v[k] = [1.5 * strict.c0, 0.0]
    assert "the sound speed): unstable" in strict.health_check()
    strict.store.v[k] = [0.0, 0.0]
    strict.store.rho[k] = 1.4 * strict.rho0
    assert "density more than 0.3 rho0 from rho0" in strict.health_check()


def test_outflow_stop_keeps_the_strict_health_check(tmp_path, smoke_case, capsys):
    out = tmp_path / "strict"
    rc = run_parsph(smoke_case, "--out", out, "--quiet", *SPLASH, "--set", "health.outflow=stop")
    err = capsys.readouterr().err
    assert rc == 3 and "positions outside the domain" in err and "set 'fluid'" in err
