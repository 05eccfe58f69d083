"""parsph-post fields (field images of several runs side by side) and the structure plots of
parsph-post plot (tip displacement against the analytical curve, energy and angular-momentum
histories), on synthetic run directories written straight from postproc/FORMAT.md."""

import math
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_post_synthetic as syn  # noqa: E402

from parsph_post import Run, plots  # noqa: E402
from parsph_post.cli import main  # noqa: E402
from parsph_post.criteria import check_criteria  # noqa: E402
from parsph_post.fields import (FieldSpec, collect, field_figure, model_label, parse_field,  # noqa: E402
                                run_title)
from parsph_post.reader import PostError  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"
T0 = 0.2541      # cantilever period [s]
A0 = 0.02306     # cantilever first-peak amplitude [m]
TIMES = (0.0, 0.1, 0.2, 0.3)


def _solid(t: float, scale: float, dp: float = 0.1) -> dict:
    """A 4 x 4 square of solid particles rotated by angle t, vonmises = scale * (1 + t) * (gid + 1),
    stress[i, j] = scale * (10 i + j + t) * (gid + 1)."""
    X = syn.lattice((-0.2, -0.2), (0.2, 0.2), dp)
    n = X.shape[0]
    c, s = math.cos(t), math.sin(t)
    x = X @ np.array([[c, s], [-s, c]])
    gid = np.arange(100, 100 + n, dtype=np.int64)
    k = (np.arange(n) + 1.0)
    stress = np.empty((n, 2, 2))
    for i in range(2):
        for j in range(2):
            stress[:, i, j] = scale * (10 * i + j + t) * k
    return {"gid": gid, "x": x, "X": X, "v": np.zeros((n, 2)) + [3.0, 4.0], "m": np.full(n, 1.0),
            "vonmises": scale * (1.0 + t) * k, "stress": stress, "herr": np.full(n, t)}


def _structure_run(root: Path, scale: float, preset: str = "enhanced", times=TIMES, **overrides) -> Path:
    struct = {"name": "square", "preset": preset, "gradient": None, "hourglass": None, "riemann": None}
    struct.update(overrides)
    config = {"case": {"name": "square_case"}, "structures": [struct]}
    run = syn.write_run(root, [(t, {"solid": _solid(t, scale)}) for t in times], config=config)
    for p in sorted((run / "snapshots").iterdir()):
        with h5py.File(p, "r+") as f:
            for name in ("vonmises", "stress"):
                f[f"sets/solid/{name}"].attrs["unit"] = "Pa"
    return run


@pytest.fixture
def two_runs(tmp_path):
    return (_structure_run(tmp_path / "orig", 3.0, preset="original"),
            _structure_run(tmp_path / "enh", 1.0, preset="enhanced"))


# ------------------------------------------------------------------ field requests

def test_parse_field_forms():
    shapes = {"vonmises": (16,), "stress": (16, 2, 2), "v": (16, 2), "my_xy": (16,)}
    assert parse_field("vonmises", shapes) == FieldSpec("vonmises", (), False, "vonmises")
    for text in ("stress_xy", "stress[0,1]", "stress[0][1]", "stress[x,y]", " stress[0, 1] "):
        fs = parse_field(text, shapes)
        assert (fs.name, fs.component, fs.magnitude) == ("stress", (0, 1), False), text
    assert parse_field("stress_yx", shapes).component == (1, 0)
    assert parse_field("v_y", shapes).component == (1,) and parse_field("v[1]", shapes).component == (1,)
    assert parse_field("v_mag", shapes).magnitude and parse_field("|v|", shapes).magnitude
    # a dataset whose name looks like a component is taken as it is
    assert parse_field("my_xy", shapes) == FieldSpec("my_xy", (), False, "my_xy")


def test_parse_field_errors_list_the_available_fields():
    shapes = {"vonmises": (16,), "stress": (16, 2, 2), "v": (16, 2)}
    with pytest.raises(PostError) as exc:
        parse_field("pressure", shapes)
    msg = str(exc.value)
    assert "no field 'pressure'" in msg
    assert "vonmises" in msg and "stress (tensor: stress_xx, stress_xy, stress_yx, stress_yy)" in msg
    assert "v (vector: v_x, v_y, v_mag)" in msg
    with pytest.raises(PostError, match="'stress' is a tensor .*choose a component"):
        parse_field("stress", shapes)
    with pytest.raises(PostError, match="index 2 out of range"):
        parse_field("stress[0,2]", shapes)
    with pytest.raises(PostError, match="1 index"):
        parse_field("stress[0]", shapes)
    with pytest.raises(PostError, match="magnitude needs a vector"):
        parse_field("|stress|", shapes)
    with pytest.raises(PostError, match="bad index"):
        parse_field("stress[a,b]", shapes)


