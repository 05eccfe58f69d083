"""Field images of a particle set: several runs side by side, one row per time.

``parsph-post fields RUN [RUN ...] --field vonmises --times 0.1 0.3 0.5 --out fig.png`` draws,
for each requested time, the snapshot of each run nearest to it: the particles of a set (default
``solid``) as a scatter at their current positions, coloured by the field. One column per run
(titled with its case name and structure model, see ``model_label``), one row per time, equal
aspect, the same axis limits in every panel (a 3D run is projected on the x-y plane; each particle
is a disc of diameter sqrt(2) dp, so a lattice shows no gaps at any rotation). Every panel of a
row shares one colour scale, from the smallest to the largest finite value over all runs at
that time (``scale="row"``, default), or every panel of the figure shares one (``scale="all"``);
each row has its colourbar, labelled with the field and the ``unit`` attribute of its dataset.

A field is a scalar dataset of the set (``vonmises``, ``p``, ``herr`` ...), a component of a
vector or tensor dataset (``v_y`` / ``v[1]``, ``stress_xy`` / ``stress[0,1]`` / ``stress[0][1]``),
or the magnitude of a vector (``v_mag`` / ``|v|``). ``field_values`` and ``parse_field`` do this
independently of the plotting; ``field_figure`` returns a ``FieldFigure`` holding the numbers
drawn (chosen snapshots, colour limits), so they can be checked.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .reader import PostError, Run
from .series import snapshot_at

AXES = "xyz"

_BRACKET = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*((?:\[[^\]]*\])+)\s*$")
_NORM = re.compile(r"^\s*\|\s*([A-Za-z_][A-Za-z0-9_]*)\s*\|\s*$")


@dataclass(frozen=True)
class FieldSpec:
    """A field request: dataset ``name``, ``component`` indices (``()`` for the whole dataset)
    and ``magnitude`` (Euclidean norm of a vector). ``label`` is the text the user gave."""
    name: str
    component: tuple[int, ...] = ()
    magnitude: bool = False
    label: str = ""


def parse_field(spec: str, available: dict[str, tuple] | None = None) -> FieldSpec:
    """Parse a field request such as ``vonmises``, ``stress_xy``, ``stress[0,1]``, ``v_y``,
    ``v[1]``, ``v_mag`` or ``|v|``.

    ``available`` maps dataset names to their shapes ``(N, ...)``; when given, the request is
    checked against it (right number of indices, in range) and a name that is itself a dataset
    wins over the ``_xy`` reading. Raises ``PostError`` listing what is available.
    """
    text = spec.strip()
    if not text:
        raise PostError("empty field name")
    have = available
    if have is not None and text in have:
        fs = FieldSpec(text, (), False, text)
    elif (m := _NORM.match(text)):
        fs = FieldSpec(m.group(1), (), True, text)
    elif (m := _BRACKET.match(text)):
        idx = []
        for part in re.findall(r"\[([^\]]*)\]", m.group(2)):
            for tok in part.split(","):
                tok = tok.strip()
                if tok in AXES and tok:
                    idx.append(AXES.index(tok))
                elif re.fullmatch(r"\d+", tok):
                    idx.append(int(tok))
                else:
                    raise PostError(f"field {spec!r}: bad index {tok!r} (expected 0, 1, 2 or x, y, z)")
        fs = FieldSpec(m.group(1), tuple(idx), False, text)
    elif "_" in text and text.rsplit("_", 1)[1] == "mag":
        fs = FieldSpec(text.rsplit("_", 1)[0], (), True, text)
    elif "_" in text and re.fullmatch(r"[xyz]{1,2}", text.rsplit("_", 1)[1]):
        base, comp = text.rsplit("_", 1)
        fs = FieldSpec(base, tuple(AXES.index(c) for c in comp), False, text)
    else:
        fs = FieldSpec(text, (), False, text)
    if have is not None:
        _check(fs, have)
    return fs


def describe_available(available: dict[str, tuple]) -> str:
    """``"alpha, herr, stress (tensor: stress_xx, stress_xy, ...), v (vector: v_x, v_y, v_mag)"``."""
    out = []
    for name in sorted(available):
        shape = tuple(available[name])
        if len(shape) <= 1:
            out.append(name)
        elif len(shape) == 2:
            comps = [f"{name}_{AXES[i]}" for i in range(min(shape[1], 3))] + [f"{name}_mag"]
            out.append(f"{name} (vector: {', '.join(comps)})")
        elif len(shape) == 3:
            n = min(shape[1], 3)
            comps = [f"{name}_{AXES[i]}{AXES[j]}" for i in range(n) for j in range(min(shape[2], 3))]
            out.append(f"{name} (tensor: {', '.join(comps)})")
        else:
            out.append(f"{name} (shape {shape[1:]})")
    return ", ".join(out)


def _check(fs: FieldSpec, have: dict[str, tuple]) -> None:
    if fs.name not in have:
        raise PostError(f"no field {fs.name!r}" + (f" (from {fs.label!r})" if fs.label != fs.name else "")
                        + f"; available: {describe_available(have)}")
    trailing = tuple(have[fs.name])[1:]
    if fs.magnitude:
        if len(trailing) != 1:
            raise PostError(f"field {fs.label!r}: a magnitude needs a vector field, {fs.name!r} has shape "
                            "(N" + "".join(f", {n}" for n in trailing) + ")")
        return
    shape = "(N" + "".join(f", {n}" for n in trailing) + ")"
    if len(fs.component) != len(trailing):
        kind = {0: "a scalar", 1: "a vector", 2: "a tensor"}.get(len(trailing), f"{len(trailing)}-index")
        if fs.component:
            raise PostError(f"field {fs.label!r}: {fs.name!r} is {kind} (shape {shape}), "
                            f"{len(fs.component)} index(es) given; available: {describe_available(have)}")
        raise PostError(f"field {fs.name!r} is {kind} (shape {shape}): choose a component; "
                        f"available: {describe_available({fs.name: have[fs.name]})}")
    for i, (c, n) in enumerate(zip(fs.component, trailing)):
        if not 0 <= c < n:
            raise PostError(f"field {fs.label!r}: index {c} out of range for axis {i + 1} of {fs.name!r} "
                            f"(size {n})")


def extract(data: np.ndarray, fs: FieldSpec) -> np.ndarray:
    """The scalar per particle of ``fs`` from the dataset array ``data`` (shape (N, ...))."""
    a = np.asarray(data)
    if fs.magnitude:
        return np.sqrt(np.sum(np.asarray(a, dtype=np.float64) ** 2, axis=1))
    if fs.component:
        a = a[(slice(None), *fs.component)]
    return np.asarray(a, dtype=np.float64)


def field_values(run: Run, which: int, set_name: str, spec: str) -> tuple[np.ndarray, np.ndarray, str, FieldSpec]:
    """``(positions, values, unit, spec)`` of a field in one snapshot of ``run``.

    Positions are ``x`` (current configuration), sorted by gid like the values. Raises
    ``PostError`` naming the run, the set and the available fields when something is missing.
    """
    sets = run.sets(which)
    path = run.file(which)
    if set_name not in sets:
        raise PostError(f"{path}: no particle set {set_name!r} (sets: {', '.join(sorted(sets)) or 'none'})")
    info = sets[set_name]["fields"]
    shapes = {k: v["shape"] for k, v in info.items()}
    try:
        fs = parse_field(spec, shapes)
    except PostError as exc:
        raise PostError(f"{path}: set {set_name!r}: {exc}") from None
    if "x" not in shapes:
        raise PostError(f"{path}: set {set_name!r} has no positions x")
    d = run.read(which, set_name, ["x", fs.name])
    return d["x"], extract(d[fs.name], fs), info[fs.name]["unit"], fs


def _scheme(s: dict) -> str:
    """The stabilisation switches of one structure, preset applied (as parsph's
    ``Structure.scheme``): ``"F2nd + DHGC + RS"``, ``"F1st, no HG, no RS"`` ..."""
    enh = s.get("preset", "enhanced") != "original"
    g = s.get("gradient") or ("f2nd" if enh else "f1st")
    hg = s.get("hourglass")
    if isinstance(hg, dict):
        kind, alpha = hg.get("kind", "dynamic"), hg.get("alpha", 5.0)
    elif isinstance(hg, str):
        kind, alpha = hg, 5.0
    else:
        kind, alpha = ("dynamic" if enh else "none"), None
    rs = s.get("riemann")
    rs = enh if rs is None else bool(rs)
    parts = [str(g).replace("f", "F", 1)]
    if kind == "dynamic":
        parts.append("DHGC")
    elif kind == "none":
        parts.append("no HG")
    else:
        parts.append(f"HG {kind}" + (f" alpha={alpha:g}" if isinstance(alpha, (int, float)) else ""))
    parts.append("RS" if rs else "no RS")
    return ", ".join(parts)


def model_label(config: dict) -> str:
    """Short description of the structure model(s) of a resolved case: the preset, ``*`` when
    gradient / hourglass / riemann override it, and the resulting switches, e.g.
    ``"enhanced: F2nd, DHGC, RS"`` or ``"enhanced*: F2nd, HG constant alpha=5, RS"``. Empty for a
    case without structures."""
    structs = config.get("structures") if isinstance(config, dict) else None
    if not isinstance(structs, list) or not structs:
        return ""
    labels = []
    for s in structs:
        if not isinstance(s, dict):
            continue
        preset = s.get("preset", "enhanced") or "enhanced"
        mod = any(s.get(k) is not None for k in ("gradient", "hourglass", "riemann"))
        labels.append(f"{preset}{'*' if mod else ''}: {_scheme(s)}")
    uniq = list(dict.fromkeys(labels))
    if len(uniq) == 1:
        return uniq[0]
    return "; ".join(f"{s.get('name', k)} {lab}" for k, (s, lab) in enumerate(zip(structs, labels)))


def run_title(run: Run) -> str:
    """Column title of a run: case name and, for structure cases, ``model_label``."""
    try:
        label = model_label(run.config)
    except PostError:
        label = ""
    return run.case_name + (f"\n{label}" if label else "")


@dataclass
class Panel:
    """One run at one requested time: the chosen snapshot and the values drawn."""
    run: str            # run directory
    title: str          # column title
    snapshot: int       # position in run.snapshots
    time: float         # its time [s]
    requested: float    # the requested time [s]
    x: np.ndarray       # positions (N, dim)
    values: np.ndarray  # field values (N,)
    vmin: float         # finite min / max of this panel (nan when none)
    vmax: float


@dataclass
class FieldRow:
    """One requested time: a panel per run and the colour limits they share."""
    requested: float
    panels: list[Panel]
    vmin: float
    vmax: float


@dataclass
class FieldFigure:
    """What ``field_figure`` drew: rows (one per time), the field, its unit, the PNG path and
    warnings (e.g. a requested time outside a run's snapshots)."""
    field: str
    unit: str
    set: str
    scale: str
    rows: list[FieldRow] = field(default_factory=list)
    path: Path | None = None
    warnings: list[str] = field(default_factory=list)


def _limits(values) -> tuple[float, float]:
    v = np.concatenate([np.ravel(a) for a in values]) if values else np.empty(0)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    return float(v.min()), float(v.max())


def _unit_text(unit: str) -> str:
    return "" if unit in ("", "1") else f" [{unit}]"


def collect(runs: list[Run], spec: str = "vonmises", times=None, set_name: str = "solid",
            scale: str = "row", titles: list[str] | None = None) -> FieldFigure:
    """Read the panels of the figure without drawing: for each requested time the snapshot of
    each run nearest to it (the earlier one on a tie), with the shared colour limits.

    ``times`` default: the last snapshot time of the run that ends first. ``scale``: ``row``
    (one colour scale per time) or ``all`` (one for the whole figure).
    """
    if scale not in ("row", "all"):
        raise PostError(f"scale must be 'row' or 'all', got {scale!r}")
    if not runs:
        raise PostError("no run given")
    for r in runs:
        if not r.snapshots:
            raise PostError(f"{r.path} has no snapshots (expected snapshots/snapshot_NNNNNN.h5)")
    if times is None or len(times) == 0:
        times = [min(float(r.times[-1]) for r in runs)]
    times = [float(t) for t in times]
    bad = [t for t in times if not math.isfinite(t)]
    if bad:
        raise PostError(f"times must be finite numbers, got {bad[0]!r}")
    if titles is not None and len(titles) != len(runs):
        raise PostError(f"{len(titles)} labels for {len(runs)} runs")
    titles = list(titles) if titles is not None else [run_title(r) for r in runs]
    if len(set(titles)) < len(titles):  # same case and model twice: tell the columns apart
        titles = [f"{t}\n({r.path.name})" for t, r in zip(titles, runs)]
    fig = FieldFigure(field=spec, unit="", set=set_name, scale=scale)
    units = {}
    for t in times:
        panels = []
        for r, title in zip(runs, titles):
            i = snapshot_at(r, t)
            ts = r.times
            x, vals, unit, fs = field_values(r, i, set_name, spec)
            units.setdefault(unit, str(r.path))
            dt = float(np.median(np.diff(ts))) if ts.size > 1 else 0.0
            if abs(float(ts[i]) - t) > 0.5 * dt + 1e-12 * max(1.0, abs(t)):
                fig.warnings.append(f"{r.path}: no snapshot near t = {t:.6g} s (its snapshots span "
                                    f"{ts[0]:.6g}..{ts[-1]:.6g} s); using t = {ts[i]:.6g} s")
            lo, hi = _limits([vals])
            panels.append(Panel(str(r.path), title, i, float(ts[i]), t, x, vals, lo, hi))
        lo, hi = _limits([p.values for p in panels])
        fig.rows.append(FieldRow(t, panels, lo, hi))
    if len(units) > 1:
        fig.warnings.append(f"the runs store {spec!r} in different units: "
                            + ", ".join(f"{u or '?'} ({p})" for u, p in units.items()))
    fig.unit = next(iter(units)) if units else ""
    if scale == "all":
        lo, hi = _limits([p.values for row in fig.rows for p in row.panels])
        for row in fig.rows:
            row.vmin, row.vmax = lo, hi
    return fig


def _marker_size(ax, fig, extent: float, dp: float | None, n: int) -> float:
    """Scatter marker size [pt^2] of a disc of diameter sqrt(2) dp on screen (``extent``: the x
    range shown [m]): discs of that size cover a square lattice of spacing dp without gaps at any
    rotation."""
    bbox = ax.get_window_extent().transformed(fig.dpi_scale_trans.inverted())
    width_pt = bbox.width * 72.0  # equal aspect: the x extent spans the axes width
    if dp is None or not dp > 0 or not extent > 0:
        return max(1.0, min(36.0, 2.0e4 / max(n, 1)))
    side = math.sqrt(2.0) * width_pt * dp / extent
    return float(np.clip(side * side, 0.05, 900.0))


def field_figure(runs: list[Run], path: str | Path, spec: str = "vonmises", times=None, set_name: str = "solid",
                 scale: str = "row", titles: list[str] | None = None, cmap: str = "viridis",
                 limits: tuple[float, float] | None = None) -> FieldFigure:
    """Draw the field comparison to the PNG ``path`` and return the ``FieldFigure`` drawn.

    ``limits``: fixed colour limits ``(lo, hi)`` for every panel instead of the data range.
    """
    from .plots import _pyplot

    plt = _pyplot()
    import matplotlib

    if cmap not in matplotlib.colormaps:
        raise PostError(f"unknown colour map {cmap!r} (e.g. viridis, plasma, cividis, RdBu_r, coolwarm)")
    data = collect(runs, spec, times, set_name, scale, titles)
    if limits is not None:
        lo, hi = float(limits[0]), float(limits[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise PostError(f"limits must be two finite numbers lo < hi, got {limits!r}")
        for row in data.rows:
            row.vmin, row.vmax = lo, hi
        data.scale = "fixed"
    import matplotlib.colors as mcolors

    nrow, ncol = len(data.rows), len(runs)
    # same axis limits in every panel: the bounding box of every particle drawn
    allx = np.concatenate([p.x[np.all(np.isfinite(p.x), axis=1)] for row in data.rows for p in row.panels])
    if allx.shape[0] == 0:
        raise PostError(f"no finite particle position in the set {set_name!r} of the chosen snapshots")
    lo_x, hi_x = allx[:, :2].min(axis=0), allx[:, :2].max(axis=0)
    dps = []
    for r in runs:
        try:
            dps.append(r.dp)
        except PostError:
            pass
    dp = min(dps) if dps else None
    pad = dp if dp else 0.02 * float(np.max(hi_x - lo_x))
    lo_x, hi_x = lo_x - pad, hi_x + pad
    span = hi_x - lo_x
    span = np.where(span > 0, span, 1.0)
    aspect = float(span[1] / span[0])
    w = 3.0
    h = float(np.clip(w * aspect, 0.8, 6.0)) + 0.5
    fig, axes = plt.subplots(nrow, ncol, figsize=(w * ncol + 1.3, h * nrow + 0.9), dpi=120, squeeze=False,
                             sharex=True, sharey=True, layout="constrained")
    label = f"{spec}{_unit_text(data.unit)}"
    scatters = []
    for r_i, row in enumerate(data.rows):
        lo, hi = row.vmin, row.vmax
        if not (math.isfinite(lo) and math.isfinite(hi)):
            lo, hi = 0.0, 1.0
        if hi <= lo:  # a uniform field: a small range around it, so the colourbar draws
            d = abs(lo) * 1e-6 or 1e-12
            lo, hi = lo - d, hi + d
        norm = mcolors.Normalize(vmin=lo, vmax=hi)
        sc = None
        for c_i, p in enumerate(row.panels):
            ax = axes[r_i, c_i]
            ax.set_xlim(lo_x[0], hi_x[0])
            ax.set_ylim(lo_x[1], hi_x[1])
            ax.set_aspect("equal", adjustable="box")
            sc = ax.scatter(p.x[:, 0], p.x[:, 1], c=p.values, s=4.0, marker="o", cmap=cmap, norm=norm,
                            linewidths=0, plotnonfinite=True)
            scatters.append((ax, sc, p.values.size))
            t_txt = f"t = {p.time:.4g} s" + ("" if abs(p.time - p.requested) <= 1e-12 * max(1.0, abs(p.requested))
                                             else f" (asked {p.requested:.4g})")
            ax.set_title((p.title + "\n" if r_i == 0 else "") + t_txt, fontsize=8)
            ax.tick_params(labelsize=7)
            if c_i == 0:
                ax.set_ylabel("y [m]", fontsize=8)
            if r_i == nrow - 1:
                ax.set_xlabel("x [m]", fontsize=8)
        cb = fig.colorbar(sc, ax=list(axes[r_i, :]), shrink=0.9, pad=0.01)
        cb.set_label(label, fontsize=8)
        cb.ax.tick_params(labelsize=7)
    fig.suptitle(f"{spec} of set {set_name!r}"
                 + (", one colour scale per row" if data.scale == "row" else
                    ", one colour scale for the figure" if data.scale == "all" else ", fixed colour scale"),
                 fontsize=9)
    # marker sizes once the layout (colourbars included) is known: discs of diameter sqrt(2) dp
    fig.canvas.draw()
    for ax, sc, n in scatters:
        sc.set_sizes([_marker_size(ax, fig, float(span[0]), dp, n)])
    path = Path(path)
    if path.parent and not path.parent.exists():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise PostError(f"cannot create {path.parent}: {exc}") from None
    try:
        fig.savefig(path)
    except OSError as exc:
        raise PostError(f"cannot write {path}: {exc}") from None
    finally:
        plt.close(fig)
    data.path = path
    return data
