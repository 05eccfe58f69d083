"""Impermeable tank faces (walls.continuity: floors, the default, and faces; parsph.boundary.walls,
"Impermeable tank faces"): which wall particles get a face normal, the continuity velocity that
replaces only the normal component of a wall's velocity, and what it does to the fluid's
continuity rate."""
import numpy as np
import pytest

from parsph.boundary import walls
from parsph.config.load import from_mapping
from parsph.config.schema import Case
from parsph.particles.fields import FLUID, WALL
from parsph.simulation import Simulation

DP = 0.02


def tank_sim(tmp_path, dim=2, continuity="faces", **over):
    """A tank of inner size 0.4 x 0.4 (x 0.2 in 3D), 4 wall layers, water 0.3 deep, no diffusion."""
    hi = [0.4, 0.4] if dim == 2 else [0.4, 0.2, 0.4]
    water = [0.4, 0.3] if dim == 2 else [0.4, 0.2, 0.3]
    m = {
        "case": {"name": "t"},
        "dim": dim,
        "gravity": [0.0, -9.81] if dim == 2 else [0.0, 0.0, -9.81],
        "particles": {"dp": DP},
        "fluid": {"u_ref": 2.0, "diffusion": "none", "viscosity": "artificial", "alpha": 0.05},
        "fluid_blocks": [{"lo": [0.0] * dim, "hi": water}],
        "walls": {"continuity": continuity, "tanks": [{"name": "tank", "lo": [0.0] * dim, "hi": hi}]},
        "time": {"end": 0.01},
    }
    for k, v in over.items():
        m[k] = v
    return Simulation(from_mapping(Case, m), str(tmp_path))


def _walls(sim):
    s = sim.store
    w = np.flatnonzero(s.ptype[: s.n_owned] == WALL)
    return s.x[w], s.wn[w]


@pytest.mark.parametrize("continuity", ["faces", "floors"])
@pytest.mark.parametrize("dim", [2, 3])
def test_face_normals_point_into_the_tank_and_skip_edges(tmp_path, dim, continuity):
    """faces: every wall particle behind exactly one face gets that face's inward unit normal; edge
    and corner particles (behind two or three faces) get none. Counts from the lattice: 20 x 4 per
    face in 2D; in 3D the floor 20 x 10 x 4, x faces 10 x 20 x 4, y faces 20 x 20 x 4. floors
    (the default): the floor's particles only."""
    sim = tank_sim(tmp_path, dim, continuity)
    x, wn = _walls(sim)
    hi = np.array([0.4, 0.4] if dim == 2 else [0.4, 0.2, 0.4])
    norm = np.linalg.norm(wn, axis=1)
    has = norm > 0
    np.testing.assert_array_equal(norm[has], 1.0)
    # inward: one step of the normal from outside the face moves towards the inner box
    outside = (x < 0.0) | (x > hi)
    floor = (x[:, -1] < 0.0) & (outside.sum(axis=1) == 1)
    np.testing.assert_array_equal(has, (outside.sum(axis=1) == 1) if continuity == "faces" else floor)
    for d in range(dim):
        e = np.eye(dim)[d]
        lo_face = (wn == e).all(axis=1)
        hi_face = (wn == -e).all(axis=1)
        assert (x[lo_face, d] < 0).all() and (x[hi_face, d] > hi[d]).all()
        n_face = 4 * int(np.prod([round(hi[k] / DP) for k in range(dim) if k != d]))
        if continuity == "floors" and d != dim - 1:
            n_face = 0
        assert lo_face.sum() == n_face
        if d != dim - 1:  # open top: no face above
            assert hi_face.sum() == n_face
        else:
            assert hi_face.sum() == 0
    assert sim.wall_normals


def test_no_normals_with_the_wall_form_or_on_moving_tanks(tmp_path):
    """walls.continuity: wall, and a tank that moves (its faces turn with it), carry no normal:
    their continuity velocity is the wall's own."""
    assert not np.any(_walls(tank_sim(tmp_path / "a", continuity="wall"))[1])
    assert not tank_sim(tmp_path / "a2", continuity="wall").wall_normals
    moving = tank_sim(tmp_path / "b", walls={
        "tanks": [{"name": "tank", "lo": [0.0, 0.0], "hi": [0.4, 0.4]}],
        "motions": [{"group": "tank", "kind": "rotation", "angle": "0.1 * sin(t)", "center": [0.2, 0.0]}]})
    assert not np.any(_walls(moving)[1]) and not moving.wall_normals
    box = tank_sim(tmp_path / "c", walls={
        "tanks": [{"name": "tank", "lo": [0.0, 0.0], "hi": [0.4, 0.4]}],
        "boxes": [{"name": "step", "lo": [0.3, 0.0], "hi": [0.4, 0.06]}]})
    s = box.store
    first, count = [(b[2], b[3]) for b in box.blocks if b[0] == "step"][0]
    in_box = (s.gid[: s.n_owned] >= first) & (s.gid[: s.n_owned] < first + count)
    assert in_box.sum() > 0 and not np.any(s.wn[: s.n_owned][in_box])


def test_continuity_velocity_replaces_only_the_normal_component():
    """vc = v + ((vw - v) . n) n: the normal part from the ghost velocity, the tangential part the
    wall's own; rows without a normal keep v bit for bit."""
    v = np.array([[0.3, 0.1, 0.2], [0.3, 0.1, 0.2], [1.1, -2.0, 0.7]])
    vw = np.array([[-1.0, 0.5, 4.0], [-1.0, 0.5, 4.0], [9.0, 9.0, 9.0]])
    wn = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    out = np.zeros_like(v)
    walls.continuity_velocity(v, vw, wn, 3, out)
    np.testing.assert_array_equal(out[0], [0.3, 0.1, 4.0])
    np.testing.assert_array_equal(out[1], [-1.0, 0.1, 0.2])
    np.testing.assert_array_equal(out[2], v[2])