def test_model_label_from_preset_and_switches():
    s = {"name": "sq", "preset": "enhanced", "gradient": None, "hourglass": None, "riemann": None}
    assert model_label({"structures": [s]}) == "enhanced: F2nd, DHGC, RS"
    assert model_label({"structures": [dict(s, preset="original")]}) == "original: F1st, no HG, no RS"
    assert (model_label({"structures": [dict(s, hourglass={"kind": "constant", "alpha": 5.0})]})
            == "enhanced*: F2nd, HG constant alpha=5, RS")
    assert model_label({"structures": [dict(s, preset="original", gradient="f2nd", riemann=True)]}) \
        == "original*: F2nd, no HG, RS"
    assert model_label({"case": {"name": "dambreak"}}) == ""


# ------------------------------------------------------------------ fields figure

def test_fields_figure_shares_one_colour_scale_per_row(two_runs, tmp_path):
    runs = [Run(p) for p in two_runs]
    out = tmp_path / "fig.png"
    fig = field_figure(runs, out, spec="vonmises", times=[0.1, 0.3])
    assert out.read_bytes()[:8] == PNG and fig.path == out
    assert fig.unit == "Pa" and fig.scale == "row" and fig.warnings == []
    assert [row.requested for row in fig.rows] == [0.1, 0.3]
    n = 16
    for row, t in zip(fig.rows, (0.1, 0.3)):
        assert [p.time for p in row.panels] == [t, t]
        # run 0 (scale 3) holds the largest value, run 1 (scale 1) the smallest
        assert row.vmin == pytest.approx(1.0 * (1 + t) * 1)
        assert row.vmax == pytest.approx(3.0 * (1 + t) * n)
        every = np.concatenate([p.values for p in row.panels])
        assert (row.vmin, row.vmax) == (every.min(), every.max())
        assert row.panels[1].vmax < row.vmax  # the second run alone would have a smaller range
    titles = [p.title for p in fig.rows[0].panels]
    assert titles == ["square_case\noriginal: F1st, no HG, no RS", "square_case\nenhanced: F2nd, DHGC, RS"]
    assert run_title(runs[0]) == titles[0]


def test_fields_scale_all_and_fixed_limits(two_runs, tmp_path):
    runs = [Run(p) for p in two_runs]
    fig = collect(runs, "vonmises", [0.1, 0.3], scale="all")
    every = np.concatenate([p.values for row in fig.rows for p in row.panels])
    assert all((row.vmin, row.vmax) == (every.min(), every.max()) for row in fig.rows)
    fig = field_figure(runs, tmp_path / "f.png", times=[0.2], limits=(0.0, 10.0))
    assert (fig.rows[0].vmin, fig.rows[0].vmax) == (0.0, 10.0) and fig.scale == "fixed"
    with pytest.raises(PostError, match="lo < hi"):
        field_figure(runs, tmp_path / "g.png", times=[0.2], limits=(1.0, 1.0))


def test_fields_tensor_component_and_vector_magnitude(two_runs, tmp_path):
    runs = [Run(p) for p in two_runs]
    fig = field_figure(runs, tmp_path / "xy.png", spec="stress[0,1]", times=[0.2])
    k = np.arange(16) + 1.0
    assert np.allclose(fig.rows[0].panels[0].values, 3.0 * (1 + 0.2) * k)
    assert np.allclose(fig.rows[0].panels[1].values, 1.0 * (1 + 0.2) * k)
    assert fig.rows[0].vmax == pytest.approx(3.0 * 1.2 * 16) and fig.unit == "Pa"
    fig_yx = collect(runs, "stress_yx", [0.2])
    assert np.allclose(fig_yx.rows[0].panels[1].values, (10 + 0.2) * k)
    fig_v = collect(runs, "v_mag", [0.0])
    assert np.allclose(fig_v.rows[0].panels[0].values, 5.0) and fig_v.unit == "m/s"


