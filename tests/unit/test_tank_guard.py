"""walls.guard = reflect (parsph.boundary.guard): fluid behind a fixed tank's face goes back."""
import numpy as np
import pytest

from conftest import CASES
from parsph.boundary import guard
from parsph.config.load import load_case
from parsph.config.schema import Case
from parsph.particles.fields import FLUID, WALL

SMOKE = CASES / "smoke_2d.yaml"


def smoke(*sets):
    return load_case(SMOKE, Case, ["walls.guard=reflect", *sets])


def test_faces_of_open_and_closed_tanks():
    case = smoke()
    t = case.walls.tanks[0]
    f, skipped = guard.faces(case)
    assert not skipped
    assert len(f) == (3 if t.open_top else 4)  # floor and two sides (and a closed top)
    layers, dp = case.tank_layers(t), case.particles.dp
    assert np.all(f[:, 3] == 0.5 * layers * dp)
    floor = f[(f[:, 0] == 1) & (f[:, 1] == 1.0)][0]
    assert floor[2] == t.lo[1] and floor[4] == pytest.approx(t.lo[0] - layers * dp)
    closed, _ = guard.faces(smoke(f"walls.tanks[0].open_top={not t.open_top}"))
    assert len(closed) == 7 - len(f)


def test_reflection_mirrors_position_and_removes_the_velocity_into_the_wall():
    case = smoke()
    t = case.walls.tanks[0]
    f, _ = guard.faces(case)
    dp = case.particles.dp
    lo, hi = np.asarray(t.lo), np.asarray(t.hi)
    mid = 0.5 * (lo[0] + hi[0])
    x = np.array([[mid, lo[1] - 0.3 * dp],            # behind the floor, moving down: mirrored, stopped
                  [mid, lo[1] - 0.3 * dp],            # behind the floor, moving up already: kept
                  [lo[0] - 0.2 * dp, lo[1] - 0.1 * dp],  # behind the left wall and the floor (corner)
                  [mid, lo[1] - 0.6 * f[0, 3]],       # deep, but within half the wall: mirrored
                  [mid, lo[1] - 1.2 * f[0, 3]],       # deeper than half the wall: left alone
                  [lo[0] - 0.2 * dp, hi[1] + 0.5],    # beside the left wall but above its top (a splash)
                  [mid, lo[1] + 0.5 * dp],            # in the tank
                  [mid, lo[1] - 0.3 * dp]])           # a wall particle there: not fluid, untouched
    v = np.array([[0.3, -1.0], [0.3, 0.5], [-0.2, -0.4], [0.0, -2.0], [0.0, -2.0], [-1.0, -1.0], [0.0, -1.0],
                  [0.0, -1.0]])
    pt = np.array([FLUID] * 7 + [WALL], dtype=np.int8)
    x0, v0 = x.copy(), v.copy()
    hits = guard.guard(x, v, pt, len(x), f)
    assert hits == 1 + 1 + 2 + 1
    np.testing.assert_allclose(x[0], [mid, lo[1] + 0.3 * dp], rtol=0, atol=1e-15)
    assert v[0].tolist() == [0.3, 0.0]  # tangential kept, normal into the wall removed
    assert v[1].tolist() == [0.3, 0.5] and x[1, 1] == pytest.approx(lo[1] + 0.3 * dp)
    np.testing.assert_allclose(x[2], [lo[0] + 0.2 * dp, lo[1] + 0.1 * dp], atol=1e-15)
    assert v[2].tolist() == [0.0, 0.0]
    assert x[3, 1] == pytest.approx(lo[1] + 0.6 * f[0, 3]) and v[3, 1] == 0.0
    for k in (4, 5, 6, 7):
        assert x[k].tolist() == x0[k].tolist() and v[k].tolist() == v0[k].tolist(), k


def test_moving_tanks_are_not_guarded(tmp_path):
    from conftest import MOUNTED_ROLLING_TANK

    p = tmp_path / "case.yaml"
    p.write_text(MOUNTED_ROLLING_TANK)
    case = load_case(p, Case, ["walls.guard=reflect"])
    f, skipped = guard.faces(case)
    assert len(f) == 0 and skipped == [case.walls.tanks[0].name]


def test_a_run_puts_a_particle_behind_the_floor_back_and_counts_it(tmp_path):
    """In a run: a fluid particle moved 0.3 dp behind the floor with a downward speed is above the
    floor face after the next step, counted in n_guarded (diagnostics); the same run without the
    guard leaves it inside the wall."""
    from parsph.simulation import Simulation

    ends = {}
    for mode in ("reflect", "none"):
        sim = Simulation(load_case(SMOKE, Case, [f"walls.guard={mode}"]), str(tmp_path / mode))
        s = sim.store
        lo = sim.case.walls.tanks[0].lo
        fluid = np.flatnonzero(s.ptype[: s.n_owned] == FLUID)
        k = fluid[np.argmin(s.x[fluid, 1])]  # a particle of the bottom row
        gid = int(s.gid[k])
        s.x[k, 1] = lo[1] - 0.3 * sim.dp
        s.v[k] = [0.0, -0.5]
        sim.advance()
        i = int(np.flatnonzero(sim.store.gid[: sim.store.n_owned] == gid)[0])  # the store may have been reordered
        ends[mode] = (float(sim.store.x[i, 1]) - lo[1], sim.diagnostics()["n_guarded"])
    assert ends["reflect"][0] > 0.0 and ends["reflect"][1] >= 1, ends
    assert ends["none"][0] < 0.0 and ends["none"][1] == 0, ends
