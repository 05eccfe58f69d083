"""2-rank MPI runs (mpiexec -n 2): bitwise equality with 1 rank across migrations and rebalances,
restarts across rank counts, the writers, signals and a failing rank."""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import CASES, newest
from parsph.io.writer import read_state
from parsph.particles.fields import STATE_FIELDS

MPIEXEC = shutil.which("mpiexec")
pytestmark = [pytest.mark.two_ranks, pytest.mark.skipif(MPIEXEC is None, reason="mpiexec not on PATH")]
SMOKE = CASES / "smoke_2d.yaml"
# slabs along x so that the collapsing column crosses the cut; the particle-count balance with a
# tight threshold so that the cut moves during the run, reproducibly (the time-based balance
# moves it by measured times: test_time_balance_narrows_the_slow_ranks_slab)
# the structure tests below place the cut through a structure by the particle-count balance too
COUNT = ["--set", "parallel.balance=count"]
SLABS_X = ["--set", "parallel.axis=0", "--set", "parallel.imbalance=1.02", "--set", "time.end=0.2"]
DECOMP = SLABS_X + COUNT


def env():
    e = dict(os.environ)
    e.pop("PARSPH_NO_MPI", None)
    e["NUMBA_NUM_THREADS"] = "1"
    return e


def parsph(out, *args, ranks=1, timeout=300, extra_env=None):
    cmd = [sys.executable, "-m", "parsph", "run", str(SMOKE), "--out", str(out), *map(str, args)]
    if ranks > 1:
        cmd = [MPIEXEC, "-n", str(ranks)] + cmd
    e = env()
    e.update(extra_env or {})
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=e)


def assert_identical(a, b):
    _, ca, sa = read_state(str(a))
    _, cb, sb = read_state(str(b))
    assert ca["step"] == cb["step"] and ca["time"] == cb["time"]
    assert set(sa) == set(sb)
    for s in sa:
        assert set(sa[s]) == set(sb[s])
        for f in STATE_FIELDS:
            if f in sa[s]:
                assert np.array_equal(sa[s][f], sb[s][f]), f"{s}.{f} differs"


@pytest.fixture(scope="module")
def one_rank(tmp_path_factory):
    out = tmp_path_factory.mktemp("one") / "run"
    r = parsph(out, *DECOMP)
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize("writer", ["virtual", "gather"])
def test_two_ranks_bitwise_equal_one_rank(one_rank, tmp_path, writer):
    out = tmp_path / "two"
    r = parsph(out, *DECOMP, "--set", f"parallel.writer={writer}", ranks=2)
    assert r.returncode == 0, r.stderr
    m = re.search(r"(\d+) rebalance\(s\), (\d+) migration\(s\), (\d+) list builds", r.stdout)
    assert m, r.stdout
    rebal, migr, builds = map(int, m.groups())
    assert rebal >= 1 and migr >= 20 and builds >= 20
    ck = newest(out)
    with h5py.File(ck) as f:
        assert f.attrs["writer"] == writer and f.attrs["nranks"] == 2
        assert f["clock"].attrs["step"] >= 200
        assert len(f["decomposition/counts"][...]) == 2
    assert_identical(newest(one_rank), ck)
    # every snapshot too, read through the postprocessing reader
    from parsph_post.reader import Run

    from parsph_post.cli import main as post

    assert post(["compare", str(one_rank), str(out)]) == 0
    assert post(["compare", str(one_rank), str(out), "--checkpoint"]) == 0
    a, b = Run(str(one_rank)), Run(str(out))
    assert len(a.snapshots) == len(b.snapshots) > 5
    for k in range(len(a.snapshots)):
        da, db = a.read(k, "fluid"), b.read(k, "fluid")
        for fld in da:
            assert np.array_equal(da[fld], db[fld]), (k, fld)


