"""Clamps carried by a moving wall group (structures[k].clamped_to) and probes in a moving frame
(output.probes[k].frame): a plate mounted in a rolling tank turns with the tank.

Until 2026-12-14 a structure's clamped particles stayed where they were generated whatever the
walls did, so case 3's plate stood still in space while its tank rolled around it by +-4 degrees
(its root at the roll axis hid it: the root moved by < 1.4 mm)."""
import numpy as np
import pytest

from conftest import MOUNTED_ROLLING_TANK as ROLLING_FSI, newest, run_parsph
from parsph.config.load import ConfigError, load_case
from parsph.config.schema import Case
from parsph.particles.fields import SOLID, WALL
from parsph.simulation import Simulation

# a stiff plate (first bending frequency ~36 Hz) on a base rocking at 4 Hz from rest (zero angular
# velocity at t = 0): quasi-static, so the mounted plate turns rigidly with the base up to
# (4/36)^2 ~ 1 % of the rotation's displacement
BASE = """
case: {name: mounted_plate}
dim: 2
gravity: [0.0, 0.0]
particles: {dp: 0.004}
walls:
  boxes:
    - {name: base, lo: [-0.02, -0.02], hi: [0.02, 0.0]}
  motions:
    - {group: base, kind: rotation, angle: "0.025 * (1 - cos(2 * pi * t / 0.25))", center: [0.0, 0.0]}
structures:
  - name: plate
    lo: [-0.008, -0.02]
    hi: [0.008, 0.1]
    material: {model: saint_venant_kirchhoff, rho0: 1000.0, E: 2.0e7, nu: 0.3}
    clamps:
      - {lo: [-0.01, -0.03], hi: [0.01, 0.0]}
    clamped_to: base
domain: {lo: [-0.2, -0.1], hi: [0.2, 0.2]}
time: {end: 0.125}
output:
  snapshot_every: 0.125
  diagnostics_every: 50
  probes:
    - {name: tip, point: [0.002, 0.1], set: solid}
    - {name: tipb, point: [0.002, 0.1], set: solid, frame: base}
    - {name: corner, point: [0.018, -0.002], set: wall, frame: base}
"""


def _sim(tmp_path, text, *sets):
    tmp_path.mkdir(exist_ok=True)
    path = tmp_path / "case.yaml"
    path.write_text(text)
    return Simulation(load_case(path, Case, list(sets)), str(tmp_path / "out"))


def _clamp_pose_error(sim, mi=0):
    """max |x - motion(X, t)| over the carried clamp particles (owned and ghosts)."""
    s = sim.store
    fixed = (s.ptype == SOLID) & (s.fixed != 0)
    x = np.empty((int(fixed.sum()), sim.dim))
    sim.motions[mi][0].apply(s.X[fixed], sim.t, x)
    return float(np.abs(s.x[fixed] - x).max())


def test_a_carried_clamp_turns_the_plate_with_its_base(tmp_path):
    """At the angle's peak (t = T/2, 0.05 rad) the clamp sits at motion(X, t) to round-off and the
    plate tip, seen from the base, stays within 3 % of the rotation's tip displacement (5 mm) of its
    reference position; in space it moved by about that displacement. Without clamped_to (the old
    behaviour) the tip stays in space and the base turns under it."""
    sim = _sim(tmp_path, BASE)
    while sim.t < 0.125 - 1e-12:
        sim.advance()
    s = sim.store
    assert _clamp_pose_error(sim) < 1e-15
    d = sim.diagnostics()
    tip0 = np.array([0.002, 0.098])
    rigid = 0.098 * 0.05  # displacement of the tip by the rotation, m
    moved = np.linalg.norm(d["probe0"] - tip0)
    seen = np.linalg.norm(d["probe1"] - tip0)
    assert 0.9 * rigid < moved < 1.1 * rigid
    assert seen < 0.03 * rigid
    # a wall particle of the base seen from the base: its reference position, to round-off
    walls = np.flatnonzero(s.ptype == WALL)
    g = sim.probe_gids[2]
    X = s.X[walls][s.gid[walls] == g][0]
    assert np.abs(d["probe2"] - X).max() < 1e-15

    still = _sim(tmp_path / "still", BASE.replace("    clamped_to: base\n", ""))
    while still.t < 0.125 - 1e-12:
        still.advance()
    d = still.diagnostics()
    assert np.linalg.norm(d["probe0"] - tip0) < 0.03 * rigid  # the plate did not turn in space
    assert np.linalg.norm(d["probe1"] - tip0) > 0.9 * rigid  # so the base turned under it




