"""PNG plots (matplotlib, Agg backend): each criterion's series against its reference, and
the diagnostics (energies and max speed over time).

For structure cases also (see ``plot_run``):
  - an oscillating probe column with ``oscillation_period`` and ``oscillation_amplitude``
    criteria (e.g. the cantilever tip ``tip_y``): d = q - q(t0) against the analytical
    ``A sin(2 pi (t - t0) / T)`` (``analytical_curves``, ``analytical_series``), in
    ``<column>_vs_analytical.png`` and overlaid on those criteria's own plots;
  - solid kinetic + strain energy, their sum, and the angular momentum from diagnostics.csv
    (``structure_series``) in ``energy_momentum.png``.
The ``*_series`` functions return the numbers drawn (``Series``), so they can be checked.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .reader import PostError, Run
from .series import Line, Series


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def safe_name(name: str) -> str:
    """A file-name-safe version of a criterion name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "criterion"


def _draw_line(ax, ln: Line) -> None:
    """One ``Line``: style ``points`` (markers), ``dashed`` (a reference curve such as the
    analytical one) or anything else (a solid line)."""
    if ln.style == "points":
        ax.plot(ln.x, ln.y, "o", ms=3, label=ln.label)
    elif ln.style == "dashed":
        ax.plot(ln.x, ln.y, "--", color="tab:red", lw=1.2, label=ln.label)
    else:
        ax.plot(ln.x, ln.y, "-", lw=1.5, label=ln.label)


