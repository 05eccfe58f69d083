"""numba's compile cache is one directory per version of parsph's sources (parsph/_numba_cache.py):
a change to any source file, also one whose bodies other modules inline, starts a fresh cache."""
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from parsph import _numba_cache as nc

PKG = Path(nc.__file__).resolve().parent


def _copy_sources(dst: Path) -> Path:
    shutil.copytree(PKG, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_source_key_follows_the_sources_not_their_location(tmp_path):
    a = _copy_sources(tmp_path / "a" / "parsph")
    b = _copy_sources(tmp_path / "b" / "parsph")
    assert nc.source_key(str(a)) == nc.source_key(str(b)) == nc.source_key(str(PKG))
    # compiled leftovers do not count
    (b / "sph" / "__pycache__").mkdir(exist_ok=True)
    (b / "sph" / "__pycache__" / "x.py").write_text("junk")
    assert nc.source_key(str(b)) == nc.source_key(str(a))
    # one byte in a module that only gets inlined elsewhere (the SPH kernel) changes the key
    f = b / "sph" / "smoothing.py"
    f.write_text(f.read_text() + "\n")
    assert nc.source_key(str(b)) != nc.source_key(str(a))


def _cache_dir_in_child(env_dir):
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(env_dir)
    code = "import parsph, numba; print(parsph.NUMBA_CACHE_DIR); print(numba.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    return out.split()


def test_the_cache_lives_under_numba_cache_dir_and_is_not_nested_in_children(tmp_path):
    want = str(tmp_path / f"parsph-src-{nc.source_key(str(PKG))}")
    assert _cache_dir_in_child(tmp_path) == [want, want]
    assert os.path.isdir(want)
    # a child process inherits the versioned directory (os.environ): it keeps using it
    assert _cache_dir_in_child(want) == [want, want]
    # a user's own directory named like ours is a base like any other
    mine = tmp_path / "parsph-numba"
    inner = str(mine / f"parsph-src-{nc.source_key(str(PKG))}")
    assert _cache_dir_in_child(mine) == [inner, inner]


def test_prune_keeps_the_newest_the_current_and_the_recently_used(tmp_path):
    old = time.time() - 3 * 86400
    made = []
    for k in range(7):
        p = tmp_path / f"parsph-src-{k:012d}"
        p.mkdir()
        os.utime(p, (old + k, old + k))  # k = 6 newest
        made.append(p)
    recent = tmp_path / "parsph-src-00000000000a"
    recent.mkdir()  # used an hour ago by a run of another version: never deleted
    os.utime(recent, (time.time() - 3600,) * 2)
    for name in ("not-ours", "parsph-numba", "parsph-numba-4711"):  # a user's or a job's own cache
        (tmp_path / name).mkdir()
        os.utime(tmp_path / name, (old, old))
    current = made[0]  # the oldest, but the one in use
    gone = nc.prune(str(tmp_path), str(current), keep=4)
    left = sorted(p.name for p in tmp_path.iterdir())
    # kept: the 4 newest by mtime (recent, 6, 5, 4), the current one, and what is not ours
    assert sorted(Path(g).name for g in gone) == [made[k].name for k in (1, 2, 3)]
    assert left == sorted([recent.name, "not-ours", "parsph-numba", "parsph-numba-4711"]
                          + [made[k].name for k in (0, 4, 5, 6)])


def test_debugging_switches_get_their_own_directory(tmp_path, monkeypatch):
    """PARSPH_SERIAL_KERNELS / NUMBA_BOUNDSCHECK / PARSPH_FMA change the compiled code, which numba's cache
    index does not see: they must not load (or overwrite) the normal build's entries."""
    import numba.core.config

    # configure() sets numba's live CACHE_DIR: restore it for the rest of the session
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", numba.core.config.CACHE_DIR)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    key = nc.source_key(str(PKG))
    for env, suffix in (({}, ""), ({"PARSPH_SERIAL_KERNELS": "1"}, "-serial"),
                        ({"PARSPH_SERIAL_KERNELS": "1", "NUMBA_BOUNDSCHECK": "1"}, "-serial-boundscheck"),
                        ({"PARSPH_FMA": "1"}, "-fma"), ({"PARSPH_FMA": "0"}, "")):
        for var in ("PARSPH_SERIAL_KERNELS", "NUMBA_BOUNDSCHECK", "PARSPH_FMA"):
            monkeypatch.delenv(var, raising=False)
        monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
        for k, v in env.items():
            monkeypatch.setenv(k, v)
        assert nc.base_dir() == str(tmp_path)
        got = nc.configure()
        assert got == str(tmp_path / f"parsph-src-{key}{suffix}")


def test_an_unwritable_cache_base_leaves_numbas_choice(tmp_path):
    """A read-only place for the cache (a compute node's home): parsph leaves NUMBA_CACHE_DIR as
    it was instead of pointing numba at a directory it cannot create."""
    if os.geteuid() == 0:
        base = "/proc/parsph-no-such-dir"  # root may write anywhere else
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        base = str(ro)
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    env["XDG_CACHE_HOME"] = base
    code = "import os, parsph; print(repr(parsph.NUMBA_CACHE_DIR), repr(os.environ.get('NUMBA_CACHE_DIR')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.split() == ["''", "None"]
