"""Prescribed rigid motion of a wall group, from formulas or measured time series (CSV).

Every particle of the group moves rigidly with its reference position X0:

    x(t) = c + R(t) (X0 - c) + d(t)
    v(t) = omega x r + d'(t)                          r = x - c - d = R(t) (X0 - c)
    a(t) = alpha x r + omega x (omega x r) + d''(t)   (tangential + centripetal + translation)

kind ``translation``: R = I, d(t) from one law per component (x = X0 + d).
kind ``rotation``:    d = 0, R = R(theta(t)) about the centre c. 2D: about the out-of-plane axis,
    counter-clockwise positive, R = [[cos, -sin], [sin, cos]], omega = theta' (scalar, about +z);
    3D: about the unit axis n through c (Rodrigues, R = I + sin(theta) K + (1 - cos(theta)) K^2,
    K the cross-product matrix of n), omega = theta' n, alpha = theta'' n (the axis is fixed).
    ``unit`` "deg" or "rad" applies to theta and its derivatives.

The clock. The law is evaluated at the motion's own time tau = t - start. Before ``start`` the
group rests at the pose of tau = 0 with zero velocity and acceleration (a law with a non-zero
rate at tau = 0, like the gate's h'(0) = 0.1463 m/s, starts with a velocity jump). ``until`` is
an absolute time: the group is active for t <= until (``active(t)``); after it the caller removes
the group (asked anyway, ``kinematics`` gives the pose of t = until with zero rates).

A law is a number, a formula string in t (``parsph.expr``: exact derivatives by jets, so x, v, a
agree to round-off), an ``Expr``, or a ``Series`` loaded from a CSV file. A series is
interpolated linearly (the measured data's own reading) and held constant beyond its ends
(the first and last values). Its rates are defined to stay consistent with that piecewise-linear
position. With h_k = t_{k+1} - t_k, slopes s_k = (y_{k+1} - y_k) / h_k and segment midpoints
m_k = t_k + h_k / 2:

    velocity      V(t) = s_k on [t_k, t_{k+1}), 0 outside [t_0, t_{n-1}]
                  the exact derivative of the position: integrating V reproduces the interpolant
    acceleration  A(t) = d/dt V_m(t), V_m the continuous piecewise-linear interpolation of the
                  points (m_k, s_k), closed by (t_0 - h_0/2, 0) and (t_{n-1} + h_{n-2}/2, 0):
                  A = (s_k - s_{k-1}) / (m_k - m_{k-1}) on [m_{k-1}, m_k)

The exact second derivative of the interpolant is a train of deltas (s_k - s_{k-1}) at the nodes;
A spreads each uniformly over the two half-segments beside its node. So the integral of A up to t
is V_m(t): it equals the slope s_k at every segment midpoint and differs from V by at most the
slope change at the nearest node (half of it on a uniform series), the integral of A over all
time is zero (the velocity jumps balance), and integrating A twice reproduces the interpolant to
max|s_k - s_{k-1}| h / 8 on a uniform series (the rounding of the polyline's corners, the
resolution of the data itself; a change of step leaves a lasting offset
|s_k - s_{k-1}| |h_{k-1} - h_k| / 4). On a uniform series A at a node is the second difference
(y_{k+1} - 2 y_k + y_{k-1}) / h^2, exact for a cubic.

``window`` W > 0 (seconds) smooths the acceleration: A_W(t) = (V_m(t + W/2) - V_m(t - W/2)) / W,
the derivative of the running mean of V_m (its integral over all time is still zero). Use it for
measured data, whose second differences are mostly noise: the rolling-tank angle without a window
has |A| up to 410 deg/s^2 and an rms of 125 deg/s^2 over 1-4.9 s, against a physical amplitude of
~105 deg/s^2 (rms 75); with W = 0.05 s the rms is 78. The price is a sinc(W/T) amplitude factor on a motion of
period T (W = 0.05 s at T = 1.214 s: 0.3 %) and a wider rounding of the integrated position.
The hold beyond the last sample is a slope change like any other: that data set ends at 4.986 s
turning at 21.4 deg/s, and its last segment is 6.3 ms long, so A is -3400 deg/s^2 for 6.3 ms there
unless smoothed (W = 0.05 s: -430 deg/s^2 for 0.05 s).

Host and device. The laws (formulas, series) are evaluated on the host only: ``Motion.frame(t)``
packs the motion at time t into FRAME_SIZE floats (centre, R, omega, alpha, d, d', d'', padded to
3D; layout at FRAME_SIZE), and the per-row body ``rigid_one`` of ``build(jit)`` turns a reference
position and that frame into x, v, a. ``Motion.apply`` runs the CPU build of that body; the CUDA
backend compiles the same body for the device (parsph.cuda.kernels.k_rigid_motion) and passes the
frame as kernel arguments, so one set of formulas serves both and only scalars cross to the device.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence, Union

import numpy as np

from parsph.backend import CPU_JIT, SERIAL_JIT
from parsph.expr import Expr, ExprError, compile_expr


class MotionError(ValueError):
    """A motion or time series that cannot be used (bad parameters, file, column or value)."""


# ------------------------------------------------------------------------------ time series


class Series:
    """y(t) from samples: linear interpolation, constant beyond the ends (module docstring).

    ``t`` strictly increasing, at least two samples; ``window`` (seconds, None: none) smooths the
    acceleration by a running mean."""

    def __init__(self, t, y, name: str = "series", window: float | None = None):
        t = np.asarray(t, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if t.ndim != 1 or t.shape != y.shape or t.size < 2:
            raise MotionError(f"{name}: need two 1-D arrays of equal length >= 2, got shapes {t.shape} and {y.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise MotionError(f"{name}: non-finite samples")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            k = bad[0]
            raise MotionError(f"{name}: time must increase strictly, but sample {k + 1} (t = {float(t[k + 1])!r}) "
                              f"follows t = {float(t[k])!r}")
        if window is not None and not (math.isfinite(float(window)) and float(window) > 0):
            raise MotionError(f"{name}: the acceleration window must be > 0 s (or None), got {window!r}")
        self.t = t
        self.y = y
        self.name = name
        self.window = None if window is None else float(window)
        h = np.diff(t)
        self.slope = np.diff(y) / h
        # V_m: slopes at segment midpoints, closed by zero half a segment beyond each end
        self._tm = np.concatenate([[t[0] - 0.5 * h[0]], t[:-1] + 0.5 * h, [t[-1] + 0.5 * h[-1]]])
        self._vm = np.concatenate([[0.0], self.slope, [0.0]])
        self._am = np.diff(self._vm) / np.diff(self._tm)

    def __repr__(self) -> str:
        w = "no window" if self.window is None else f"window {self.window:g} s"
        return f"Series({self.name!r}, {self.t.size} samples, t in [{self.t[0]:g}, {self.t[-1]:g}], {w})"

    def value(self, t):
        return np.interp(t, self.t, self.y)

    def velocity(self, t):
        """V: slope of the segment [t_k, t_{k+1}) holding t; 0 outside the samples."""
        return _piecewise_constant(self.t, self.slope, t)

    def midpoint_velocity(self, t):
        """V_m: the slopes interpolated linearly between segment midpoints (the integral of A)."""
        return np.interp(t, self._tm, self._vm)

    def acceleration(self, t):
        """A = V_m', or with a window W the running-mean form (V_m(t + W/2) - V_m(t - W/2)) / W."""
        if self.window is None:
            return _piecewise_constant(self._tm, self._am, t)
        w = self.window
        return (self.midpoint_velocity(np.asarray(t, dtype=np.float64) + 0.5 * w)
                - self.midpoint_velocity(np.asarray(t, dtype=np.float64) - 0.5 * w)) / w

    def derivatives(self, t):
        """(y, V, A) at t (module docstring for the definitions)."""
        return self.value(t), self.velocity(t), self.acceleration(t)