def plot_series(series: Series, path: str | Path) -> Path:
    """Draw one ``Series`` (lines, points, horizontal reference lines) to a PNG at ``path``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    for ln in series.lines:
        _draw_line(ax, ln)
    for y, label in series.hlines:
        ax.axhline(y, color="k", ls="--", lw=1, label=label)
    ax.set_title(series.title, fontsize=10)
    ax.set_xlabel(series.xlabel)
    ax.set_ylabel(series.ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_panels(panels: list[Series], path: str | Path, title: str | None = None) -> Path:
    """Draw several ``Series`` as panels stacked over a shared x axis to a PNG at ``path``."""
    plt = _pyplot()
    n = len(panels)
    fig, axes = plt.subplots(n, 1, figsize=(6.4, 3.2 * n), dpi=120, sharex=True, squeeze=False)
    for ax, series in zip(axes[:, 0], panels):
        for ln in series.lines:
            _draw_line(ax, ln)
        for y, label in series.hlines:
            ax.axhline(y, color="k", ls=":", lw=1, label=label)
        ax.set_title(series.title, fontsize=9)
        ax.set_ylabel(series.ylabel, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(panels[-1].xlabel)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------- analytical oscillation

#: Criterion kinds whose ``column`` is an oscillating displacement; their plots get the
#: analytical curve when the column has one.
OSCILLATION_KINDS = ("oscillation_period", "oscillation_amplitude", "amplitude_decay")


def analytical_curves(checked: list[dict]) -> dict[str, tuple[float, float]]:
    """``{column: (amplitude A, period T)}`` for every diagnostics column that has both an
    ``oscillation_amplitude`` and an ``oscillation_period`` criterion (``checked``: entries of
    ``criteria.check_criteria``). A column with only one of the two gets no curve (A or T would
    be unknown); with several criteria of one kind on a column, the first counts."""
    amp, per = {}, {}
    for c in checked:
        p = c.get("params", {})
        if c.get("kind") == "oscillation_amplitude":
            amp.setdefault(p["column"], float(p["amplitude"]))
        elif c.get("kind") == "oscillation_period":
            per.setdefault(p["column"], float(p["period"]))
    return {col: (amp[col], per[col]) for col in amp if col in per}


def analytical_line(t0: float, t1: float, amplitude: float, period: float, sign: float = 1.0,
                    n: int | None = None) -> Line:
    """The analytical displacement ``sign * A sin(2 pi (t - t0) / T)`` on ``[t0, t1]`` (0 at t0,
    like d = q - q(t0)), at least 40 points per period, labelled ``analytical``."""
    if n is None:
        n = int(min(max(200, 40 * (t1 - t0) / period + 1), 20000))
    t = np.linspace(t0, t1, max(n, 2))
    return Line("analytical", t, sign * amplitude * np.sin(2.0 * math.pi * (t - t0) / period), "dashed")


def _first_side(d: np.ndarray) -> float:
    """+1 or -1: the side of the first excursion of d (+1 when nothing moves)."""
    from .criteria import _lobes

    finite = d[np.isfinite(d)] if d.size else d
    if finite.size == 0:
        return 1.0
    lobes = _lobes(np.where(np.isfinite(d), d, 0.0))
    return float(lobes[0][2]) if lobes else 1.0


def analytical_series(run: Run, column: str, amplitude: float, period: float) -> Series:
    """d = column - column(first row) of diagnostics.csv against time, with the analytical
    ``A sin(2 pi (t - t0) / T)``. The sign of the curve follows the side of the run's first
    excursion (the sine has no preferred sign; the initial velocity decides it)."""
    from .criteria import _displacement

    t, _, d = _displacement(run, column)
    sign = _first_side(d)
    title = (f"{column}: displacement against A sin(2 pi t / T), A = {amplitude:.6g}, T = {period:.6g} s")
    return Series(title=title, xlabel="time [s]", ylabel=f"d = {column} - {column}(t0)",
                  lines=[Line(f"d ({column})", t, d), analytical_line(float(t[0]), float(t[-1]), amplitude,
                                                                      period, sign)])


# ----------------------------------------------------------------------- energy, angular momentum

#: diagnostics columns of the structure energy panel (summed for the total)
ENERGY_COLUMNS = ("solid_kinetic_energy", "strain_energy")


def _rel_change(q: np.ndarray) -> float:
    q0 = float(q[0]) if q.size else math.nan
    if not q.size or not math.isfinite(q0) or q0 == 0.0 or not np.all(np.isfinite(q)):
        return math.nan
    return float(np.max(np.abs(q - q0)) / abs(q0))


def structure_series(run: Run) -> list[Series]:
    """Panels of the structure histories from diagnostics.csv: the solid kinetic energy, the
    strain energy and their sum (where those columns exist), and the angular momentum (where
    ``angular_momentum`` exists). The labels give the largest relative change from the first
    row. Empty when diagnostics.csv has none of those columns."""
    d = run.diagnostics()
    if "time" not in d or d["time"].dtype.kind != "f":
        raise PostError(f"{run.diagnostics_path} has no numeric time column")
    t = d["time"]
    panels = []
    energies = [c for c in ENERGY_COLUMNS if c in d and d[c].dtype.kind == "f"]
    if energies:
        lines = [Line(c, t, d[c]) for c in energies]
        if len(energies) > 1:
            total = np.sum([d[c] for c in energies], axis=0)
            rel = _rel_change(total)
            lines.append(Line(" + ".join(energies) + (f" (max |E - E0|/E0 = {rel:.3%})" if math.isfinite(rel) else ""),
                              t, total, "dashed"))
        panels.append(Series(title=f"{run.case_name}: energies", xlabel="time [s]",
                             ylabel="energy [J]\n(per unit depth in 2D)", lines=lines))
    if "angular_momentum" in d and d["angular_momentum"].dtype.kind == "f":
        h = d["angular_momentum"]
        rel = _rel_change(h)
        label = "angular_momentum" + (f" (max |H - H0|/|H0| = {rel:.3%})" if math.isfinite(rel) else "")
        panels.append(Series(title=f"{run.case_name}: angular momentum about the origin", xlabel="time [s]",
                             ylabel="H [kg m^2/s]\n(per unit depth in 2D)", lines=[Line(label, t, h)]))
    return panels


def plot_diagnostics(run: Run, path: str | Path) -> Path | None:
    """Energies (every column whose name contains ``energy``, and their sum, as changes from the
    first row) and ``max_speed`` against time from diagnostics.csv. Returns the PNG path, or None if neither kind of column exists."""
    d = run.diagnostics()
    if "time" not in d:
        raise PostError(f"{run.diagnostics_path} has no time column")
    t = d["time"]
    energies = [k for k in d if "energy" in k and d[k].dtype.kind == "f"]
    has_speed = "max_speed" in d and d["max_speed"].dtype.kind == "f"
    if not energies and not has_speed:
        return None
    plt = _pyplot()
    n = int(bool(energies)) + int(has_speed)
    fig, axes = plt.subplots(n, 1, figsize=(6.4, 3.2 * n), dpi=120, sharex=True, squeeze=False)
    axes = axes[:, 0]
    k = 0
    if energies:
        # changes from the first row: kinetic and potential energy differ by orders of magnitude,
        # their exchange and the drift of the sum are what a reader looks for
        for name in energies:
            axes[k].plot(t, d[name] - d[name][0], label=f"{name} - initial")
        if len(energies) > 1:
            total = np.sum([d[name] for name in energies], axis=0)
            axes[k].plot(t, total - total[0], "k--", lw=1, label="sum - initial")
        axes[k].set_ylabel("energy change [J]\n(per unit depth in 2D)")
        axes[k].legend(fontsize=8)
        axes[k].grid(True, alpha=0.3)
        k += 1
    if has_speed:
        axes[k].plot(t, d["max_speed"], label="max_speed")
        axes[k].set_ylabel("max |v| [m/s]")
        axes[k].grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{run.case_name}: diagnostics", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_run(run: Run, out: str | Path | None = None) -> tuple[list[Path], list[str]]:
    """Plot every configured criterion that has a series, and the diagnostics.

    Returns ``(paths written, error messages)``; a criterion that cannot be evaluated is skipped
    with an error message, the others are still plotted.
    """
    from .report import configured_criteria, evaluate_all

    out = run.path / "plots" if out is None else Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PostError(f"cannot create {out}: {exc}") from None
    written, errors = [], []
    curves = {}
    report = run.config.get("report")
    if isinstance(report, dict) and report.get("criteria"):
        checked = configured_criteria(run)
        curves = analytical_curves(checked)
        _, results, errors = evaluate_all(run, checked, series=True)
        for c, r in zip(checked, results):
            if r is not None and r.series is not None:
                col = c["params"].get("column")
                if c["kind"] in OSCILLATION_KINDS and col in curves and r.series.lines:
                    # d is the first line of these series; the curve takes its time range and side
                    d0 = r.series.lines[0]
                    if d0.x.size:
                        r.series.lines.append(analytical_line(float(d0.x[0]), float(d0.x[-1]), *curves[col],
                                                              sign=_first_side(np.asarray(d0.y))))
                written.append(plot_series(r.series, out / f"{safe_name(c['name'])}.png"))
        for col, (A, T) in curves.items():
            try:
                written.append(plot_series(analytical_series(run, col, A, T),
                                           out / f"{safe_name(col)}_vs_analytical.png"))
            except PostError as exc:
                errors.append(f"{col} against the analytical curve: {exc}")
    if run.diagnostics_path.is_file():
        p = plot_diagnostics(run, out / "diagnostics.png")
        if p is not None:
            written.append(p)
        panels = structure_series(run)
        if panels:
            written.append(plot_panels(panels, out / "energy_momentum.png"))
    return written, errors
