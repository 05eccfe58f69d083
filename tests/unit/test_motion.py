"""Prescribed rigid motion of wall groups (parsph.boundary.motion): rotations are rigid with
v = omega x r and a = alpha x r + omega x (omega x r); formula laws (the dam-break gate) give x, v, a
consistent to round-off; CSV laws (the rolling tank) reproduce the linear interpolation, their
velocity integrates back to it and their acceleration integrates back to the velocity's running
mean; start/until; the CSV loader's errors."""
import math
from pathlib import Path

import numpy as np
import pytest

from parsph.boundary.motion import Motion, MotionError, Series, load_series, rotation_matrix
from parsph.expr import compile_expr

REPO = Path(__file__).resolve().parents[2]
GATE = "-285.115*t**3 + 72.305*t**2 + 0.1463*t"


def data_file(name: str) -> Path:
    """A reference data file: the case copy (cases/reference) or the shared data folder."""
    for folder in (REPO / "cases" / "reference", REPO / "shared" / "data", REPO.parent / "shared" / "data"):
        if (folder / name).is_file():
            return folder / name
    pytest.skip(f"{name} not found under cases/reference or shared/data")


def gate(t):
    """h, h', h'' of the gate law (VALIDATION.md case 5)."""
    return (-285.115 * t ** 3 + 72.305 * t ** 2 + 0.1463 * t, -855.345 * t ** 2 + 144.61 * t + 0.1463,
            -1710.69 * t + 144.61)


def points(dim, n=40, seed=3):
    return np.random.default_rng(seed).uniform(-0.5, 0.8, size=(n, dim))


def state(motion, X0, t):
    x, v, a = np.empty_like(X0), np.empty_like(X0), np.empty_like(X0)
    motion.apply(X0, t, x, v, a)
    return x, v, a


def pair_distances(x):
    return np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)


def exact_double_integral(f, breaks, t0, t1, v0=0.0, x0=0.0):
    """Integrate a piecewise-constant f twice exactly from t0: on a partition holding all its
    breaks f is constant on each piece, so v and x are exact linear and quadratic pieces.
    Returns t -> (v(t), x(t)) for t in [t0, t1]."""
    b = np.unique(np.concatenate([[t0, t1], breaks[(breaks > t0) & (breaks < t1)]]))
    dt = np.diff(b)
    fk = f(0.5 * (b[1:] + b[:-1]))
    v = v0 + np.concatenate([[0.0], np.cumsum(fk * dt)])
    x = x0 + np.concatenate([[0.0], np.cumsum(v[:-1] * dt + 0.5 * fk * dt * dt)])

    def at(t):
        i = np.clip(np.searchsorted(b, t, side="right") - 1, 0, dt.size - 1)
        tau = t - b[i]
        return v[i] + fk[i] * tau, x[i] + v[i] * tau + 0.5 * fk[i] * tau * tau
    return at


def midpoints_closed(t):
    """Segment midpoints, closed by half a segment beyond each end (the breaks of A)."""
    h = np.diff(t)
    return np.concatenate([[t[0] - h[0] / 2], t[:-1] + h / 2, [t[-1] + h[-1] / 2]])


# ------------------------------------------------------------------------------ rotation kinematics


