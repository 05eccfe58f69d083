"""``parsph-post``: inspect, index, probe, plot and check a parsph run directory.

    parsph-post info DIR
    parsph-post xdmf DIR
    parsph-post probe DIR --field p [--set fluid] (--point X Y [Z] ... | --line X0 Y0 X1 Y1 --n 50) [--out probe.csv]
    parsph-post plot DIR [--out DIR/plots]
    parsph-post fields DIR [DIR ...] [--field vonmises] [--times T ...] [--set solid] [--scale row|all]
                       [--limits LO HI] [--label TEXT ...] [--cmap viridis] [--out DIR1/plots/fields_<field>.png]
    parsph-post report DIR
    parsph-post compare DIR1|FILE1 DIR2|FILE2 [--rtol R] [--atol A] [--snapshot K | --time T | --checkpoint] [--strict-fields]
    parsph-post merge FILE_OR_DIR [--out PATH | --in-place]

Exit codes: 0 success (report: every non-informational criterion passed; compare: no
difference), 1 report failed / compare found a difference, 2 usage error or missing / invalid
files (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .reader import PostError, Run


def _cmd_info(args) -> int:
    """Print what a run directory contains."""
    run = Run(args.dir)
    print(f"run          {run.path}")
    print(f"case         {run.case_name}")
    if run.status_path.is_file():
        st = run.status()
        msg = f", {st.get('message')}" if st.get("message") else ""
        print(f"status       {st.get('state', '?')} (exit code {st.get('exit_code', '?')}, "
              f"step {st.get('step', '?')}, t = {st.get('time', '?')} s{msg})")
    else:
        print("status       (no status.json)")
    if run.snapshots:
        t = run.times
        print(f"snapshots    {len(run.snapshots)}, t = {t[0]:.6g} .. {t[-1]:.6g} s")
    else:
        print("snapshots    none")
    if run.checkpoints:
        print(f"checkpoints  {len(run.checkpoints)}, steps {', '.join(map(str, run.checkpoint_steps))}")
    else:
        print("checkpoints  none")
    if run.failure_state is not None:
        print(f"failure      {run.failure_state.name}")
    if run.diagnostics_path.is_file():
        d = run.diagnostics()
        n = len(next(iter(d.values()))) if d else 0
        print(f"diagnostics  {n} rows, columns {', '.join(d)}")
    if not (run.snapshots or run.checkpoints or run.failure_state):
        return 0
    src = run.first_file()
    a = run.attrs(src)
    print(f"file         {src.relative_to(run.path)} (kind {a.get('kind', '?')}, parsph {a.get('parsph_version', '?')})")
    print(f"dim {a.get('dim', '?')}  dp {a.get('dp', '?')} m  h {a.get('h', '?')} m  kernel {a.get('kernel', '?')}  "
          f"nranks {a.get('nranks', '?')}  writer {a.get('writer', '?')}  cpu fma {a.get('cpu_fma', '?')}")
    for name, s in run.sets(src).items():
        fields = ", ".join(f"{k} [{v['unit'] or '?'}]" + ("" if len(v["shape"]) == 1 else f" {v['shape'][1:]}")
                           for k, v in s["fields"].items())
        print(f"set {name:<8} {s['count']} particles: {fields}")
    return 0


def _cmd_xdmf(args) -> int:
    """Write DIR/snapshots.xdmf."""
    from .xdmf import write_xdmf

    print(write_xdmf(Run(args.dir)))
    return 0


def _cmd_probe(args) -> int:
    """Interpolate a field at points over time; CSV to --out or stdout."""
    from .probes import line_points, probe, write_probe_csv

    run = Run(args.dir)
    dim = run.dim
    if (args.point is None) == (args.line is None):
        raise PostError("probe: give --point X Y [Z] (repeatable) or --line X0 Y0 [Z0] X1 Y1 [Z1]")
    if args.point is not None:
        bad = [p for p in args.point if len(p) != dim]
        if bad:
            raise PostError(f"probe: the run is {dim}D, each --point needs {dim} coordinates (got {bad[0]})")
        points = np.array(args.point, dtype=float)
    else:
        if len(args.line) != 2 * dim:
            raise PostError(f"probe: the run is {dim}D, --line needs {2 * dim} numbers (got {len(args.line)})")
        points = line_points(args.line[:dim], args.line[dim:], args.n)
    times, values = probe(run, args.field, points, args.set)
    unit = run.sets(0).get(args.set, {}).get("fields", {}).get(args.field, {}).get("unit", "")
    write_probe_csv(args.out if args.out else sys.stdout, times, values, points, args.field, args.set, unit)
    if args.out:
        print(args.out, file=sys.stderr)
    return 0


def _cmd_plot(args) -> int:
    """Write PNGs of the criteria series and diagnostics; print their paths."""
    from .plots import plot_run

    paths, errors = plot_run(Run(args.dir), args.out)
    for p in paths:
        print(p)
    for e in errors:
        print(f"parsph-post: error: {e}", file=sys.stderr)
    if not paths and not errors:
        print("parsph-post: nothing to plot (no criterion with a series, no diagnostics.csv)", file=sys.stderr)
    return 2 if errors else 0


def _cmd_fields(args) -> int:
    """Field images of several runs side by side, one row per time; print the PNG path."""
    from pathlib import Path

    from .fields import field_figure
    from .plots import safe_name

    runs = [Run(d) for d in args.dirs]
    out = Path(args.out) if args.out else runs[0].path / "plots" / f"fields_{safe_name(args.field)}.png"
    if out.is_dir():
        out = out / f"fields_{safe_name(args.field)}.png"
    fig = field_figure(runs, out, spec=args.field, times=args.times, set_name=args.set, scale=args.scale,
                       titles=args.label, cmap=args.cmap, limits=args.limits)
    for w in fig.warnings:
        print(f"parsph-post: warning: {w}", file=sys.stderr)
    for row in fig.rows:
        chosen = ", ".join(f"{Path(p.run).name} t = {p.time:.6g} s" for p in row.panels)
        print(f"t = {row.requested:.6g} s: {chosen}; colour scale {row.vmin:.6g} .. {row.vmax:.6g} "
              f"{fig.unit if fig.unit not in ('', '1') else ''}".rstrip(), file=sys.stderr)
    print(fig.path)
    return 0


def _cmd_report(args) -> int:
    """Evaluate report.criteria, print the table, write DIR/report.json."""
    from .report import build_report, format_table, write_report

    run = Run(args.dir)
    report, errors = build_report(run)
    print(format_table(report))
    print(f"wrote {write_report(run, report)}")
    for e in errors:
        print(f"parsph-post: error: {e}", file=sys.stderr)
    if errors:
        return 2
    return 0 if report["passed"] else 1


def _cmd_compare(args) -> int:
    """Compare one state of two runs (or two files) by gid; 0 equal, 1 different."""
    from .compare import compare_files, format_result, select_states

    a, b = select_states(args.a, args.b, snapshot=args.snapshot, time=args.time, checkpoint=args.checkpoint)
    result = compare_files(a, b, rtol=args.rtol, atol=args.atol, strict_fields=args.strict_fields)
    print(format_result(result))
    return 0 if result.passed else 1


def _cmd_merge(args) -> int:
    """Merge virtual / mpio files into plain gid-sorted gather files."""
    from pathlib import Path

    from .merge import describe, file_writer, merge_file, merge_run

    target = Path(args.target)
    if args.in_place and args.out:
        raise PostError("merge: --out and --in-place exclude each other")
    if not target.exists():
        raise PostError(f"not found: {target} (expected a run directory or a parsph .h5 file)")
    if target.is_dir():
        done, skipped = merge_run(target, args.out, in_place=args.in_place, log=print)
        total = len(done) + len(skipped)
        if not done:
            print(f"nothing to merge: all {total} file(s) of {target} were written by the gather writer")
        else:
            print(f"merged {len(done)} file(s), {len(skipped)} gather file(s) left as they are")
        return 0
    writer = file_writer(target)
    if writer == "gather":
        print(f"{target} was written by the gather writer (one file sorted by gid): nothing to merge")
        return 0
    if args.in_place:
        res = merge_file(target, in_place=True)
    else:
        if args.out:
            out = Path(args.out)
        else:  # DIR/merged/<name> for a file of a run directory, like a DIR merge
            base = target.parent
            if base.name in ("snapshots", "checkpoints") and (base.parent / "config_resolved.yaml").exists():
                base = base.parent
            out = base / "merged" / target.name
        if out.is_dir():
            out = out / target.name
        res = merge_file(target, out)
    print(describe(res))
    return 0


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors raise instead of exiting (main turns them into code 2)."""

    def error(self, message):
        raise PostError(f"{message} (see {self.prog} --help)")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="parsph-post", description="Postprocess a parsph run directory.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    s = sub.add_parser("info", help="what a run directory contains")
    s.add_argument("dir", metavar="DIR")
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser("xdmf", help="write DIR/snapshots.xdmf for ParaView")
    s.add_argument("dir", metavar="DIR")
    s.set_defaults(func=_cmd_xdmf)

    s = sub.add_parser("probe", help="SPH-interpolated field at points over time (CSV)")
    s.add_argument("dir", metavar="DIR")
    s.add_argument("--field", required=True, help="field to interpolate, e.g. p, rho, v")
    s.add_argument("--set", default="fluid", help="particle set (default fluid)")
    s.add_argument("--point", nargs="+", type=float, action="append", metavar="X",
                   help="probe point X Y [Z]; repeat for several points")
    s.add_argument("--line", nargs="+", type=float, metavar="X",
                   help="line probe: start and end point, X0 Y0 [Z0] X1 Y1 [Z1]")
    s.add_argument("--n", type=int, default=50, help="points on the line (default 50)")
    s.add_argument("--out", help="CSV file (default: standard output)")
    s.set_defaults(func=_cmd_probe)

    s = sub.add_parser("plot", help="PNGs of criteria against reference data, and diagnostics")
    s.add_argument("dir", metavar="DIR")
    s.add_argument("--out", help="output folder (default DIR/plots)")
    s.set_defaults(func=_cmd_plot)

    s = sub.add_parser("fields", help="PNG of a particle field of several runs side by side, one row per time")
    s.add_argument("dirs", nargs="+", metavar="DIR", help="run directories, one column each")
    s.add_argument("--field", default="vonmises",
                   help="scalar dataset (vonmises, p, herr ...), a component (stress_xy, stress[0,1], v_y, v[1]) "
                        "or a vector magnitude (v_mag, |v|); default vonmises")
    s.add_argument("--times", nargs="+", type=float, metavar="T",
                   help="times [s], one row each: the nearest snapshot of each run "
                        "(default: the last snapshot time of the run that ends first)")
    s.add_argument("--set", default="solid", help="particle set (default solid)")
    s.add_argument("--scale", choices=("row", "all"), default="row",
                   help="row: one colour scale per time over all runs (default); all: one for the figure")
    s.add_argument("--limits", nargs=2, type=float, metavar=("LO", "HI"), help="fixed colour limits")
    s.add_argument("--label", nargs="+", metavar="TEXT",
                   help="column titles, one per run (default: case name and structure model)")
    s.add_argument("--cmap", default="viridis", help="matplotlib colour map (default viridis)")
    s.add_argument("--out", help="PNG file or folder (default DIR1/plots/fields_<field>.png)")
    s.set_defaults(func=_cmd_fields)

    s = sub.add_parser("report", help="evaluate report.criteria, write DIR/report.json")
    s.add_argument("dir", metavar="DIR")
    s.set_defaults(func=_cmd_report)

    s = sub.add_parser("compare", help="compare one state of two runs (or two files) field by field, by gid")
    s.add_argument("a", metavar="DIR1|FILE1")
    s.add_argument("b", metavar="DIR2|FILE2")
    s.add_argument("--rtol", type=float, default=0.0, metavar="R",
                   help="relative tolerance (default 0; with --atol 0: bitwise comparison)")
    s.add_argument("--atol", type=float, default=0.0, metavar="A", help="absolute tolerance (default 0)")
    which = s.add_mutually_exclusive_group()
    which.add_argument("--snapshot", type=int, metavar="K",
                       help="snapshot index K of each run, negative from the end (default: the last)")
    which.add_argument("--time", type=float, metavar="T", help="the snapshot nearest time T [s] in each run")
    which.add_argument("--checkpoint", action="store_true", help="the newest checkpoint of each run")
    s.add_argument("--strict-fields", action="store_true",
                   help="a field present in only one file is a difference")
    s.set_defaults(func=_cmd_compare)

    s = sub.add_parser("merge", help="turn virtual / mpio files into plain gid-sorted gather files")
    s.add_argument("target", metavar="FILE_OR_DIR")
    s.add_argument("--out", metavar="PATH",
                   help="output file (for a FILE) or folder (for a DIR); default DIR/merged/<same name> "
                        "(a FILE outside a run directory: merged/ beside it)")
    s.add_argument("--in-place", action="store_true",
                   help="replace each file atomically and delete its per-rank sources NAME.rankNNNN.h5")
    s.set_defaults(func=_cmd_merge)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 1 report failed, 2 error)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except PostError as exc:
        print(f"parsph-post: error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else 0
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
