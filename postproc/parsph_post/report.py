"""Evaluate the pass criteria of a run (``report.criteria`` of its resolved config).

``DIR/report.json``::

    {"case": <case.name>,
     "criteria": [{"name", "kind", "value", "target", "passed", "informational", "detail",
                   "resolution" (the by_dp spacing whose parameters applied, or null)}, ...],
     "passed": <every non-informational criterion passed>,
     "run": {"state", "time", "time_end", "message"}}   (status.json and time.end, when there is a status.json)

Non-finite values are stored as ``null``. A criterion that cannot be evaluated (missing file
or field, bad axis ...) is stored with ``passed: false`` and ``detail: "error: ..."``, and the
CLI exits with code 2 instead of 1.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import criteria as crit
from .reader import PostError, Run


def configured_criteria(run: Run) -> list[dict]:
    """The checked criteria of ``run.config['report']['criteria']`` (see ``criteria.check_criteria``).

    Raises ``PostError`` when the case lists none, or listing every invalid entry.
    """
    report = run.config.get("report")
    entries = report.get("criteria") if isinstance(report, dict) else None
    if not entries:
        raise PostError(f"case {run.case_name!r} lists no report.criteria: nothing to evaluate")
    particles = run.config.get("particles")
    dp = particles.get("dp") if isinstance(particles, dict) else None
    try:
        dp = None if dp is None else crit._number(dp)  # the criteria's own reading of a number
    except ValueError:
        dp = None  # not a spacing: by_dp entries then apply to no run (parsph itself rejects such a dp)
    return crit.check_criteria(entries, dp=dp)


def _plain(v):
    """JSON-safe version of a value: numpy scalars/arrays to Python, non-finite floats to None."""
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def evaluate_all(run: Run, checked: list[dict], *, series: bool = False):
    """Evaluate every checked criterion.

    Returns ``(rows, results, errors)``: report rows (dicts in report.json form), the ``Result``
    objects (``None`` where evaluation failed) and error messages ``"<name>: <message>"``.
    """
    rows, results, errors = [], [], []
    for c in checked:
        try:
            r = crit.evaluate(run, c, series=series)
        except PostError as exc:
            errors.append(f"{c['name']}: {exc}")
            r = None
        results.append(r)
        rows.append({
            "name": c["name"], "kind": c["kind"],
            "value": _plain(r.value) if r else None,
            "target": _plain(r.target) if r else None,
            "passed": bool(r.passed) if r else False,
            "informational": c["informational"],
            "detail": (r.detail if r else f"error: {errors[-1].split(': ', 1)[1]}")
            + ("" if c.get("resolution") is None else f" [by_dp: the parameters for dp = {c['resolution']:g}]"),
            "resolution": c.get("resolution"),
        })
    return rows, results, errors


def run_state(run: Run) -> dict | None:
    """How far the run got: status.json's state, time and message with the config's time.end
    (None without a readable status.json). A run stopped by --max-wall, a signal or
    time.max_steps says "incomplete": its criteria see only the data written until then, which a
    time window (e.g. "the second half of the run") may cover only in part."""
    try:
        st = run.status()
    except PostError:
        return None
    try:
        end = (run.config.get("time") or {}).get("end")
    except (PostError, AttributeError):
        end = None
    return {"state": st.get("state"), "time": st.get("time"), "time_end": end, "message": st.get("message", "")}


def build_report(run: Run) -> tuple[dict, list[str]]:
    """Evaluate ``run``'s criteria; return the report.json dict and the evaluation errors."""
    rows, _, errors = evaluate_all(run, configured_criteria(run))
    passed = all(r["passed"] for r in rows if not r["informational"]) and not errors
    report = {"case": run.case_name, "criteria": rows, "passed": bool(passed)}
    state = run_state(run)
    if state is not None:
        report["run"] = state
    return report, errors


def unfinished_note(report: dict) -> str | None:
    """A line for the table when the run did not finish (report["run"]), else None."""
    st = report.get("run")
    if not st or st.get("state") in (None, "finished"):
        return None
    t, end = st.get("time"), st.get("time_end")
    at = f" at t = {t:.6g} s" if isinstance(t, (int, float)) else ""
    of = f" of time.end = {end:g} s" if isinstance(end, (int, float)) else ""
    why = f" ({st['message']})" if st.get("message") else ""
    return (f"note: the run is not finished: status.json says '{st['state']}'{at}{of}{why}; the criteria "
            "use the data written until then (continue it with parsph run ... --restart auto)")


def write_report(run: Run, report: dict, path: str | Path | None = None) -> Path:
    """Write ``report`` as JSON (default ``DIR/report.json``) and return the path."""
    path = run.path / "report.json" if path is None else Path(path)
    try:
        path.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise PostError(f"cannot write {path}: {exc}") from None
    return path


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def format_table(report: dict) -> str:
    """The report as a text table: name, kind, value, target, passed, then each detail."""
    head = ("criterion", "kind", "value", "target", "passed")
    rows = []
    for r in report["criteria"]:
        ok = ("PASS" if r["passed"] else "FAIL") + (" (info)" if r["informational"] else "")
        rows.append((r["name"], r["kind"], _fmt(r["value"]), _fmt(r["target"]), ok))
    widths = [max(len(x[k]) for x in [head] + rows) for k in range(len(head))]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()
    out = [f"case {report['case']}", line(head), line(["-" * w for w in widths])]
    out += [line(r) for r in rows]
    out.append("")
    out += [f"{r['name']}: {r['detail']}" for r in report["criteria"]]
    out.append("")
    note = unfinished_note(report)
    if note:
        out += [note, ""]
    out.append("PASSED" if report["passed"] else "FAILED")
    return "\n".join(out)