@pytest.mark.parametrize("dim", [2, 3])
def test_rotation_is_rigid_with_v_omega_cross_r(dim):
    c = np.array([0.3045, 0.0, 0.1][:dim])
    axis = (1.0, 2.0, 2.0) if dim == 3 else None
    m = Motion("rotation", dim, angle="0.7*sin(5*t) + 0.2*t**2", center=c, axis=axis, unit="rad")
    X0 = points(dim)
    d0 = pair_distances(X0)
    for t in (0.0, 0.13, 0.77, 2.4):
        x, v, a = state(m, X0, t)
        k = m.kinematics(t)
        np.testing.assert_allclose(pair_distances(x), d0, atol=1e-14)
        np.testing.assert_allclose(k.R @ k.R.T, np.eye(dim), atol=1e-15)
        assert np.linalg.det(k.R) == pytest.approx(1.0, abs=1e-14)
        r = x - c
        w = np.array([0, 0, k.omega]) if dim == 2 else k.omega
        wr = np.cross(np.broadcast_to(w, (len(r), 3)), np.pad(r, ((0, 0), (0, 3 - dim))))[:, :dim]
        np.testing.assert_allclose(v, wr, atol=1e-14)
        np.testing.assert_allclose((v * r).sum(axis=1), 0.0, atol=1e-14)  # rigid: v is normal to r
        th = 0.7 * math.sin(5 * t) + 0.2 * t * t
        assert k.theta == pytest.approx(th, rel=1e-15, abs=1e-16)
        np.testing.assert_allclose(k.R, rotation_matrix(th, None if dim == 2 else np.array(axis) / 3.0), atol=1e-15)


@pytest.mark.parametrize("dim", [2, 3])
def test_constant_omega_gives_pure_centripetal_acceleration(dim):
    omega = 2.5
    m = Motion("rotation", dim, angle=f"{omega}*t", center=[0.1] * dim, axis=(0, 0, 1) if dim == 3 else None)
    X0 = points(dim)
    for t in (0.0, 0.4, 1.3):
        x, v, a = state(m, X0, t)
        r = x - 0.1
        if dim == 3:
            r[:, 2] = 0.0  # distance from the axis
        np.testing.assert_allclose(a, -omega ** 2 * r, atol=1e-13)
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), omega * np.linalg.norm(r, axis=1), rtol=1e-13)
        assert m.kinematics(t).alpha == pytest.approx(0.0 if dim == 2 else np.zeros(3))


def test_rotation_sense_units_and_axis():
    p = np.array([[1.0, 0.0]])
    x = np.empty_like(p)
    Motion("rotation", 2, angle=90, center=(0, 0), unit="deg").apply(p, 0.0, x)
    np.testing.assert_allclose(x, [[0.0, 1.0]], atol=1e-15)  # counter-clockwise positive
    Motion("rotation", 2, angle=90, center=(0, 0), unit="deg", axis=(0, 0, -2)).apply(p, 0.0, x)
    np.testing.assert_allclose(x, [[0.0, -1.0]], atol=1e-15)
    q = np.array([[1.0, 0.0, 0.0]])
    y = np.empty_like(q)
    Motion("rotation", 3, angle="pi/2", center=(0, 0, 0), axis=(0, 0, 5)).apply(q, 0.0, y)
    np.testing.assert_allclose(y, [[0.0, 1.0, 0.0]], atol=1e-15)
    k = Motion("rotation", 2, angle="30*t", center=(0, 0), unit="deg").kinematics(1.0)
    assert k.omega == pytest.approx(math.radians(30)) and k.theta == pytest.approx(math.radians(30))


@pytest.mark.parametrize("dim", [2, 3])
def test_formula_rotation_x_v_a_are_consistent_by_central_differences(dim):
    m = Motion("rotation", dim, angle="4*sin(2*pi*t/1.214)", unit="deg", center=[0.3045, 0.0, 0.0][:dim],
               axis=(0, 1, 0) if dim == 3 else None)
    X0 = points(dim)
    d = 1e-5
    for t in (0.05, 0.5, 1.1):
        xm, vm, _ = state(m, X0, t - d)
        x0, v0, a0 = state(m, X0, t)
        xp, vp, _ = state(m, X0, t + d)
        np.testing.assert_allclose((xp - xm) / (2 * d), v0, atol=1e-9)  # O(d^2 |x'''|)
        np.testing.assert_allclose((xp - 2 * x0 + xm) / d ** 2, a0, atol=5e-5)  # round-off eps |x| / d^2
        np.testing.assert_allclose((vp - vm) / (2 * d), a0, atol=1e-8)


# ------------------------------------------------------------------------------ the dam-break gate