def _drho(sim, v):
    s = sim.store
    s.v[s.ptype == FLUID] = v
    sim.fluid_rates()
    f = np.flatnonzero(s.ptype[: s.n_owned] == FLUID)
    return s.x[f], s.drho[f].copy()


def test_uniform_approach_doubles_the_compression_by_the_floor(tmp_path):
    """Water moving uniformly down at U: fluid pairs give exactly nothing (u_ij = 0), so drho comes
    from the walls alone. A floor at rest compresses with u_ij = -U; the mirrored ghost fluid comes
    up at +U (vw = -<v_f>), u_ij = -2U: twice the rate, for every particle whose wall neighbours
    are all floor-face particles. Uniform motion along the floor: nothing changes (the tangential
    part is the wall's own), away from the side faces."""
    gn, wall = tank_sim(tmp_path / "gn"), tank_sim(tmp_path / "w", continuity="wall")
    fl = tank_sim(tmp_path / "fl", continuity="floors")
    U = 0.5
    x, d_gn = _drho(gn, [0.0, -U])
    x2, d_w = _drho(wall, [0.0, -U])
    _, d_fl = _drho(fl, [0.0, -U])
    np.testing.assert_array_equal(x, x2)
    h = gn.h
    band = (x[:, 0] > 2 * h + DP) & (x[:, 0] < 0.4 - 2 * h - DP)  # no side wall or edge within 2h
    near = band & (x[:, 1] < 2 * h - DP / 2)  # within reach of the first wall row at -dp/2
    assert near.sum() >= 20 and (d_w[near] > 0).all()
    np.testing.assert_allclose(d_gn[near], 2.0 * d_w[near], rtol=1e-12)
    np.testing.assert_array_equal(d_fl[near], d_gn[near])  # floors: the same floor
    far = band & (x[:, 1] > 2 * h + DP)
    assert np.abs(d_gn[far]).max() < 1e-9 * np.abs(d_gn).max()
    # along the floor
    _, t_gn = _drho(gn, [U, 0.0])
    _, t_w = _drho(wall, [U, 0.0])
    np.testing.assert_array_equal(t_gn[band], t_w[band])
    # towards the right face: the same doubling there
    side = (x[:, 0] > 0.4 - 2 * h + DP / 2) & (x[:, 1] > 2 * h + DP) & (x[:, 1] < 0.3 - 2 * h)
    assert side.sum() > 0 and (t_w[side] > 0).all()
    np.testing.assert_allclose(t_gn[side], 2.0 * t_w[side], rtol=1e-12)
    _, t_fl = _drho(fl, [U, 0.0])
    np.testing.assert_array_equal(t_fl[side], t_w[side])  # floors: side faces keep the wall's velocity


@pytest.mark.parametrize("dim", [2, 3])
def test_continuity_and_divergence_share_the_face_velocity(tmp_path, dim):
    """With tank faces (and VEM, whose divergence comes from the same continuity velocity), no
    diffusion: drho_i/dt = -rho_i (div u)_i to the last bit, on a perturbed state; the faces change
    both (the control: the wall form gives another divergence near the floor)."""
    sims = [tank_sim(tmp_path / c, dim, continuity=c, fluid={"u_ref": 2.0, "diffusion": "none", "vem": True})
            for c in ("floors", "wall")]
    divs = []
    for sim in sims:
        s = sim.store
        rng = np.random.default_rng(5)
        f = s.ptype == FLUID
        s.v[f] = rng.normal(0.0, 0.3, (f.sum(), dim))
        s.rho[f] *= 1.0 + rng.normal(0.0, 0.005, f.sum())
        sim.fluid_rates()
        rows = np.flatnonzero(s.ptype[: s.n_owned] == FLUID)
        np.testing.assert_array_equal(s.drho[rows], -s.rho[rows] * sim._div[rows])
        divs.append((s.x[rows], sim._div[rows].copy()))
    x, d_gn = divs[0]
    _, d_w = divs[1]
    h = sims[0].h
    assert np.abs(d_gn - d_w)[x[:, -1] < h].max() > 1e-2 * np.abs(d_w).max()
    if dim == 2:  # (in 3D the y faces, 0.2 apart, are within reach of every particle)
        away = (x[:, 1] > 2 * h + DP) & (x[:, 0] > 2 * h + DP) & (x[:, 0] < 0.4 - 2 * h - DP)
        assert away.sum() > 20
        np.testing.assert_array_equal(d_gn[away], d_w[away])  # no face within reach


def test_free_slip_mirrors_the_normal_velocity_too(tmp_path):
    """With walls.slip = free_slip the viscous term skips walls, but the ghost velocity is still
    extrapolated (its normal part is the continuity's): the same doubling at the floor."""
    slip = {"tanks": [{"name": "tank", "lo": [0.0, 0.0], "hi": [0.4, 0.4]}], "slip": "free_slip"}
    fl = tank_sim(tmp_path / "fl", walls=dict(slip, continuity="floors"))
    wall = tank_sim(tmp_path / "w", walls=dict(slip, continuity="wall"))
    x, d_fl = _drho(fl, [0.0, -0.5])
    _, d_w = _drho(wall, [0.0, -0.5])
    h = fl.h
    near = (x[:, 0] > 2 * h + DP) & (x[:, 0] < 0.4 - 2 * h - DP) & (x[:, 1] < 2 * h - DP / 2)
    assert near.sum() >= 20 and (d_w[near] > 0).all()
    np.testing.assert_allclose(d_fl[near], 2.0 * d_w[near], rtol=1e-12)