def test_restart_across_rank_counts(one_rank, tmp_path):
    for first, second in ((2, 1), (1, 2)):
        out = tmp_path / f"r{first}{second}"
        r = parsph(out, *DECOMP, "--set", "time.max_steps=250", ranks=first)
        assert r.returncode == 75, r.stderr
        head = re.search(r"(\d+) particles \((\d+) fluid\)", r.stdout)
        r = parsph(out, *DECOMP, "--restart", "auto", ranks=second)
        assert r.returncode == 0, r.stderr
        # the header counts owned particles: a restarted store already holds ghosts there
        assert head and re.search(r"(\d+) particles \((\d+) fluid\)", r.stdout).groups() == head.groups()
        assert_identical(newest(one_rank), newest(out))


def _rank_pids(parent: int) -> list[int]:
    out = subprocess.run(["ps", "-eo", "pid,ppid,args"], capture_output=True, text=True).stdout
    rows = [l.split(None, 2) for l in out.splitlines()[1:]]
    children = {}
    for pid, ppid, args in rows:
        children.setdefault(int(ppid), []).append((int(pid), args))
    found, todo = [], [parent]
    while todo:
        p = todo.pop()
        for c, args in children.get(p, []):
            todo.append(c)
            if "-m parsph" in args and "mpiexec" not in args:
                found.append(c)
    return found


def test_sigusr1_checkpoints_and_resubmission_finishes_identically(one_rank, tmp_path):
    """What SLURM's --signal=USR1@T does: every task gets SIGUSR1; all ranks agree, checkpoint,
    exit 75; the resubmitted run (--restart auto) ends identical to the uninterrupted run."""
    out = tmp_path / "sig"
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "parsph", "run", str(SMOKE), "--out", str(out), *DECOMP,
           "--set", "time.dt_max=2e-5"]  # slow enough to be signalled mid-run
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env())
    diag = out / "diagnostics.csv"
    t0 = time.time()
    while time.time() - t0 < 120:
        if diag.exists() and len(diag.read_text().splitlines()) > 30:
            break
        time.sleep(0.2)
    pids = _rank_pids(p.pid)
    assert len(pids) == 2, pids
    for pid in pids:
        os.kill(pid, signal.SIGUSR1)
    so, se = p.communicate(timeout=120)
    assert p.returncode == 75, se
    st = json.loads((out / "status.json").read_text())
    assert st["state"] == "incomplete" and st["message"] == "SIGUSR1"
    r = parsph(out, *DECOMP, "--set", "time.dt_max=2e-5", "--restart", "auto", ranks=2)
    assert r.returncode == 0, r.stderr
    ref = tmp_path / "ref"
    r = parsph(ref, *DECOMP, "--set", "time.dt_max=2e-5")
    assert r.returncode == 0, r.stderr
    assert_identical(newest(ref), newest(out))


def test_a_failing_rank_ends_all_ranks_promptly(tmp_path):
    t0 = time.time()
    r = parsph(tmp_path / "f", *DECOMP, ranks=2, timeout=120, extra_env={"PARSPH_FAULT": "1:20"})
    assert time.time() - t0 < 120
    assert r.returncode != 0
    assert "fault injected by PARSPH_FAULT on rank 1 at step 20" in r.stderr
    assert "error on rank 1" in r.stderr
    st = json.loads((tmp_path / "f" / "status.json").read_text())
    assert st["state"] == "failed" and "rank 1: RuntimeError: fault injected" in st["message"]


@pytest.mark.skipif(not h5py.get_config().mpi, reason="h5py without MPI: the mpio writer needs the parallel-HDF5 stack")
def test_mpio_writer_matches(one_rank, tmp_path):
    out = tmp_path / "mpio"
    r = parsph(out, *DECOMP, "--set", "parallel.writer=mpio", ranks=2)
    assert r.returncode == 0, r.stderr
    with h5py.File(newest(out)) as f:
        assert f.attrs["writer"] == "mpio"
    assert_identical(newest(one_rank), newest(out))