def test_fields_nearest_snapshot(two_runs):
    run = Run(two_runs[0])
    fig = collect([run], "vonmises", [0.14, 0.16, 0.15, -1.0, 0.3, 0.29])
    got = [(p.snapshot, p.time) for row in fig.rows for p in row.panels]
    assert got == [(1, 0.1), (2, 0.2), (1, 0.1), (0, 0.0), (3, 0.3), (3, 0.3)]  # tie: the earlier one
    assert np.allclose(fig.rows[1].panels[0].values, 3.0 * 1.2 * (np.arange(16) + 1))
    assert len(fig.warnings) == 1 and "no snapshot near t = -1 s" in fig.warnings[0]
    # the last snapshot time of the run that ends first by default
    short = _structure_run(two_runs[0].parent / "short", 1.0, times=(0.0, 0.1))
    fig = collect([run, Run(short)], "vonmises")
    assert [p.time for p in fig.rows[0].panels] == [0.1, 0.1]


def test_fields_cli(two_runs, tmp_path, capsys):
    out = tmp_path / "cmp.png"
    assert main(["fields", *map(str, two_runs), "--field", "stress_xy", "--times", "0.1", "0.3",
                 "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert out.read_bytes()[:8] == PNG
    # default field vonmises, default output DIR1/plots/fields_vonmises.png
    assert main(["fields", str(two_runs[0]), "--times", "0.2", "--scale", "all", "--label", "A"]) == 0
    default = two_runs[0] / "plots" / "fields_vonmises.png"
    assert capsys.readouterr().out.strip() == str(default) and default.read_bytes()[:8] == PNG


def test_fields_cli_errors_exit_2_without_traceback(two_runs, tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "parsph_post.cli", "fields", *args], capture_output=True,
                              text=True, timeout=120)

    proc = cli(*map(str, two_runs), "--field", "nope", "--out", str(tmp_path / "x.png"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1
    assert "no field 'nope'" in proc.stderr and "vonmises" in proc.stderr and "stress_xy" in proc.stderr
    proc = cli(str(two_runs[0]), "--field", "stress")
    assert proc.returncode == 2 and "choose a component" in proc.stderr and "Traceback" not in proc.stderr
    proc = cli(str(two_runs[0]), str(tmp_path / "missing"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "run directory not found" in proc.stderr and "missing" in proc.stderr
    proc = cli(str(two_runs[0]), "--set", "fluid")
    assert proc.returncode == 2 and "no particle set 'fluid' (sets: solid)" in proc.stderr
    proc = cli(str(two_runs[0]), "--label", "a", "b")
    assert proc.returncode == 2 and "2 labels for 1 runs" in proc.stderr
    proc = cli(str(two_runs[0]), "--cmap", "no_such_map")
    assert proc.returncode == 2 and "unknown colour map 'no_such_map'" in proc.stderr
    assert "Traceback" not in proc.stderr
    empty = syn.write_run(tmp_path / "empty", [])
    proc = cli(str(empty))
    assert proc.returncode == 2 and "has no snapshots" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.png").exists()


# ------------------------------------------------------------------ analytical tip displacement

def _csv(cols: dict) -> str:
    names = list(cols)
    rows = [",".join(names)]
    for i in range(len(cols[names[0]])):
        rows.append(",".join("%.17g" % float(cols[c][i]) for c in names))
    return "\n".join(rows) + "\n"


def _cantilever(tmp_path, sign=1.0, crits=None, name="cant"):
    t = np.linspace(0.0, 3 * T0, 400)
    om = 2 * math.pi / (1.02 * T0)  # the "run" oscillates 2 % slower than theory
    diag = {"step": np.arange(t.size), "time": t, "tip_x": np.full(t.size, 0.2),
            "tip_y": 0.001 + sign * 0.98 * A0 * np.sin(om * t),
            "solid_kinetic_energy": 10.0 * np.cos(om * t) ** 2,
            "strain_energy": 10.0 * np.sin(om * t) ** 2 - 0.01 * t,
            "angular_momentum": 2.0 * np.cos(om * t)}
    if crits is None:
        crits = [{"name": "period", "kind": "oscillation_period", "column": "tip_y", "period": T0, "tolerance": 0.03},
                 {"name": "first peak", "kind": "oscillation_amplitude", "column": "tip_y", "amplitude": A0,
                  "tolerance": 0.05},
                 {"name": "decay", "kind": "amplitude_decay", "column": "tip_y", "periods": 2, "tolerance": 0.05}]
    config = {"case": {"name": "cantilever"}, "report": {"criteria": crits}}
    return syn.write_run(tmp_path / name, [], config=config, diagnostics=_csv(diag)), diag


def test_analytical_curves_need_amplitude_and_period(tmp_path):
    run, _ = _cantilever(tmp_path)
    checked = check_criteria(Run(run).config["report"]["criteria"])
    assert plots.analytical_curves(checked) == {"tip_y": (A0, T0)}
    only = check_criteria([{"name": "p", "kind": "oscillation_period", "column": "tip_y", "period": T0,
                            "tolerance": 0.03},
                           {"name": "a", "kind": "oscillation_amplitude", "column": "other_y", "amplitude": A0,
                            "tolerance": 0.05}])
    assert plots.analytical_curves(only) == {}


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_analytical_series_values(tmp_path, sign):
    run, diag = _cantilever(tmp_path, sign)
    s = plots.analytical_series(Run(run), "tip_y", A0, T0)
    d, ana = s.lines
    assert d.label == "d (tip_y)" and ana.label == "analytical"
    assert np.allclose(d.x, diag["time"]) and np.allclose(d.y, diag["tip_y"] - diag["tip_y"][0])
    assert ana.x[0] == 0.0 and ana.x[-1] == pytest.approx(3 * T0)
    assert np.allclose(ana.y, sign * A0 * np.sin(2 * math.pi * ana.x / T0), atol=1e-15)
    assert ana.y[0] == 0.0
    assert ana.x.size >= 40 * 3  # at least 40 points per period
    k = np.argmin(np.abs(ana.x - T0 / 4))
    assert ana.y[k] == pytest.approx(sign * A0, rel=1e-3)


def test_plot_run_overlays_the_analytical_curve(tmp_path, monkeypatch, capsys):
    drawn = {}
    real = plots.plot_series

    def spy(series, path):
        drawn[Path(path).name] = series
        return real(series, path)

    monkeypatch.setattr(plots, "plot_series", spy)
    run, _ = _cantilever(tmp_path)
    assert main(["plot", str(run)]) == 0
    printed = [Path(p).name for p in capsys.readouterr().out.split()]
    assert printed == ["period.png", "first_peak.png", "decay.png", "tip_y_vs_analytical.png",
                       "diagnostics.png", "energy_momentum.png"]
    for name in printed:
        assert (run / "plots" / name).read_bytes()[:8] == PNG
    for name in ("period.png", "first_peak.png", "decay.png", "tip_y_vs_analytical.png"):
        ana = [ln for ln in drawn[name].lines if ln.label == "analytical"]
        assert len(ana) == 1, name
        assert np.allclose(ana[0].y, A0 * np.sin(2 * math.pi * (ana[0].x - ana[0].x[0]) / T0), atol=1e-15)
    # no analytical curve without both criteria on the column
    drawn.clear()
    run2, _ = _cantilever(tmp_path, crits=[{"name": "first peak", "kind": "oscillation_amplitude",
                                            "column": "tip_y", "amplitude": A0, "tolerance": 0.05}], name="c2")
    assert main(["plot", str(run2)]) == 0
    assert "tip_y_vs_analytical.png" not in capsys.readouterr().out
    assert not any(ln.label == "analytical" for ln in drawn["first_peak.png"].lines)


# ------------------------------------------------------------------ energy and angular momentum

def test_structure_series_energy_and_angular_momentum(tmp_path):
    run, diag = _cantilever(tmp_path)
    energy, momentum = plots.structure_series(Run(run))
    ke, strain, total = energy.lines
    assert (ke.label, strain.label) == ("solid_kinetic_energy", "strain_energy")
    assert np.allclose(ke.y, diag["solid_kinetic_energy"]) and np.allclose(strain.y, diag["strain_energy"])
    expect = diag["solid_kinetic_energy"] + diag["strain_energy"]
    assert np.allclose(total.y, expect) and np.allclose(total.x, diag["time"])
    rel = np.max(np.abs(expect - expect[0])) / expect[0]
    assert total.label.startswith("solid_kinetic_energy + strain_energy") and f"{rel:.3%}" in total.label
    (h,) = momentum.lines
    assert np.allclose(h.y, diag["angular_momentum"]) and h.label.startswith("angular_momentum")
    path = plots.plot_panels([energy, momentum], tmp_path / "em.png")
    assert path.read_bytes()[:8] == PNG


def test_structure_series_empty_for_fluid_diagnostics(tmp_path):
    run = syn.write_run(tmp_path / "fluid", [], diagnostics="step,time,kinetic_energy,potential_energy,max_speed\n"
                                                             "0,0.0,0.0,10.0,0.0\n10,0.01,1.0,9.0,0.5\n")
    assert plots.structure_series(Run(run)) == []
    only_h = syn.write_run(tmp_path / "h", [], diagnostics="step,time,angular_momentum\n0,0.0,5.0\n1,0.1,5.0\n")
    (panel,) = plots.structure_series(Run(only_h))
    assert "0.000%" in panel.lines[0].label
