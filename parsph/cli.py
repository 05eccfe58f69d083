"""Command line: ``parsph [run] case.yaml | check case.yaml | defaults | info``. No physics here.

Exit codes: 0 finished, 75 incomplete (checkpoint written; continue with --restart auto),
2 bad input, 3 health check failed, 1 anything else.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
import traceback

from parsph import __version__

EXIT_CONFIG = 2


class UsageError(Exception):
    pass


def parse_duration(text: str) -> float:
    """'23h50m', '90m', '1d2h', '3600' (seconds), '45s' -> seconds."""
    t = text.strip().lower()
    if re.fullmatch(r"\d+(\.\d+)?", t):
        return float(t)
    m = re.fullmatch(r"(?:(\d+)d)?(?:(\d+)h)?(?:(\d+)m)?(?:(\d+)s)?", t)
    if not t or not m or not any(m.groups()):
        raise UsageError(f"--max-wall: cannot read '{text}' as a duration (examples: 23h50m, 90m, 3600)")
    d, h, mi, s = (int(g) if g else 0 for g in m.groups())
    return float(((d * 24 + h) * 60 + mi) * 60 + s)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="parsph", description="MPI-parallel SPH for hydroelastic FSI. "
                                "Run a case: parsph case.yaml  (or: mpirun -n N parsph case.yaml)")
    p.add_argument("--version", action="version", version=f"parsph {__version__}")
    sub = p.add_subparsers(dest="command")
    r = sub.add_parser("run", help="run a case")
    r.add_argument("case", help="case file (YAML)")
    r.add_argument("--out", help="output folder (default out/<case name>)")
    r.add_argument("--overwrite", action="store_true", help="delete an existing run in the output folder first")
    r.add_argument("--restart", metavar="auto|FILE", help="continue from the newest checkpoint of the output "
                   "folder (auto; starts fresh if there is none) or from a checkpoint file")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case value, e.g. --set particles.dp=0.005 (repeatable)")
    r.add_argument("--max-wall", help="wall-time budget, e.g. 23h50m: then checkpoint and exit 75")
    r.add_argument("--backend", choices=("cpu", "cuda"), help="override run.backend")
    r.add_argument("--threads", type=int, help="Numba threads per rank (override run.threads)")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    c = sub.add_parser("check", help="validate a case without running it")
    c.add_argument("case")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    sub.add_parser("defaults", help="print a fully commented reference case with every default")
    sub.add_parser("info", help="versions, threads, MPI and HDF5 capabilities")
    return p


def _load(path, overrides, extra=()):
    from parsph.config.load import load_case
    from parsph.config.schema import Case

    return load_case(path, Case, list(overrides) + list(extra))


def _summary(case) -> str:
    from parsph.simulation import generate_particles
    from parsph.solid import materials

    data, table = generate_particles(case)
    c0 = case.fluid.c0
    lines = [f"case '{case.case.name}': {case.dim}D, dp = {case.particles.dp:g} m, h = {case.h:g} m, "
             + (f"c_f = {c0:g} m/s, " if c0 is not None and case.fluid_blocks else "") + f"end = {case.time.end:g} s"]
    for name, set_name, first, count in table:
        lines.append(f"  {set_name:6s} {name:20s} {count:9d} particles (gid {first}..{first + count - 1})")
    dts = []
    if c0 is not None and case.fluid_blocks:
        dts.append(("fluid acoustic", case.time.cfl * case.h / c0))
    for s in case.structures:
        cp = materials.c_p(s.material.E, s.material.nu, s.material.rho0)
        g, hg, alpha, rs = s.scheme
        lines.append(f"  structure '{s.name}': c_p = {cp:.4g} m/s, {g.upper()}, hourglass {hg}"
                     + (f" (alpha = {alpha:g})" if hg == "constant" else "") + f", RS {'on' if rs else 'off'}"
                     + (f"; clamps carried by '{s.clamped_to}'" if s.clamped_to else ""))
        dts.append((f"structure '{s.name}'", case.time.cfl * case.h / cp))
    dt = min(d for _, d in dts) if dts else float("nan")
    n = len(data['gid'])
    if case.structures and case.fluid_blocks and case.fsi.subcycling:
        # multi-rate: fluid steps at the fluid CFL step (at most the added-mass limit while wetted),
        # the structures sub-cycled inside them at their own step
        from parsph.simulation import added_mass_dt

        dtf = dts[0][1]
        lim = added_mass_dt(case)
        lines.append(f"  total {n} particles; fluid dt ~ {dtf:.3e} s (acoustic CFL)"
                     + (f", at most {lim:.3e} s while fluid touches a structure (fsi.added_mass_limit, fsi.interface_limit)"
                        if lim is not None and lim < dtf else ""))
        wet = min(dtf, lim) if lim is not None else dtf
        steps = f"~{case.time.end / dtf:.0f} fluid steps dry" + (
            f", ~{case.time.end / wet:.0f} if wetted throughout" if wet < dtf else "")
        lines.append(f"  {steps}; structures sub-cycled at dt ~ {dt:.3e} s, ~{case.time.end / dt:.0f} sub-steps")
    else:
        lines.append(f"  total {n} particles; dt ~ {dt:.3e} s ({min(dts, key=lambda t: t[1])[0] if dts else '-'}), "
                     f"~{case.time.end / dt:.0f} steps")
    return "\n".join(lines)


def cmd_check(args) -> int:
    case = _load(args.case, args.overrides)
    print(_summary(case))
    for w in case.advisories():
        print(f"warning: {w}")
    print("ok: the case is valid")
    return 0


def cmd_defaults(args) -> int:
    from parsph.config.load import defaults_yaml
    from parsph.config.schema import Case

    sys.stdout.write(defaults_yaml(Case, title="parsph reference case: every key with its default, unit and range"))
    return 0


def cmd_info(args) -> int:
    import h5py
    import numba
    import numpy

    print(f"parsph {__version__}  python {sys.version.split()[0]}  numpy {numpy.__version__}  numba {numba.__version__}")
    print(f"numba threads: {numba.config.NUMBA_NUM_THREADS} (NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'unset')}), "
          f"cache dir: {numba.config.CACHE_DIR} (one per version of the sources)")
    from parsph import backend

    print(f"CPU kernels: FMA contraction {'on (PARSPH_FMA=1)' if backend.FMA else 'off (the default)'}")
    print(f"h5py {h5py.__version__}, HDF5 {h5py.version.hdf5_version}, parallel (mpio): {h5py.get_config().mpi}")
    try:
        from mpi4py import MPI

        print(f"mpi4py: {MPI.Get_library_version().splitlines()[0]}")
    except Exception as e:  # noqa: BLE001 - informational only
        print(f"mpi4py: not available ({e})")
    try:
        from numba import cuda

        print(f"cuda: {'available' if cuda.is_available() else 'not available'}")
    except Exception:  # noqa: BLE001
        print("cuda: numba-cuda not installed")
    return 0


def cmd_run(args, comm) -> int:
    from parsph.log import Log
    from parsph.simulation import Simulation, newest_checkpoint

    log = Log(comm.rank, quiet=args.quiet)
    extra = []
    if args.backend:
        extra.append(f"run.backend={args.backend}")
    if args.threads:
        extra.append(f"run.threads={args.threads}")
    max_wall = parse_duration(args.max_wall) if args.max_wall else None
    case = _load(args.case, args.overrides, extra)
    out = args.out or os.path.join("out", case.case.name)
    restart = None
    existing = os.path.exists(os.path.join(out, "config_resolved.yaml")) or os.path.exists(os.path.join(out, "status.json"))
    if args.restart:
        if args.overwrite:
            raise UsageError("--restart and --overwrite exclude each other")
        if args.restart == "auto":
            restart = newest_checkpoint(out)
            if restart is None:
                log.info(f"--restart auto: no checkpoint in {out}, starting from the beginning")
        else:
            restart = args.restart
            if not os.path.isfile(restart):
                raise UsageError(f"--restart: no checkpoint file {restart}")
    elif existing:
        if not args.overwrite:
            raise UsageError(f"{out} already holds a run: use --overwrite to replace it, "
                             f"--restart auto to continue it, or --out to choose another folder")
        comm.barrier()
        if comm.rank == 0:
            for sub in ("snapshots", "checkpoints"):
                shutil.rmtree(os.path.join(out, sub), ignore_errors=True)
            import glob

            for f in ["diagnostics.csv", "status.json", "report.json", "STOP"] + glob.glob(os.path.join(out, "failure_state*.h5")):
                if os.path.exists(os.path.join(out, f)):
                    os.remove(os.path.join(out, f))
        comm.barrier()
    if args.restart and comm.rank == 0 and os.path.exists(os.path.join(out, "STOP")):
        # a continuation asked for explicitly clears the stop request that ended the last job
        # (jobs/*.sbatch check for STOP before they start parsph, so a chain still stops)
        log.info(f"removing the stop file {os.path.join(out, 'STOP')}")
        os.remove(os.path.join(out, "STOP"))
    os.makedirs(out, exist_ok=True)
    args.out_resolved = out
    comm.barrier()
    sim = Simulation(case, out, comm=comm, log=log, restart=restart, max_wall=max_wall,
                     case_dir=os.path.dirname(os.path.abspath(str(args.case))))
    return sim.run()


def _record_failure(args, rank: int, message: str) -> None:
    """The failing rank marks the run failed in DIR/status.json (jobs/chain.sh stops on it),
    keeping the step and time the running run last wrote there (its newest output)."""
    import json

    out = getattr(args, "out_resolved", None)
    if not out or not os.path.isdir(out):
        return
    status = {"state": "failed", "exit_code": 1}
    try:
        with open(os.path.join(out, "status.json")) as f:
            last = json.load(f)
        status.update({k: last[k] for k in ("step", "time") if k in last})
    except (OSError, ValueError, TypeError):
        pass
    status["message"] = f"rank {rank}: {message}"
    try:
        with open(os.path.join(out, "status.json.tmp"), "w") as f:
            json.dump(status, f)
        os.replace(os.path.join(out, "status.json.tmp"), os.path.join(out, "status.json"))
    except OSError:
        pass


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # ``parsph case.yaml ...`` means ``parsph run case.yaml ...``
    if argv and argv[0] not in ("run", "check", "defaults", "info", "-h", "--help", "--version") and not argv[0].startswith("-"):
        argv.insert(0, "run")
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return EXIT_CONFIG
    from parsph.config.load import ConfigError
    from parsph.parallel.comm import world

    comm = world() if args.command == "run" else None
    try:
        if args.command == "run":
            return cmd_run(args, comm)
        return {"check": cmd_check, "defaults": cmd_defaults, "info": cmd_info}[args.command](args)
    except (ConfigError, UsageError) as e:
        if comm is None or comm.rank == 0:
            print(f"error: {e}", file=sys.stderr)
        return EXIT_CONFIG
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into a reader that stopped early (parsph defaults | head)
        try:
            sys.stdout = open(os.devnull, "w")  # no second error when Python flushes stdout at exit
        except OSError:
            pass
        return 0
    except Exception as e:  # an internal error: show where, and end every rank promptly
        rank = comm.rank if comm is not None else 0
        sys.stderr.write(f"error on rank {rank}: parsph failed with an internal error (please report it):\n")
        traceback.print_exc()
        sys.stderr.flush()
        _record_failure(args, rank, f"{type(e).__name__}: {e}")
        if comm is not None and comm.size > 1:
            import time

            time.sleep(0.5)  # let the launcher forward this rank's stderr before the abort kills it
            comm.abort(1)
        return 1


if __name__ == "__main__":
    sys.exit(main())