def run_case(case, args, out, ranks):
    cmd = [sys.executable, "-m", "parsph", "run", str(case), "--out", str(out), *args]
    if ranks > 1:
        cmd = [MPIEXEC, "-n", str(ranks)] + cmd
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env())


@pytest.mark.parametrize("clamp", ["face", "mirror"])
def test_structure_two_ranks_bitwise(tmp_path, clamp):
    """The cantilever plate cut by the slab boundary (slabs along x, the plate's axis). With the
    mirror clamp (images and their force transfer on rank 0, the cut beyond the 4h band) too."""
    case = CASES / "cantilever_plate_2d.yaml"
    args = ["--set", "particles.dp=0.005", "--set", "time.end=0.05", "--set", "parallel.axis=0", *COUNT,
            "--set", f"structures[0].clamp_nodes={clamp}"]

    def run(out, ranks):
        return run_case(case, args, out, ranks)

    r1 = run(tmp_path / "one", 1)
    assert r1.returncode == 0, r1.stderr
    r2 = run(tmp_path / "two", 2)
    assert r2.returncode == 0, r2.stderr
    m = re.search(r"cuts \[([-0-9.e]+)\], owned per rank \[(\d+), (\d+)\], \d+ rebalance\(s\), (\d+) migration", r2.stdout)
    assert m and -0.06 < float(m.group(1)) < 0.2 and int(m.group(2)) > 0 and int(m.group(3)) > 0, r2.stdout
    # a plate particle crosses the cut at a list build between predictor and corrector (step 1039,
    # face clamp): the corrector must then update the new owned rows (it used the step start's
    # count, which left the arriving particle at its predicted state: 6e-6 m off, 2026-12-14)
    assert clamp != "face" or int(m.group(4)) >= 1, r2.stdout
    _, ca, sa = read_state(str(newest(tmp_path / "one")))
    _, cb, sb = read_state(str(newest(tmp_path / "two")))
    assert ca["step"] == cb["step"] >= 200
    for f in STATE_FIELDS:
        if f in sa["solid"]:
            assert np.array_equal(sa["solid"][f], sb["solid"][f]), f


def test_mirror_clamp_keeps_the_cut_out_of_its_band(tmp_path):
    """A cantilever with a root as long as its free part: the count-balanced cut would fall at the
    clamp face, between the mirror images and their free particles. The slabs keep it out of the
    band face +- (4h + dp) (Slabs.keep_together), and the run equals the 1-rank run bit for bit."""
    case = CASES / "cantilever_plate_2d.yaml"
    args = ["--set", "particles.dp=0.005", "--set", "time.end=0.01", "--set", "parallel.axis=0", *COUNT,
            "--set", "structures[0].clamp_nodes=mirror", "--set", "structures[0].lo=[-0.2,-0.01]",
            "--set", "structures[0].clamps=[{lo: [-0.21, -0.02], hi: [0.0, 0.02]}]", "--set", "domain.lo=[-0.3,-0.15]"]
    r1 = run_case(case, args, tmp_path / "one", 1)
    assert r1.returncode == 0, r1.stderr
    r2 = run_case(case, args, tmp_path / "two", 2)
    assert r2.returncode == 0, r2.stdout[-2000:] + r2.stderr[-3000:]
    m = re.search(r"cuts \[([-0-9.e]+)\]", r2.stdout)
    assert m and abs(float(m.group(1))) >= 0.045 - 1e-9, r2.stdout
    _, ca, sa = read_state(str(newest(tmp_path / "one")))
    _, cb, sb = read_state(str(newest(tmp_path / "two")))
    assert ca["step"] == cb["step"]
    for f in STATE_FIELDS:
        if f in sa["solid"]:
            assert np.array_equal(sa["solid"][f], sb["solid"][f]), f


