"""Shared helpers: run parsph in-process (compiled kernels are reused across tests)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
CASES = REPO / "cases"


def run_parsph(*args) -> int:
    from parsph.cli import main

    return main([str(a) for a in args])


def report(out) -> dict:
    """The run's report (parsph-post's build_report, as report.json holds it); a report error
    fails the test."""
    from parsph_post.reader import Run
    from parsph_post.report import build_report

    rep, errors = build_report(Run(str(out)))
    assert not errors, errors
    return rep


def criteria(out) -> dict:
    """The run's report rows by criterion name."""
    return {c["name"]: c for c in report(out)["criteria"]}


def read_set(path, set_name="fluid"):
    from parsph.io.writer import read_state

    attrs, clock, sets = read_state(str(path))
    return attrs, clock, sets[set_name]


def two_evaluation_steps(monkeypatch, sim):
    """Make the structure steps (a run without fluid) and sub-steps (sub-cycled FSI) those before
    2026-12-15 / 2026-12-23: a rate evaluation at the (sub-)step's start kicks
    v* = v^k + dt/2 a^k before the evaluation at the predicted state (the fluid's scheme)."""
    from parsph.stepping import integrator

    drift = integrator.drift_rows

    def drift_with_start_evaluation(x, x0, v0, fixed, rows, dt):
        s = sim.store
        sim.structure_rates(push_history=True)
        free = rows[s.fixed[rows] == 0]
        s.v[free] = s.v0[free] + (0.5 * dt) * s.a[free]
        drift(x, x0, v0, fixed, rows, dt)

    monkeypatch.setattr(integrator, "drift_rows", drift_with_start_evaluation)


def newest(out, sub="checkpoints"):
    files = sorted((Path(out) / sub).glob("checkpoint_" + "[0-9]" * 9 + ".h5"))
    assert files, f"no files in {Path(out) / sub}"
    return files[-1]


@pytest.fixture
def smoke_case():
    return CASES / "smoke_2d.yaml"


# a small rolling tank with a stiff plate clamped in its floor and carried by it
# (structures[0].clamped_to), sub-cycled ~30x: tests/unit/test_mounted_clamp.py, tests/mpi
MOUNTED_ROLLING_TANK = """
case: {name: mounted_plate_fsi}
dim: 2
particles: {dp: 0.01}
fluid: {u_ref: 1.5}
fluid_blocks:
  - {name: left, lo: [0.0, 0.0], hi: [0.13, 0.06]}
  - {name: right, lo: [0.17, 0.0], hi: [0.3, 0.06]}
walls:
  tanks:
    - {name: tank, lo: [0.0, 0.0], hi: [0.3, 0.15], open_top: false}
  motions:
    - {group: tank, kind: rotation, angle: "8 * sin(2 * pi * t / 0.5)", unit: deg, center: [0.15, 0.0]}
structures:
  - name: plate
    lo: [0.13, -0.03]
    hi: [0.17, 0.05]
    material: {model: saint_venant_kirchhoff, rho0: 1100.0, E: 2.0e8, nu: 0.3}
    clamps:
      - {lo: [0.1, -0.04], hi: [0.2, 0.0]}
    clamped_to: tank
time: {end: 0.01}
output: {snapshot_every: 0.01, diagnostics_every: 5}
"""
