"""Pass/fail criterion kinds evaluated by ``parsph-post report``.

A case lists its criteria in the resolved config under ``report.criteria``; each entry is a
mapping with ``name`` (unique), ``kind`` (a key of ``KINDS``), optional ``informational: true``
(printed and stored, never fails the report), optional ``by_dp`` (parameters that differ with the
run's particle spacing, see ``check_criteria``) and the parameters of its kind::

    report:
      criteria:
        - {name: bottom_pressure, kind: bottom_pressure, bottom: 0.0, rho: 1000.0, g: 9.81,
           depth: 1.0, tolerance: 0.01, at: last}
        - {name: front_ko, kind: front_position, origin: 0.0, length: 0.146,
           reference: /abs/or/run-relative/koshizuka_oka_1996.csv, t_max: 3.0, tolerance: 0.05}

Each kind is a function ``fn(run, params, *, series=False) -> Result`` whose docstring documents
every parameter; ``params`` are the checked, defaults-filled parameters (``check_criteria``).
Reference-data paths are used as given when absolute, else resolved against the run directory
(then the current directory).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .reader import PostError, Run
from .series import Line, Series, front_positions, read_table, resolve_path, snapshot_at, speed

_REQUIRED = object()


@dataclass
class Result:
    """Outcome of one criterion: value, target, passed, a detail string, optional plot series."""
    value: Any
    target: Any
    passed: bool
    detail: str
    series: Series | None = None


@dataclass
class Kind:
    """A criterion kind: its function, parameters ``{name: (default or _REQUIRED, checker)}`` and
    an optional ``validate(params)`` that checks parameters against each other (after every
    parameter passed its own checker) and raises ``ValueError(message)``."""
    fn: Callable
    params: dict[str, tuple[Any, Callable]]
    validate: Callable | None = None


KINDS: dict[str, Kind] = {}

# ----------------------------------------------------------------------- parameter checkers
# Each takes the raw YAML value and returns the checked value or raises ValueError(message).


def _number(v):
    # PyYAML (YAML 1.1) reads 1e-3 (no dot) as a string: accept numeric strings for that reason
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            raise ValueError(f"expected a finite number, got {v!r}") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {v!r}")
    return float(v)


def _positive(v):
    v = _number(v)
    if v <= 0:
        raise ValueError(f"expected a positive number, got {v!r}")
    return v


def _nonneg(v):
    v = _number(v)
    if v < 0:
        raise ValueError(f"expected a number >= 0, got {v!r}")
    return v


def _axis(v):
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 2:
        raise ValueError(f"expected an axis index 0, 1 or 2, got {v!r}")
    return v


def _optional_axis(v):
    return None if v is None else _axis(v)


def _string(v):
    if not isinstance(v, str) or not v:
        raise ValueError(f"expected a non-empty string, got {v!r}")
    return v


def _optional_string(v):
    return None if v is None else _string(v)


def _optional_number(v):
    return None if v is None else _number(v)


def _vector(v):
    if not isinstance(v, (list, tuple)) or not v:
        raise ValueError(f"expected a list of numbers, got {v!r}")
    return [_number(c) for c in v]


def _window(v):
    if v is None:
        return None
    w = _vector(v)
    if len(w) != 2 or not w[0] < w[1]:
        raise ValueError(f"expected [lo, hi] with lo < hi, got {v!r}")
    return w


def _at(v):
    if v is None or v == "last":
        return "last"
    try:
        return _number(v)
    except ValueError:
        raise ValueError(f"expected 'last' or a time in seconds, got {v!r}") from None


def criterion(kind: str, *, validate: Callable | None = None, **params):
    """Register ``fn`` as criterion kind ``kind`` with parameters ``name=(default, checker)``;
    ``validate(params)``, if given, checks the checked parameters together (raises ValueError)."""
    def deco(fn):
        KINDS[kind] = Kind(fn, params, validate)
        return fn
    return deco


COMMON_KEYS = ("name", "kind", "informational", "by_dp")
# two spacings are the same resolution within this relative difference (a --set of 0.01 against
# a case file's 1e-2, or a dp computed as L / n)
DP_RTOL = 1e-9


def _by_dp(raw, spec) -> list[tuple[float, dict]]:
    """Check a criterion's ``by_dp`` list: ``[{dp: <spacing>, <parameter>: <value>, ...}, ...]``,
    each entry naming one particle spacing (m) and the parameters of the criterion's kind (or
    ``informational``) that replace the criterion's own at that spacing; raises ValueError."""
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"expected a list of mappings {{dp: <spacing>, <parameter>: <value>}}, got {raw!r}")
    out = []
    for j, e in enumerate(raw):
        if not isinstance(e, dict) or "dp" not in e:
            raise ValueError(f"[{j}]: expected a mapping with 'dp' and the parameters it changes, got {e!r}")
        dp = _positive(e["dp"])
        over = {k: v for k, v in e.items() if k != "dp"}
        if not over:
            raise ValueError(f"[{j}] (dp = {dp:g}): names no parameter to change")
        for k in over:
            if k not in spec and k != "informational":
                raise ValueError(f"[{j}] (dp = {dp:g}): unknown parameter {k!r} (parameters: {', '.join(spec)}, "
                                 "informational)")
        if any(abs(dp - d) <= DP_RTOL * dp for d, _ in out):
            raise ValueError(f"[{j}]: dp = {dp:g} is listed twice")
        out.append((dp, over))
    return out


def check_criteria(entries, dp: float | None = None) -> list[dict]:
    """Check a ``report.criteria`` list; return one dict per criterion with ``name``, ``kind``,
    ``informational``, ``params`` (defaults filled in, values converted) and ``resolution`` (the
    ``by_dp`` spacing whose parameters were used, else None).

    ``by_dp`` lets a criterion's parameters depend on the resolution, as VALIDATION.md's do (case
    4: 5 % with 10 particles across the plate, 10 % at 5)::

        - {name: w_mid, kind: time_average, column: mid_y, target: -6.85e-5, tolerance: 0.05,
           by_dp: [{dp: 0.01, tolerance: 0.1}]}

    ``dp`` is the run's particle spacing (``particles.dp``): the entry with the same spacing
    (relative ``DP_RTOL``) replaces the parameters it names; at any other spacing, or with
    ``dp=None``, the criterion's own apply. Every entry is checked whatever ``dp`` is.

    Raises ``PostError`` listing every problem at once (unknown kind, missing or unknown
    parameter, wrong type, repeated name), each naming its criterion.
    """
    if entries is None:
        entries = []
    if not isinstance(entries, list):
        raise PostError(f"report.criteria must be a list of mappings, got {type(entries).__name__}")
    errors, out, seen = [], [], set()
    for k, e in enumerate(entries):
        label = f"report.criteria[{k}]"
        if not isinstance(e, dict):
            errors.append(f"{label}: expected a mapping with name and kind, got {e!r}")
            continue
        name = e.get("name")
        if not isinstance(name, str) or not name:
            errors.append(f"{label}: missing or empty 'name'")
            name = None
        else:
            label = f"{label} ({name!r})"
            if name in seen:
                errors.append(f"{label}: name used by an earlier criterion")
            seen.add(name)
        kind = e.get("kind")
        info = e.get("informational", False)
        if not isinstance(info, bool):
            errors.append(f"{label}: informational: expected true or false, got {info!r}")
        if kind is None:
            errors.append(f"{label}: missing 'kind' (one of {', '.join(sorted(KINDS))})")
            continue
        if kind not in KINDS:
            errors.append(f"{label}: unknown kind {kind!r} (known: {', '.join(sorted(KINDS))})")
            continue
        spec = KINDS[kind].params
        params, n_errors, resolution = {}, len(errors), None
        if "by_dp" in e:
            try:
                table = _by_dp(e["by_dp"], spec)
            except ValueError as exc:
                errors.append(f"{label}: by_dp{exc}" if str(exc).startswith("[") else f"{label}: by_dp: {exc}")
                table = []
            for d, over in table:
                if not isinstance(over.get("informational", False), bool):
                    errors.append(f"{label}: by_dp (dp = {d:g}): informational: expected true or false, "
                                  f"got {over['informational']!r}")
                for key, value in over.items():  # checked here also where the run's dp is another
                    if key != "informational":
                        try:
                            spec[key][1](value)
                        except ValueError as exc:
                            errors.append(f"{label}: by_dp (dp = {d:g}): {key}: {exc}")
            match = [(d, over) for d, over in table if dp is not None and abs(dp - d) <= DP_RTOL * d]
            if match:
                resolution, over = match[0]
                e = {k: v for k, v in e.items() if k != "by_dp"} | over
                info = e.get("informational", False)
        for key in e:
            if key not in COMMON_KEYS and key not in spec:
                errors.append(f"{label}: unknown parameter {key!r} for kind {kind} "
                              f"(parameters: {', '.join(spec)})")
        for key, (default, checker) in spec.items():
            if key not in e:
                if default is _REQUIRED:
                    errors.append(f"{label}: missing parameter {key!r} (kind {kind})")
                    continue
                raw = default
            else:
                raw = e[key]
            try:
                params[key] = checker(raw)
            except ValueError as exc:
                errors.append(f"{label}: {key}: {exc}")
        if KINDS[kind].validate is not None and len(errors) == n_errors:
            try:
                KINDS[kind].validate(params)
            except ValueError as exc:
                errors.append(f"{label}: {exc}")
        out.append({"name": name, "kind": kind, "informational": info is True, "params": params,
                    "resolution": resolution})
    if errors:
        raise PostError("invalid report criteria:\n  " + "\n  ".join(errors))
    return out


def evaluate(run: Run, checked: dict, *, series: bool = False) -> Result:
    """Evaluate one checked criterion (an entry of ``check_criteria``) on ``run``."""
    return KINDS[checked["kind"]].fn(run, checked["params"], series=series)


# ----------------------------------------------------------------------- helpers


def _vertical(run: Run, axis):
    dim = run.dim
    axis = dim - 1 if axis is None else axis
    if axis >= dim:
        raise PostError(f"axis {axis} does not exist in a {dim}D run")
    return axis


def _when(run: Run, i: int, at) -> str:
    t = float(run.times[i])
    s = f"t = {t:.6g} s (snapshot {run.snapshots[i].name})"
    if at != "last":
        s += f", nearest to requested t = {at:.6g} s"
    return s


def _thin(n: int, limit: int = 20000) -> np.ndarray:
    """At most ``limit`` evenly spread indices out of ``n`` (to keep scatter plots light)."""
    return np.arange(n) if n <= limit else np.linspace(0, n - 1, limit).astype(np.int64)


# ----------------------------------------------------------------------- kinds


@criterion("bottom_pressure", set=("fluid", _string), axis=(None, _optional_axis), bottom=(_REQUIRED, _number),
           window=(None, _window), rho=(_REQUIRED, _positive), g=(9.81, _positive), depth=(_REQUIRED, _positive),
           tolerance=(_REQUIRED, _nonneg), at=("last", _at))