def test_fsi_two_ranks_bitwise(tmp_path):
    """The FSI smoke case (dam break onto a soft plate, sub-cycling, VEM + HPDC) with the slab cut
    through the plate (slabs along x; a high wall cost puts the balanced cut at x ~ 0.15, inside
    the plate 0.14..0.18): fluid and structure state identical to the last bit. All the fluid is on
    rank 0 at the start: the mpio writer must let a rank with no particle of a set take part in
    the collective writes (it hung there once)."""
    case = CASES / "fsi_smoke_2d.yaml"
    args = ["--set", "parallel.axis=0", "--set", "parallel.wall_cost=5", "--set", "fluid.vem=true",
            "--set", "fluid.hpdc=true", *COUNT]

    def run(out, ranks):
        return run_case(case, args, out, ranks)

    r1 = run(tmp_path / "one", 1)
    assert r1.returncode == 0, r1.stderr
    r2 = run(tmp_path / "two", 2)
    assert r2.returncode == 0, r2.stderr
    m = re.search(r"cuts \[([-0-9.e]+)\], owned per rank \[(\d+), (\d+)\]", r2.stdout)
    assert m and 0.14 < float(m.group(1)) < 0.18, r2.stdout
    _, ca, sa = read_state(str(newest(tmp_path / "one")))
    _, cb, sb = read_state(str(newest(tmp_path / "two")))
    assert ca["step"] == cb["step"] >= 100
    for name in ("fluid", "solid"):
        for f in STATE_FIELDS:
            if f in sa[name]:
                assert np.array_equal(sa[name][f], sb[name][f]), (name, f)
    # (diagnostics.csv sums rank partial sums, so its totals agree to round-off, not bitwise)


def test_thin_plate_two_ranks_bitwise(tmp_path):
    """The thin-plate case (a 2-layer rigid plate at x = 0.19..0.21 between two water levels,
    VEM + HPDC) with the slab cut within 2h of the plate (measured at x = 0.16): the culling of
    pairs across the plate and the one-sided boundary use only owned and ghost data, so the state
    is identical to the last bit (parsph.fsi.thin: the decision is ordered by gid)."""
    case = CASES / "thin_plate_two_levels_2d.yaml"
    args = ["--set", "parallel.axis=0", "--set", "time.end=0.03", "--set", "fluid.vem=true", "--set", "fluid.hpdc=true",
            *COUNT]
    r1 = run_case(case, args, tmp_path / "one", 1)
    assert r1.returncode == 0, r1.stderr
    r2 = run_case(case, args, tmp_path / "two", 2)
    assert r2.returncode == 0, r2.stderr
    m = re.search(r"cuts \[([-0-9.e]+)\], owned per rank \[(\d+), (\d+)\]", r2.stdout)
    assert m and 0.15 < float(m.group(1)) < 0.25, r2.stdout
    _, ca, sa = read_state(str(newest(tmp_path / "one")))
    _, cb, sb = read_state(str(newest(tmp_path / "two")))
    assert ca["step"] == cb["step"] >= 100
    for name in ("fluid", "wall", "solid"):
        for f in STATE_FIELDS:
            if f in sa[name]:
                assert np.array_equal(sa[name][f], sb[name][f]), (name, f)


def test_carried_clamp_two_ranks_bitwise(tmp_path):
    """A plate clamped in a rolling tank's floor and carried by it (structures[0].clamped_to),
    sub-cycled, cut by the slab boundary: the clamp's pose is motion(X, t) on owned and ghost rows
    alike, so the state is identical to the last bit."""
    from conftest import MOUNTED_ROLLING_TANK

    case = tmp_path / "case.yaml"
    case.write_text(MOUNTED_ROLLING_TANK)
    args = ["--set", "parallel.axis=0", "--set", "time.end=0.02", *COUNT]
    r1 = run_case(case, args, tmp_path / "one", 1)
    assert r1.returncode == 0, r1.stderr
    r2 = run_case(case, args, tmp_path / "two", 2)
    assert r2.returncode == 0, r2.stderr
    m = re.search(r"cuts \[([-0-9.e]+)\], owned per rank \[(\d+), (\d+)\]", r2.stdout)
    assert m and 0.13 < float(m.group(1)) < 0.17, r2.stdout  # through the plate
    _, ca, sa = read_state(str(newest(tmp_path / "one")))
    _, cb, sb = read_state(str(newest(tmp_path / "two")))
    assert ca["step"] == cb["step"] >= 20
    assert not np.array_equal(sa["solid"]["x"], sa["solid"]["X"])  # the clamp moved
    for name in ("fluid", "wall", "solid"):
        for f in STATE_FIELDS:
            if f in sa[name]:
                assert np.array_equal(sa[name][f], sb[name][f]), (name, f)