def test_gate_formula_matches_the_analytic_derivatives_of_the_polynomial():
    m = Motion("translation", 2, displacement=[0, GATE], until=0.15, name="gate")
    X0 = np.array([[0.2, 0.0], [0.202, 0.3]])
    for t in np.linspace(0.0, 0.15, 31):
        h, dh, ddh = gate(t)
        k = m.kinematics(t)
        np.testing.assert_allclose(k.d, [0.0, h], rtol=1e-14, atol=1e-16)
        np.testing.assert_allclose(k.d_dot, [0.0, dh], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(k.d_ddot, [0.0, ddh], rtol=1e-12, atol=1e-12)
        x, v, a = state(m, X0, t)
        np.testing.assert_allclose(x, X0 + [0.0, h], rtol=1e-15, atol=1e-16)
        np.testing.assert_allclose(v, [[0.0, dh]] * 2, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(a, [[0.0, ddh]] * 2, rtol=1e-12, atol=1e-12)
    # central differences of the applied positions (error d^2 h'''/6 = 2.9e-8 m/s at d = 1e-5)
    d = 1e-5
    for t in (0.01, 0.07, 0.14):
        xm, xp = state(m, X0, t - d)[0], state(m, X0, t + d)[0]
        assert (xp - xm)[0, 1] / (2 * d) == pytest.approx(gate(t)[1], abs=1e-7)


def test_gate_until_removes_it_and_freezes_the_pose():
    m = Motion("translation", 2, displacement=["0", GATE], until=0.15)
    assert m.active(0.0) and m.active(0.15) and not m.active(0.1500001)
    k = m.kinematics(0.3)
    np.testing.assert_allclose(k.d, [0.0, gate(0.15)[0]], rtol=1e-14)
    assert not k.d_dot.any() and not k.d_ddot.any()
    assert Motion("translation", 2, displacement=[0, 0]).active(1e9)


def test_start_holds_the_tau_zero_pose_at_rest_then_shifts_the_clock():
    m = Motion("translation", 2, displacement=["0.1 + t", "t**2"], start=0.5)
    k = m.kinematics(0.2)
    np.testing.assert_allclose(k.d, [0.1, 0.0])
    assert not k.d_dot.any() and not k.d_ddot.any()
    k = m.kinematics(0.8)  # tau = 0.3
    np.testing.assert_allclose(k.d, [0.4, 0.09])
    np.testing.assert_allclose(k.d_dot, [1.0, 0.6])
    np.testing.assert_allclose(k.d_ddot, [0.0, 2.0])


def test_gate_csv_equals_the_polynomial_and_its_rates_follow_the_definitions():
    s = load_series(data_file("dambreak_gate_lift.csv"), 0, 1)  # tab separated, no header
    assert s.t.size == 101 and s.t[0] == 0.0 and s.t[-1] == 0.15 and s.window is None
    np.testing.assert_allclose(s.y, gate(s.t)[0], rtol=0, atol=1e-13)
    mid = 0.5 * (s.t[1:] + s.t[:-1])
    h = np.diff(s.t)
    # slope of a cubic's chord = its derivative at the midpoint + h^2 h'''/24
    np.testing.assert_allclose(s.velocity(mid), gate(mid)[1], atol=(1.5e-3) ** 2 / 24 * 1710.69 * 1.01)
    # at interior nodes A is the second difference, exact for a cubic; over the half-segments
    # beside the node the true h'' moves by at most |h'''| h / 2
    nodes = s.t[1:-1]
    np.testing.assert_allclose(s.acceleration(nodes), gate(nodes)[2], rtol=1e-8, atol=1e-6)
    tt = np.linspace(0.001, 0.149, 997)
    assert np.abs(s.acceleration(tt) - gate(tt)[2]).max() <= 1710.69 * h.max() / 2 * 1.01
    m = Motion("translation", 2, displacement=[0.0, s], until=0.15)
    np.testing.assert_allclose(m.kinematics(0.0753).d[1], np.interp(0.0753, s.t, s.y), rtol=1e-15)


# ------------------------------------------------------------------------------ the rolling tank


def rolling_tank():
    return load_series(data_file("rolling_tank_roll_angle.csv"), 0, 1)


def tank_outline(n=60):
    """Points on the walls of the 0.609 x 0.3445 m tank (VALIDATION.md case 3)."""
    s = np.linspace(0, 1, n)
    L, H = 0.609, 0.3445
    return np.concatenate([np.stack([s * L, 0 * s], 1), np.stack([0 * s, s * H], 1),
                           np.stack([0 * s + L, s * H], 1), np.stack([s * L, 0 * s + H], 1)])


def test_rolling_tank_csv_positions_are_the_linear_interpolation():
    s = rolling_tank()
    assert s.t.size == 499 and s.t[0] == pytest.approx(0.011045301269) and s.t[-1] == pytest.approx(4.9862958296)
    m = Motion("rotation", 2, angle=s, unit="deg", center=(0.3045, 0.0), name="tank")
    X0 = tank_outline()
    for t in (0.0, 0.005, 0.5, 1.2345, 3.0, 4.99, 5.0):
        x, v, a = state(m, X0, t)
        th = math.radians(np.interp(t, s.t, s.y))
        np.testing.assert_allclose(x, (0.3045, 0.0) + (X0 - (0.3045, 0.0)) @ rotation_matrix(th).T, atol=1e-15)
    # before the data: the first sample's angle (0.0194 deg, not zero) at rest
    k = m.kinematics(0.0)
    assert k.theta == pytest.approx(math.radians(s.y[0])) and k.omega == 0.0


def test_rolling_tank_velocity_is_the_segment_slope_and_integrates_back_to_the_position():
    s = rolling_tank()
    m = Motion("rotation", 2, angle=s, unit="deg", center=(0.3045, 0.0))
    X0 = tank_outline(8)
    # inside a segment x is linear in theta: central differences give v to round-off
    d = 1e-6
    for k in (3, 100, 250, 497):
        t = 0.5 * (s.t[k] + s.t[k + 1])
        xm, xp = state(m, X0, t - d)[0], state(m, X0, t + d)[0]
        np.testing.assert_allclose((xp - xm) / (2 * d), state(m, X0, t)[1], rtol=1e-5, atol=1e-9)
        assert m.kinematics(t).omega == pytest.approx(math.radians(s.slope[k]), rel=1e-14)
    assert s.velocity(s.t[10]) == s.slope[10]  # right-continuous at nodes
    assert s.velocity(s.t[-1]) == 0.0 and s.velocity(s.t[0] - 1e-9) == 0.0
    # a solver-like step that ignores the nodes (midpoint rule, dt = 1e-4 s): the integrated angle
    # stays within 2e-4 deg of the interpolant; the interpolant itself is uncertain by
    # max|slope change| h / 8 = 0.0115 deg (the corner rounding at its nodes)
    dt = 1e-4
    tm = np.arange(0.0, 5.0, dt)
    theta = s.y[0] + np.concatenate([[0.0], np.cumsum(s.velocity(tm + dt / 2)) * dt])
    err = np.abs(theta - s.value(np.append(tm, 5.0))).max()
    resolution = np.abs(np.diff(s.slope)).max() * 0.01 / 8
    assert err < 2e-4 < resolution


def test_rolling_tank_acceleration_integrates_to_the_midpoint_slopes_and_back_to_the_position():
    s = rolling_tank()
    assert s.window is None
    m = midpoints_closed(s.t)
    slopes = np.concatenate([[0.0], s.slope, [0.0]])
    ds = np.diff(slopes)  # slope change at each node, the hold beyond the ends included
    integral = exact_double_integral(s.acceleration, m, -0.1, 5.1, 0.0, s.y[0])
    tt = np.unique(np.concatenate([np.linspace(-0.1, 5.1, 52001), s.t, m]))
    v, x = integral(tt)
    # integrated once: the slopes interpolated between segment midpoints, each slope at its midpoint
    np.testing.assert_allclose(v, s.midpoint_velocity(tt), atol=1e-10)
    np.testing.assert_allclose(integral(m[1:-1])[0], s.slope, atol=1e-10)
    dv = np.abs(v - s.velocity(tt))
    assert dv.max() <= np.abs(ds).max() * 0.5 + 1e-9  # half the largest slope change (10.7 deg/s, the end stop)
    assert integral(5.1)[0] == pytest.approx(0.0, abs=1e-10)  # the velocity jumps balance: zero impulse
    # A times the node's half-segments is its slope change
    np.testing.assert_allclose(s.acceleration(s.t[1:-1]) * 0.5 * (s.t[2:] - s.t[:-2]), ds[1:-1], atol=1e-9)
    # integrated twice: within max|slope change| h / 8 of the interpolant (the rounding of the
    # polyline's corners, the data's own resolution), plus the lasting offset a change of step
    # leaves, |s_k - s_{k-1}| |h_{k-1} - h_k| / 4 (1.3e-5 deg after the first, uneven, samples)
    err = np.abs(x - s.value(tt))
    h = np.diff(s.t)
    offset = (np.abs(ds[1:-1]) * np.abs(np.diff(h))).sum() / 4
    inside = tt < 4.97
    assert err[inside].max() <= np.abs(ds[:-2]).max() * 0.01 / 8 + offset  # 0.0051 deg
    assert err.max() <= np.abs(ds).max() * 0.01 / 8 + offset  # 0.014 deg, at the end stop (4.98 s)


def test_wider_window_filters_the_measured_noise():
    s = rolling_tank()
    s5 = load_series(data_file("rolling_tank_roll_angle.csv"), 0, 1, window=0.05)
    tt = np.linspace(1.0, 4.9, 20001)
    rms = [np.sqrt(np.mean(x.acceleration(tt) ** 2)) for x in (s, s5)]
    omega = 2 * math.pi / 1.214
    physical = omega ** 2 * 3.94 / math.sqrt(2)  # rms of a 3.94 deg sine at 1.214 s: 74.6 deg/s^2
    assert rms[0] > 1.5 * physical and rms[1] < 1.15 * physical


# ------------------------------------------------------------------------------ the CSV loader


def write(tmp_path, text, name="s.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_load_series_headers_delimiters_comments_and_base_dir(tmp_path):
    text = "# provenance line\ntime [s]; angle [deg]; note\n0; 0; a\n\n0.5; 1.5; b\n1; 2; c\n"
    write(tmp_path, text)
    s = load_series("s.csv", "time [s]", "Angle [deg]", base_dir=tmp_path)  # case-insensitive fallback
    np.testing.assert_array_equal(s.y, [0.0, 1.5, 2.0])
    assert load_series(tmp_path / "s.csv", 0, 1).y[1] == 1.5
    write(tmp_path, "0 1\n1 3\n2 4\n", "w.txt")  # whitespace separated, headerless
    w = load_series("w.txt", "0", 1, base_dir=tmp_path)
    assert w.value(0.5) == 2.0 and w.velocity(0.5) == 2.0 and w.velocity(1.5) == 1.0
    assert w.acceleration(1.0) == pytest.approx(-1.0)  # slope change -1 spread over W = 1 s


def test_load_series_text_columns_are_not_a_header_and_series_checks_its_samples(tmp_path):
    write(tmp_path, "0,0,start\n1,2,stop\n")  # a notes column, no header
    s = load_series(tmp_path / "s.csv", 0, 1)
    assert s.t.tolist() == [0.0, 1.0] and s.velocity(0.5) == 2.0
    write(tmp_path, "0,5;1,5\n1,0;2,0\n", "eu.csv")  # decimal commas: ';' wins, the value is reported
    with pytest.raises(MotionError, match=r"line 1: time '0,5' \(column 0\) is not a number"):
        load_series(tmp_path / "eu.csv", 0, 1)
    with pytest.raises(MotionError, match="time must increase strictly, but sample 2"):
        Series([0.0, 1.0, 1.0], [0, 1, 2], name="x")
    with pytest.raises(MotionError, match="window must be > 0"):
        Series([0.0, 1.0], [0, 1], window=0.0)


def test_load_series_missing_file_names_the_resolved_path(tmp_path):
    with pytest.raises(MotionError) as info:
        load_series("data/roll.csv", 0, 1, base_dir=tmp_path)
    msg = str(info.value)
    assert "not found" in msg and str(tmp_path / "data" / "roll.csv") in msg and "relative to" in msg
    with pytest.raises(MotionError, match="is a folder"):
        load_series(tmp_path, 0, 1)


def test_load_series_column_errors_list_the_columns(tmp_path):
    write(tmp_path, "time,angle\n0,0\n1,1\n")
    with pytest.raises(MotionError, match=r"no column 'theta'; available columns: 'time', 'angle'"):
        load_series(tmp_path / "s.csv", "time", "theta")
    with pytest.raises(MotionError, match=r"column index 5 out of range 0\.\.1"):
        load_series(tmp_path / "s.csv", 0, 5)
    write(tmp_path, "0,0\n1,1\n", "h.csv")
    with pytest.raises(MotionError, match=r"no header row, so choose columns by 0-based index: 0\.\.1"):
        load_series(tmp_path / "h.csv", "time", 1)


@pytest.mark.parametrize("text,needle", [
    ("t,y\n0,0\n1,1\n0.5,2\n", "line 4: time 0.5 does not increase after 1 (line 3)"),
    ("t,y\n0,0\n1,1\n1,2\n", "line 4: time 1 does not increase"),
    ("t,y\n0,0\n1,abc\n", "line 3: value 'abc' (column 1) is not a number"),
    ("0,0\n1,nan\n", "line 2: value 'nan' (column 1) is not finite"),
    ("t,y\n0,0\n1\n", "line 3: 1 field(s), need at least 2"),
    ("t,y\n0,0\n", "need at least two data rows"),
    ("# only a comment\n", "no data rows"),
])
def test_load_series_value_errors_give_the_line(tmp_path, text, needle):
    p = write(tmp_path, text)
    with pytest.raises(MotionError) as info:
        load_series(p, 0, 1)
    assert needle in str(info.value) and str(p) in str(info.value)


# ------------------------------------------------------------------------------ construction errors


@pytest.mark.parametrize("kw,needle", [
    (dict(kind="spin", dim=2), "kind must be 'translation' or 'rotation'"),
    (dict(kind="rotation", dim=2, angle="t"), "door.center: need 2 components"),
    (dict(kind="rotation", dim=3, angle="t", center=(0, 0, 0)), "door.axis: a 3D rotation needs an axis"),
    (dict(kind="rotation", dim=2, angle="t", center=(0, 0), axis=(1, 0, 0)), "out-of-plane axis"),
    (dict(kind="rotation", dim=2, angle="t", center=(0, 0), unit="grad"), "door.unit"),
    (dict(kind="rotation", dim=2, angle="sin(tt)", center=(0, 0)), "door.angle: 'sin(tt)': unknown name 'tt'"),
    (dict(kind="translation", dim=2, displacement=["t"]), "door.displacement: need 2 laws"),
    (dict(kind="translation", dim=2, displacement=["t", "x"]), "door.displacement[1]: 'x': unknown name 'x'"),
    (dict(kind="translation", dim=2, displacement=[0, 0], start=1.0, until=0.5), "door.until"),
])
def test_motion_parameter_errors_name_the_parameter(kw, needle):
    with pytest.raises(MotionError) as info:
        Motion(name="door", **kw)
    assert needle in str(info.value)


def test_non_finite_law_is_reported_with_the_time():
    m = Motion("translation", 2, displacement=["0", "log(t - 1)"], name="door")
    with pytest.raises(MotionError, match=r"door: the motion law has no finite value at t = 0\.5"):
        m.kinematics(0.5)
    m2 = Motion("rotation", 2, angle=compile_expr("t"), center=(0, 0))
    assert m2.kinematics(1.0).omega == 1.0