def bottom_pressure(run: Run, p: dict, *, series: bool = False) -> Result:
    """Hydrostatic pressure at the tank floor against rho g depth.

    Value: straight-line least-squares fit ``p(z) = a + b z`` of the pressure of the set's
    particles whose axis-0 coordinate lies in ``window``, against their vertical coordinate z,
    evaluated at ``z = bottom``. Target ``rho * g * depth``. Passed if
    ``|value - target| <= tolerance * |target|``.

    Parameters:
      set        particle set (default ``fluid``)
      axis       vertical axis index (default dim - 1)
      bottom     coordinate of the tank floor along ``axis`` [m] (required)
      window     [lo, hi] along axis 0 of the particles used [m] (default: middle third of the
                 set's axis-0 extent in that snapshot)
      rho        fluid density [kg/m^3] (required)
      g          gravity [m/s^2] (default 9.81)
      depth      still-water depth [m] (required)
      tolerance  relative tolerance, e.g. 0.01 (required)
      at         ``last`` (default) or a time [s]: the snapshot nearest to it
    """
    i = snapshot_at(run, p["at"])
    axis = _vertical(run, p["axis"])
    d = run.read(i, p["set"], ["x", "p"])
    x, pres = d["x"], d["p"]
    target = p["rho"] * p["g"] * p["depth"]
    if x.shape[0] == 0:
        return Result(None, target, False, f"set {p['set']!r} is empty at {_when(run, i, p['at'])}")
    if p["window"] is None:
        lo, hi = float(x[:, 0].min()), float(x[:, 0].max())
        w = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0)
    else:
        w = tuple(p["window"])
    sel = (x[:, 0] >= w[0]) & (x[:, 0] <= w[1])
    z, ps = x[sel, axis], pres[sel]
    if z.size < 2 or np.ptp(z) == 0:
        return Result(None, target, False,
                      f"{z.size} particles with distinct heights in window [{w[0]:.6g}, {w[1]:.6g}]: "
                      f"cannot fit p(z) at {_when(run, i, p['at'])}")
    b, a = np.polyfit(z, ps, 1)
    value = float(a + b * p["bottom"])
    rel = abs(value - target) / abs(target)
    passed = bool(abs(value - target) <= p["tolerance"] * abs(target))
    detail = (f"fit p = {a:.6g} {b:+.6g} z over {z.size} particles, x0 in [{w[0]:.6g}, {w[1]:.6g}], "
              f"{_when(run, i, p['at'])}; slope {b:.6g} Pa/m vs -rho g = {-p['rho'] * p['g']:.6g}; "
              f"relative error {rel:.3%} (tolerance {p['tolerance']:.3%})")
    s = None
    if series:
        k = _thin(z.size)
        zz = np.linspace(p["bottom"], float(z.max()), 50)
        s = Series(title=f"bottom pressure, {_when(run, i, p['at'])}", xlabel="vertical coordinate [m]",
                   ylabel="pressure [Pa]",
                   lines=[Line("particles in window", z[k], ps[k], "points"),
                          Line("least-squares fit", zz, a + b * zz),
                          Line("hydrostatic rho g (bottom + depth - z)", zz,
                               p["rho"] * p["g"] * (p["bottom"] + p["depth"] - zz))],
                   hlines=[(target, "rho g depth")])
    return Result(value, target, passed, detail, s)


@criterion("max_speed", set=("fluid", _string), limit=(_REQUIRED, _positive), at=("last", _at))
def max_speed(run: Run, p: dict, *, series: bool = False) -> Result:
    """Largest particle speed of a set in one snapshot against a limit.

    Value: ``max_j |v_j|`` over the set in the chosen snapshot. Target ``limit``. Passed if
    ``value < limit`` (a non-finite speed fails).

    Parameters:
      set    particle set (default ``fluid``)
      limit  speed limit [m/s] (required), e.g. 1e-3 sqrt(g H) for a tank at rest
      at     ``last`` (default) or a time [s]: the snapshot nearest to it
    Series (plot): max |v| of every snapshot against time, with the limit.
    """
    i = snapshot_at(run, p["at"])
    v = run.read(i, p["set"], ["v"])["v"]
    sp = speed(v)
    value = float(np.max(sp)) if sp.size else 0.0
    passed = bool(np.all(np.isfinite(sp)) and value < p["limit"])
    detail = f"max |v| = {value:.6g} m/s over {sp.size} particles at {_when(run, i, p['at'])}"
    if sp.size and not np.all(np.isfinite(sp)):
        detail += f"; {int(np.sum(~np.isfinite(sp)))} non-finite velocities"
    s = None
    if series:
        vmax = [float(np.max(speed(run.read(k, p["set"], ["v"])["v"]), initial=0.0)) for k in range(len(run.snapshots))]
        s = Series(title=f"max speed of {p['set']}", xlabel="time [s]", ylabel="max |v| [m/s]",
                   lines=[Line("max |v| per snapshot", run.times, np.array(vmax))],
                   hlines=[(p["limit"], "limit")])
    return Result(value, p["limit"], passed, detail, s)


@criterion("inside_box", set=("fluid", _string), lo=(_REQUIRED, _vector), hi=(_REQUIRED, _vector))
def inside_box(run: Run, p: dict, *, series: bool = False) -> Result:
    """No particle of a set leaves a box, in any snapshot.

    Value: the largest number, over all snapshots, of particles of the set outside
    ``[lo, hi]`` (per axis, bounds included as inside; a non-finite position counts as outside).
    Target 0. Passed if value == 0.

    Parameters:
      set  particle set (default ``fluid``)
      lo   lower corner, one number per axis [m] (required)
      hi   upper corner, one number per axis [m] (required)
    Series (plot): particles outside per snapshot against time.
    """
    dim = run.dim
    lo, hi = np.array(p["lo"]), np.array(p["hi"])
    if lo.size != dim or hi.size != dim:
        raise PostError(f"inside_box: lo and hi need {dim} numbers in a {dim}D run, got {lo.size} and {hi.size}")
    if not run.snapshots:
        raise PostError(f"{run.path} has no snapshots")
    counts = []
    for k in range(len(run.snapshots)):
        x = run.read(k, p["set"], ["x"])["x"]
        counts.append(int(np.sum(~np.all((x >= lo) & (x <= hi), axis=1))))
    counts = np.array(counts)
    worst = int(np.argmax(counts))
    value = int(counts[worst])
    if value == 0:
        detail = f"all particles inside in all {counts.size} snapshots"
    else:
        bad = int(np.sum(counts > 0))
        detail = (f"{value} particles outside at t = {run.times[worst]:.6g} s ({run.snapshots[worst].name}); "
                  f"{bad} of {counts.size} snapshots have particles outside, first at t = "
                  f"{run.times[np.argmax(counts > 0)]:.6g} s")
    s = None
    if series:
        s = Series(title=f"{p['set']} particles outside the box", xlabel="time [s]", ylabel="particles outside",
                   lines=[Line("outside", run.times, counts.astype(float))])
    return Result(value, 0, value == 0, detail, s)


def load_reference(run: Run, path, series_name: str | None) -> tuple[np.ndarray, np.ndarray]:
    """Reference (T, Z) columns of a CSV; ``series_name`` selects rows of a ``series`` column."""
    ref_path = resolve_path(run, path)
    tab = read_table(ref_path)
    for col in ("T", "Z"):
        if col not in tab or tab[col].dtype.kind != "f":
            raise PostError(f"{ref_path}: needs numeric columns T and Z (columns: {', '.join(tab)})")
    T, Z = tab["T"], tab["Z"]
    if "series" in tab:
        names = list(dict.fromkeys(tab["series"].tolist()))
        if series_name is None:
            raise PostError(f"{ref_path} holds several series ({', '.join(names)}): choose one with the parameter 'series'")
        if series_name not in names:
            raise PostError(f"{ref_path}: no series {series_name!r} (series: {', '.join(names)})")
        sel = tab["series"] == series_name
        T, Z = T[sel], Z[sel]
    elif series_name is not None:
        raise PostError(f"{ref_path} has no 'series' column, but the criterion sets series: {series_name!r}")
    return T, Z


@criterion("front_position", set=("fluid", _string), axis=(0, _axis), origin=(_REQUIRED, _number),
           length=(_REQUIRED, _positive), g=(9.81, _positive), reference=(_REQUIRED, _string),
           series=(None, _optional_string), t_max=(_REQUIRED, _positive), tolerance=(_REQUIRED, _nonneg),
           floor=(None, _optional_number))
def front_position(run: Run, p: dict, *, series: bool = False) -> Result:
    """Dam-break surge front against reference data, non-dimensional.

    Per snapshot: ``x_front`` = max over the set of the coordinate along ``axis`` (only particles
    below ``floor`` on the vertical axis dim - 1 when ``floor`` is set);
    ``Z = (x_front - origin) / length``, ``T = t sqrt(2 g / length)``. For every reference point
    with ``0 < T <= t_max``, Z_sim is interpolated linearly in T between snapshots; a reference
    point outside the simulated T range is reported in the detail and fails the criterion.
    Value: ``max |Z_sim - Z_ref| / Z_ref`` over those points. Target ``tolerance``. Passed if
    ``value <= tolerance`` and every point was inside the simulated range.

    Parameters:
      set        particle set (default ``fluid``)
      axis       axis of the surge (default 0)
      origin     coordinate of the wall the column rests against [m] (required)
      length     initial column width a [m] (required)
      g          gravity [m/s^2] (default 9.81)
      reference  CSV with columns T, Z (``#`` comments, header line) (required)
      series     which series of a reference file that has a ``series`` column
                 (e.g. ``a1.125in`` in martin_moyce_1952.csv); required for such a file
      t_max      largest non-dimensional T compared (required), e.g. 3.0
      tolerance  relative tolerance, e.g. 0.05 (required)
      floor      optional: only particles with vertical coordinate < floor [m] define the front
    Series (plot): simulated Z(T) and the reference points.
    """
    T_ref, Z_ref = load_reference(run, p["reference"], p["series"])
    use = (T_ref > 0) & (T_ref <= p["t_max"])
    if not np.any(use):
        raise PostError(f"{p['reference']}: no reference point with 0 < T <= t_max = {p['t_max']:g}")
    if not run.snapshots:
        raise PostError(f"{run.path} has no snapshots")
    dim = run.dim
    if p["axis"] >= dim:
        raise PostError(f"axis {p['axis']} does not exist in a {dim}D run")
    t = run.times
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise PostError(f"{run.path}: snapshot times are not increasing")
    xf = front_positions(run, p["set"], p["axis"], p["floor"], dim - 1)
    a = p["length"]
    T_sim = t * math.sqrt(2.0 * p["g"] / a)
    Z_sim = (xf - p["origin"]) / a
    parts, errs, outside = [], [], []
    for Tr, Zr in zip(T_ref[use], Z_ref[use]):
        if not T_sim[0] <= Tr <= T_sim[-1]:
            outside.append(f"T {Tr:g}")
            continue
        Zs = float(np.interp(Tr, T_sim, Z_sim))
        e = abs(Zs - Zr) / Zr
        if not math.isfinite(e):
            outside.append(f"T {Tr:g} (no front)")
            continue
        errs.append(e)
        parts.append(f"T {Tr:g}: {Zs:.4g} vs {Zr:.4g} ({(Zs - Zr) / Zr:+.1%})")
    value = max(errs) if errs else None
    passed = bool(errs) and not outside and value <= p["tolerance"]
    detail = "; ".join(parts)
    if outside:
        detail += ("; " if detail else "") + (f"outside the simulated range T = {T_sim[0]:.4g}..{T_sim[-1]:.4g}: "
                                             + ", ".join(outside))
    s = None
    if series:
        name = p["reference"].replace("\\", "/").rsplit("/", 1)[-1]
        if p["series"]:
            name += f" ({p['series']})"
        s = Series(title=f"surge front, a = {a:g} m", xlabel="T = t sqrt(2g/a)", ylabel="Z = (x_front - origin)/a",
                   lines=[Line("parsph", T_sim, Z_sim), Line(name, T_ref, Z_ref, "points")])
    return Result(value, p["tolerance"], passed, detail, s)


# ======================================================================= structure kinds
# Criteria for the elastic-solid validation cases (VALIDATION.md cases 1 and 2). Most work on
# diagnostics.csv (columns solid_kinetic_energy, strain_energy, angular_momentum, herr_max, the
# probe positions <name>_x ...); radii_symmetry reads the solid set of the snapshots.


def _column_list(v):
    if isinstance(v, str):
        return [_string(v)]
    if not isinstance(v, (list, tuple)) or not v:
        raise ValueError(f"expected a column name or a non-empty list of column names, got {v!r}")
    return [_string(c) for c in v]


def _optional_positive(v):
    return None if v is None else _positive(v)


def _optional_vector(v):
    return None if v is None else _vector(v)


def _points(v):
    if not isinstance(v, (list, tuple)) or len(v) < 2:
        raise ValueError(f"expected a list of at least two points (each a list of numbers), got {v!r}")
    pts = [_vector(p) for p in v]
    if len({len(p) for p in pts}) != 1:
        raise ValueError(f"all points need the same number of coordinates, got {v!r}")
    return pts


def _at_all(v):
    if v is None or v == "all":
        return "all"
    if v == "last":
        return "last"
    try:
        return _number(v)
    except ValueError:
        raise ValueError(f"expected 'all', 'last' or a time in seconds, got {v!r}") from None


def _count(v):
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ValueError(f"expected a whole number >= 1, got {v!r}")
    return v


#: Hysteresis of the crossing detection, as a fraction of the largest excursion: a crossing
#: counts only once the signal has gone beyond +-_BAND * max|s| on the other side, so jitter
#: about the crossing level does not count as extra crossings.
_BAND = 0.01


