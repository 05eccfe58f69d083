"""Rank-aware logging: messages from rank 0 (or any rank, prefixed), and the progress line."""
from __future__ import annotations

import sys
import time


class Log:
    def __init__(self, rank: int = 0, quiet: bool = False):
        self.rank = rank
        self.quiet = quiet

    def info(self, msg: str) -> None:
        if self.rank == 0 and not self.quiet:
            print(msg, flush=True)

    def warn(self, msg: str) -> None:
        if self.rank == 0:
            print(f"warning: {msg}", file=sys.stderr, flush=True)

    def error(self, msg: str, any_rank: bool = False) -> None:
        if self.rank == 0 or any_rank:
            pre = f"[rank {self.rank}] " if any_rank else ""
            print(f"error: {pre}{msg}", file=sys.stderr, flush=True)


def fmt_seconds(s: float) -> str:
    if s != s or s == float("inf"):
        return "?"
    s = int(round(s))
    h, r = divmod(s, 3600)
    m, sec = divmod(r, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else (f"{m}m{sec:02d}s" if m else f"{sec}s")


class Progress:
    """Prints at most every ``every`` wall seconds: t/end, step, dt, N, particle-steps/s, ETA.

    The ETA is the remaining simulated time at the current step, (t_end - t) / dt steps, at the
    wall time per step since the previous line. An FSI run's step drops by 10-20x at first contact
    (the wetted interface limit), so the average since the start, which the particle-steps/s
    figure is, would promise the end far too early for the rest of the run."""

    def __init__(self, log: Log, every: float, t_end: float, n_particles: int, step0: int):
        self.log, self.every, self.t_end, self.n = log, every, t_end, n_particles
        self.wall0 = time.perf_counter()
        self.last = self.wall0  # first line after `every` seconds (the first steps include compilation)
        self.step0 = self.last_step = step0

    def eta(self, t: float, step: int, dt: float, now: float) -> float:
        """Seconds to t_end at the current dt and the wall time per step since the last line."""
        steps, wall = step - self.last_step, now - self.last
        if t >= self.t_end:
            return 0.0
        if steps <= 0 or wall <= 0 or not dt > 0:
            return float("inf")
        return (self.t_end - t) / dt * wall / steps

    def update(self, t: float, step: int, dt: float, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last < self.every:
            return
        eta = self.eta(t, step, dt, now)
        self.last, self.last_step = now, step
        el = now - self.wall0
        steps = step - self.step0
        rate = self.n * steps / el if el > 0 else 0.0
        self.log.info(f"t = {t:.5f} / {self.t_end:g} s  step {step}  dt = {dt:.3e} s  N = {self.n}  "
                      f"{rate / 1e6:.3f} M particle-steps/s  elapsed {fmt_seconds(el)}  ETA {fmt_seconds(eta)}")