def test_outflow_removal_on_two_ranks_equals_one_rank(tmp_path):
    """health.outflow = remove on 2 ranks (the spilled water leaves on the right rank; every rank
    takes part in the removal's build and counts): the same particles removed, the same final
    state bit for bit and the same n_outflow as on 1 rank."""
    spill = ["--set", "walls.tanks[0].hi=[0.4, 0.3]", "--set", "fluid_blocks[0].hi=[0.2, 0.3]",
             "--set", "domain.lo=[-0.1, -0.1]", "--set", "domain.hi=[0.7, 1.0]", "--set", "time.end=0.6",
             "--set", "health.max_outflow=0.05", "--set", "parallel.axis=0", "--quiet"]
    outs = []
    for ranks in (1, 2):
        out = tmp_path / f"r{ranks}"
        r = parsph(out, *spill, ranks=ranks)
        assert r.returncode == 0, r.stderr[-3000:]
        outs.append(out)
    assert_identical(newest(outs[0]), newest(outs[1]))
    _, c1, _ = read_state(str(newest(outs[0])))
    _, c2, _ = read_state(str(newest(outs[1])))
    assert c1["n_outflow"] == c2["n_outflow"] >= 1


@pytest.mark.parametrize("slow", [0, 1])
def test_time_balance_narrows_the_slow_ranks_slab(one_rank, tmp_path, slow):
    """parallel.balance = time (the default imbalance gate 1.1): one rank's measured compute time
    made 4x what it is (PARSPH_BALANCE_SKEW, a deterministic slow rank): the cut moves until that
    rank owns a small share of the particles, in either direction, and the state stays bit for
    bit the 1-rank state (ownership never changes a sum's order)."""
    out = tmp_path / "two"
    args = ["--set", "parallel.axis=0", "--set", "time.end=0.2", "--set", "parallel.balance=time",
            "--set", "parallel.balance_every=20"]
    r = parsph(out, *args, ranks=2, extra_env={"PARSPH_BALANCE_SKEW": f"{slow}:4"})
    assert r.returncode == 0, r.stderr
    m = re.search(r"\(balance: time\): cuts \[[-0-9.e]+\], owned per rank \[(\d+), (\d+)\], (\d+) rebalance", r.stdout)
    assert m, r.stdout
    owned = [int(m.group(1)), int(m.group(2))]
    assert int(m.group(3)) >= 1
    # the count balance ends this run near half and half ([264, 328] with DECOMP). With a rank 4x
    # slow the time balance ends at [534, 58] or [592, 0] on a quiet machine (2026-12-15, 4 runs
    # of 4): a fixed per-step overhead keeps the slow rank from any share where its time could
    # match, and the cut keeps moving, since the factor busy / cost overrates a rank with little
    # cost. Where other processes take the cores, the wall-clock times are noisy and the end
    # share wanders: 0 to 140 of 592 with one to two CPU burners beside the ranks here, and 172
    # (29 %) in a loaded CI run (2026-12-24, which failed the earlier bar of 25 %). The bar is a
    # third, against the count balance's 45 % and 55 %
    assert owned[slow] < sum(owned) / 3, r.stdout
    assert_identical(newest(one_rank), newest(out))