def _piecewise_constant(nodes, values, t):
    """values[k] on [nodes[k], nodes[k+1]), 0 outside [nodes[0], nodes[-1])."""
    t = np.asarray(t, dtype=np.float64)
    k = np.searchsorted(nodes, t, side="right") - 1
    inside = (k >= 0) & (k < values.size)
    out = np.where(inside, values[np.clip(k, 0, values.size - 1)], 0.0)
    return float(out) if out.ndim == 0 else out


def _is_number(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


def _split(line: str, delim: str | None) -> list[str]:
    return [f.strip() for f in (line.split(delim) if delim else line.split())]


def _column(spec, header: list[str] | None, ncols: int, where: str) -> int:
    """Index of a column chosen by header name or by 0-based index."""
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
        idx = int(spec)
    elif isinstance(spec, str) and header is not None:
        if spec in header:
            return header.index(spec)
        folded = [h.casefold() for h in header]
        if spec.strip().casefold() in folded:
            return folded.index(spec.strip().casefold())
        names = ", ".join(repr(h) for h in header)
        raise MotionError(f"{where}: no column {spec!r}; available columns: {names} (or an index 0..{ncols - 1})")
    elif isinstance(spec, str) and spec.strip().isdigit():
        idx = int(spec)
    elif isinstance(spec, str):
        raise MotionError(f"{where}: no column {spec!r}: the file has no header row, so choose columns by "
                          f"0-based index: 0..{ncols - 1}")
    else:
        raise MotionError(f"{where}: a column is a header name or a 0-based index, got {spec!r}")
    if not 0 <= idx < ncols:
        names = f"{', '.join(repr(h) for h in header)}" if header else f"{ncols} unnamed columns"
        raise MotionError(f"{where}: column index {idx} out of range 0..{ncols - 1} ({names})")
    return idx


def resolve_path(path, base_dir=None) -> Path:
    """``path`` as given when absolute, else relative to ``base_dir`` (the case file's folder)."""
    p = Path(os.path.expanduser(str(path)))
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    return p.resolve()


def load_series(path, time_column=0, value_column=1, *, base_dir=None, window: float | None = None,
                name: str | None = None) -> Series:
    """Read one time series from a delimited text file (CSV, tab or whitespace separated).

    Columns are chosen by header name (when the first row is a header) or by 0-based index; the
    delimiter is the first of tab, ';', ',' found in the first row, else whitespace. Blank lines
    and lines starting with '#' are skipped; the first row is a header when it has text where the
    second row has a number. A relative ``path`` is resolved against ``base_dir``
    (pass the case file's folder). Errors name the resolved path and the line: a missing file, a
    missing column (listing those available), a non-numeric or non-finite value, too few fields,
    fewer than two rows, time not strictly increasing."""
    p = resolve_path(path, base_dir)
    given = f" (given as {str(path)!r}" + (f", relative to {str(base_dir)!r})" if base_dir is not None else ")")
    if not p.is_file():
        what = "is a folder, not a file" if p.exists() else "not found"
        raise MotionError(f"time-series file {what}: {p}{given}")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise MotionError(f"cannot read time-series file {p}: {exc}") from None
    lines = [(n, s.strip()) for n, s in enumerate(text.splitlines(), start=1)]
    lines = [(n, s) for n, s in lines if s and not s.startswith("#")]
    if not lines:
        raise MotionError(f"{p}: no data rows")
    first = lines[0][1]
    delim = next((d for d in ("\t", ";", ",") if d in first), None)  # ',' last: a decimal comma
    fields = _split(first, delim)
    # a header has text where the next row has a number (a text column of notes is not one)
    second = _split(lines[1][1], delim) if len(lines) > 1 else []
    if any(not _is_number(f) and k < len(second) and _is_number(second[k]) for k, f in enumerate(fields)):
        header = fields
        lines = lines[1:]
    else:
        header = None
    ncols = len(fields)
    label = name or (f"{p.name}:{value_column}")
    it = _column(time_column, header, ncols, f"{p} (time column)")
    iv = _column(value_column, header, ncols, f"{p} (value column)")
    t = np.empty(len(lines))
    y = np.empty(len(lines))
    raw_t = []
    for k, (n, s) in enumerate(lines):
        row = _split(s, delim)
        if len(row) <= max(it, iv):
            raise MotionError(f"{p}, line {n}: {len(row)} field(s), need at least {max(it, iv) + 1}: {s!r}")
        for arr, i, what in ((t, it, "time"), (y, iv, "value")):
            try:
                arr[k] = float(row[i])
            except ValueError:
                raise MotionError(f"{p}, line {n}: {what} {row[i]!r} (column {i}) is not a number") from None
            if not math.isfinite(arr[k]):
                raise MotionError(f"{p}, line {n}: {what} {row[i]!r} (column {i}) is not finite")
        raw_t.append(row[it])
    if t.size < 2:
        raise MotionError(f"{p}: need at least two data rows, found {t.size}")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = bad[0]
        raise MotionError(f"{p}, line {lines[k + 1][0]}: time {raw_t[k + 1]} does not increase after "
                          f"{raw_t[k]} (line {lines[k][0]}); time must increase strictly")
    return Series(t, y, name=label, window=window)


# ------------------------------------------------------------------------------ rigid motion

Law = Union[float, int, str, Expr, Series]


def _law(spec, what: str):
    """A callable tau -> (f, f', f'') from a number, formula, Expr or Series."""
    if isinstance(spec, Series):
        return spec.derivatives
    if isinstance(spec, Expr):
        expr = spec
    else:
        try:
            expr = compile_expr(spec, ("t",), what)
        except ExprError as exc:
            raise MotionError(str(exc)) from None
    if set(expr.variables) != {"t"}:
        raise MotionError(f"{what}: a motion law is a formula in t only, got variables {expr.variables}")
    return lambda tau: expr.derivatives("t", t=tau)


@dataclass(frozen=True)
class Kinematics:
    """The rigid motion at one instant: x = c + R (X0 - c) + d (module docstring).

    ``omega``/``alpha``: 2D a float (about +z), 3D a (3,) vector; zero for a translation.
    ``d``, ``d_dot``, ``d_ddot``: translation and its rates, zero for a rotation.
    ``theta``: the rotation angle in radians (0 for a translation)."""

    R: np.ndarray
    omega: float | np.ndarray
    alpha: float | np.ndarray
    d: np.ndarray
    d_dot: np.ndarray
    d_ddot: np.ndarray
    theta: float = 0.0


def rotation_matrix(theta: float, axis=None) -> np.ndarray:
    """2D (axis None): [[cos, -sin], [sin, cos]]; 3D: Rodrigues about the unit vector ``axis``."""
    c, s = math.cos(theta), math.sin(theta)
    if axis is None:
        return np.array([[c, -s], [s, c]])
    n = np.asarray(axis, dtype=np.float64)
    k = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


# the frame (Motion.frame), each part padded to 3D: c [0:3], R row-major [3:12], omega [12:15],
# alpha [15:18], d [18:21], d' [21:24], d'' [24:27]
FRAME_SIZE = 27


def build(jit):
    """The per-row body of the rigid motion, compiled with ``jit`` (CPU: ``CPU_JIT``; CUDA: a device
    function): ``rigid_one(X0, i, fr, x, v, a)`` writes row i of x, v, a from X0[i] and the frame
    ``fr`` (``Motion.frame``), with r_i = sum_j R_ij (X0 - c)_j summed in the order j = 0, 1, 2:

        x = (c + r) + d
        2D: v = omega e_z x r + d',  a = (alpha e_z x r - omega^2 r) + d''      (e_z x r = (-r_1, r_0))
        3D: v = omega x r + d',      a = (alpha x r + omega x (omega x r)) + d''
    Dimension-generic through X0.shape[1]; 2D reads only the 2x2 block of R and the z components
    of omega and alpha."""

    @jit
    def rigid_one(X0, i, fr, x, v, a):
        if X0.shape[1] == 2:
            q0 = X0[i, 0] - fr[0]
            q1 = X0[i, 1] - fr[1]
            r0 = fr[3] * q0 + fr[4] * q1
            r1 = fr[6] * q0 + fr[7] * q1
            x[i, 0] = fr[0] + r0 + fr[18]
            x[i, 1] = fr[1] + r1 + fr[19]
            w = fr[14]
            al = fr[17]
            ww = w * w
            v[i, 0] = w * -r1 + fr[21]
            v[i, 1] = w * r0 + fr[22]
            a[i, 0] = al * -r1 - ww * r0 + fr[24]
            a[i, 1] = al * r0 - ww * r1 + fr[25]
            return
        q0 = X0[i, 0] - fr[0]
        q1 = X0[i, 1] - fr[1]
        q2 = X0[i, 2] - fr[2]
        r0 = fr[3] * q0 + fr[4] * q1 + fr[5] * q2
        r1 = fr[6] * q0 + fr[7] * q1 + fr[8] * q2
        r2 = fr[9] * q0 + fr[10] * q1 + fr[11] * q2
        x[i, 0] = fr[0] + r0 + fr[18]
        x[i, 1] = fr[1] + r1 + fr[19]
        x[i, 2] = fr[2] + r2 + fr[20]
        w0, w1, w2 = fr[12], fr[13], fr[14]
        l0, l1, l2 = fr[15], fr[16], fr[17]
        u0 = w1 * r2 - w2 * r1  # omega x r
        u1 = w2 * r0 - w0 * r2
        u2 = w0 * r1 - w1 * r0
        v[i, 0] = u0 + fr[21]
        v[i, 1] = u1 + fr[22]
        v[i, 2] = u2 + fr[23]
        a[i, 0] = (l1 * r2 - l2 * r1) + (w1 * u2 - w2 * u1) + fr[24]
        a[i, 1] = (l2 * r0 - l0 * r2) + (w2 * u0 - w0 * u2) + fr[25]
        a[i, 2] = (l0 * r1 - l1 * r0) + (w0 * u1 - w1 * u0) + fr[26]

    return rigid_one


rigid_one = build(CPU_JIT)


@SERIAL_JIT
def rigid_rows(X0, fr, x, v, a):
    """rigid_one over every row of X0 (the CPU driver of ``Motion.apply``)."""
    for i in range(X0.shape[0]):
        rigid_one(X0, i, fr, x, v, a)


class Motion:
    """Prescribed rigid motion of one wall group, built from plain parameters.

    kind        "translation" or "rotation"
    dim         2 or 3
    displacement  translation: one law per component (number, formula in t, Expr or Series), metres
    angle       rotation: the law of theta(t), in ``unit``
    center      rotation: the point c the axis passes through (dim components)
    axis        rotation: 3D the axis direction (normalised here); 2D None (+z, counter-clockwise)
                or (0, 0, +-1) to choose the sense
    unit        "deg" or "rad" (rotation)
    start       seconds; the law's clock is tau = t - start, rest before it
    until       seconds (absolute) or None; the group is active for t <= until
    name        label used in errors
    """

    def __init__(self, kind: str, dim: int, *, displacement: Sequence[Law] | None = None, angle: Law | None = None,
                 center: Sequence[float] | None = None, axis: Sequence[float] | None = None, unit: str = "rad",
                 start: float = 0.0, until: float | None = None, name: str = "motion"):
        self.name = name
        if dim not in (2, 3):
            raise MotionError(f"{name}: dim must be 2 or 3, got {dim!r}")
        if kind not in ("translation", "rotation"):
            raise MotionError(f"{name}: kind must be 'translation' or 'rotation', got {kind!r}")
        self.kind = kind
        self.dim = dim
        if not math.isfinite(float(start)):
            raise MotionError(f"{name}.start: must be finite, got {start!r}")
        self.start = float(start)
        if until is not None and not float(until) >= self.start:
            raise MotionError(f"{name}.until: {until!r} must not be before start = {self.start!r}")
        self.until = None if until is None else float(until)
        self._n = None
        self.center = np.zeros(dim)
        if kind == "translation":
            for key, val in (("angle", angle), ("center", center), ("axis", axis)):
                if val is not None:
                    raise MotionError(f"{name}.{key}: only for kind 'rotation'")
            if displacement is None or isinstance(displacement, (str, Series, Expr)) or len(displacement) != dim:
                raise MotionError(f"{name}.displacement: need {dim} laws (one per component), got {displacement!r}")
            self._laws = [_law(s, f"{name}.displacement[{k}]") for k, s in enumerate(displacement)]
            self._scale = 1.0
        else:
            if displacement is not None:
                raise MotionError(f"{name}.displacement: only for kind 'translation'")
            if angle is None:
                raise MotionError(f"{name}.angle: a rotation needs an angle law")
            if center is None or len(center) != dim:
                raise MotionError(f"{name}.center: need {dim} components, got {center!r}")
            self.center = np.asarray(center, dtype=np.float64)
            if unit not in ("deg", "rad"):
                raise MotionError(f"{name}.unit: 'deg' or 'rad', got {unit!r}")
            self._scale = math.pi / 180.0 if unit == "deg" else 1.0
            self._sense = 1.0
            if axis is not None:
                a = np.asarray(axis, dtype=np.float64)
                norm = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
                if not norm > 0 or not math.isfinite(norm):
                    raise MotionError(f"{name}.axis: need a non-zero 3-vector, got {axis!r}")
                a = a / norm
                if dim == 2:
                    if abs(a[0]) > 1e-12 or abs(a[1]) > 1e-12:
                        raise MotionError(f"{name}.axis: a 2D rotation is about the out-of-plane axis (0, 0, +-1), "
                                          f"got {axis!r}")
                    self._sense = math.copysign(1.0, a[2])
                else:
                    self._n = a
            elif dim == 3:
                raise MotionError(f"{name}.axis: a 3D rotation needs an axis direction")
            self._laws = [_law(angle, f"{name}.angle")]
        self.unit = unit

    def __repr__(self) -> str:
        return f"Motion({self.name!r}, {self.kind}, {self.dim}D, start={self.start}, until={self.until})"

    def active(self, t: float) -> bool:
        """Whether the group exists at time t (t <= until)."""
        return self.until is None or t <= self.until

    def kinematics(self, t: float) -> Kinematics:
        """R, omega, alpha (rotation) or d, d', d'' (translation) at time t (module docstring)."""
        rest = t < self.start or (self.until is not None and t > self.until)
        t_eff = min(t, self.until) if self.until is not None else t
        tau = max(t_eff - self.start, 0.0)
        vals = [law(tau) for law in self._laws]
        f = np.array([[float(c) for c in v] for v in vals])  # (laws, 3): f, f', f''
        if not np.all(np.isfinite(f[:, 0] if rest else f)):
            raise MotionError(f"{self.name}: the motion law has no finite value at t = {float(t)!r} "
                              f"(tau = {float(tau)!r}): {f.tolist()}")
        if rest:
            f[:, 1:] = 0.0
        dim = self.dim
        if self.kind == "translation":
            zero = 0.0 if dim == 2 else np.zeros(3)
            return Kinematics(np.eye(dim), zero, zero, f[:, 0].copy(), f[:, 1].copy(), f[:, 2].copy())
        th, om, al = f[0] * self._scale
        z = np.zeros(dim)
        if dim == 2:
            th, om, al = self._sense * th, self._sense * om, self._sense * al
            return Kinematics(rotation_matrix(th), float(om), float(al), z, z.copy(), z.copy(), float(th))
        n = self._n
        return Kinematics(rotation_matrix(th, n), om * n, al * n, z, z.copy(), z.copy(), float(th))

    def frame(self, t: float) -> tuple:
        """The motion at time t as FRAME_SIZE floats, the scalars the per-row body ``rigid_one``
        needs: (c, R row-major, omega, alpha, d, d', d''), each padded to 3D (offsets at FRAME_SIZE;
        2D: R in the upper-left 2x2 block, omega and alpha on the z component)."""
        return self._frame(self.kinematics(t))

    def _frame(self, k: Kinematics) -> tuple:
        dim = self.dim

        def pad(vec):
            out = np.zeros(3)
            out[:dim] = vec
            return out

        R = np.eye(3)
        R[:dim, :dim] = k.R
        w, al = (np.array([0.0, 0.0, k.omega]), np.array([0.0, 0.0, k.alpha])) if dim == 2 else (k.omega, k.alpha)
        parts = (pad(self.center), R.ravel(), w, al, pad(k.d), pad(k.d_dot), pad(k.d_ddot))
        return tuple(float(f) for f in np.concatenate(parts))

    def to_reference(self, x, t: float) -> np.ndarray:
        """The inverse of the motion at time t: the point (or rows) x in the group's own frame,
        X0 = c + R^T (x - c - d), so that apply(to_reference(x, t), t) = x (the rigid group's
        reference pose; e.g. a plate tip relative to a rolling tank)."""
        k = self.kinematics(t)
        c = self.center
        return c + (np.asarray(x, float) - c - np.asarray(k.d, float)) @ np.asarray(k.R, float)

    def apply(self, X0, t: float, x_out, v_out=None, a_out=None) -> Kinematics:
        """Set positions, velocities and accelerations of the group from reference positions X0.

        X0 and the outputs are (n, dim) arrays (outputs written in place; v_out, a_out optional):
        x = c + R (X0 - c) + d, v = omega x r + d', a = alpha x r + omega x (omega x r) + d''
        with r = R (X0 - c), by the per-row body ``rigid_one`` (``build``) from ``frame(t)``.
        Returns the kinematics used."""
        X0 = np.ascontiguousarray(X0, dtype=np.float64)
        if X0.ndim != 2 or X0.shape[1] != self.dim:
            raise MotionError(f"{self.name}: X0 must be (n, {self.dim}), got {X0.shape}")
        k = self.kinematics(t)
        x, v, a = np.empty_like(X0), np.empty_like(X0), np.empty_like(X0)
        rigid_rows(X0, self._frame(k), x, v, a)
        x_out[...] = x
        if v_out is not None:
            v_out[...] = v
        if a_out is not None:
            a_out[...] = a
        return k
