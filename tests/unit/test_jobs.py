"""Tests for the cluster job templates in jobs/.

Everything runs locally with fakes: a fake ``sbatch`` / ``srun`` / ``squeue``
and a stub ``parsph`` are put first on PATH, and SLURM_* variables are set by
hand, so no Slurm installation (and no parsph build) is needed.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
JOBS = REPO / "jobs"
SHELL_FILES = sorted(p for p in JOBS.iterdir() if p.suffix in (".sh", ".sbatch"))
TEMPLATES = ["cpu.sbatch", "gpu.sbatch"]

BASH = shutil.which("bash") or "/bin/bash"


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def clean_env(**extra: str) -> dict[str, str]:
    """The current environment without anything the scripts read, plus extra."""
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("SLURM_", "SRUN_", "PARSPH_", "NUMBA_"))
        and k not in ("CASE", "OUT", "TMPDIR", "OMP_NUM_THREADS")
    }
    env.update(extra)
    return env


def write_exe(path: Path, text: str) -> Path:
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return path


def run(args, env, cwd=None, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(a) for a in args], env=env, cwd=cwd, capture_output=True,
        text=True, timeout=timeout,
    )


def read_lines(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


@pytest.fixture
def fakebin(tmp_path: Path) -> Path:
    d = tmp_path / "fakebin"
    d.mkdir()
    return d


# --------------------------------------------------------------------------
# static checks
# --------------------------------------------------------------------------

def test_expected_files_exist():
    names = {p.name for p in JOBS.iterdir()}
    for name in ("env.sh", "lib.sh", "cpu.sbatch", "gpu.sbatch", "chain.sh",
                 "should_continue.sh", "README.md"):
        assert name in names, f"jobs/{name} missing"


@pytest.mark.parametrize("script", SHELL_FILES, ids=lambda p: p.name)
def test_bash_syntax(script: Path):
    res = run([BASH, "-n", script], env=clean_env())
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("name", ["chain.sh", "should_continue.sh"])
def test_entry_points_executable(name: str):
    assert os.access(JOBS / name, os.X_OK), f"jobs/{name} should be chmod +x"


@pytest.mark.parametrize("script", SHELL_FILES, ids=lambda p: p.name)
def test_shellcheck(script: Path):
    sc = shutil.which("shellcheck")
    if sc is None:
        pytest.skip("shellcheck is not installed (not installing it for the tests)")
    res = run([sc, "-x", "-s", "bash", "-P", JOBS, script], env=clean_env(), cwd=JOBS)
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("name", TEMPLATES)
def test_templates_signal_job_steps_not_batch_shell(name: str):
    text = (JOBS / name).read_text()
    directives = [l for l in text.splitlines() if l.startswith("#SBATCH")]
    assert "#SBATCH --signal=USR1@300" in directives
    assert not any("--signal=B:" in l for l in directives)
    # every directive must come before the first command, or sbatch ignores it
    first_cmd = next(i for i, l in enumerate(text.splitlines())
                     if l.strip() and not l.startswith("#"))
    last_directive = max(i for i, l in enumerate(text.splitlines())
                         if l.startswith("#SBATCH"))
    assert last_directive < first_cmd


def sbatch_directives(name: str) -> list[str]:
    return [l.split()[1] for l in (JOBS / name).read_text().splitlines()
            if l.startswith("#SBATCH ")]


def test_cpu_template_resources():
    d = sbatch_directives("cpu.sbatch")
    for opt in ("--ntasks=", "--cpus-per-task=", "--time="):
        assert any(x.startswith(opt) for x in d), opt


def test_gpu_template_one_rank_per_gpu():
    d = sbatch_directives("gpu.sbatch")
    assert "--gpus-per-task=1" in d or (
        any(x.startswith("--gres=gpu:") for x in d)
        and any(x.startswith("--ntasks-per-node=") for x in d))
    assert any(x.startswith("--time=") for x in d)


# --------------------------------------------------------------------------
# should_continue.sh
# --------------------------------------------------------------------------

def should_continue(dirpath: Path, *, status=None, raw=None):
    if status is not None or raw is not None:
        dirpath.mkdir(parents=True, exist_ok=True)
        (dirpath / "status.json").write_text(raw if raw is not None else json.dumps(status))
    return run([BASH, JOBS / "should_continue.sh", dirpath], env=clean_env())


@pytest.mark.parametrize(
    "status, expected",
    [
        ({"state": "finished", "exit_code": 0}, 1),
        ({"state": "incomplete", "exit_code": 75}, 0),
        ({"state": "failed", "exit_code": 2}, 2),
        ({"state": "failed", "exit_code": 3}, 2),
        ({"state": "running", "exit_code": None}, 0),   # a crashed job left it
        ({"state": "running"}, 0),
        ({"state": "FINISHED", "exit_code": 0}, 1),     # case-insensitive
        # no/unknown state: fall back on exit_code
        ({"exit_code": 0}, 1),
        ({"exit_code": 75}, 0),
        ({"exit_code": 3}, 2),
        ({"state": "weird"}, 0),
    ],
    ids=lambda v: json.dumps(v) if isinstance(v, dict) else str(v),
)
def test_should_continue_states(tmp_path: Path, status, expected):
    res = should_continue(tmp_path / "out", status=status)
    assert res.returncode == expected, res.stdout + res.stderr


def test_should_continue_missing_status_is_fresh_run(tmp_path: Path):
    (tmp_path / "out").mkdir()
    res = should_continue(tmp_path / "out")
    assert res.returncode == 0
    assert "fresh run" in res.stderr


def test_should_continue_missing_dir_is_fresh_run(tmp_path: Path):
    res = should_continue(tmp_path / "does-not-exist")
    assert res.returncode == 0


@pytest.mark.parametrize("raw", ["", "{not json", "[1, 2]", '"finished"'])
def test_should_continue_corrupt_status_counts_as_interrupted(tmp_path: Path, raw):
    res = should_continue(tmp_path / "out", raw=raw)
    assert res.returncode == 0
    assert "WARNING" in res.stderr


def test_should_continue_handles_odd_paths(tmp_path: Path):
    d = tmp_path / "dir with spaces 'and' quotes"
    res = should_continue(d, status={"state": "finished", "exit_code": 0})
    assert res.returncode == 1, res.stderr


def test_should_continue_usage_error(tmp_path: Path):
    res = run([BASH, JOBS / "should_continue.sh"], env=clean_env())
    assert res.returncode == 3
    assert "usage" in res.stderr


def test_should_continue_without_python_is_an_error(tmp_path: Path):
    d = tmp_path / "out"
    d.mkdir()
    (d / "status.json").write_text('{"state": "finished"}')
    env = clean_env(PARSPH_PYTHON="no-such-python-xyz")
    res = run([BASH, JOBS / "should_continue.sh", d], env=env)
    assert res.returncode == 3


# --------------------------------------------------------------------------
# chain.sh
# --------------------------------------------------------------------------

FAKE_SBATCH = r"""#!/bin/bash
# fake sbatch: log the arguments (one per line) of call N to $SBATCH_LOG.N
n=$(( $(cat "$SBATCH_LOG.count" 2>/dev/null || echo 0) + 1 ))
echo "$n" > "$SBATCH_LOG.count"
printf '%s\n' "$@" > "$SBATCH_LOG.$n"
echo "PARSPH_JOBS_DIR=${PARSPH_JOBS_DIR:-}" > "$SBATCH_LOG.$n.env"
if [[ -n "${SBATCH_FAIL_AT:-}" && "$n" == "$SBATCH_FAIL_AT" ]]; then
    echo "sbatch: error: Batch job submission failed" >&2
    exit 1