def _diag(run: Run, names: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(time, columns)`` of diagnostics.csv, checking that ``time`` and ``names`` exist, are
    numeric and that there is at least one row."""
    d = run.diagnostics()
    need = list(dict.fromkeys(["time", *names]))
    missing = [c for c in need if c not in d]
    if missing:
        raise PostError(f"{run.diagnostics_path}: no column {', '.join(map(repr, missing))} "
                        f"(columns: {', '.join(d)})")
    bad = [c for c in need if d[c].dtype.kind != "f"]
    if bad:
        raise PostError(f"{run.diagnostics_path}: column {', '.join(map(repr, bad))} is not numeric")
    if d["time"].size == 0:
        raise PostError(f"{run.diagnostics_path} has no rows")
    return d["time"], d


def _summed(d: dict, cols: list[str]) -> np.ndarray:
    return np.sum([d[c] for c in cols], axis=0)


def _first_bad(t: np.ndarray, q: np.ndarray) -> str:
    bad = ~np.isfinite(q)
    return f"{int(bad.sum())} non-finite values, the first at t = {float(t[np.argmax(bad)]):.6g} s"


def _crossings(t: np.ndarray, s: np.ndarray) -> list[tuple[float, int]]:
    """Crossings of ``s`` through 0 as ``(time, direction)`` (+1 upward, -1 downward), with the
    hysteresis ``_BAND``; the time is the last sign change of s between leaving one side and
    reaching the other, interpolated linearly between rows."""
    amp = float(np.max(np.abs(s))) if s.size else 0.0
    band = _BAND * amp
    side = np.where(s > band, 1, np.where(s < -band, -1, 0))
    idx = np.flatnonzero(side)
    out = []
    for k in range(1, idx.size):
        a, b = idx[k - 1], idx[k]
        new = int(side[b])
        if new == side[a]:
            continue
        seg = s[a:b + 1]
        if new > 0:
            js = np.flatnonzero((seg[:-1] < 0) & (seg[1:] >= 0))
        else:
            js = np.flatnonzero((seg[:-1] > 0) & (seg[1:] <= 0))
        j = a + int(js[-1])
        tc = t[j] + (t[j + 1] - t[j]) * (-s[j]) / (s[j + 1] - s[j])
        out.append((float(tc), new))
    return out


def _lobes(d: np.ndarray) -> list[tuple[int, int, int, bool]]:
    """Excursions of ``d`` to one side of 0, as ``(start, end, side, complete)`` row ranges
    ``[start, end)``: a lobe starts at the first row beyond +-_BAND * max|d| on its side and is
    complete once d has gone beyond the band on the other side (the next lobe's start)."""
    amp = float(np.max(np.abs(d))) if d.size else 0.0
    band = _BAND * amp
    side = np.where(d > band, 1, np.where(d < -band, -1, 0))
    idx = np.flatnonzero(side)
    if amp == 0 or idx.size == 0:
        return []
    starts = [int(idx[0])] + [int(idx[k]) for k in range(1, idx.size) if side[idx[k]] != side[idx[k - 1]]]
    ends = starts[1:] + [d.size]
    return [(s0, e0, int(side[s0]), k < len(starts) - 1) for k, (s0, e0) in enumerate(zip(starts, ends))]


def _peak(t: np.ndarray, d: np.ndarray, lobe) -> tuple[float, float]:
    """``(|d| at the extremum of the lobe, its time)``."""
    s0, e0, side, _ = lobe
    j = s0 + int(np.argmax(side * d[s0:e0]))
    return float(abs(d[j])), float(t[j])


def _displacement(run: Run, column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(time, q, d = q - q(first row))`` of a diagnostics column."""
    t, d = _diag(run, [column])
    q = d[column]
    return t, q, q - q[0]


def _d_plot(title: str, column: str, t, d, lines=(), hlines=()) -> Series:
    return Series(title=title, xlabel="time [s]", ylabel=f"d = {column} - {column}(t0)",
                  lines=[Line(f"d ({column})", t, d), *lines], hlines=list(hlines))


@criterion("conserved_quantity", columns=(_REQUIRED, _column_list), tolerance=(_REQUIRED, _nonneg),
           t_max=(None, _optional_positive))
def conserved_quantity(run: Run, p: dict, *, series: bool = False) -> Result:
    """A diagnostics quantity stays at its initial value, relatively.

    ``q`` = sum of ``columns`` per row of diagnostics.csv, ``q0`` its first row. Value:
    ``max |q - q0| / |q0|`` over the rows with ``time <= t_max`` (a non-finite q gives inf).
    Target ``tolerance``. Passed if ``value <= tolerance``. An error (exit 2) when ``q0 == 0``:
    the relative change is undefined (for a quantity that should stay at zero, such as linear
    momentum, use ``column_max``).

    Parameters:
      columns    diagnostics column name, or a list of names that are summed (required), e.g.
                 angular_momentum, or [solid_kinetic_energy, strain_energy]
      tolerance  relative tolerance, e.g. 0.005 (required)
      t_max      optional: only rows with time <= t_max [s] count (default: all rows)
    Series (plot): (q - q0)/|q0| against time, with +-tolerance.
    """
    cols = p["columns"]
    label = " + ".join(cols)
    t, d = _diag(run, cols)
    q = _summed(d, cols)
    q0 = float(q[0])
    if not math.isfinite(q0):
        raise PostError(f"conserved_quantity: {label} is not finite in the first row of {run.diagnostics_path}")
    if q0 == 0.0:
        raise PostError(f"conserved_quantity: {label} is 0 in the first row (t = {t[0]:.6g} s) of "
                        f"{run.diagnostics_path}: the relative change |q - q0|/|q0| is undefined "
                        f"(for a quantity that should stay at zero use kind column_max)")
    sel = np.ones(t.size, bool) if p["t_max"] is None else t <= p["t_max"]
    if not np.any(sel):
        raise PostError(f"conserved_quantity: no diagnostics row with t <= t_max = {p['t_max']:g} s")
    ts, rel = t[sel], np.abs(q[sel] - q0) / abs(q0)
    window = f"{int(sel.sum())} rows, t = {ts[0]:.6g}..{ts[-1]:.6g} s"
    if p["t_max"] is not None and t[-1] < p["t_max"]:
        window += f" (the series ends before t_max = {p['t_max']:g} s)"
    if not np.all(np.isfinite(rel)):
        value, passed = math.inf, False
        detail = f"{label}: q0 = {q0:.6g}; {_first_bad(ts, rel)} over {window}"
    else:
        w = int(np.argmax(rel))
        value = float(rel[w])
        passed = bool(value <= p["tolerance"])
        detail = (f"{label}: q0 = {q0:.6g}, max |q - q0|/|q0| = {value:.3e} ({value:.3%}) at t = {ts[w]:.6g} s "
                  f"(q = {q[sel][w]:.6g}) over {window}; tolerance {p['tolerance']:.3%}")
    s = None
    if series:
        s = Series(title=f"relative change of {label}", xlabel="time [s]", ylabel="(q - q0)/|q0|",
                   lines=[Line(label, ts, (q[sel] - q0) / abs(q0))],
                   hlines=[(p["tolerance"], "+tolerance"), (-p["tolerance"], "-tolerance")])
    return Result(value, p["tolerance"], passed, detail, s)


@criterion("energy_budget", columns=(_REQUIRED, _column_list), min_ratio=(_REQUIRED, _positive),
           max_excess=(_REQUIRED, _nonneg))
def energy_budget(run: Run, p: dict, *, series: bool = False) -> Result:
    """Total energy of a dissipative scheme: not too much lost by the end, never gained.

    ``E`` = sum of ``columns`` per row of diagnostics.csv, ``E0`` its first row (must be > 0).
    Value: ``E_last / E0`` (last row). Target ``min_ratio``. Passed if
    ``E_last >= min_ratio * E0`` and ``max(E) / E0 - 1 <= max_excess`` (every row); a
    non-finite E fails. The detail gives both numbers.

    Parameters:
      columns     diagnostics column name, or a list of names that are summed (required), e.g.
                  [solid_kinetic_energy, strain_energy]
      min_ratio   smallest allowed E_last / E0 (required), e.g. 0.97
      max_excess  largest allowed max(E) / E0 - 1 (required), e.g. 0.001
    Series (plot): E / E0 against time, with min_ratio and 1 + max_excess.
    """
    cols = p["columns"]
    label = " + ".join(cols)
    t, d = _diag(run, cols)
    E = _summed(d, cols)
    E0 = float(E[0])
    if not (math.isfinite(E0) and E0 > 0):
        raise PostError(f"energy_budget: {label} = {E0:.6g} in the first row of {run.diagnostics_path}; "
                        f"E0 must be a positive number")
    value = float(E[-1] / E0)
    if not np.all(np.isfinite(E)):
        passed = False
        detail = f"{label}: E0 = {E0:.6g}; {_first_bad(t, E)}"
        value = value if math.isfinite(value) else math.inf
    else:
        w = int(np.argmax(E))
        excess = float(E[w] / E0 - 1.0)
        low, high = value >= p["min_ratio"], excess <= p["max_excess"]
        passed = bool(low and high)
        detail = (f"{label}: E0 = {E0:.6g}; E_last/E0 = {value:.6f} at t = {t[-1]:.6g} s "
                  f"(min_ratio {p['min_ratio']:g}: {'ok' if low else 'too much lost'}); "
                  f"max(E)/E0 - 1 = {excess:.3e} at t = {t[w]:.6g} s "
                  f"(max_excess {p['max_excess']:g}: {'ok' if high else 'energy gained'}); {t.size} rows")
    s = None
    if series:
        s = Series(title=f"energy budget {label}", xlabel="time [s]", ylabel="E / E0",
                   lines=[Line(label, t, E / E0)],
                   hlines=[(p["min_ratio"], "min_ratio"), (1.0 + p["max_excess"], "1 + max_excess")])
    return Result(value, p["min_ratio"], passed, detail, s)


@criterion("column_max", column=(_REQUIRED, _string), limit=(_REQUIRED, _number))
def column_max(run: Run, p: dict, *, series: bool = False) -> Result:
    """Largest value of a diagnostics column, over every row, against a limit.

    Value: ``max`` of the column over all rows of diagnostics.csv (inf when a value is not
    finite). Target ``limit``. Passed if ``value < limit``.

    Parameters:
      column  diagnostics column (required), e.g. herr_max
      limit   the value must stay below it (required), e.g. 0.05
    Series (plot): the column against time, with the limit.
    """
    col = p["column"]
    t, d = _diag(run, [col])
    q = d[col]
    if not np.all(np.isfinite(q)):
        value, passed = math.inf, False
        detail = f"{col}: {_first_bad(t, q)} over {t.size} rows (limit {p['limit']:g})"
    else:
        w = int(np.argmax(q))
        value = float(q[w])
        passed = bool(value < p["limit"])
        detail = (f"max {col} = {value:.6g} at t = {t[w]:.6g} s over {t.size} rows, t = {t[0]:.6g}..{t[-1]:.6g} s "
                  f"(limit {p['limit']:g})")
    s = None
    if series:
        s = Series(title=f"{col}", xlabel="time [s]", ylabel=col, lines=[Line(col, t, q)],
                   hlines=[(p["limit"], "limit")])
    return Result(value, p["limit"], passed, detail, s)


@criterion("radii_symmetry", set=("solid", _string), points=(_REQUIRED, _points), center=(None, _optional_vector),
           at=("all", _at_all), tolerance=(_REQUIRED, _nonneg))
def radii_symmetry(run: Run, p: dict, *, series: bool = False) -> Result:
    """Symmetry of a body: equivalent material points stay at the same distance from a centre.

    For each of ``points`` the particle of the set whose reference position ``X`` is nearest to
    it is chosen once, in the first snapshot (``x`` of the first snapshot when the set has no
    ``X`` field; the detail says so). In every snapshot considered, their radii
    ``r = |x - center|`` give ``spread = (max r - min r) / mean r``. Value: the largest spread
    over the snapshots considered (inf for a non-finite one). Target ``tolerance``. Passed if
    ``value <= tolerance``.

    Parameters:
      set        particle set (default ``solid``)
      points     list of at least two reference points, one number per axis each [m]
                 (required), e.g. the four corners of a square
      center     the centre the radii are measured from [m] (default: the origin)
      at         ``all`` (default: every snapshot), ``last``, or a time [s]: the snapshot
                 nearest to it
      tolerance  largest allowed spread, e.g. 0.01 (required)
    Series (plot): spread per snapshot against time, with the tolerance.
    """
    if not run.snapshots:
        raise PostError(f"{run.path} has no snapshots")
    dim = run.dim
    pts = np.array(p["points"])
    if pts.shape[1] != dim:
        raise PostError(f"radii_symmetry: points need {dim} coordinates in a {dim}D run, got {pts.shape[1]}")
    center = np.zeros(dim) if p["center"] is None else np.array(p["center"])
    if center.size != dim:
        raise PostError(f"radii_symmetry: center needs {dim} coordinates in a {dim}D run, got {center.size}")
    sets = run.sets(0)
    if p["set"] not in sets:
        raise PostError(f"{run.snapshots[0]}: no particle set {p['set']!r} (sets: {', '.join(sorted(sets)) or 'none'})")
    ref_field = "X" if "X" in sets[p["set"]]["fields"] else "x"
    X = run.read(0, p["set"], [ref_field])
    gid_all, Xr = X["gid"], X[ref_field]
    if gid_all.size == 0:
        raise PostError(f"{run.snapshots[0]}: set {p['set']!r} is empty")
    dist = np.linalg.norm(Xr[None, :, :] - pts[:, None, :], axis=2)
    pick = np.argmin(dist, axis=1)
    if np.unique(pick).size != pick.size:
        raise PostError(f"radii_symmetry: two points have the same nearest particle (gid {gid_all[pick].tolist()}): "
                        f"the points must be farther apart than the particle spacing")
    gids = gid_all[pick]
    far = float(np.max(dist[np.arange(pick.size), pick]))
    if p["at"] == "all":
        which = list(range(len(run.snapshots)))
    else:
        which = [snapshot_at(run, p["at"])]
    spreads, radii = [], []
    for k in which:
        d = run.read(k, p["set"], ["x"])
        pos = np.searchsorted(d["gid"], gids)
        pos = np.minimum(pos, d["gid"].size - 1)
        if d["gid"].size == 0 or not np.array_equal(d["gid"][pos], gids):
            raise PostError(f"{run.snapshots[k]}: set {p['set']!r} lacks some of the chosen particles "
                            f"(gid {gids.tolist()})")
        r = np.linalg.norm(d["x"][pos] - center, axis=1)
        mean = float(np.mean(r))
        sp = (float(np.max(r)) - float(np.min(r))) / mean if mean > 0 else math.inf
        spreads.append(sp if math.isfinite(sp) else math.inf)
        radii.append(r)
    spreads = np.array(spreads)
    w = int(np.argmax(spreads))
    value = float(spreads[w])
    passed = bool(value <= p["tolerance"])
    t = run.times[which]
    chosen = f"particles gid {gids.tolist()} nearest to the points (farthest |{ref_field} - point| = {far:.3g} m)"
    if ref_field == "x":
        chosen += "; the set has no X field: chosen by x of the first snapshot"
    detail = (f"largest spread (max r - min r)/mean r = {value:.3e} ({value:.3%}) at t = {t[w]:.6g} s "
              f"(radii {', '.join(f'{x:.6g}' for x in radii[w])} m) over {len(which)} snapshot(s); {chosen}; "
              f"tolerance {p['tolerance']:.3%}")
    s = None
    if series:
        s = Series(title=f"radii symmetry of {p['set']}", xlabel="time [s]", ylabel="(max r - min r) / mean r",
                   lines=[Line("spread", t, spreads, "line" if len(which) > 1 else "points")],
                   hlines=[(p["tolerance"], "tolerance")])
    return Result(value, p["tolerance"], passed, detail, s)


@criterion("oscillation_period", column=(_REQUIRED, _string), period=(_REQUIRED, _positive),
           tolerance=(_REQUIRED, _nonneg), t_min=(None, _optional_number))
def oscillation_period(run: Run, p: dict, *, series: bool = False) -> Result:
    """Period of an oscillating diagnostics column (e.g. a probe position) against theory.

    ``d(t) = q(t) - q(first row)`` over the rows with ``time >= t_min``. Crossings of d through
    its mean over those rows are found with linear interpolation between rows (with a
    hysteresis of 1 % of the largest excursion, so jitter about the mean adds no crossings).
    Value: the mean spacing of same-direction crossings over the whole series,
    ``(sum of (last - first) crossing time, upward and downward) / (number of spacings)``.
    Target ``period``. Passed if ``|value - period| <= tolerance * period``. Fewer than two
    crossings in the same direction (less than one cycle) fails with an explanation.

    Parameters:
      column     diagnostics column (required), e.g. tip_y
      period     analytical period [s] (required), e.g. 0.2541
      tolerance  relative tolerance, e.g. 0.03 (required)
      t_min      optional: only rows with time >= t_min [s] (default: all rows)
    Series (plot): d against time, its mean and the crossings.
    """
    col, P = p["column"], p["period"]
    t, q, dd = _displacement(run, col)
    sel = np.ones(t.size, bool) if p["t_min"] is None else t >= p["t_min"]
    t, dd = t[sel], dd[sel]
    if t.size < 3:
        return Result(None, P, False, f"{t.size} diagnostics rows of {col}"
                      + (f" with t >= t_min = {p['t_min']:g} s" if p["t_min"] is not None else "")
                      + ": too few to measure a period")
    if not np.all(np.isfinite(dd)):
        return Result(None, P, False, f"{col}: {_first_bad(t, dd)}: no period measured")
    mean = float(np.mean(dd))
    cr = _crossings(t, dd - mean)
    up = [c for c, k in cr if k > 0]
    down = [c for c, k in cr if k < 0]
    n_up, n_down = max(len(up) - 1, 0), max(len(down) - 1, 0)
    span = f"t = {t[0]:.6g}..{t[-1]:.6g} s"
    s = None
    if series:
        s = _d_plot(f"oscillation of {col}", col, t, dd,
                    lines=[Line("crossings of the mean", np.array([c for c, _ in cr]), np.full(len(cr), mean), "points")],
                    hlines=[(mean, "mean of d")])
    if n_up + n_down == 0:
        return Result(None, P, False,
                      f"{len(up)} upward and {len(down)} downward crossings of the mean of d = {col} - {col}(t0) over "
                      f"{span}: a period needs at least two crossings in the same direction (one full cycle); "
                      f"run longer", s)
    total = (up[-1] - up[0] if n_up else 0.0) + (down[-1] - down[0] if n_down else 0.0)
    value = total / (n_up + n_down)
    err = (value - P) / P
    passed = bool(abs(value - P) <= p["tolerance"] * P)
    detail = (f"measured period {value:.6g} s from the crossings of the mean of d = {col} - {col}(t0) over {span}: "
              f"{n_up} upward + {n_down} downward crossing spacings (cycles) used; analytical {P:.6g} s, "
              f"error {err:+.3%} (tolerance {p['tolerance']:.3%})")
    return Result(value, P, passed, detail, s)


@criterion("oscillation_amplitude", column=(_REQUIRED, _string), amplitude=(_REQUIRED, _positive),
           tolerance=(_REQUIRED, _nonneg))
def oscillation_amplitude(run: Run, p: dict, *, series: bool = False) -> Result:
    """First peak of an oscillation (e.g. a probe displacement) against theory.

    ``d(t) = q(t) - q(first row)``. The first excursion of d starts at the first row with
    ``|d| > 1 %`` of max |d| and ends when d has gone through zero to beyond -1 % on the other
    side (about half a period). Value: max |d| over that first excursion. Target ``amplitude``.
    Passed if ``|value - amplitude| <= tolerance * amplitude``. A series in which d never comes
    back through zero (first peak not complete) fails with an explanation.

    Parameters:
      column     diagnostics column (required), e.g. tip_y
      amplitude  analytical first-peak |d| (required), e.g. 0.02306 [m]
      tolerance  relative tolerance, e.g. 0.05 (required)
    Series (plot): d against time, the first peak and +-amplitude on its side.
    """
    col, A = p["column"], p["amplitude"]
    t, q, dd = _displacement(run, col)
    if not np.all(np.isfinite(dd)):
        return Result(None, A, False, f"{col}: {_first_bad(t, dd)}: no amplitude measured")
    lobes = _lobes(dd)
    if not lobes:
        return Result(None, A, False, f"d = {col} - {col}(t0) is 0 in all {t.size} rows: nothing oscillates")
    value, tp = _peak(t, dd, lobes[0])
    side = lobes[0][2]
    s = None
    if series:
        s = _d_plot(f"first peak of {col}", col, t, dd, lines=[Line("first peak", np.array([tp]),
                                                                     np.array([side * value]), "points")],
                    hlines=[(side * A, "analytical amplitude")])
    if not lobes[0][3]:
        return Result(None, A, False,
                      f"d = {col} - {col}(t0) does not come back through zero after its first excursion "
                      f"(max |d| = {value:.6g} at t = {tp:.6g} s, series ends at t = {t[-1]:.6g} s): the first peak is "
                      f"not complete; run longer", s)
    err = (value - A) / A
    passed = bool(abs(value - A) <= p["tolerance"] * A)
    t_end = float(t[lobes[1][0]])
    detail = (f"first peak |d| = {value:.6g} at t = {tp:.6g} s (d = {col} - {col}(t0), "
              f"{'positive' if side > 0 else 'negative'} first excursion, back through zero by t = {t_end:.6g} s); "
              f"analytical {A:.6g}, error {err:+.3%} (tolerance {p['tolerance']:.3%})")
    return Result(value, A, passed, detail, s)


@criterion("amplitude_decay", column=(_REQUIRED, _string), periods=(_REQUIRED, _count),
           tolerance=(_REQUIRED, _nonneg))
def amplitude_decay(run: Run, p: dict, *, series: bool = False) -> Result:
    """Loss of oscillation amplitude over a number of cycles (numerical damping).

    ``d(t) = q(t) - q(first row)`` is split at its zero crossings into excursions (with a
    hysteresis of 1 % of max |d|; see oscillation_amplitude). ``A_1`` = max |d| of the first
    excursion, ``A_k`` = max |d| of the excursion ``periods`` cycles later (excursion number
    ``2 periods``, same sign as the first; one cycle = one same-direction crossing spacing).
    Value: ``1 - A_k / A_1`` (negative when the amplitude grew). Target ``tolerance``. Passed if
    ``value <= tolerance``. A series too short to hold that excursion complete fails with an
    explanation.

    Parameters:
      column     diagnostics column (required), e.g. tip_y
      periods    number of cycles between the two peaks (required), e.g. 3
      tolerance  largest allowed decay, e.g. 0.05 (required)
    Series (plot): d against time and the two peaks.
    """
    col, n = p["column"], p["periods"]
    t, q, dd = _displacement(run, col)
    if not np.all(np.isfinite(dd)):
        return Result(None, p["tolerance"], False, f"{col}: {_first_bad(t, dd)}: no decay measured")
    lobes = _lobes(dd)
    if not lobes:
        return Result(None, p["tolerance"], False, f"d = {col} - {col}(t0) is 0 in all {t.size} rows: nothing oscillates")
    m = 2 * n
    complete = sum(1 for lb in lobes if lb[3])
    peaks = [_peak(t, dd, lb) for lb in lobes]
    s = None
    if series:
        use = peaks[:1] + ([peaks[m]] if len(peaks) > m else [])
        s = _d_plot(f"amplitude decay of {col} over {n} cycles", col, t, dd,
                    lines=[Line("peaks compared", np.array([x[1] for x in use]),
                                np.array([lobes[0][2] * x[0] for x in use]), "points")])
    if complete <= m:
        return Result(None, p["tolerance"], False,
                      f"series too short: d = {col} - {col}(t0) has {complete} complete half-cycles (excursions "
                      f"between zero crossings) up to t = {t[-1]:.6g} s; comparing the first peak with the one "
                      f"{n} cycles later needs {m + 1}: run longer", s)
    (A1, t1), (Ak, tk) = peaks[0], peaks[m]
    value = 1.0 - Ak / A1
    passed = bool(value <= p["tolerance"])
    detail = (f"A_1 = {A1:.6g} at t = {t1:.6g} s, A_{n + 1} = {Ak:.6g} at t = {tk:.6g} s ({n} cycles later, "
              f"mean cycle {(tk - t1) / n:.6g} s); decay 1 - A_{n + 1}/A_1 = {value:+.3%}"
              + (" (the amplitude grew)" if value < 0 else "") + f" (tolerance {p['tolerance']:.3%})")
    return Result(value, p["tolerance"], passed, detail, s)


def _other_run_path(run: Run, p: dict) -> tuple[Path, Path, str]:
    """``(path, shown, how)`` of the other run of a comparison criterion (parameters ``other``
    and ``command``): ``other`` as given when absolute, else relative to this run's directory;
    ``shown`` is the normalised path for messages; ``how`` says how to make the other run."""
    other_path = Path(p["other"]).expanduser()
    if not other_path.is_absolute():
        other_path = run.path / other_path
    shown = Path(os.path.normpath(other_path))  # run/../orig -> orig, for the messages only
    how = (f"make it first with: {p['command']}" if p["command"] else
           f"make it first with `parsph run <case file> --out {shown}` and the comparison settings "
           f"(the criterion's parameter 'command' can name the exact command)")
    return other_path, shown, how


def _other_column(other: Run, col: str):
    """``(state, status dict, time, column)`` of the other run; time and column are None when it
    has no diagnostics.csv (or, for a failed run only, an unreadable one)."""
    state, st = None, {}
    if other.status_path.is_file():
        st = other.status()
        state = st.get("state")
    t2 = q2 = None
    if other.diagnostics_path.is_file():
        try:
            t2, d2 = _diag(other, [col])
            q2 = d2[col]
        except PostError:
            if state != "failed":
                raise
    return state, st, t2, q2


@criterion("ratio_to_run", other=(_REQUIRED, _string), column=(_REQUIRED, _string), min_ratio=(_REQUIRED, _positive),
           command=(None, _optional_string))
def ratio_to_run(run: Run, p: dict, *, series: bool = False) -> Result:
    """Another run of the case (e.g. the original model) is at least ``min_ratio`` times worse.

    Value: ``max(column in the other run) / max(column in this run)`` over all rows of each
    diagnostics.csv (inf when the other run's column has a non-finite value). Target
    ``min_ratio``. Passed if ``value >= min_ratio``, or if the other run's status.json says
    ``state: failed`` (it blew up; value inf, the detail says so). A missing other run is an
    error (exit 2) whose message names the command that makes it.

    Parameters:
      other      the other run directory (required): absolute, or relative to this run's
                 directory (e.g. ../spinning_square_2d_original)
      column     diagnostics column compared (required), e.g. herr_max
      min_ratio  smallest allowed ratio (required), e.g. 2.0
      command    optional: the command that makes the other run, quoted in the error message
                 when it is missing (e.g. "parsph run cases/spinning_square_2d.yaml --out
                 out/spinning_square_2d_original --set structures[0].preset=original")
    Series (plot): the column of both runs against time.
    """
    col = p["column"]
    other_path, shown, how = _other_run_path(run, p)
    if not other_path.is_dir():
        raise PostError(f"ratio_to_run: the other run {shown} does not exist; {how}")
    try:
        other = Run(other_path)
    except PostError as exc:
        raise PostError(f"ratio_to_run: {exc}; {how}") from None
    t, d = _diag(run, [col])
    mine = d[col]
    mine_max = float(np.max(mine)) if np.all(np.isfinite(mine)) else math.nan
    state, st, t2, q2 = _other_column(other, col)
    s = None
    if series:
        lines = [Line(f"this run ({run.path.name})", t, mine)]
        if q2 is not None:
            lines.append(Line(f"other run ({shown.name})", t2, q2))
        s = Series(title=f"{col}: this run and {shown.name}", xlabel="time [s]", ylabel=col, lines=lines)
    mine_txt = f"this run max {col} = {mine_max:.6g}"
    if state == "failed":
        at = f" at step {st.get('step')}, t = {st.get('time')}" if "step" in st or "time" in st else ""
        msg = f": {st.get('message')}" if st.get("message") else ""
        before = ""
        if q2 is not None and q2.size:
            fin = q2[np.isfinite(q2)]
            if fin.size:
                before = f"; its max {col} before failing was {float(np.max(fin)):.6g}"
        return Result(math.inf, p["min_ratio"], True,
                      f"the other run {shown} failed (blew up){at}{msg}{before}; {mine_txt}: counts as passed", s)
    if q2 is None:
        raise PostError(f"ratio_to_run: no diagnostics.csv in the other run {shown} (state {state!r}); {how}")
    note = f", state {state}" if state not in (None, "finished") else ""
    if not math.isfinite(mine_max):
        return Result(math.nan, p["min_ratio"], False,
                      f"this run's {col}: {_first_bad(t, mine)}: no ratio (other run {shown}{note})", s)
    if not np.all(np.isfinite(q2)):
        return Result(math.inf, p["min_ratio"], True,
                      f"the other run {shown}{note} blew up: {col} has {_first_bad(t2, q2)}; {mine_txt}", s)
    other_max = float(np.max(q2))
    if mine_max == 0.0:
        value = math.inf if other_max > 0 else math.nan
    else:
        value = other_max / mine_max
    passed = bool(value >= p["min_ratio"])
    detail = (f"max {col}: other run {other_max:.6g} ({shown}{note}) vs this run {mine_max:.6g}: "
              f"ratio {value:.4g} (min_ratio {p['min_ratio']:g})")
    return Result(value, p["min_ratio"], passed, detail, s)


# ======================================================================= fluid–structure kinds
# Criteria for the fluid–structure validation cases (VALIDATION.md cases 3, 4 and 5), on
# diagnostics.csv: probe displacements (tip_x, mid_y ...), the coupling force (fsi_force_x ...),
# the smallest fluid–structure distance, the RMS velocity divergence ... Where a kind has
# ``displacement: true`` it works on ``d = q - q(first row)`` like the structure kinds above.


class _Unmeasured(Exception):
    """The quantity cannot be measured on this series: the criterion fails with this message."""


def _bool(v):
    if not isinstance(v, bool):
        raise ValueError(f"expected true or false, got {v!r}")
    return v


def _nonzero(v):
    v = _number(v)
    if v == 0:
        raise ValueError("expected a non-zero number (the tolerance is relative to it), got 0")
    return v


def _sign(v):
    if isinstance(v, str) and v.strip() in ("+1", "-1"):
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v not in (1, -1):
        raise ValueError(f"expected +1 (positive) or -1 (negative), got {v!r}")
    return int(v)


def _time_window(v):
    """``t0``, ``[t0]`` or ``[t0, t1]`` (t1 may be null: the end of the series) -> ``[t0, t1 or None]``."""
    try:
        if isinstance(v, (list, tuple)) and len(v) in (1, 2):
            t0 = _number(v[0])
            t1 = None if len(v) == 1 or v[1] is None else _number(v[1])
        else:
            t0, t1 = _number(v), None
    except ValueError:
        raise ValueError(f"expected a start time t0 [s], [t0] or [t0, t1], got {v!r}") from None
    if t1 is not None and not t0 < t1:
        raise ValueError(f"expected [t0, t1] with t0 < t1, got {v!r}")
    return [t0, t1]


def _optional_time_window(v):
    return None if v is None else _time_window(v)


def _choice(*names):
    def check(v):
        if v not in names:
            raise ValueError(f"expected one of {', '.join(names)}, got {v!r}")
        return v
    return check


def _cycles(v):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ValueError(f"expected [first, last] cycle numbers (from 1), got {v!r}")
    a, b = (_count(c) for c in v)
    if a > b:
        raise ValueError(f"expected [first, last] with first <= last, got {v!r}")
    return [a, b]


def _optional_cycles(v):
    return None if v is None else _cycles(v)


def _signal(run: Run, column: str, displacement: bool):
    """``(time, signal, label)``: the column, or ``d = q - q(first row)`` when ``displacement``."""
    t, q, dd = _displacement(run, column)
    if displacement:
        return t, dd, f"d = {column} - {column}(t0)"
    return t, q, column


def _increasing(run: Run, t: np.ndarray):
    if t.size > 1 and not np.all(np.diff(t) > 0):
        k = int(np.argmax(~(np.diff(t) > 0)))
        raise PostError(f"{run.diagnostics_path}: the time column is not increasing "
                        f"(row {k + 2}: t = {t[k + 1]:.9g} s after t = {t[k]:.9g} s)")


def _span(t: np.ndarray, t0: float | None, t1: float | None, what: str) -> tuple[float, float]:
    """The part ``[ta, tb]`` of the window ``[t0, t1]`` (None: the first / last row) that the rows
    cover. A window end beyond the rows by more than one median row spacing is not covered
    (``_Unmeasured``); within that, the window is clipped to the rows."""
    if t.size < 2:
        raise _Unmeasured(f"{t.size} diagnostics row(s): {what} needs at least two")
    gap = float(np.median(np.diff(t)))
    lo = float(t[0]) if t0 is None else t0
    hi = float(t[-1]) if t1 is None else t1
    cover = f"the diagnostics rows cover t = {t[0]:.6g}..{t[-1]:.6g} s"
    if lo < t[0] - gap:
        raise _Unmeasured(f"{what}: the window starts at t = {lo:.6g} s, before the series ({cover})")
    if hi > t[-1] + gap:
        raise _Unmeasured(f"{what}: the series ends before the window end t = {hi:.6g} s ({cover}); run longer")
    ta, tb = max(lo, float(t[0])), min(hi, float(t[-1]))
    if not tb > ta:
        raise _Unmeasured(f"{what}: the window t = {lo:.6g}..{hi:.6g} s is empty ({cover})")
    return ta, tb


def _window_rows(t: np.ndarray, y: np.ndarray, ta: float, tb: float) -> tuple[np.ndarray, np.ndarray, int]:
    """``(tw, yw, n)``: the rows strictly inside ``(ta, tb)`` (``n`` of them) with values
    interpolated linearly at ``ta`` and ``tb`` added at the ends."""
    inner = (t > ta) & (t < tb)
    tw = np.concatenate([[ta], t[inner], [tb]])
    yw = np.concatenate([[np.interp(ta, t, y)], y[inner], [np.interp(tb, t, y)]])
    return tw, yw, int(inner.sum())


def _time_mean(tw: np.ndarray, yw: np.ndarray) -> float:
    """Time-weighted (trapezoid) mean of the samples ``yw`` at times ``tw``."""
    return float(np.sum(0.5 * (yw[1:] + yw[:-1]) * np.diff(tw)) / (tw[-1] - tw[0]))


def _pct(x: float) -> str:
    return f"{x:+.2%}".replace("%", " %")


@criterion("time_average", column=(_REQUIRED, _string), window=(_REQUIRED, _time_window),
           target=(_REQUIRED, _nonzero), tolerance=(_REQUIRED, _nonneg), displacement=(True, _bool))
def time_average(run: Run, p: dict, *, series: bool = False) -> Result:
    """Time average of a diagnostics column (e.g. a mid-span deflection) against theory.

    ``d = q - q(first row)`` (``displacement: true``, the default) or ``d = q``. Value: the
    time-weighted mean of d over the window, ``integral of d dt / (t1 - t0)`` by the trapezoid
    rule over the rows inside the window, with d interpolated linearly at its two ends (so rows
    need not be evenly spaced). Target ``target``. Passed if
    ``|value - target| <= tolerance * |target|``. A window the rows do not cover (an end
    beyond the series by more than one median row spacing; within that it is clipped to the
    rows) or a non-finite d in it fails with an explanation.

    Parameters:
      column        diagnostics column (required), e.g. mid_y
      window        [t0, t1] [s], or [t0] / t0 for t0 to the end of the series (required),
                    e.g. [0.5, 1.0]: the last half of a 1 s run
      target        expected mean (required, non-zero), e.g. -6.85e-5 [m]
      tolerance     relative tolerance, e.g. 0.05 (required)
      displacement  true (default): average q - q(first row); false: average q itself
    Series (plot): d against time, its mean over the window and the target.
    """
    col, target = p["column"], p["target"]
    t, y, label = _signal(run, col, p["displacement"])
    _increasing(run, t)
    s = None
    if series:
        s = Series(title=f"time average of {col}", xlabel="time [s]", ylabel=label, lines=[Line(label, t, y)],
                   hlines=[(target, "target")])
    try:
        ta, tb = _span(t, *p["window"], "a time average")
    except _Unmeasured as exc:
        return Result(None, target, False, f"{col}: {exc}", s)
    tw, yw, n = _window_rows(t, y, ta, tb)
    if not np.all(np.isfinite(yw)):
        return Result(None, target, False, f"{label}: {_first_bad(tw, yw)} in the window t = {ta:.6g}..{tb:.6g} s", s)
    value = _time_mean(tw, yw)
    err = value / target - 1.0
    passed = bool(abs(value - target) <= p["tolerance"] * abs(target))
    if s is not None:
        s.lines.append(Line(f"mean over {ta:.6g}..{tb:.6g} s", np.array([ta, tb]), np.array([value, value])))
    clipped = "" if (p["window"][1] is None or tb >= p["window"][1]) else " (window clipped to the last row)"
    detail = (f"mean {label} = {value:.6g} over t = {ta:.6g}..{tb:.6g} s{clipped} ({n} rows inside, time-weighted) "
              f"vs target {target:.6g} ({_pct(err)}: value/target - 1; tolerance {p['tolerance']:.2%})")
    return Result(value, target, passed, detail, s)


@criterion("drift", column=(_REQUIRED, _string), interval=(_REQUIRED, _positive), tolerance=(_REQUIRED, _nonneg),
           displacement=(True, _bool))
def drift(run: Run, p: dict, *, series: bool = False) -> Result:
    """No drift at the end of a run: a column (e.g. a deflection) has settled.

    ``d = q - q(first row)`` (``displacement: true``, the default) or ``d = q``. ``t_end`` is
    the last row; ``d(t_end - interval)`` is interpolated linearly between rows. Value: the
    relative change ``|d(t_end) - d(t_end - interval)| / |d(t_end)|`` (inf when d(t_end) = 0 and
    d changed, nan when both are 0). Target ``tolerance``. Passed if ``value < tolerance``. A
    series shorter than ``interval`` or a non-finite d in the last interval fails.

    Parameters:
      column        diagnostics column (required), e.g. mid_y
      interval      time before the end the last value is compared with [s] (required), e.g. 0.1
      tolerance     largest relative change, e.g. 0.02 (required)
      displacement  true (default): use q - q(first row); false: q itself
    Series (plot): d against time and the two values compared.
    """
    col, tol = p["column"], p["tolerance"]
    t, y, label = _signal(run, col, p["displacement"])
    _increasing(run, t)
    te = float(t[-1])
    tb = te - p["interval"]
    s = None
    if series:
        s = Series(title=f"drift of {col} over the last {p['interval']:g} s", xlabel="time [s]", ylabel=label,
                   lines=[Line(label, t, y)])
    if tb < t[0]:
        return Result(None, tol, False, f"{col}: the series (t = {t[0]:.6g}..{te:.6g} s) is shorter than "
                                        f"interval = {p['interval']:g} s: no drift measured", s)
    k = max(int(np.searchsorted(t, tb, side="right")) - 1, 0)
    if not np.all(np.isfinite(y[k:])):
        return Result(None, tol, False, f"{label}: {_first_bad(t[k:], y[k:])} in the last {p['interval']:g} s", s)
    ye, yb = float(y[-1]), float(np.interp(tb, t, y))
    change = abs(ye - yb)
    if ye == 0.0:
        value = math.inf if change > 0 else math.nan
    else:
        value = change / abs(ye)
    passed = bool(value < tol)
    if s is not None:
        s.lines.append(Line("compared", np.array([tb, te]), np.array([yb, ye]), "points"))
    rel = f"{value:.3%} of |d(t_end)|" if math.isfinite(value) else f"relative change undefined ({label} is 0 at t_end)"
    detail = (f"{label}: {ye:.6g} at t_end = {te:.6g} s, {yb:.6g} at t_end - {p['interval']:g} s = {tb:.6g} s "
              f"(interpolated): change {change:.3g}, {rel} (tolerance {tol:.2%})")
    return Result(value, tol, passed, detail, s)


def _sine_fit(t: np.ndarray, y: np.ndarray, harmonics: int):
    """Dominant frequency of ``y(t)`` (rows in a window): ``(f, f_fft, amplitude, model)``.

    1. ``y`` is resampled linearly onto ``n = max(rows, 64)`` evenly spaced times over the window
       ``T = t[-1] - t[0]``; ``s = (t - t[0]) / T``; weights ``w = Hann(s) = sin^2(pi s)``.
    2. Coarse: the w-weighted least-squares line ``c0 + c1 s`` is removed, the residual times w is
       Fourier transformed zero-padded to >= 16 n points; ``f_fft`` = the largest peak with
       ``f >= 1/T`` (at least one cycle in the window), to about 1/(32 T).
    3. Fine: ``f`` minimises the w-weighted least-squares residual of
       ``c0 + c1 s + sum_k=1..harmonics (a_k cos 2 pi k f t + b_k sin 2 pi k f t)`` (linear in
       c, a, b for each f), on 21 points over ``f_fft +- 1/(4T)`` and then by golden section to
       1e-9 f.
    A sinusoid with up to ``harmonics`` harmonics on a linear trend is fitted exactly (the
    result is exact to round-off, whatever the window length); the Hann weight makes what is
    not modelled (noise, transients, other modes) leak little into the fit.
    """
    T = float(t[-1] - t[0])
    n = max(t.size, 64)
    s = np.linspace(0.0, 1.0, n)
    yu = np.interp(t[0] + s * T, t, y)
    w = np.sin(np.pi * s) ** 2
    sw = np.sqrt(w)
    trend = np.stack([np.ones(n), s], axis=1)
    c = np.linalg.lstsq(trend * sw[:, None], yu * sw, rcond=None)[0]
    r = (yu - trend @ c) * w
    if not np.any(np.abs(r) > 1e-12 * float(np.max(np.abs(yu)))):
        raise _Unmeasured("no oscillation in the window (the signal is a straight line)")
    nfft = 1 << int(math.ceil(math.log2(16 * n)))
    F = np.abs(np.fft.rfft(r, nfft))
    f = np.fft.rfftfreq(nfft, d=T / (n - 1))
    ok = np.flatnonzero((f >= 1.0 / T) & (f > 0))
    if ok.size == 0:
        raise _Unmeasured(f"the window T = {T:.6g} s holds no frequency >= 1/T below the Nyquist frequency")
    f_fft = float(f[ok[np.argmax(F[ok])]])
    yw = yu * sw

    def design(fr):
        cols = [trend]
        for k in range(1, harmonics + 1):
            ph = 2 * np.pi * k * fr * T * s
            cols.append(np.stack([np.cos(ph), np.sin(ph)], axis=1))
        return np.concatenate(cols, axis=1)

    def residual(fr):
        A = design(fr) * sw[:, None]
        coef = np.linalg.lstsq(A, yw, rcond=None)[0]
        e = yw - A @ coef
        return float(e @ e)

    grid = np.linspace(f_fft - 0.25 / T, f_fft + 0.25 / T, 21)
    grid = grid[grid > 0]
    j = int(np.argmin([residual(x) for x in grid]))
    step = 0.025 / T
    a, b = max(grid[j] - step, 0.5 * grid[j]), grid[j] + step
    g = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = b - g * (b - a), a + g * (b - a)
    e1, e2 = residual(x1), residual(x2)
    while b - a > 1e-9 * f_fft:
        if e1 < e2:
            b, x2, e2 = x2, x1, e1
            x1 = b - g * (b - a)
            e1 = residual(x1)
        else:
            a, x1, e1 = x1, x2, e2
            x2 = a + g * (b - a)
            e2 = residual(x2)
    fr = 0.5 * (a + b)
    coef = np.linalg.lstsq(design(fr) * sw[:, None], yw, rcond=None)[0]
    amp = float(math.hypot(coef[2], coef[3]))
    model = (t[0] + s * T, design(fr) @ coef)
    return fr, f_fft, amp, model


@criterion("dominant_frequency", column=(_REQUIRED, _string), frequency=(_REQUIRED, _positive),
           tolerance=(_REQUIRED, _nonneg), t_min=(None, _optional_number), t_max=(None, _optional_number),
           harmonics=(3, _count),
           validate=lambda p: _ordered(p, "t_min", "t_max"))
def dominant_frequency(run: Run, p: dict, *, series: bool = False) -> Result:
    """Dominant frequency of an oscillating column (e.g. a plate-tip displacement) against a target.

    The rows with ``t_min <= time <= t_max`` (window T long) of the column; its mean and linear
    trend are removed (so ``d = q - q(first row)`` gives the same result). Method (numpy only):
    the peak of a Hann-windowed FFT zero-padded 16x (``f >= 1/T`` only: at least one cycle in
    the window) is refined by a Hann-weighted least-squares fit of a sinusoid with its first
    ``harmonics`` harmonics plus a straight line, the frequency being the one that minimises the
    fit residual (golden section to 1e-9 relative). A plain FFT resolves only 1/T (0.29 Hz over
    3.5 s); this fit is exact to round-off for a sinusoid with up to ``harmonics`` harmonics on a
    linear trend, and on a 0.82 Hz sine over 3.5 s (2.9 cycles) with 5 % noise, a 30 % second
    harmonic, a decaying 3.6 Hz transient and a decaying offset its error was 0.01..0.16 % over
    six noise realisations (a single-sinusoid fit, ``harmonics: 1``: 0.13..0.45 %; the tests
    require 0.2 %). Value: that frequency [Hz]. Target ``frequency``. Passed if
    ``|value - frequency| <= tolerance * frequency``. Fewer than 8 rows, a window the rows do
    not cover (by more than one median row spacing) or a non-finite value fails.

    Parameters:
      column     diagnostics column (required), e.g. tip_x
      frequency  expected frequency [Hz] (required), e.g. 0.8237 (= 1/1.214 s)
      tolerance  relative tolerance, e.g. 0.02 (required)
      t_min      optional: window start [s] (default: the first row), e.g. 1.5
      t_max      optional: window end [s] (default: the last row), e.g. 5.0
      harmonics  harmonics of the dominant frequency fitted with it (default 3: f, 2f, 3f;
                 1: a single sinusoid)
    Series (plot): d = column - column(t0) against time and the fitted model over the window.
    """
    col, F0 = p["column"], p["frequency"]
    t, y, label = _signal(run, col, True)
    _increasing(run, t)
    s = None
    if series:
        s = _d_plot(f"dominant frequency of {col}", col, t, y)
    try:
        ta, tb = _span(t, p["t_min"], p["t_max"], "a frequency")
        sel = (t >= ta) & (t <= tb)
        tw, yw = t[sel], y[sel]
        if tw.size < 8:
            raise _Unmeasured(f"{tw.size} rows in t = {ta:.6g}..{tb:.6g} s: too few for a frequency (8 at least)")
        if not np.all(np.isfinite(yw)):
            raise _Unmeasured(f"{_first_bad(tw, yw)} in t = {ta:.6g}..{tb:.6g} s: no frequency measured")
        value, f_fft, amp, (tm, ym) = _sine_fit(tw, yw, p["harmonics"])
    except _Unmeasured as exc:
        return Result(None, F0, False, f"{col}: {exc}", s)
    T = float(tw[-1] - tw[0])
    if s is not None:
        s.lines.append(Line(f"fit, f = {value:.6g} Hz", tm, ym))
    err = (value - F0) / F0
    passed = bool(abs(value - F0) <= p["tolerance"] * F0)
    detail = (f"dominant frequency of {col} over t = {tw[0]:.6g}..{tw[-1]:.6g} s ({tw.size} rows, "
              f"{value * T:.3g} cycles): {value:.6g} Hz (period {1 / value:.6g} s; fitted amplitude {amp:.3g}, "
              f"{p['harmonics']} harmonic(s); FFT peak {f_fft:.4g} Hz, resolution 1/T = {1 / T:.3g} Hz) vs "
              f"{F0:.6g} Hz: error {_pct(err)} (tolerance {p['tolerance']:.2%})")
    return Result(value, F0, passed, detail, s)


def _ordered(p: dict, lo: str, hi: str):
    if p[lo] is not None and p[hi] is not None and not p[lo] <= p[hi]:
        raise ValueError(f"{lo} = {p[lo]:g} must not be larger than {hi} = {p[hi]:g}")


@criterion("first_exceed", columns=(_REQUIRED, _column_list), threshold=(_REQUIRED, _positive),
           t_lo=(_REQUIRED, _number), t_hi=(_REQUIRED, _number),
           validate=lambda p: _ordered(p, "t_lo", "t_hi"))
def first_exceed(run: Run, p: dict, *, series: bool = False) -> Result:
    """First time a quantity exceeds a threshold (e.g. first fluid–plate contact) in a time range.

    ``m`` = the Euclidean norm of ``columns`` per row, ``sqrt(sum of q^2)`` (|q| for one
    column). Value: the first time m > ``threshold``, interpolated linearly between that row and
    the row before (the first row's time if m already exceeds it there). Target
    ``[t_lo, t_hi]``. Passed if ``t_lo <= value <= t_hi``. Never exceeding it fails with value
    None (the detail says 'never' and gives the largest m); a non-finite m before the first
    exceedance fails too.

    Parameters:
      columns    diagnostics column, or a list whose norm is used (required), e.g.
                 [fsi_force_x, fsi_force_y]
      threshold  absolute threshold, in the columns' unit (required), e.g. 1.0 [N/m]
      t_lo       earliest allowed time [s] (required), e.g. 0.12
      t_hi       latest allowed time [s] (required), e.g. 0.25
    Series (plot): m against time, the threshold and the first exceedance.
    """
    cols, thr = p["columns"], p["threshold"]
    label = f"|({', '.join(cols)})|" if len(cols) > 1 else f"|{cols[0]}|"
    t, d = _diag(run, cols)
    _increasing(run, t)
    m = np.sqrt(np.sum([d[c] ** 2 for c in cols], axis=0))
    target = [p["t_lo"], p["t_hi"]]
    over = np.flatnonzero(np.isfinite(m) & (m > thr))
    bad = np.flatnonzero(~np.isfinite(m))
    s = None
    if series:
        s = Series(title=f"first time {label} > {thr:g}", xlabel="time [s]", ylabel=label,
                   lines=[Line(label, t, m)], hlines=[(thr, "threshold")])
    rng = f"required in t = {p['t_lo']:.6g}..{p['t_hi']:.6g} s"
    if bad.size and (not over.size or bad[0] < over[0]):
        return Result(None, target, False, f"{label}: {_first_bad(t, m)} before it exceeds {thr:g}; {rng}", s)
    if not over.size:
        fin = m[np.isfinite(m)]
        top = f"; largest {label} = {float(np.max(fin)):.6g} at t = {float(t[np.argmax(m)]):.6g} s" if fin.size else ""
        return Result(None, target, False,
                      f"{label} never exceeds {thr:g} over t = {t[0]:.6g}..{t[-1]:.6g} s ({t.size} rows){top}; {rng}", s)
    k = int(over[0])
    if k == 0:
        value, how = float(t[0]), "already in the first row"
    else:
        value = float(t[k - 1] + (t[k] - t[k - 1]) * (thr - m[k - 1]) / (m[k] - m[k - 1]))
        how = f"interpolated between rows at t = {t[k - 1]:.6g} and {t[k]:.6g} s"
    passed = bool(p["t_lo"] <= value <= p["t_hi"])
    if s is not None:
        s.lines.append(Line("first exceedance", np.array([value]), np.array([thr]), "points"))
    where = "" if passed else (" (too early)" if value < p["t_lo"] else " (too late)")
    detail = (f"{label} first exceeds {thr:g} at t = {value:.6g} s{where} ({how}; {label} = {m[k]:.6g} there); {rng}")
    return Result(value, target, passed, detail, s)


@criterion("extremum_sign", column=(_REQUIRED, _string), window=(_REQUIRED, _window), sign=(_REQUIRED, _sign),
           displacement=(True, _bool))
def extremum_sign(run: Run, p: dict, *, series: bool = False) -> Result:
    """Direction of the largest excursion of a column in a time window (e.g. the plate tip moves
    downstream during the first impact).

    ``d = q - q(first row)`` (``displacement: true``, the default) or ``d = q``, over the rows
    with ``t0 <= time <= t1``. Value: the d of largest |d| there (signed). Target ``sign``.
    Passed if the value is non-zero with that sign. No row in the window, d = 0 throughout or a
    non-finite d fails with an explanation.

    Parameters:
      column        diagnostics column (required), e.g. tip_x
      window        [t0, t1] [s] (required), e.g. [0.15, 0.35]
      sign          +1 (positive, default direction of the axis) or -1 (required)
      displacement  true (default): use q - q(first row); false: q itself
    Series (plot): d against time, the window and the extremum.
    """
    col, want = p["column"], p["sign"]
    t0, t1 = p["window"]
    t, y, label = _signal(run, col, p["displacement"])
    sel = (t >= t0) & (t <= t1)
    tw, yw = t[sel], y[sel]
    names = {1: "positive", -1: "negative"}
    s = None
    if series:
        s = Series(title=f"sign of the largest {label} in {t0:g}..{t1:g} s", xlabel="time [s]", ylabel=label,
                   lines=[Line(label, t, y)], hlines=[(0.0, "0")])
    if tw.size == 0:
        return Result(None, want, False, f"{col}: no diagnostics row in t = {t0:.6g}..{t1:.6g} s "
                                         f"(rows cover t = {t[0]:.6g}..{t[-1]:.6g} s)", s)
    if not np.all(np.isfinite(yw)):
        return Result(None, want, False, f"{label}: {_first_bad(tw, yw)} in t = {t0:.6g}..{t1:.6g} s", s)
    j = int(np.argmax(np.abs(yw)))
    value = float(yw[j])
    got = 0 if value == 0 else (1 if value > 0 else -1)
    passed = got == want
    if s is not None:
        s.lines.append(Line("largest |d|", np.array([tw[j]]), np.array([value]), "points"))
    detail = (f"largest |{label}| in t = {t0:.6g}..{t1:.6g} s ({tw.size} rows): {label} = {value:.6g} at "
              f"t = {tw[j]:.6g} s, {names.get(got, 'zero')} (required {names[want]}; range of {label} there "
              f"{float(yw.min()):.6g}..{float(yw.max()):.6g})")
    return Result(value, want, passed, detail, s)


def _fraction(v):
    v = _number(v)
    if not 0.0 < v <= 1.0:
        raise ValueError(f"expected a fraction in (0, 1], got {v!r}")
    return v


def _turning_points(t: np.ndarray, s: np.ndarray, band: float) -> list[tuple[float, float]]:
    """Turning points of ``s`` after its first row, which is taken as a crest (the signal leaves
    it downward): a trough (crest) counts once s has risen (fallen) by at least ``band`` from the
    running minimum (maximum) since the last turning point; returns (time, value) of each."""
    out = []
    down = True
    ext, t_ext = float(s[0]), float(t[0])
    for k in range(1, s.size):
        v = float(s[k])
        if down:
            if v < ext:
                ext, t_ext = v, float(t[k])
            elif v >= ext + band:
                out.append((t_ext, ext))
                down, ext, t_ext = False, v, float(t[k])
        else:
            if v > ext:
                ext, t_ext = v, float(t[k])
            elif v <= ext - band:
                out.append((t_ext, ext))
                down, ext, t_ext = True, v, float(t[k])
    return out


@criterion("recovery", column=(_REQUIRED, _string), window=(_REQUIRED, _window), sign=(_REQUIRED, _sign),
           recover=(0.3, _fraction), swing=(0.1, _fraction), turns=(2, _count), displacement=(True, _bool))
def recovery(run: Run, p: dict, *, series: bool = False) -> Result:
    """The excursion of a column recovers after its peak and oscillates afterwards (VALIDATION.md
    case 5: the plate recovers and oscillates after the first impact).

    ``s = sign * d``, with ``d`` as in extremum_sign (``q - q(first row)`` by default). The peak:
    the largest s over the rows with ``t0 <= time <= t1`` (``window``), s_p at t_p; it must be
    positive. Then, over every row after t_p (to the end of the run):
      * recovery ``r = (s_p - min s) / s_p``, the fraction of the peak excursion given back;
      * turning points: the troughs and crests of s after the peak that the signal leaves again
        by at least ``swing`` s_p (a hysteresis: jitter smaller than that is no oscillation).
    Value ``[r, number of turning points]``, target ``[recover, turns]``. Passed if
    ``r >= recover`` and there are at least ``turns`` turning points (2: the plate springs back
    and swings forward again). A run that ends before that fails, saying so; a non-finite s
    after the window's start fails too.

    Parameters:
      column        diagnostics column (required), e.g. tip_x
      window        [t0, t1] [s] in which the peak is sought (required), e.g. [0.12, 0.4]
      sign          +1 or -1: the direction of the peak excursion (required)
      recover       fraction of the peak that must be given back (default 0.3)
      swing         hysteresis of the turning points, as a fraction of the peak (default 0.1)
      turns         turning points required after the peak (default 2)
      displacement  true (default): use q - q(first row); false: q itself
    Series (plot): s against time, the peak and the turning points.
    """
    col, want = p["column"], p["sign"]
    t0, t1 = p["window"]
    t, y, label = _signal(run, col, p["displacement"])
    _increasing(run, t)
    sv = want * y
    slabel = label if want == 1 else f"-({label})"
    target = [p["recover"], p["turns"]]
    s = None
    if series:
        s = Series(title=f"recovery of {slabel} after its peak in {t0:g}..{t1:g} s", xlabel="time [s]", ylabel=slabel,
                   lines=[Line(slabel, t, sv)], hlines=[(0.0, "0")])
    sel = np.flatnonzero((t >= t0) & (t <= t1))
    if sel.size == 0:
        return Result(None, target, False, f"{col}: no diagnostics row in t = {t0:.6g}..{t1:.6g} s "
                                           f"(rows cover t = {t[0]:.6g}..{t[-1]:.6g} s)", s)
    after0 = int(sel[0])
    if not np.all(np.isfinite(sv[after0:])):
        return Result(None, target, False, f"{slabel}: {_first_bad(t[after0:], sv[after0:])} after t = {t0:.6g} s", s)
    kp = int(sel[np.argmax(sv[sel])])
    sp = float(sv[kp])
    if sp <= 0.0:
        return Result(None, target, False, f"{slabel} has no positive peak in t = {t0:.6g}..{t1:.6g} s "
                                           f"(largest {sp:.6g} at t = {t[kp]:.6g} s)", s)
    rest_t, rest = t[kp:], sv[kp:]
    if rest.size < 2:
        return Result([0.0, 0], target, False, f"the peak {slabel} = {sp:.6g} at t = {t[kp]:.6g} s is the last "
                                               "row: the run ends before any recovery", s)
    kmin = int(np.argmin(rest))
    r = (sp - float(rest[kmin])) / sp
    turns = _turning_points(rest_t, rest, p["swing"] * sp)
    passed = r >= p["recover"] and len(turns) >= p["turns"]
    if s is not None:
        s.lines.append(Line("peak", np.array([t[kp]]), np.array([sp]), "points"))
        if turns:
            s.lines.append(Line("turning points", np.array([a for a, _ in turns]), np.array([b for _, b in turns]),
                                "points"))
    shown = ", ".join(f"{b:.4g} at {a:.4g} s" for a, b in turns[:6]) + (", ..." if len(turns) > 6 else "")
    detail = (f"peak {slabel} = {sp:.6g} at t = {t[kp]:.6g} s; after it, to t = {t[-1]:.6g} s: lowest "
              f"{float(rest[kmin]):.6g} at t = {rest_t[kmin]:.6g} s, recovery r = {r:.3g} (required >= "
              f"{p['recover']:g}); {len(turns)} turning points with swings >= {p['swing']:g} of the peak "
              f"(required >= {p['turns']})" + (f": {shown}" if turns else ""))
    return Result([float(r), len(turns)], target, passed, detail, s)


@criterion("column_min", column=(_REQUIRED, _string), limit=(_REQUIRED, _number))
def column_min(run: Run, p: dict, *, series: bool = False) -> Result:
    """Smallest value of a diagnostics column, over every row, against a limit (the mirror of
    column_max).

    Value: ``min`` of the column over all rows of diagnostics.csv (-inf when a value is not
    finite). Target ``limit``. Passed if ``value > limit``.

    Parameters:
      column  diagnostics column (required), e.g. fsi_min_distance
      limit   the value must stay above it (required), e.g. 0.5 dp = 0.001 [m]
    Series (plot): the column against time, with the limit.
    """
    col = p["column"]
    t, d = _diag(run, [col])
    q = d[col]
    if not np.all(np.isfinite(q)):
        value, passed = -math.inf, False
        detail = f"{col}: {_first_bad(t, q)} over {t.size} rows (limit {p['limit']:g})"
    else:
        w = int(np.argmin(q))
        value = float(q[w])
        passed = bool(value > p["limit"])
        detail = (f"min {col} = {value:.6g} at t = {t[w]:.6g} s over {t.size} rows, t = {t[0]:.6g}..{t[-1]:.6g} s "
                  f"(limit {p['limit']:g})")
    s = None
    if series:
        s = Series(title=f"{col}", xlabel="time [s]", ylabel=col, lines=[Line(col, t, q)],
                   hlines=[(p["limit"], "limit")])
    return Result(value, p["limit"], passed, detail, s)


def _extrema(t: np.ndarray, dd: np.ndarray, quantity: str, cycles) -> list[tuple[str, float, float]]:
    """``[(label, signed d, time)]`` of the extrema compared by refinement_agreement."""
    if not np.all(np.isfinite(dd)):
        raise _Unmeasured(f"{_first_bad(t, dd)}")
    lobes = _lobes(dd)
    if not lobes:
        raise _Unmeasured(f"d is 0 in all {t.size} rows: nothing moves")
    if quantity == "first_peak":
        use = [("first peak", 0)]
    else:
        a, b = cycles
        use = [(f"cycle {c} {'first' if h == 0 else 'second'} extremum", 2 * (c - 1) + h)
               for c in range(a, b + 1) for h in (0, 1)]
    need = use[-1][1] + 1
    complete = sum(1 for lb in lobes if lb[3])
    if complete < need:
        raise _Unmeasured(f"{complete} complete excursion(s) between zero crossings up to t = {t[-1]:.6g} s, "
                          f"{need} needed: run longer")
    out = []
    for name, k in use:
        amp, tp = _peak(t, dd, lobes[k])
        out.append((name, lobes[k][2] * amp, tp))
    return out


@criterion("refinement_agreement", other=(_REQUIRED, _string), column=(_REQUIRED, _string),
           quantity=(_REQUIRED, _choice("first_peak", "extrema", "mean")), cycles=(None, _optional_cycles),
           window=(None, _optional_time_window), tolerance=(_REQUIRED, _nonneg), command=(None, _optional_string),
           validate=lambda p: _check_quantity(p))
def refinement_agreement(run: Run, p: dict, *, series: bool = False) -> Result:
    """A displacement agrees between this run and another one (a refined run, or the same case
    with another setting, e.g. without sub-cycling).

    In each run ``d = q - q(first row)``. ``quantity: first_peak`` and ``extrema``: d is split at
    its zero crossings into excursions as in oscillation_amplitude (hysteresis 1 % of max |d|);
    first_peak is the extremum of the first excursion (its |d| is what oscillation_amplitude
    measures), extrema are those of cycles ``cycles = [a, b]`` (cycle c = excursions 2c - 1 and
    2c, counted from 1; e.g. [2, 4] compares 6 extrema), paired one by one. ``quantity: mean``:
    the time-weighted mean of d over ``window`` (as time_average; an open end is this run's last
    row, and the other run is measured over the same times), e.g. a static deflection. The
    values are compared signed, so opposite directions do not agree. Value: the largest relative
    difference ``|d_this - d_other| / |d_other|``. Target ``tolerance``. Passed if ``value <=
    tolerance``. A missing other run (or one without diagnostics.csv, or one that failed), or a
    series that does not hold the extrema complete or does not cover the window, fails with an
    explanation (the other-run message names ``command`` when given), not an error.

    Parameters:
      other      the other run directory (required): absolute, or relative to this run's
                 directory (e.g. ../rolling_tank_2d_fine)
      column     diagnostics column (required), e.g. tip_x
      quantity   first_peak, extrema or mean (required)
      cycles     [first, last] cycle numbers, from 1 (required with extrema only), e.g. [2, 4]
      window     [t0, t1] or [t0] [s] (required with mean only)
      tolerance  largest relative difference, e.g. 0.10 (required)
      command    optional: the command that makes the other run, quoted when it is missing
    Series (plot): d of both runs against time and the extrema compared.
    """
    col, tol = p["column"], p["tolerance"]
    other_path, shown, how = _other_run_path(run, p)
    t, q, dd = _displacement(run, col)
    s = None
    if series:
        s = _d_plot(f"{col}: this run and {shown.name}", col, t, dd)
        s.lines[0] = Line(f"this run ({run.path.name})", t, dd)
    try:
        if not other_path.is_dir():
            raise _Unmeasured(f"the other run {shown} does not exist; {how}")
        try:
            other = Run(other_path)
        except PostError as exc:
            raise _Unmeasured(f"the other run: {exc}; {how}") from None
        state, st, t2, q2 = _other_column(other, col)
        if state == "failed":
            msg = f": {st.get('message')}" if st.get("message") else ""
            raise _Unmeasured(f"the other run {shown} failed{msg}: nothing to compare with")
        if q2 is None:
            raise _Unmeasured(f"no diagnostics.csv in the other run {shown} (state {state!r}); {how}")
        d2 = q2 - q2[0]
        if s is not None:
            s.lines.append(Line(f"other run ({shown.name})", t2, d2))
        window = _closed_window(p["window"], t) if p["quantity"] == "mean" else None
        try:
            mine = _compared(run, t, dd, p, window)
        except _Unmeasured as exc:
            raise _Unmeasured(f"this run ({run.path.name}): d = {col} - {col}(t0): {exc}") from None
        try:
            theirs = _compared(other, t2, d2, p, window)
        except _Unmeasured as exc:
            raise _Unmeasured(f"other run {shown}: d = {col} - {col}(t0): {exc}") from None
    except _Unmeasured as exc:
        return Result(None, tol, False, str(exc), s)
    rels, parts = [], []
    for (name, a, ta), (_, b, tb) in zip(mine, theirs):
        if b == 0.0:  # a mean can be exactly zero (extrema are not)
            r = 0.0 if a == b else math.inf
            rel = "no relative difference" if a == b else "the other run's is 0"
        else:
            r = abs(a - b) / abs(b)
            rel = _pct((a - b) / abs(b))
        rels.append(r)
        at = ("", "") if p["quantity"] == "mean" else (f" at t = {ta:.4g} s", f" at t = {tb:.4g} s")
        parts.append(f"{name}: {a:.6g}{at[0]} vs {b:.6g}{at[1]} ({rel})")
    if s is not None:
        what = "mean (at the window's middle)" if p["quantity"] == "mean" else "extrema"
        s.lines.append(Line(f"{what}, this run", np.array([x[2] for x in mine]), np.array([x[1] for x in mine]),
                            "points"))
        s.lines.append(Line(f"{what}, other run", np.array([x[2] for x in theirs]),
                            np.array([x[1] for x in theirs]), "points"))
    value = float(max(rels))
    passed = bool(value <= tol)
    detail = (f"d = {col} - {col}(t0), this run ({run.path.name}) vs other run ({shown}): " + "; ".join(parts)
              + f"; largest relative difference {value:.2%} (tolerance {tol:.2%})")
    return Result(value, tol, passed, detail, s)


def _compared(run: Run, t, d, p: dict, window) -> list:
    """``[(label, signed d, time)]`` that refinement_agreement pairs: the extrema, or the mean over
    ``window`` (labelled with the window's mid time)."""
    if p["quantity"] != "mean":
        return _extrema(t, d, p["quantity"], p["cycles"])
    value, where = _statistic(run, t, d, window, "mean")
    if not math.isfinite(value):
        raise _Unmeasured(f"non-finite in {where}")
    return [(f"mean over {where}", value, 0.5 * (window[0] + window[1]))]


def _closed_window(window, t: np.ndarray) -> list[float]:
    """``[t0, t1]`` of an optional window whose open ends (or the whole of it) are this run's
    first and last row times: a comparison with another run measures both over the same times."""
    t0, t1 = window or (None, None)
    return [float(t[0]) if t0 is None else t0, float(t[-1]) if t1 is None else t1]


def _check_quantity(p: dict):
    if p["quantity"] == "extrema" and p["cycles"] is None:
        raise ValueError("quantity extrema needs the parameter 'cycles' ([first, last], e.g. [2, 4])")
    if p["quantity"] != "extrema" and p["cycles"] is not None:
        raise ValueError(f"cycles is used with quantity extrema only (quantity is {p['quantity']})")
    if p["quantity"] == "mean" and p["window"] is None:
        raise ValueError("quantity mean needs the parameter 'window' ([t0, t1] or [t0], e.g. [0.5])")
    if p["quantity"] != "mean" and p["window"] is not None:
        raise ValueError(f"window is used with quantity mean only (quantity is {p['quantity']})")


def _statistic(run: Run, t: np.ndarray, q: np.ndarray, window, statistic: str) -> tuple[float, str]:
    """``(value, where)``: the time-weighted mean or RMS of ``q`` over ``window = [t0, t1]``."""
    _increasing(run, t)
    ta, tb = _span(t, *window, f"the {statistic}")
    tw, qw, n = _window_rows(t, q, ta, tb)
    where = f"t = {ta:.6g}..{tb:.6g} s"
    if not np.all(np.isfinite(qw)):
        return math.nan, where
    value = _time_mean(tw, qw) if statistic == "mean" else math.sqrt(max(_time_mean(tw, qw * qw), 0.0))
    return value, where


@criterion("ratio_to_run_mean", other=(_REQUIRED, _string), column=(_REQUIRED, _string),
           min_ratio=(_REQUIRED, _positive), statistic=("mean", _choice("mean", "rms")),
           window=(None, _optional_time_window), command=(None, _optional_string))
def ratio_to_run_mean(run: Run, p: dict, *, series: bool = False) -> Result:
    """Another run of the case is at least ``min_ratio`` times worse, on a time mean or RMS
    (e.g. the RMS velocity divergence without VEM + HPDC against the one with them).

    Statistic of the column over the window in each run: ``mean`` = time-weighted (trapezoid)
    mean, ``rms`` = square root of the time-weighted mean of its square; the window ends are
    interpolated linearly between rows, and clipped to the rows when within one median row
    spacing of them; an open window end (or no window) is taken from this run's rows, and the
    other run is measured over the same times. Value: ``statistic(other run) / statistic(this
    run)``. Target
    ``min_ratio``. Passed if ``value >= min_ratio``, or if the other run's status.json says
    ``state: failed`` or its column is non-finite in the window (it blew up; value inf), as
    ratio_to_run. A missing other run is an error (exit 2) whose message names the command that
    makes it (as ratio_to_run); a window one of the runs does not cover fails.

    Parameters:
      other      the other run directory (required): absolute, or relative to this run's
                 directory (e.g. ../dambreak_plate_2d_plain)
      column     diagnostics column compared (required), e.g. div_v_rms
      min_ratio  smallest allowed ratio (required), e.g. 5.0
      statistic  mean (default) or rms
      window     optional: [t0, t1] or [t0] [s] (default: the time span of this run's rows)
      command    optional: the command that makes the other run, quoted in the error message
    Series (plot): the column of both runs against time.
    """
    col, stat = p["column"], p["statistic"]
    other_path, shown, how = _other_run_path(run, p)
    if not other_path.is_dir():
        raise PostError(f"ratio_to_run_mean: the other run {shown} does not exist; {how}")
    try:
        other = Run(other_path)
    except PostError as exc:
        raise PostError(f"ratio_to_run_mean: {exc}; {how}") from None
    t, d = _diag(run, [col])
    mine = d[col]
    state, st, t2, q2 = _other_column(other, col)
    s = None
    if series:
        lines = [Line(f"this run ({run.path.name})", t, mine)]
        if q2 is not None:
            lines.append(Line(f"other run ({shown.name})", t2, q2))
        s = Series(title=f"{col}: this run and {shown.name}", xlabel="time [s]", ylabel=col, lines=lines)
    name = f"{stat} {col}"
    window = _closed_window(p["window"], t)
    try:
        mine_v, where = _statistic(run, t, mine, window, stat)
    except _Unmeasured as exc:
        return Result(None, p["min_ratio"], False, f"this run's {col}: {exc}", s)
    mine_txt = f"this run {name} = {mine_v:.6g} over {where}"
    if state == "failed":
        at = f" at step {st.get('step')}, t = {st.get('time')}" if "step" in st or "time" in st else ""
        msg = f": {st.get('message')}" if st.get("message") else ""
        return Result(math.inf, p["min_ratio"], True,
                      f"the other run {shown} failed (blew up){at}{msg}; {mine_txt}: counts as passed", s)
    if q2 is None:
        raise PostError(f"ratio_to_run_mean: no diagnostics.csv in the other run {shown} (state {state!r}); {how}")
    note = f", state {state}" if state not in (None, "finished") else ""
    if not math.isfinite(mine_v):
        return Result(math.nan, p["min_ratio"], False,
                      f"this run's {col} is non-finite in {where}: no ratio (other run {shown}{note})", s)
    try:
        other_v, where2 = _statistic(other, t2, q2, window, stat)
    except _Unmeasured as exc:
        return Result(None, p["min_ratio"], False, f"the other run {shown}{note}: {col}: {exc}; {mine_txt}", s)
    if not math.isfinite(other_v):
        return Result(math.inf, p["min_ratio"], True,
                      f"the other run {shown}{note} blew up: {col} is non-finite in {where2}; {mine_txt}", s)
    if mine_v == 0.0:
        value = math.inf if other_v > 0 else math.nan
    else:
        value = other_v / mine_v
    passed = bool(value >= p["min_ratio"])
    detail = (f"{name} (time-weighted): other run {other_v:.6g} over {where2} ({shown}{note}) vs this run "
              f"{mine_v:.6g} over {where}: ratio {value:.4g} (min_ratio {p['min_ratio']:g})")
    return Result(value, p["min_ratio"], passed, detail, s)
