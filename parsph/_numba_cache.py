"""numba's compile cache, one directory per version of parsph's sources.

Why: numba invalidates a cached kernel only when the file that defines it changes (numba#1833,
and its documentation's caching notes). parsph compiles its kernels from per-particle bodies
defined in other modules (``build(jit)`` and ``inline="always"`` bodies: the structure passes
hold materials' stress and stabilisation's RS bodies, the fluid rates the kernel of
sph.smoothing), so an edit or a ``git pull`` that changes smoothing.py alone would leave every
kernel that inlines it running the old code from the cache. Keying the directory by a hash of
all of parsph's sources makes any change start a fresh cache.

Where: ``$NUMBA_CACHE_DIR/parsph-src-<key>`` when NUMBA_CACHE_DIR is set, else
``$XDG_CACHE_HOME/parsph/numba-cache/parsph-src-<key>`` (``~/.cache`` without XDG_CACHE_HOME), with
``-serial`` / ``-boundscheck`` / ``-fma`` appended under PARSPH_SERIAL_KERNELS=1 / NUMBA_BOUNDSCHECK=1 /
PARSPH_FMA=1 (numba's
cache index ignores such compile options too, numba#6845, so they need a directory of their own). The
key is the first 12 hex digits of the SHA-256 over the relative paths and contents of
``parsph/**/*.py``, read once at import (about 0.6 MB, a few ms). Sibling ``parsph-src-*`` directories
untouched for more than a day are deleted beyond the newest ``KEEP``, so switching versions does
not fill the disk. ``parsph info`` prints the directory in use.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import time

KEEP = 4  # newest sibling cache directories kept (other versions of the sources)
PREFIX = "parsph-src-"
# the names configure() makes; nothing else is ever taken for one (a user's own
# NUMBA_CACHE_DIR such as $SCRATCH/parsph-numba, jobs/env.sh's parsph-numba-<jobid>)
VERSIONED = re.compile(r"^parsph-src-[0-9a-f]{12}(-serial)?(-boundscheck)?(-fma)?$")
PRUNE_AGE_S = 86400.0  # never delete a directory used within the last day (a run of another version)


def env_switch(var: str) -> bool:
    """A compile switch of the environment is on unless unset, empty or "0". parsph.backend reads
    its switches with this too, so a switch that changes the compiled code always changes the
    cache directory (configure)."""
    return os.environ.get(var, "0") not in ("", "0")


def source_key(root: str) -> str:
    """12 hex digits of SHA-256 over every ``*.py`` under ``root`` (relative path and bytes, in
    sorted order): the same key for the same sources on any machine and rank."""
    h = hashlib.sha256()
    files = []
    for d, subdirs, names in os.walk(root):
        subdirs[:] = sorted(s for s in subdirs if s != "__pycache__")
        files += [os.path.join(d, n) for n in names if n.endswith(".py")]
    for f in sorted(files):
        h.update(os.path.relpath(f, root).replace(os.sep, "/").encode())
        h.update(b"\0")
        with open(f, "rb") as fh:
            h.update(fh.read())
        h.update(b"\0")
    return h.hexdigest()[:12]


def base_dir() -> str:
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        base = os.path.normpath(base)
        # a process started by a parsph process inherits the versioned directory: use its parent
        return os.path.dirname(base) if VERSIONED.match(os.path.basename(base)) else base
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(xdg, "parsph", "numba-cache")


def prune(base: str, current: str, keep: int = KEEP, age_s: float = PRUNE_AGE_S) -> list[str]:
    """Delete versioned directories (``parsph-src-<key>``) in ``base`` other than ``current`` beyond the ``keep``
    newest (by modification time), if untouched for ``age_s``. Returns the deleted paths; errors
    (another rank deleting the same directory, permissions) are ignored."""
    try:
        names = [n for n in os.listdir(base) if VERSIONED.match(n)]
    except OSError:
        return []
    dirs = []
    for n in names:
        p = os.path.join(base, n)
        try:
            dirs.append((os.path.getmtime(p), p))
        except OSError:
            continue
    dirs.sort(reverse=True)
    now = time.time()
    gone = []
    for k, (mtime, p) in enumerate(dirs):
        if k < keep or os.path.abspath(p) == os.path.abspath(current) or now - mtime < age_s:
            continue
        shutil.rmtree(p, ignore_errors=True)
        gone.append(p)
    return gone


def configure() -> str:
    """Point numba's cache at the directory of these sources; returns it (or, where it cannot
    be created, NUMBA_CACHE_DIR as it was, '' if unset: numba's own choice). Called by
    parsph/__init__.py before any kernel module is imported (numba picks a function's cache
    location when the function is decorated)."""
    root = os.path.dirname(os.path.abspath(__file__))
    base = base_dir()
    # compile switches that numba's cache index does not see either (target options, numba#6845)
    flags = "".join(f"-{name}" for var, name in (("PARSPH_SERIAL_KERNELS", "serial"), ("NUMBA_BOUNDSCHECK", "boundscheck"),
                                                             ("PARSPH_FMA", "fma"))
                    if env_switch(var))
    path = os.path.join(base, f"{PREFIX}{source_key(root)}{flags}")
    try:
        os.makedirs(path, exist_ok=True)
        os.utime(path)  # marks this version as in use for prune()
        usable = os.access(path, os.W_OK)
    except OSError:
        usable = False
    if not usable:
        # e.g. a read-only home on a compute node: leave numba's own choice (with the user's
        # NUMBA_CACHE_DIR numba reports the problem itself); returns that choice
        return os.environ.get("NUMBA_CACHE_DIR", "")
    os.environ["NUMBA_CACHE_DIR"] = path  # numba reads it when numba.core.config is imported
    cfg = sys.modules.get("numba.core.config")
    if cfg is not None:  # numba already imported by the caller: set its live configuration
        cfg.CACHE_DIR = path
    prune(base, path)
    return path