fi
echo "Submitted batch job 1234$n"
"""


@pytest.fixture
def fake_sbatch(fakebin: Path, tmp_path: Path):
    write_exe(fakebin / "sbatch", FAKE_SBATCH)
    log = tmp_path / "sbatch.log"

    def calls() -> list[list[str]]:
        n = int((tmp_path / "sbatch.log.count").read_text()) if \
            (tmp_path / "sbatch.log.count").exists() else 0
        return [read_lines(Path(f"{log}.{i}")) for i in range(1, n + 1)]

    env = clean_env(PATH=f"{fakebin}{os.pathsep}{os.environ['PATH']}",
                    SBATCH_LOG=str(log))
    return env, calls, log


@pytest.mark.parametrize("k", [1, 3, 5])
def test_chain_submits_k_dependent_jobs(fake_sbatch, k):
    env, calls, _ = fake_sbatch
    script = JOBS / "cpu.sbatch"
    res = run([BASH, JOBS / "chain.sh", "-n", k, script, "--nodes=2", "--ntasks=16"],
              env=env)
    assert res.returncode == 0, res.stderr
    got = calls()
    assert len(got) == k
    # first job: no dependency
    assert got[0] == ["--nodes=2", "--ntasks=16", str(script)]
    # job i depends on job i-1; sbatch options come before the script
    for i in range(1, k):
        assert got[i] == [f"--dependency=afterany:1234{i}", "--nodes=2",
                          "--ntasks=16", str(script)]
    ids = [f"1234{i}" for i in range(1, k + 1)]
    assert res.stdout.split() == ids


def test_chain_default_count_and_script_args(fake_sbatch):
    env, calls, _ = fake_sbatch
    script = JOBS / "gpu.sbatch"
    res = run([BASH, JOBS / "chain.sh", script, "-p", "gpu", "--",
               "--set", "dt=1e-4"], env=env)
    assert res.returncode == 0, res.stderr
    got = calls()
    assert len(got) == 3
    assert got[0] == ["-p", "gpu", str(script), "--set", "dt=1e-4"]
    assert got[2] == ["--dependency=afterany:12342", "-p", "gpu", str(script),
                      "--set", "dt=1e-4"]


def test_chain_after_existing_job(fake_sbatch):
    env, calls, _ = fake_sbatch
    res = run([BASH, JOBS / "chain.sh", "-n", 2, "-d", 999, JOBS / "cpu.sbatch"], env=env)
    assert res.returncode == 0, res.stderr
    got = calls()
    assert got[0][0] == "--dependency=afterany:999"
    assert got[1][0] == "--dependency=afterany:12341"


def test_chain_exports_jobs_dir(fake_sbatch):
    env, _, log = fake_sbatch
    res = run([BASH, JOBS / "chain.sh", "-n", 1, JOBS / "cpu.sbatch"], env=env, cwd="/")
    assert res.returncode == 0, res.stderr
    assert Path(f"{log}.1.env").read_text().strip() == f"PARSPH_JOBS_DIR={JOBS}"


def test_chain_stops_when_sbatch_fails(fake_sbatch):
    env, calls, _ = fake_sbatch
    env["SBATCH_FAIL_AT"] = "2"
    res = run([BASH, JOBS / "chain.sh", "-n", 4, JOBS / "cpu.sbatch"], env=env)
    assert res.returncode == 1
    assert len(calls()) == 2
    assert "12341" in res.stderr          # tells which jobs are already queued


@pytest.mark.parametrize("args", [[], ["-n", "0", "X"], ["-n", "two", "X"],
                                  ["-n", "2", "no-such-script.sbatch"]])
def test_chain_usage_errors(fake_sbatch, args):
    env, calls, _ = fake_sbatch
    args = [str(JOBS / "cpu.sbatch") if a == "X" else a for a in args]
    res = run([BASH, JOBS / "chain.sh", *args], env=env)
    assert res.returncode == 2
    assert calls() == []


# --------------------------------------------------------------------------
# cpu.sbatch / gpu.sbatch with a fake srun and a stub parsph
# --------------------------------------------------------------------------

FAKE_SRUN = r"""#!/bin/bash
# fake srun: log the command line, then either exit with FAKE_SRUN_RC or run it
printf '%s\n' "$*" >> "$FAKE_LOG.srun"
if [[ -n "${FAKE_SRUN_RC:-}" ]]; then exit "$FAKE_SRUN_RC"; fi
exec "$@"
"""

STUB_PARSPH = r"""#!/bin/bash
# stub parsph: record argv and the environment it sees, exit FAKE_PARSPH_RC
printf '%s\n' "$@" > "$FAKE_LOG.parsph.args"
{
  echo "NUMBA_NUM_THREADS=$NUMBA_NUM_THREADS"
  echo "NUMBA_CACHE_DIR=$NUMBA_CACHE_DIR"
  echo "OMP_NUM_THREADS=$OMP_NUM_THREADS"
  echo "MKL_NUM_THREADS=$MKL_NUM_THREADS"
  echo "OPENBLAS_NUM_THREADS=$OPENBLAS_NUM_THREADS"
  echo "SRUN_CPUS_PER_TASK=$SRUN_CPUS_PER_TASK"
} > "$FAKE_LOG.parsph.env"
exit "${FAKE_PARSPH_RC:-0}"
"""


class Job:
    """Runs a job template as Slurm would run the batch script."""

    def __init__(self, tmp_path: Path, fakebin: Path):
        self.tmp = tmp_path
        self.log = tmp_path / "fake"
        self.out = tmp_path / "run out"      # a space on purpose
        self.scratch = tmp_path / "scratch"
        write_exe(fakebin / "srun", FAKE_SRUN)
        write_exe(fakebin / "parsph", STUB_PARSPH)
        # a squeue that knows nothing, so a real one can never be consulted
        write_exe(fakebin / "squeue", "#!/bin/bash\nexit 1\n")
        self.env = clean_env(
            PATH=f"{fakebin}{os.pathsep}{os.environ['PATH']}",
            FAKE_LOG=str(self.log),
            SLURM_JOB_ID="4242",
            SLURM_NTASKS="4",
            SLURM_JOB_NUM_NODES="1",
            SLURM_CPUS_PER_TASK="6",
            SLURM_SUBMIT_DIR=str(tmp_path),
            SLURM_JOB_END_TIME=str(int(time.time()) + 3600 + 30),
            CASE="cases/dam_break_2d.yaml",
            OUT=str(self.out),
            PARSPH_SCRATCH=str(self.scratch),
        )

    def __call__(self, template: str, *args, script: Path | None = None, **env):
        e = dict(self.env)
        for k, v in env.items():
            if v is None:
                e.pop(k, None)
            else:
                e[k] = str(v)
        return run([BASH, script or JOBS / template, *args], env=e, cwd=self.tmp)

    def status(self, state: str, code):
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "status.json").write_text(json.dumps({"state": state, "exit_code": code}))

    @property
    def srun_calls(self) -> list[str]:
        return read_lines(Path(f"{self.log}.srun"))

    @property
    def parsph_args(self) -> list[str]:
        return read_lines(Path(f"{self.log}.parsph.args"))

    @property
    def parsph_env(self) -> dict[str, str]:
        return dict(l.split("=", 1) for l in read_lines(Path(f"{self.log}.parsph.env")))


@pytest.fixture
def job(tmp_path: Path, fakebin: Path) -> Job:
    return Job(tmp_path, fakebin)


@pytest.mark.parametrize("template", TEMPLATES)
@pytest.mark.parametrize("rc", [0, 75])
def test_template_exit_code_from_fake_srun(job: Job, template, rc):
    res = job(template, FAKE_SRUN_RC=rc)
    assert res.returncode == rc, res.stdout + res.stderr
    assert len(job.srun_calls) == 1


@pytest.mark.parametrize("template", TEMPLATES)
@pytest.mark.parametrize("rc", [0, 75, 1, 2, 3])
def test_template_passes_parsph_exit_code_through(job: Job, template, rc):
    res = job(template, FAKE_PARSPH_RC=rc)
    assert res.returncode == rc, res.stdout + res.stderr
    assert f"exit {rc}:" in res.stdout


@pytest.mark.parametrize("template", TEMPLATES)
def test_template_command_line(job: Job, template):
    res = job(template, "--set", "output.every=100")
    assert res.returncode == 0, res.stdout + res.stderr
    args = job.parsph_args
    assert args[:6] == ["run", "cases/dam_break_2d.yaml", "--out", str(job.out),
                        "--restart", "auto"]
    # time left 3630 s - 240 s margin = 3390 s -> 56 min
    assert args[args.index("--max-wall") + 1] == "0h56m"
    assert args[-2:] == ["--set", "output.every=100"]
    assert ("--backend" in args) == (template == "gpu.sbatch")
    if template == "gpu.sbatch":
        assert args[args.index("--backend") + 1] == "cuda"
    assert job.srun_calls[0].startswith("parsph run ")


@pytest.mark.parametrize("template", TEMPLATES)
def test_template_environment(job: Job, template):
    res = job(template)
    assert res.returncode == 0, res.stdout + res.stderr
    env = job.parsph_env
    assert env["NUMBA_NUM_THREADS"] == "6"
    assert env["SRUN_CPUS_PER_TASK"] == "6"
    assert env["OMP_NUM_THREADS"] == "1"
    assert env["MKL_NUM_THREADS"] == "1"
    assert env["OPENBLAS_NUM_THREADS"] == "1"
    cache = Path(env["NUMBA_CACHE_DIR"])
    assert cache == job.scratch / "parsph-numba-4242"
    assert cache.is_dir()


def test_template_default_out(job: Job):
    res = job("cpu.sbatch", OUT=None)
    assert res.returncode == 0, res.stderr
    assert job.parsph_args[3] == "out/dam_break_2d"


@pytest.mark.parametrize("template", TEMPLATES)
@pytest.mark.parametrize("state, code", [("finished", 0), ("failed", 2), ("failed", 3)])
def test_template_guard_skips_finished_or_failed(job: Job, template, state, code):
    job.status(state, code)
    res = job(template, FAKE_PARSPH_RC=1)
    assert res.returncode == 0, res.stdout + res.stderr
    assert job.srun_calls == []


@pytest.mark.parametrize("state, code", [("incomplete", 75), ("running", None)])
def test_template_guard_resumes(job: Job, state, code):
    job.status(state, code)
    res = job("cpu.sbatch", FAKE_PARSPH_RC=75)
    assert res.returncode == 75
    assert len(job.srun_calls) == 1


def test_template_stop_file_prevents_start(job: Job):
    job.status("incomplete", 75)
    (job.out / "STOP").touch()
    res = job("cpu.sbatch")
    assert res.returncode == 0
    assert job.srun_calls == []
    assert "STOP" in res.stdout


def test_template_guard_error_is_an_error(job: Job):
    job.status("finished", 0)
    res = job("cpu.sbatch", PARSPH_PYTHON="no-such-python-xyz")
    assert res.returncode == 1
    assert job.srun_calls == []


def test_template_max_wall_explicit_and_disabled(job: Job):
    job("cpu.sbatch", PARSPH_MAX_WALL="23h30m")
    args = job.parsph_args
    assert args[args.index("--max-wall") + 1] == "23h30m"
    job("cpu.sbatch", PARSPH_MAX_WALL="none")
    assert "--max-wall" not in job.parsph_args


def test_template_max_wall_from_squeue(job: Job, fakebin: Path):
    write_exe(fakebin / "squeue", '#!/bin/bash\necho "1-00:00:00"\n')
    job("cpu.sbatch", SLURM_JOB_END_TIME=None)
    args = job.parsph_args
    assert args[args.index("--max-wall") + 1] == "23h56m"   # 86400 - 240 s


def test_template_no_time_limit_known(job: Job):
    res = job("cpu.sbatch", SLURM_JOB_END_TIME=None)
    assert res.returncode == 0, res.stderr
    assert "--max-wall" not in job.parsph_args


def test_template_launcher_and_cmd_overrides(job: Job):
    res = job("cpu.sbatch", PARSPH_LAUNCHER="none", PARSPH_CMD="parsph")
    assert res.returncode == 0
    assert job.srun_calls == []
    assert job.parsph_args[0] == "run"


def test_template_found_from_slurm_spool_copy(job: Job, tmp_path: Path):
    """Slurm runs a copy of the script from its spool dir: $0 says nothing."""
    spool = tmp_path / "spool" / "job4242"
    spool.mkdir(parents=True)
    copy = spool / "slurm_script"
    shutil.copy(JOBS / "cpu.sbatch", copy)
    # via PARSPH_JOBS_DIR (what chain.sh sets)
    res = job("", script=copy, PARSPH_JOBS_DIR=JOBS, FAKE_PARSPH_RC=75)
    assert res.returncode == 75, res.stderr
    # via <submit dir>/jobs
    res = job("", script=copy, SLURM_SUBMIT_DIR=REPO, FAKE_PARSPH_RC=75)
    assert res.returncode == 75, res.stderr
    # nowhere to be found: an error, not a silent success
    res = job("", script=copy, FAKE_PARSPH_RC=0)
    assert res.returncode == 1
    assert "PARSPH_JOBS_DIR" in res.stderr


# --------------------------------------------------------------------------
# env.sh and lib.sh
# --------------------------------------------------------------------------

def bash_c(code: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return run([BASH, "-c", code, "bash"], env=env)


def test_env_defaults(tmp_path: Path):
    env = clean_env(PARSPH_SCRATCH=str(tmp_path), PARSPH_ENV_QUIET="1")
    res = bash_c(f'set -u; source "{JOBS}/env.sh" || exit 9; [[ $- == *u* ]] || exit 8; '
                 'echo "$NUMBA_NUM_THREADS $OMP_NUM_THREADS $NUMBA_CACHE_DIR"', env)
    assert res.returncode == 0, res.stderr
    threads, omp, cache = res.stdout.split()
    assert (threads, omp) == ("1", "1")
    assert Path(cache).parent == tmp_path and Path(cache).is_dir()
    assert res.stdout.count("\n") == 1        # quiet: no summary


def test_env_threads_and_summary(tmp_path: Path):
    env = clean_env(PARSPH_SCRATCH=str(tmp_path), SLURM_CPUS_PER_TASK="16",
                    SLURM_JOB_ID="77")
    res = bash_c(f'source "{JOBS}/env.sh" && echo "T=$NUMBA_NUM_THREADS"', env)
    assert res.returncode == 0, res.stderr
    assert "T=16" in res.stdout
    assert "threads/rank=16" in res.stdout
    assert (tmp_path / "parsph-numba-77").is_dir()


def test_env_bad_venv_fails(tmp_path: Path):
    env = clean_env(PARSPH_SCRATCH=str(tmp_path), PARSPH_VENV=str(tmp_path / "nope"))
    res = bash_c(f'source "{JOBS}/env.sh" || exit 9; exit 0', env)
    assert res.returncode == 9
    assert "PARSPH_VENV" in res.stderr


def test_env_activates_venv(tmp_path: Path):
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    (venv / "bin" / "activate").write_text('export VIRTUAL_ENV="%s"\n' % venv)
    env = clean_env(PARSPH_SCRATCH=str(tmp_path), PARSPH_VENV=str(venv),
                    PARSPH_ENV_QUIET="1")
    res = bash_c(f'set -u; source "{JOBS}/env.sh" || exit 9; echo "$VIRTUAL_ENV"', env)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == str(venv)


@pytest.mark.parametrize(
    "text, seconds",
    [("5", 300), ("05:30", 330), ("1:00:00", 3600), ("08:09", 489),
     ("23:59:59", 86399), ("1-00", 86400), ("2-03:04", 183840),
     ("1-00:00:08", 86408), (" 10:00 ", 600)],
)
def test_duration_parsing(text, seconds):
    res = bash_c(f'source "{JOBS}/lib.sh"; parsph_duration_to_seconds {text!r}', clean_env())
    assert res.returncode == 0, res.stderr
    assert int(res.stdout) == seconds


@pytest.mark.parametrize("text", ["UNLIMITED", "NOT_SET", "INVALID", "", "1:2:3:4", "-5"])
def test_duration_parsing_rejects(text):
    res = bash_c(f'source "{JOBS}/lib.sh"; parsph_duration_to_seconds {text!r}', clean_env())
    assert res.returncode != 0


@pytest.mark.parametrize(
    "left, margin, expected",
    [(86400, None, "23h56m"), (3600, "600", "0h50m"), (400, None, "0h3m"),
     (30, None, "0h1m")],
)
def test_max_wall_from_end_time(left, margin, expected):
    env = clean_env(SLURM_JOB_END_TIME=str(int(time.time()) + left + 20))
    if margin is not None:
        env["PARSPH_WALL_MARGIN"] = margin
    res = bash_c(f'source "{JOBS}/lib.sh"; parsph_max_wall', env)
    assert res.stdout.strip() == expected


# --------------------------------------------------------------------------
# dam_break_3d.sbatch: the full 3D tier through gpu.sbatch / cpu.sbatch
# --------------------------------------------------------------------------

def test_dam_break_3d_wrapper_runs_the_full_tier(job: Job):
    res = job("dam_break_3d.sbatch", "--set", "output.snapshot_every=0.05", CASE=None, OUT=None)
    assert res.returncode == 0, res.stdout + res.stderr
    args = job.parsph_args
    assert args[:6] == ["run", "cases/dam_break_elastic_plate_3d.yaml", "--out",
                        "out/dam_break_elastic_plate_3d_dp0.001", "--restart", "auto"]
    assert (REPO / args[1]).is_file()
    assert args[args.index("--backend") + 1] == "cuda"
    assert args[args.index("--max-wall") + 1] == "0h56m"
    # the resolution first, the caller's arguments after it (a later --set wins)
    assert args[-4:] == ["--set", "particles.dp=0.001", "--set", "output.snapshot_every=0.05"]
    assert job.srun_calls[0].startswith("parsph run ")
    d = sbatch_directives("dam_break_3d.sbatch")
    assert "--gpus-per-task=1" in d and "--signal=USR1@300" in d
    assert not any("--signal=B:" in x for x in d)


def test_dam_break_3d_wrapper_cpu_template_dp_and_exit_codes(job: Job):
    res = job("dam_break_3d.sbatch", CASE=None, OUT=None, PARSPH_TEMPLATE="cpu.sbatch", PARSPH_DP="0.002",
              FAKE_PARSPH_RC=75)
    assert res.returncode == 75, res.stdout + res.stderr
    args = job.parsph_args
    assert "--backend" not in args
    assert args[3] == "out/dam_break_elastic_plate_3d_dp0.002" and args[-2:] == ["--set", "particles.dp=0.002"]
    job.status("finished", 0)               # the guard of the template still applies
    res = job("dam_break_3d.sbatch", FAKE_PARSPH_RC=1)
    assert res.returncode == 0 and len(job.srun_calls) == 1
    res = job("dam_break_3d.sbatch", CASE=None, OUT=None, PARSPH_TEMPLATE="nope.sbatch")
    assert res.returncode == 1 and "PARSPH_TEMPLATE" in res.stderr
