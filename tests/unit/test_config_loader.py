"""Tests of the strict case loader (parsph.config.load) against a toy schema."""
from __future__ import annotations

import dataclasses
import os
import pickle
from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np
import pytest
import yaml

from parsph.config import (ConfigError, apply_overrides, defaults_yaml, dump_yaml, from_mapping, load_case,
                           param, to_mapping)

# ------------------------------------------------------------------------------- toy schema


@dataclass(frozen=True)
class Info:
    name: str = param("toy", help="case name of the toy")
    note: str = param("", help="free text note")


@dataclass(frozen=True)
class Fluid:
    rho0: float = param(1000.0, unit="kg/m^3", min=0.0, min_exclusive=True, help="reference density")
    viscosity: float = param(1.0e-6, unit="m^2/s", min=0.0, help="kinematic viscosity")
    model: Literal["laminar", "artificial"] = param("laminar", help="viscosity model")
    sound_speed: Optional[float] = param(None, unit="m/s", min=0.0, min_exclusive=True, help="sound speed")
    alpha: float = param(0.1, min=0.0, max=1.0, help="artificial viscosity coefficient")

    def check(self):
        if self.model == "artificial" and self.sound_speed is None:
            return [("sound_speed", "is needed with model 'artificial'")]
        return []


@dataclass(frozen=True)
class Block:
    name: str = param("block", help="block label")
    lo: tuple[float, ...] = param(required=True, example=(0.0, 0.0), length=2, unit="m", help="lower corner")
    hi: tuple[float, ...] = param(required=True, example=(1.0, 1.0), length=2, unit="m", help="upper corner")
    layers: int = param(1, min=1, help="particle layers")

    def check(self):
        if any(h <= lo for lo, h in zip(self.lo, self.hi)):
            return [("hi", "must be larger than lo in every component")]
        return []


@dataclass(frozen=True)
class Probe:
    at: tuple[float, float] = param((0.5, 0.5), help="probe position")
    every: int = param(10, min=1, help="steps between probe samples")


@dataclass(frozen=True)
class Output:
    fields: tuple[str, ...] = param(("x", "p"), choices=("x", "v", "p", "rho"), help="snapshot fields")
    every: int = param(10, min=1, help="steps between snapshots")
    dir: str | None = param(None, help="output folder")


@dataclass(frozen=True)
class Report:
    mesh_file: Optional[str] = param(None, path=True, help="mesh file read by the report")
    criteria: tuple[dict, ...] = param((), help="pass criteria (opaque mappings)")


@dataclass(frozen=True)
class Toy:
    info: Info = param(factory=Info, help="identification")
    dim: int = param(2, choices=(2, 3), help="spatial dimension")
    gravity: tuple[float, ...] = param((0.0, -9.81), unit="m/s^2", help="gravity vector")
    fluid: Fluid = param(Fluid(), help="fluid properties")
    blocks: tuple[Block, ...] = param((), help="fluid blocks")
    probe: Optional[Probe] = param(None, help="optional probe")
    output: Output = param(factory=Output, help="output settings")
    report: Report = param(factory=Report, help="report settings")
    extra: dict = param(factory=dict, help="opaque extra settings")

    def check(self):
        errs = []
        if len(self.gravity) != self.dim:
            errs.append(("gravity", f"expected {self.dim} components, got {len(self.gravity)}"))
        seen = set()
        for k, b in enumerate(self.blocks):
            if b.name in seen:
                errs.append((f"blocks[{k}].name", f"duplicate block name '{b.name}'"))
            seen.add(b.name)
        return errs


def errors_of(mapping, **kw) -> list[str]:
    with pytest.raises(ConfigError) as ei:
        from_mapping(Toy, mapping, **kw)
    return ei.value.errors


