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
    wall time per step of the last ``window`` wall seconds (the progress lines in it, at least the
    last one). An FSI run's step drops by 10-20x at first contact (the wetted interface limit), so
    the average since the start, which the particle-steps/s figure is, would promise the end far
    too early for the rest of the run; a single line's interval (5 s) swings the estimate by
    +-20 % with output writes and list builds (case 4's full tier: 2h37m .. 3h34m on consecutive
    lines). The window forgets the first interval, which includes compilation, after a minute."""

    WINDOW = 60.0  # wall seconds of progress history behind the ETA's time per step

    def __init__(self, log: Log, every: float, t_end: float, n_particles: int, step0: int,
                 window: float = WINDOW):
        self.log, self.every, self.t_end, self.n, self.window = log, every, t_end, n_particles, window
        self.wall0 = time.perf_counter()
        self.last = self.wall0  # first line after `every` seconds (the first steps include compilation)
        self.step0 = step0
        self.marks = [(self.wall0, step0)]  # (wall time, step) of the start and the recent lines

    def eta(self, t: float, step: int, dt: float, now: float) -> float:
        """Seconds to t_end at the current dt and the wall time per step since the oldest mark
        still inside the window (the last line's mark at least)."""
        if t >= self.t_end:
            return 0.0
        w0, s0 = next((m for m in self.marks if now - m[0] <= self.window), self.marks[-1])
        steps, wall = step - s0, now - w0
        if steps <= 0 or wall <= 0 or not dt > 0:
            return float("inf")
        return (self.t_end - t) / dt * wall / steps

    def mark(self, now: float, step: int) -> None:
        """Record a progress line at wall time ``now``; marks that have left the window go."""
        self.last = now
        self.marks = [m for m in self.marks if now - m[0] <= self.window] + [(now, step)]

    def update(self, t: float, step: int, dt: float, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last < self.every:
            return
        eta = self.eta(t, step, dt, now)
        self.mark(now, step)
        el = now - self.wall0
        steps = step - self.step0
        rate = self.n * steps / el if el > 0 else 0.0
        self.log.info(f"t = {t:.5f} / {self.t_end:g} s  step {step}  dt = {dt:.3e} s  N = {self.n}  "
                      f"{rate / 1e6:.3f} M particle-steps/s  elapsed {fmt_seconds(el)}  ETA {fmt_seconds(eta)}")