def test_subcycled_steps_move_the_carried_clamp_at_every_structure_sub_stage(tmp_path, monkeypatch):
    """Multi-rate steps: the clamp moves with the tank inside the structure sub-cycle (at each
    sub-step's midpoint t + (k + 1/2) h, where the sub-step's one rate evaluation is, then at
    t + dt), so that vbar, the velocity the fluid sees, is the clamp's mean velocity over the step;
    a single-rate step moves it with the walls."""
    sim = _sim(tmp_path, ROLLING_FSI)
    assert sim.subcycle and sim.mounted
    times = []
    orig = sim._apply_mounted
    monkeypatch.setattr(sim, "_apply_mounted", lambda t: (times.append(t), orig(t)))
    for _ in range(3):
        sim.advance()
    s = sim.store
    t0, dt = sim.t - sim.dt, sim.dt
    nsub = sim.substeps
    assert nsub > 1
    h = dt / nsub
    last = times[-(nsub + 1):]
    expect = [t0 + (k + 0.5) * h for k in range(nsub)] + [t0 + dt]
    assert len(times) == 3 * (nsub + 1)  # nothing else moves it (nsub is the same in the three steps)
    assert np.allclose(last, expect, rtol=0, atol=1e-15)
    assert _clamp_pose_error(sim) < 1e-15
    fixed = np.flatnonzero((s.ptype == SOLID) & (s.fixed != 0))
    motion = sim.motions[0][0]
    x0 = np.empty((fixed.size, 2))
    motion.apply(s.X[fixed], t0, x0)
    assert np.abs(s.vbar[fixed] - (s.x[fixed] - x0) / dt).max() < 1e-12
    assert np.abs(s.vbar[fixed]).max() > 1e-4  # it does move

    single = _sim(tmp_path / "single", ROLLING_FSI, "fsi.subcycling=false")
    for _ in range(3):
        single.advance()
    assert not single.subcycle and _clamp_pose_error(single) < 1e-15


def test_a_carried_clamp_restarts_bitwise(tmp_path):
    from test_run_control import assert_same_state

    case = tmp_path / "case.yaml"
    case.write_text(ROLLING_FSI)
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_parsph(case, "--out", full, "--quiet") == 0
    assert run_parsph(case, "--out", part, "--quiet", "--set", "time.max_steps=8") == 75
    assert run_parsph(case, "--out", part, "--quiet", "--restart", "auto") == 0
    assert_same_state(newest(full), newest(part))


@pytest.mark.parametrize("edit, key, words", [
    (("    clamped_to: base\n", "    clamped_to: floor\n"), "structures[0].clamped_to", "no moving wall group named 'floor'"),
    (("    clamps:\n      - {lo: [-0.01, -0.03], hi: [0.01, 0.0]}\n", ""), "structures[0].clamped_to", "no clamps"),
    (("center: [0.0, 0.0]}", "center: [0.0, 0.0], until: 0.1}"), "structures[0].clamped_to", "removed at"),
    (("frame: base}", "frame: tank}"), "output.probes[1].frame", "no moving wall group named 'tank'"),
])
def test_carried_clamp_and_probe_frame_errors_name_the_key(tmp_path, edit, key, words):
    path = tmp_path / "case.yaml"
    path.write_text(BASE.replace(*edit, 1))
    with pytest.raises(ConfigError) as e:
        load_case(path, Case)
    assert key in str(e.value) and words in str(e.value)


def test_a_clamp_in_a_moving_group_without_clamped_to_is_flagged(tmp_path):
    """The trap case 3 fell into: a clamp inside a moving group's walls that the group does not
    carry. `parsph check` and the run warn and name the key; carried, or clear of the group
    (case 5's plate beside its lifting gate), nothing is said."""
    from conftest import CASES

    path = tmp_path / "case.yaml"
    path.write_text(BASE.replace("    clamped_to: base\n", ""))
    (w,) = load_case(path, Case).advisories()
    assert "structures[0] ('plate')" in w and "clamped_to: base" in w
    def clamp_advisories(path, *sets):  # (case 3 also has its boxes snapped to the lattice: test_config_loader)
        return [a for a in load_case(path, Case, list(sets)).advisories() if "clamped_to" in a]

    assert clamp_advisories(CASES / "rolling_tank_plate_2d.yaml") == []
    assert clamp_advisories(CASES / "rolling_tank_plate_2d.yaml", "structures[0].clamped_to=null")
    assert load_case(CASES / "dam_break_elastic_plate_2d.yaml", Case).advisories() == []
    # a tank's walls are its layers: a clamp in the floor is flagged, one held inside the fluid is not
    path.write_text(ROLLING_FSI.replace("    clamped_to: tank\n", ""))
    assert len(load_case(path, Case).advisories()) == 1
    path.write_text(ROLLING_FSI.replace("    clamped_to: tank\n", "").replace("hi: [0.2, 0.0]}", "hi: [0.2, 0.01]}")
                    .replace("lo: [0.1, -0.04]", "lo: [0.1, 0.0]"))
    assert load_case(path, Case).advisories() == []

