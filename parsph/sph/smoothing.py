"""Wendland C2 smoothing kernel (Wendland 1995; Dehnen & Aly 2012 normalisation), support 2h.

    W(r, h) = alpha_d (1 - q/2)^4 (2q + 1),   q = r/h < 2,
    alpha_2 = 7 / (4 pi h^2),   alpha_3 = 21 / (16 pi h^3).

    dW/dr = alpha_d * (-5 q (1 - q/2)^3) / h.

Kernels work with ``F_ij = (dW/dr)/r`` so that ``grad_i W_ij = F_ij * r_ij`` without a division
by r in the caller (and a finite value at r -> 0, where the gradient vanishes anyway).
"""
from __future__ import annotations

import math

from parsph.backend import CPU_JIT


def alpha(dim: int, h: float) -> float:
    """Normalisation constant alpha_d of the 2D or 3D Wendland C2 kernel."""
    if dim == 2:
        return 7.0 / (4.0 * math.pi * h * h)
    if dim == 3:
        return 21.0 / (16.0 * math.pi * h * h * h)
    raise ValueError(f"dim must be 2 or 3, got {dim}")


def build(jit):
    """Compile the kernel functions with ``jit`` (CPU or CUDA device)."""

    # Divisions by h are written as products with 1/h: inlined into a neighbour loop, 1/h is
    # loop-invariant and computed once, while r / h and / h^2 cost two divisions per pair, the
    # first on each pair's critical path (sqrt -> q -> F -> every term) and both on the divider
    # the sqrt uses. Measured: fluid rates -14 %, div u -26 % (benchmarks/README.md, 2026-12-25;
    # removing other divisions of the pair terms gave nothing). The product differs from the
    # division in the last bit only.
    @jit
    def w(r, h, a_d):
        """W(r) for r < 2h, else 0."""
        q = r * (1.0 / h)
        if q >= 2.0:
            return 0.0
        t = 1.0 - 0.5 * q
        return a_d * t * t * t * t * (2.0 * q + 1.0)

    @jit
    def f(r, h, a_d):
        """(dW/dr)/r = -5 alpha_d (1 - q/2)^3 / h^2, for r < 2h, else 0."""
        inv = 1.0 / h
        q = r * inv
        if q >= 2.0:
            return 0.0
        t = 1.0 - 0.5 * q
        return -5.0 * a_d * t * t * t * (inv * inv)

    return w, f


w, f = build(CPU_JIT)
