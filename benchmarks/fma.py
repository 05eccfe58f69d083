"""The CPU kernels with and without FMA contraction (PARSPH_FMA=1, parsph/backend.py): the same
benchmarks run in alternating processes, default build then PARSPH_FMA=1, --rounds times.

    python benchmarks/fma.py [--rounds 2] [--threads 1 2] [--model-cost]

Runs benchmarks/fluid_2d.py (--steps 100 at each of --threads) and benchmarks/structure_2d.py
(--steps 150 --rounds 5), and with --model-cost benchmarks/model_cost.py --dims 2, each as a child
process with PARSPH_FMA unset or set to 1 (the flag is read when parsph is imported; each build
has its own compile cache; each benchmark compiles and warms up before it times). Prints
each child's result lines under its build's name; compare the figures of one round, measured
minutes apart on the same machine.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run(script, args, fma, keep):
    env = dict(os.environ)
    env.pop("PARSPH_FMA", None)
    if fma:
        env["PARSPH_FMA"] = "1"
    r = subprocess.run([sys.executable, str(HERE / script), *args], env=env, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{script} failed (PARSPH_FMA={int(fma)}):\n{r.stderr[-3000:]}")
    return [line for line in r.stdout.splitlines() if keep(line)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--model-cost", action="store_true", help="also benchmarks/model_cost.py --dims 2")
    a = ap.parse_args()
    threads = [str(t) for t in a.threads]
    jobs = [("fluid_2d.py", ["--steps", "100", "--threads", *threads], lambda s: "particle-steps" in s),
            ("structure_2d.py", ["--steps", "150", "--rounds", "5"], lambda s: "particle-steps" in s or "time x" in s)]
    if a.model_cost:
        jobs.append(("model_cost.py", ["--dims", "2"], lambda s: bool(s.strip())))
    for r in range(a.rounds):
        for fma in (False, True):
            print(f"== round {r + 1}: {'PARSPH_FMA=1' if fma else 'default (no contraction)'}", flush=True)
            for script, args, keep in jobs:
                for line in run(script, args, fma, keep):
                    print(f"  {script}: {line.strip()}", flush=True)


if __name__ == "__main__":
    main()