def write(tmp_path, text, name="case.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


# ------------------------------------------------------------------------------------ tests


def test_defaults_from_empty_mapping():
    for raw in ({}, None):
        toy = from_mapping(Toy, raw)
        assert toy.info == Info()
        assert toy.fluid == Fluid()
        assert toy.dim == 2 and toy.gravity == (0.0, -9.81) and toy.blocks == ()
        assert toy.probe is None and toy.output.fields == ("x", "p") and toy.extra == {}
    # 'section:' with nothing under it means all defaults
    assert from_mapping(Toy, {"fluid": None}).fluid == Fluid()


def test_unknown_key_with_suggestion_and_valid_keys():
    errs = errors_of({"fluid": {"viscositty": 1e-6}, "blokcs": [], "output": {"zzz": 1}})
    assert "fluid.viscositty: unknown key; did you mean 'viscosity'?" in errs
    assert "blokcs: unknown key; did you mean 'blocks'?" in errs
    [e] = [e for e in errs if e.startswith("output.zzz")]
    assert "valid keys: 'fields', 'every', 'dir'" in e


def test_wrong_types_are_friendly():
    errs = errors_of({
        "fluid": {"rho0": "abc", "model": "lamnar"},
        "blocks": [{"lo": "abc", "hi": [1.0, 1.0]}, {"lo": [0, 0], "hi": [1, "x"]}],
        "dim": 3.5,
        "output": {"every": [1], "dir": 12},
        "probe": 5,
        "extra": [1, 2],
    })
    assert "fluid.rho0: expected a number, got 'abc'" in errs
    assert "fluid.model: expected one of 'laminar', 'artificial', got 'lamnar'; did you mean 'laminar'?" in errs
    assert "blocks[0].lo: expected a list of 2 numbers, got 'abc'" in errs
    assert "blocks[1].hi: expected a list of 2 numbers, got [1, 'x']" in errs
    assert "dim: expected one of 2, 3, got 3.5" in errs
    assert "output.every: expected an integer, got [1]" in errs
    assert "output.dir: expected a string or null, got 12 (put it in quotes to make it a string)" in errs
    assert "probe: expected a mapping (a section with keys 'at', 'every') or null, got 5" in errs
    assert "extra: expected a mapping, got [1, 2]" in errs
    assert not any("<class" in e or "NoneType" in e for e in errs)


def test_integers_and_lengths():
    toy = from_mapping(Toy, {"output": {"every": 3.0}, "blocks": [{"lo": [0, 0], "hi": [1, 2], "layers": "4"}]})
    assert toy.output.every == 3 and type(toy.output.every) is int
    assert toy.blocks[0].lo == (0.0, 0.0) and all(type(x) is float for x in toy.blocks[0].lo)
    assert toy.blocks[0].layers == 4
    errs = errors_of({"output": {"every": 3.5}, "blocks": [{"lo": [0, 0, 0], "hi": [1, 1]}],
                      "probe": {"at": [1.0]}})
    assert "output.every: expected an integer, got 3.5" in errs
    assert "blocks[0].lo: expected a list of 2 numbers, got [0, 0, 0] (3 elements)" in errs
    assert "probe.at: expected a list of 2 numbers, got [1.0] (1 element)" in errs


def test_out_of_range():
    errs = errors_of({"fluid": {"rho0": 0, "alpha": 1.5, "viscosity": -1.0},
                      "output": {"every": 0, "fields": ["x", "q"]}})
    assert "fluid.rho0: must be > 0.0, got 0" in errs
    assert "fluid.alpha: must be >= 0.0 and <= 1.0, got 1.5" in errs
    assert "fluid.viscosity: must be >= 0.0, got -1.0" in errs
    assert "output.every: must be >= 1, got 0" in errs
    assert "output.fields[1]: expected one of 'x', 'v', 'p', 'rho', got 'q'" in errs
    # inclusive bounds are allowed
    assert from_mapping(Toy, {"fluid": {"viscosity": 0, "alpha": 1}}).fluid.alpha == 1.0


def test_all_errors_reported_together():
    with pytest.raises(ConfigError) as ei:
        from_mapping(Toy, {"fluid": {"rho0": -1, "viscositty": 1}, "dim": "two", "gravity": 3,
                           "blocks": [{"hi": [1, 1]}]}, source="case.yaml")
    e = ei.value
    assert len(e.errors) == 5
    text = str(e)
    assert text.splitlines()[0] == "5 errors in case.yaml:"
    assert len(text.splitlines()) == 6
    assert "blocks[0].lo: is required (a list of 2 numbers: lower corner)" in e.errors
    assert isinstance(e, ValueError)
    assert pickle.loads(pickle.dumps(e)).errors == e.errors
    assert str(ConfigError(["x: bad"], "c.yaml")) == "1 error in c.yaml:\n  - x: bad"


def test_bool_rejected_for_numbers():
    errs = errors_of({"fluid": {"rho0": True}, "output": {"every": False}, "gravity": [0, True]})
    assert "fluid.rho0: expected a number, got true" in errs
    assert "output.every: expected an integer, got false" in errs
    assert "gravity: expected a list of numbers, got [0, true]" in errs
    assert any(e.startswith("info.name: expected a string, got true") for e in
               errors_of({"info": {"name": True}}))


def test_string_numbers_accepted_for_floats(tmp_path):
    raw = yaml.safe_load("fluid:\n  viscosity: 1e-3\ngravity: [0, -9.81e0]\n")
    assert raw["fluid"]["viscosity"] == "1e-3"  # YAML 1.1 reads it as a string
    toy = from_mapping(Toy, raw)
    assert toy.fluid.viscosity == 1e-3 and toy.gravity == (0.0, -9.81)
    toy = load_case(write(tmp_path, "fluid:\n  rho0: 1e3\n  sound_speed: 2.5E+1\n"), Toy)
    assert toy.fluid.rho0 == 1000.0 and toy.fluid.sound_speed == 25.0
    assert "fluid.rho0: expected a number, got '1e3x'" in errors_of({"fluid": {"rho0": "1e3x"}})
    assert "fluid.rho0: expected a number, got nan" in errors_of({"fluid": {"rho0": float("nan")}})


def test_overrides(tmp_path):
    raw = {"blocks": [{"name": "a", "lo": [0, 0], "hi": [1, 1]}, {"name": "b", "lo": [2, 0], "hi": [3, 1]}]}
    out = apply_overrides(raw, ["blocks[1].hi=[4, 5]", "fluid.viscosity=1e-3", "output.fields=[x,p,rho]",
                                "info.note=hello world", "output.dir="])
    assert raw["blocks"][1]["hi"] == [3, 1]  # input untouched
    assert out["blocks"][1]["hi"] == [4, 5]
    assert out["fluid"] == {"viscosity": "1e-3"}  # created; validated later
    assert out["output"] == {"fields": ["x", "p", "rho"], "dir": None}
    toy = from_mapping(Toy, out)
    assert toy.blocks[1].hi == (4.0, 5.0) and toy.fluid.viscosity == 1e-3
    assert toy.info.note == "hello world" and toy.output.fields == ("x", "p", "rho")

    p = write(tmp_path, "dim: 2\nblocks:\n  - {lo: [0, 0], hi: [1, 1]}\n")
    toy = load_case(p, Toy, overrides=["blocks[0].lo=[0.5, 0.5]", "dim=2"])
    assert toy.blocks[0].lo == (0.5, 0.5)

    with pytest.raises(ConfigError) as ei:
        load_case(p, Toy, overrides=["fluid.viscositty=1", "blocks[3].lo=[0,0]", "nonsense", "fluid.rho0=-5",
                                     "a..b=1", "dim[0]=1", "blocks.x=1", "probe[0]=1"])
    errs = ei.value.errors
    assert "fluid.viscositty: unknown key; did you mean 'viscosity'?" in errs
    assert "--set 'blocks[3].lo=[0,0]': index 3 is out of range (blocks has 1 element)" in errs
    assert any(e.startswith("--set 'nonsense': expected dotted.path=value") for e in errs)
    assert any(e.startswith("--set 'a..b=1': invalid key path") for e in errs)
    assert "--set 'dim[0]=1': dim is not a list (it is 2)" in errs
    assert any(e.startswith("--set 'blocks.x=1': blocks is not a mapping") for e in errs)
    assert "fluid.rho0: must be > 0.0, got -5" in errs  # validation errors collected with override errors

    with pytest.raises(ConfigError):
        apply_overrides({}, ["x=[1,"])


def test_yaml_syntax_error_has_line_number(tmp_path):
    p = write(tmp_path, "fluid:\n  rho0: 1000\n  nu: [1, 2\ndim: 2\n")
    with pytest.raises(ConfigError) as ei:
        load_case(p, Toy)
    [msg] = ei.value.errors
    assert msg.startswith("YAML syntax error at line 4")
    assert str(p) in str(ei.value)
    p = write(tmp_path, "fluid:\n  rho0: 1\n bad: 2\n", "c2.yaml")
    with pytest.raises(ConfigError, match=r"line 3, column 2"):
        load_case(p, Toy)


def test_file_level_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read the case file"):
        load_case(tmp_path / "missing.yaml", Toy)
    with pytest.raises(ConfigError, match=r"\(top level\): expected a mapping"):
        load_case(write(tmp_path, "- 1\n- 2\n"), Toy)
    assert load_case(write(tmp_path, "# only a comment\n", "empty.yaml"), Toy) == from_mapping(Toy, {})
    with pytest.raises(ConfigError) as ei:
        load_case(write(tmp_path, "dim: 2\nfluid: {rho0: 1}\ndim: 2\n", "dup.yaml"), Toy)
    assert ei.value.errors == ["line 3: duplicate key 'dim' (first given at line 1; only one may be given)"]


def test_path_resolution(tmp_path):
    case_dir = tmp_path / "cases" / "toy"
    (case_dir / "data").mkdir(parents=True)
    (case_dir / "data" / "mesh.msh").write_text("mesh")
    (case_dir / "ref.csv").write_text("t,x\n")
    p = write(case_dir, "report:\n  mesh_file: data/mesh.msh\n  criteria:\n"
                        "    - {name: a, reference: ref.csv, tol: 0.1}\n"
                        "    - {name: b, nested: {curve_file: data/mesh.msh}, label: ref.csv}\n")
    cwd = os.getcwd()
    os.chdir(tmp_path)  # relative to the case file, not the working directory
    try:
        toy = load_case(os.path.relpath(p), Toy)
    finally:
        os.chdir(cwd)
    assert toy.report.mesh_file == str(case_dir / "data" / "mesh.msh")
    assert os.path.isabs(toy.report.mesh_file)
    a, b = toy.report.criteria
    assert a == {"name": "a", "reference": str(case_dir / "ref.csv"), "tol": 0.1}
    assert b["nested"]["curve_file"] == str(case_dir / "data" / "mesh.msh")
    assert b["label"] == "ref.csv"  # other keys are left alone

    p = write(case_dir, "report:\n  mesh_file: nope.msh\n  criteria: [{name: c, reference: gone.csv}]\n", "bad.yaml")
    with pytest.raises(ConfigError) as ei:
        load_case(p, Toy)
    errs = ei.value.errors
    assert len(errs) == 2
    assert errs[0].startswith(f"report.mesh_file: file not found: {case_dir / 'nope.msh'}")
    assert errs[1].startswith(f"report.criteria[0].reference: file not found: {case_dir / 'gone.csv'}")
    # without a file: relative to base_dir
    toy = from_mapping(Toy, {"report": {"mesh_file": "ref.csv"}}, base_dir=str(case_dir))
    assert toy.report.mesh_file == str(case_dir / "ref.csv")


def test_round_trip(tmp_path):
    (tmp_path / "ref.csv").write_text("x\n")
    raw = {"info": {"name": "rt"}, "dim": 2, "gravity": [0, -1], "fluid": {"model": "artificial", "sound_speed": 20},
           "blocks": [{"name": "a", "lo": [0, 0], "hi": [1, 1]}, {"name": "b", "lo": [1, 0], "hi": [2, 0.5]}],
           "probe": {"at": [0.1, 0.2]}, "output": {"fields": ["x", "rho"], "dir": "out/rt"},
           "report": {"mesh_file": "ref.csv", "criteria": [{"name": "c", "reference": "ref.csv", "k": [1, 2]}]},
           "extra": {"anything": {"goes": [1, "two"]}}}
    toy = from_mapping(Toy, raw, base_dir=str(tmp_path))
    m = to_mapping(toy)
    assert list(m) == [f.name for f in dataclasses.fields(Toy)]
    assert m["gravity"] == [0.0, -1.0] and isinstance(m["blocks"], list)
    assert from_mapping(Toy, m) == toy
    text = dump_yaml(toy)
    assert "gravity: [0.0, -1.0]" in text
    assert text.index("info:") < text.index("dim:") < text.index("extra:")  # field order kept
    assert from_mapping(Toy, yaml.safe_load(text)) == toy
    assert from_mapping(Toy, yaml.safe_load(dump_yaml(from_mapping(Toy, {})))) == from_mapping(Toy, {})


def _helps(cls, seen=None):
    seen = set() if seen is None else seen
    if cls in seen:
        return []
    seen.add(cls)
    out = []
    for f in dataclasses.fields(cls):
        out.append(f.metadata["help"])
    for sub in (Info, Fluid, Block, Probe, Output, Report):
        if sub is not cls and sub not in seen:
            out += _helps(sub, seen)
    return out


def test_defaults_yaml_loads_back_and_documents_everything():
    text = defaults_yaml(Toy, title="Toy reference case")
    assert text.startswith("# Toy reference case")
    helps = _helps(Toy)
    assert len(helps) == 27
    for h in helps:
        assert f"# {h}" in text, h
    assert "unit: kg/m^3" in text and "range: > 0.0" in text and "one of 'laminar', 'artificial'" in text
    assert "REQUIRED" in text and "one example element" in text
    raw = yaml.safe_load(text)
    toy = from_mapping(Toy, raw)
    # defaults everywhere, plus one example block made of the element's defaults and examples
    assert toy.blocks == (Block(lo=(0.0, 0.0), hi=(1.0, 1.0)),)
    assert dataclasses.replace(toy, blocks=()) == from_mapping(Toy, {})
    assert raw["probe"] is None and "#   at: [0.5, 0.5]" in text  # optional section shown commented out
    # every schema key appears, nested ones indented
    assert "\n  viscosity: 1.0e-06\n" in text and "\n  - name: block\n" in text


def test_check_hooks_with_dotted_prefixes():
    errs = errors_of({"blocks": [{"lo": [0, 0], "hi": [1, 1]}, {"lo": [0, 0], "hi": [1, -1]},
                                 {"name": "block", "lo": [0, 0], "hi": [2, 2]}],
                      "fluid": {"model": "artificial"}})
    assert errs == ["fluid.sound_speed: is needed with model 'artificial'",
                    "blocks[1].hi: must be larger than lo in every component"]
    # the root check runs once all sections are clean
    errs = errors_of({"blocks": [{"lo": [0, 0], "hi": [1, 1]}, {"lo": [0, 0], "hi": [2, 2]}], "dim": 3})
    assert errs == ["gravity: expected 3 components, got 2", "blocks[1].name: duplicate block name 'block'"]
    # a section's check does not run when its own fields failed
    errs = errors_of({"fluid": {"model": "artificial", "rho0": "x"}})
    assert errs == ["fluid.rho0: expected a number, got 'x'"]
    # ... nor when it has an unknown key (a typo would otherwise cascade into check messages)
    errs = errors_of({"fluid": {"model": "artificial", "sound_spead": 30.0}})
    assert errs == ["fluid.sound_spead: unknown key; did you mean 'sound_speed'?"]


def test_param_declarations():
    f = {x.name: x for x in dataclasses.fields(Block)}
    assert f["lo"].metadata["required"] and f["lo"].kw_only
    assert f["lo"].metadata["length"] == 2 and f["lo"].metadata["example"] == (0.0, 0.0)
    assert f["layers"].metadata["min"] == 1 and not f["layers"].metadata["required"]
    assert Toy().fluid is not Toy().fluid  # an instance default is copied per instance
    with pytest.raises(TypeError):
        param(1.0, required=True)
    with pytest.raises(ValueError):
        param(1.0, min=2.0, max=1.0)
    assert param([1, 2]).default == (1, 2)


def test_case_gravity_default_follows_dim():
    """parsph's own schema: without a gravity key, g = -9.81 m/s^2 along the last axis in 2D and
    3D (a 3D case used to fail with 'expected 3 components'); an explicit vector is kept and still
    checked against dim; the resolved case and `parsph defaults` say so."""
    from parsph.config.schema import Case, default_gravity

    def case(dim, **extra):
        m = {"case": {"name": "g"}, "dim": dim, "particles": {"dp": 0.1}, "fluid": {"u_ref": 2.0},
             "fluid_blocks": [{"lo": [0.0] * dim, "hi": [1.0] * dim}], "time": {"end": 1.0}}
        m.update(extra)
        return from_mapping(Case, m)

    assert case(2).gravity == (0.0, -9.81) == default_gravity(2)
    assert case(3).gravity == (0.0, 0.0, -9.81) == default_gravity(3)
    assert case(3, gravity=None).gravity == (0.0, 0.0, -9.81)
    assert case(3, gravity=[0.0, -1.0, 0.0]).gravity == (0.0, -1.0, 0.0)
    assert case(2, gravity=[0, 0]).gravity == (0.0, 0.0)
    with pytest.raises(ConfigError) as e:
        case(3, gravity=[0.0, -9.81])
    assert any(m.startswith("gravity: expected 3 components") for m in e.value.errors)
    # the resolved case (config_resolved.yaml, HDF5 attributes) holds the vector, and loads back
    text = dump_yaml(case(3))
    assert "gravity: [0.0, 0.0, -9.81]" in text
    assert from_mapping(Case, yaml.safe_load(text)).gravity == (0.0, 0.0, -9.81)
    # the reference case documents the dim-dependent default
    ref = defaults_yaml(Case)
    assert "gravity: null" in ref and "[0.0, 0.0, -9.81] in 3D" in ref
    # --set dim=3 on a case without gravity gets the 3D default
    assert from_mapping(Case, {"case": {"name": "g"}, "particles": {"dp": 0.1}, "fluid": {"u_ref": 2.0},
                               "fluid_blocks": [{"lo": [0, 0, 0], "hi": [1, 1, 1]}], "time": {"end": 1.0}},
                        overrides=["dim=3"]).gravity == (0.0, 0.0, -9.81)


def test_report_criteria_are_checked_before_the_run():
    """A typo in report.criteria is a config error of parsph check / run (parsph_post's own
    checker, with the run's dp for by_dp), not a failure of 'parsph-post report' hours later."""
    from parsph.config.schema import Case

    def case(criteria, dp=0.1):
        return from_mapping(Case, {"case": {"name": "r"}, "particles": {"dp": dp}, "fluid": {"u_ref": 2.0},
                                   "fluid_blocks": [{"lo": [0, 0], "hi": [1, 1]}], "time": {"end": 1.0},
                                   "report": {"criteria": criteria}})

    good = {"name": "w", "kind": "time_average", "column": "mid_y", "window": [0.5], "target": -6.85e-5,
            "tolerance": 0.05, "by_dp": [{"dp": 0.1, "tolerance": 0.1}]}
    assert case([good]).report.criteria[0]["by_dp"] == [{"dp": 0.1, "tolerance": 0.1}]
    with pytest.raises(ConfigError) as e:
        case([dict(good, tolerence=0.1), {"name": "k", "kind": "no_such_kind"}])
    msgs = e.value.errors
    assert any(m.startswith("report.criteria: report.criteria[0] ('w'): unknown parameter 'tolerence'") for m in msgs), msgs
    assert any("report.criteria[1] ('k'): unknown kind 'no_such_kind'" in m for m in msgs), msgs
    with pytest.raises(ConfigError) as e:
        case([dict(good, by_dp=[{"dp": 0.1, "window": [0.9, 0.2]}])])
    assert any("by_dp (dp = 0.1): window: expected [t0, t1] with t0 < t1" in m for m in e.value.errors), e.value.errors


def _plate_case(tmp_path, clamp_hi_x, extra=""):
    p = tmp_path / "plate.yaml"
    p.write_text(f"""
case: {{name: face_clamp}}
dim: 2
gravity: [0.0, 0.0]
particles: {{dp: 0.004}}
structures:
  - name: plate
    lo: [-0.02, -0.01]
    hi: [0.1, 0.01]
    material: {{model: saint_venant_kirchhoff, rho0: 1000.0, E: 2.0e6, nu: 0.3975}}
    clamp_nodes: face
    clamps:
      - {{lo: [-0.03, -0.02], hi: [{clamp_hi_x}, 0.02]}}
{extra}
time: {{end: 0.001}}
""")
    return p


def test_face_clamp_puts_one_fixed_node_layer_on_the_clamp_face(tmp_path):
    from parsph.config.schema import Case
    from parsph.simulation import generate_particles

    case = load_case(str(_plate_case(tmp_path, 0.0)), Case)
    data, _ = generate_particles(case)
    x, fixed = data["x"], data["fixed"].astype(bool)
    assert fixed.sum() == 5  # H/dp = 5 nodes, all on x = 0; nothing deeper
    assert np.allclose(x[fixed, 0], 0.0)
    assert np.allclose(np.sort(x[fixed, 1]), -0.01 + 0.004 * (np.arange(5) + 0.5))
    assert (x[~fixed, 0] > 0).all() and (~fixed).sum() == 25 * 5  # the free lattice is unchanged
    assert np.allclose(data["V0"][fixed], 0.004 ** 2)


def test_face_clamp_stands_for_its_clamped_part_as_walls_when_there_is_fluid(tmp_path):
    """With fluid in the case, the clamped lattice that the face clamp leaves out of the structure
    becomes a wall block '<name>_clamp' (generate.clamp_walls): exactly the block's lattice points
    inside the clamp (5 x 5 here), after the structures in gid order; none without fluid, nor with
    fill where no tank's walls stand (its clamped particles are structure particles; the fill
    base behind tank walls: test_fill_clamp_base_fills_the_clamp_box_behind_the_tank_walls_only)."""
    from parsph.config.schema import Case
    from parsph.particles.fields import SOLID, WALL
    from parsph.particles.generate import lattice
    from parsph.simulation import generate_particles

    water = """fluid: {u_ref: 1.0}
fluid_blocks:
  - {name: water, lo: [0.0, 0.01], hi: [0.1, 0.05]}"""
    data, table = generate_particles(load_case(str(_plate_case(tmp_path, 0.0, water)), Case))
    assert [(n, kind) for n, kind, _, _ in table] == [("water", "fluid"), ("plate", "solid"), ("plate_clamp", "wall")]
    w = data["ptype"] == WALL
    grid = lattice((-0.02, -0.01), (0.1, 0.01), 0.004)
    assert np.array_equal(data["x"][w], grid[grid[:, 0] < 0])
    assert np.array_equal(data["X"][w], data["x"][w]) and (data["fixed"][w] == 0).all()
    assert (data["ptype"] == SOLID).sum() == 25 * 5 + 5  # the structure is unchanged: free lattice + face nodes
    # where a wall box stands already (here the lower half of the clamp), no second wall
    base = water + "\nwalls:\n  boxes:\n    - {name: base, lo: [-0.02, -0.01], hi: [0.0, 0.0]}"
    data, _ = generate_particles(load_case(str(_plate_case(tmp_path, 0.0, base)), Case))
    w = data["ptype"] == WALL
    below, above = grid[(grid[:, 0] < 0) & (grid[:, 1] < 0)], grid[(grid[:, 0] < 0) & (grid[:, 1] > 0)]
    assert np.array_equal(data["x"][w], np.concatenate([below, above]))  # the box's 10, then the clamp's other 15
    for extra, fill in ((water, "fill"), ("", "face")):
        path = _plate_case(tmp_path, 0.0, extra)
        if fill == "fill":
            path.write_text(path.read_text().replace("clamp_nodes: face", "clamp_nodes: fill"))
        data, table = generate_particles(load_case(str(path), Case))
        assert not (data["ptype"] == WALL).any(), fill


@pytest.mark.parametrize("hi_x, words", [(0.001, "cell boundary"), (0.2, "exactly one face")])
def test_face_clamp_geometry_errors_are_config_errors(tmp_path, hi_x, words):
    from parsph.config.schema import Case

    with pytest.raises(ConfigError) as e:
        load_case(str(_plate_case(tmp_path, hi_x)), Case)
    assert words in str(e.value) and "structures[0].clamps[0]" in str(e.value)


def test_walls_are_not_generated_inside_structures(tmp_path):
    """A plate root clamped in a tank's floor bounds the fluid there itself: the tank's wall
    lattice skips the structure's block (before 2026-12-14 cases 3 and 5 had 8 floor particles
    inside the root, a doubled boundary at the plate's foot), and nothing else of it changes."""
    from parsph.config.schema import Case
    from parsph.particles.fields import SOLID, WALL
    from parsph.particles.generate import tank_walls
    from parsph.simulation import generate_particles

    p = tmp_path / "tank.yaml"
    p.write_text("""
case: {name: root_in_floor}
dim: 2
particles: {dp: 0.01}
fluid: {u_ref: 1.0}
fluid_blocks:
  - {name: left, lo: [0.0, 0.0], hi: [0.1, 0.05]}
  - {name: right, lo: [0.12, 0.0], hi: [0.3, 0.05]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0], hi: [0.3, 0.1], open_top: false}
structures:
  - {name: plate, lo: [0.1, -0.04], hi: [0.12, 0.06], clamps: [{lo: [0.0, -0.05], hi: [0.3, 0.0]}],
     material: {model: saint_venant_kirchhoff, rho0: 1000.0, E: 1.0e6, nu: 0.3}}
time: {end: 0.001}
""")
    data, table = generate_particles(load_case(str(p), Case))
    x = data["x"]
    blocks = {name: (first, count) for name, _, first, count in table}
    first, count = blocks["tank"]
    full = tank_walls((0.0, 0.0), (0.3, 0.1), 0.01, 4, False, 1)
    root = np.all((full > (0.1, -0.04)) & (full < (0.12, 0.06)), axis=1)
    assert root.sum() == 8  # 2 columns x 4 floor layers
    assert np.array_equal(x[first:first + count], full[~root])
    assert (data["fixed"][data["ptype"] == SOLID] == 1).sum() == 8  # the root itself is the structure's
    # the clamp box reaches 1 dp below the floor's 4 layers: that row is the clamp base
    first, count = blocks["plate_clamp"]
    assert np.allclose(x[first:first + count], np.stack([0.005 + 0.01 * np.arange(30), np.full(30, -0.045)], axis=1))
    assert (data["ptype"] == WALL).sum() == len(full) - 8 + 30


def test_fill_clamp_base_fills_the_clamp_box_behind_the_tank_walls_only(tmp_path):
    """clamp_nodes: fill with fluid and a tank: the clamp box's lattice (the structure's, continued)
    outside the structure, the tank's walls and interior and the fluid becomes the wall block
    '<name>_clamp' (generate.clamp_walls): case 5's root clamped in a box under the floor no longer
    stands in a void (three tunnelled fluid particles fell into it in the 2D full tier). A box that
    reaches into the tank (a selection region around a plate held rigid) adds nothing there; the
    base is carried with a mounted clamp (clamped_to)."""
    from parsph.config.schema import Case
    from parsph.particles.fields import WALL
    from parsph.particles.generate import aligned_lattice, in_tank_walls
    from parsph.simulation import generate_particles

    def case(clamp_hi_y, tanks=True):
        p = tmp_path / "c5.yaml"
        walls = "walls:\n  tanks:\n    - {name: tank, lo: [0.0, 0.0], hi: [0.8, 0.6]}\n" if tanks else ""
        p.write_text(f"""
case: {{name: base}}
dim: 2
particles: {{dp: 0.002}}
fluid: {{u_ref: 1.0}}
fluid_blocks:
  - {{name: water, lo: [0.0, 0.0], hi: [0.2, 0.4]}}
{walls}structures:
  - {{name: plate, lo: [0.596, -0.02], hi: [0.6, 0.09], clamps: [{{lo: [0.58, -0.03], hi: [0.62, {clamp_hi_y}]}}],
     material: {{model: saint_venant_kirchhoff, rho0: 1000.0, E: 1.0e6, nu: 0.3}}}}
time: {{end: 0.001}}
""")
        data, table = generate_particles(load_case(str(p), Case))
        return data, {name: (first, count) for name, _, first, count in table}

    data, blocks = case(0.0)
    first, count = blocks["plate_clamp"]
    base = data["x"][first:first + count]
    assert (data["ptype"][first:first + count] == WALL).all()
    want = aligned_lattice((0.596, -0.02), (0.58, -0.03), (0.62, 0.0), 0.002)
    want = want[~np.all((want > (0.596 - 1e-9, -0.02 - 1e-9)) & (want < (0.6 + 1e-9, 0.09 + 1e-9)), axis=1)]
    want = want[~in_tank_walls(want, (0.0, 0.0), (0.8, 0.6), 0.002, 4, True, 1)]
    assert len(want) == 20 * 15 - 2 * 10 - (20 - 2) * 4 == 208
    assert np.array_equal(base, want)
    # every point of the box below the floor's layers now has a particle within dp (no void)
    probe = aligned_lattice((0.58, -0.03), (0.58, -0.03), (0.62, -0.008), 0.001)
    others = data["x"][(data["ptype"] == WALL) | (np.arange(len(data["x"])) >= blocks["plate"][0])]
    d = np.sqrt(((probe[:, None, :] - others[None, :, :]) ** 2).sum(-1)).min(axis=1)
    assert d.max() <= 0.002 * 0.75
    # a clamp box up into the tank: the same base (nothing inside the tank's interior)
    data2, blocks2 = case(0.05)
    f2, c2 = blocks2["plate_clamp"]
    assert np.array_equal(data2["x"][f2:f2 + c2], base)
    # without a tank: no base (a clamp box alone does not say where the solid is)
    _, blocks3 = case(0.0, tanks=False)
    assert "plate_clamp" not in blocks3
    # a moving tank: the base only where the clamp moves with it (clamped_to: the base is carried
    # with the clamped particles, Simulation._build_mounted); a clamp fixed in space under a moving
    # floor gets none (it is flagged by advisories())
    case(0.0)  # the file with the tank again
    p = tmp_path / "c5.yaml"
    roll = "  motions:\n    - {group: tank, kind: rotation, angle: '0.1 * t', center: [0.4, 0.0]}\n"
    text = p.read_text().replace("structures:", roll + "structures:")
    p.write_text(text)
    assert "plate_clamp" not in {name for name, *_ in generate_particles(load_case(str(p), Case))[1]}
    p.write_text(text.replace("material:", "clamped_to: tank, material:"))
    _, table5 = generate_particles(load_case(str(p), Case))
    assert {name: count for name, _, _, count in table5}["plate_clamp"] == 208


def test_face_clamp_wall_block_name_clash_is_a_config_error(tmp_path):
    from parsph.config.schema import Case

    extra = """fluid: {u_ref: 1.0}
fluid_blocks:
  - {name: water, lo: [0.0, 0.01], hi: [0.1, 0.05]}
walls:
  boxes:
    - {name: plate_clamp, lo: [0.1, -0.01], hi: [0.12, 0.05]}"""
    with pytest.raises(ConfigError) as e:
        load_case(str(_plate_case(tmp_path, 0.0, extra)), Case)
    assert "structures[0].name" in str(e.value) and "plate_clamp" in str(e.value)


def test_boxes_not_a_whole_number_of_spacings_are_flagged_with_what_the_lattice_fills():
    """generate.lattice fills round((hi - lo) / dp) layers from lo: a box of 12.5 dp becomes 12
    layers, and the run and `parsph check` say so (advisories), naming the key, the axis and the
    snapped hi; boxes of whole layers say nothing. Checked against the generated particles."""
    from conftest import CASES
    from parsph.config.schema import Case
    from parsph.particles import generate

    case = load_case(CASES / "hydrostatic_tank_3d.yaml", Case)  # 0.5 m floor at dp = 0.04
    notes = [a for a in case.advisories() if "whole number of particle spacings" in a]
    assert [n.split(" (")[0] for n in notes] == ["fluid_blocks[0]", "walls.tanks[0]"]
    assert "axis 0: 0.5 m = 12.5 dp, filled with 12 layers, hi -> 0.48" in notes[0]
    assert "axis 2" not in notes[0]  # 1.0 m = 25 dp
    x = generate.lattice(case.fluid_blocks[0].lo, case.fluid_blocks[0].hi, 0.04)
    assert np.isclose(x[:, 0].max() + 0.02, 0.48)  # what the note says the particles cover
    assert not [a for a in load_case(CASES / "hydrostatic_tank_3d.yaml", Case, ["particles.dp=0.05"]).advisories()
                if "whole number" in a]
    # case 3 at dp = 0.002: 0.115 m of oil is 57.5 layers (58 filled: 0.116 m), the plate 67.5
    case3 = load_case(CASES / "rolling_tank_plate_2d.yaml", Case)
    plate = [a for a in case3.advisories() if a.startswith("structures[0]")]
    assert len(plate) == 1 and "axis 1: 0.135 m = 67.5 dp, filled with 68 layers, hi -> 0.116" in plate[0]
