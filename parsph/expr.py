"""Safe arithmetic formulas from case files (prescribed motion, initial fields): never ``eval``.

A formula is a Python *expression* restricted to

    numbers              1, 0.5, 2e-3 (become float64 when parsed)
    variables            the names the caller allows, e.g. t, or t, x, y, z
    constants            pi, e
    operators            + - * / ** (binary), + - (unary), parentheses
    functions            sin cos tan asin acos atan atan2 sinh cosh tanh exp log log10 sqrt abs
                         min max floor ceil
    a conditional        a if test else b, the test built from < <= > >= == != and, or, not

and evaluates with numpy semantics on float64 scalars or arrays (variables broadcast against each
other; IEEE results instead of exceptions: log(-1) is nan, 1/0 is inf; callers check finiteness).

Why this is safe. The source is parsed with ``ast.parse(mode="eval")`` (parsing runs no code),
every node is checked against the whitelist above, and the tree is turned into nested Python
closures that call only the numpy functions of ``FUNCTIONS`` and the float operators. Nothing is
handed to ``eval``, ``exec`` or ``compile``: there is no namespace through which builtins,
attributes, imports, subscripts, lambdas or comprehensions could be reached, because those nodes
are rejected before any closure exists. Resource guards: numeric literals are converted to float64
at parse time, so ``**`` is floating-point power and ``10**10**10`` overflows to inf in a
microsecond instead of building a 10^10-digit integer (which is what Python's own compile-time
constant folding would attempt); constant sub-expressions are folded here, at compile time, and
a non-finite result is an error; the source length and nesting depth are bounded.

Exact time derivatives. ``Expr.derivatives`` evaluates the same closures on second-order jets
(v, v', v'') of one variable (forward-mode automatic differentiation, truncated Taylor arithmetic):
every operator and function applies its chain rule, e.g. for g(u): (g(u), g'(u) u',
g''(u) u'^2 + g'(u) u''). The derivatives are therefore exact to round-off for every formula,
polynomials and trigonometric laws alike; there is no step to choose. For the non-smooth pieces
the derivative of the branch in force is taken: abs' = sign (0 at 0), floor' = ceil' = 0,
min/max/conditionals differentiate the selected argument. ``derivatives(f, t, dt)`` also accepts a
plain callable and then uses central differences (error terms in its docstring).
"""
from __future__ import annotations

import ast
import math
from typing import Callable, Iterable

import numpy as np

MAX_LENGTH = 4000  # characters; a 30-term Fourier series is about 800
MAX_DEPTH = 200  # nested operations (a 30-term sum is about 35)

CONSTANTS = {"pi": math.pi, "e": math.e}


class ExprError(ValueError):
    """A formula that is not allowed or cannot be evaluated; ``token`` is the offending piece."""

    def __init__(self, message: str, token: str | None = None):
        super().__init__(message)
        self.token = token


# ------------------------------------------------------------------------------ jets (forward AD)


class _Jet:
    """Truncated Taylor expansion (value, first, second derivative) in the differentiation variable.

    Arithmetic on jets carries exact first and second derivatives through a formula (second-order
    forward-mode AD). Components are float64 scalars or arrays; numpy operands defer to the
    reflected methods (``__array_ufunc__ = None``)."""

    __slots__ = ("v", "d1", "d2")
    __array_ufunc__ = None

    def __init__(self, v, d1, d2):
        self.v = v
        self.d1 = d1
        self.d2 = d2

    def chain(self, g0, g1, g2) -> "_Jet":
        """g(u) from g(u), g'(u), g''(u): (g, g' u', g'' u'^2 + g' u'')."""
        return _Jet(g0, g1 * self.d1, g2 * self.d1 * self.d1 + g1 * self.d2)

    def __neg__(self):
        return _Jet(-self.v, -self.d1, -self.d2)

    def __pos__(self):
        return self

    def __add__(self, o):
        o = _lift(o)
        return _Jet(self.v + o.v, self.d1 + o.d1, self.d2 + o.d2)

    __radd__ = __add__

    def __sub__(self, o):
        o = _lift(o)
        return _Jet(self.v - o.v, self.d1 - o.d1, self.d2 - o.d2)

    def __rsub__(self, o):
        return _lift(o) - self

    def __mul__(self, o):
        a, b = self, _lift(o)
        return _Jet(a.v * b.v, a.d1 * b.v + a.v * b.d1, a.d2 * b.v + 2.0 * a.d1 * b.d1 + a.v * b.d2)

    __rmul__ = __mul__

    def __truediv__(self, o):
        a, b = self, _lift(o)
        q0 = a.v / b.v
        q1 = (a.d1 - q0 * b.d1) / b.v
        q2 = (a.d2 - 2.0 * q1 * b.d1 - q0 * b.d2) / b.v
        return _Jet(q0, q1, q2)

    def __rtruediv__(self, o):
        return _lift(o) / self

    def __pow__(self, n):
        if isinstance(n, _Jet):  # u ** w = exp(w log u), u > 0
            return _f_exp(n * _f_log(self))
        u = self.v
        return self.chain(np.power(u, n), _cpow(n, u, n - 1.0), _cpow(n * (n - 1.0), u, n - 2.0))

    def __rpow__(self, a):  # a ** u, a constant
        g = np.power(a, self.v)
        la = np.log(a)
        return self.chain(g, la * g, la * la * g)


def _lift(o) -> _Jet:
    return o if isinstance(o, _Jet) else _Jet(o, 0.0, 0.0)


def _cpow(c, u, p):
    """c * u**p, exactly 0 where c == 0 (the power rule's 0 * 0**-1 at u = 0 for t**1, t**2)."""
    r = c * np.power(u, p)
    return np.where(c == 0, 0.0, r) if np.any(c == 0) else r


def _value(a):
    return a.v if isinstance(a, _Jet) else a


def _select(cond, a, b):
    """where(cond, a, b) for numbers or jets (the derivative of the selected branch)."""
    if isinstance(a, _Jet) or isinstance(b, _Jet):
        a, b = _lift(a), _lift(b)
        return _Jet(np.where(cond, a.v, b.v), np.where(cond, a.d1, b.d1), np.where(cond, a.d2, b.d2))
    return np.where(cond, a, b)


# ------------------------------------------------------------------------------ the functions


def _unary(f, d1, d2):
    """A function of one argument from g, g' and g'' (each a numpy function of the value)."""
    def fn(u):
        if isinstance(u, _Jet):
            x = u.v
            return u.chain(f(x), d1(x), d2(x))
        return f(u)
    return fn


def _zero(x):
    return np.zeros_like(x)


_f_exp = _unary(np.exp, np.exp, np.exp)
_f_log = _unary(np.log, lambda x: 1.0 / x, lambda x: -1.0 / (x * x))


def _f_atan2(y, x):
    if not (isinstance(y, _Jet) or isinstance(x, _Jet)):
        return np.arctan2(y, x)
    y, x = _lift(y), _lift(x)
    r2 = x.v * x.v + y.v * y.v
    n = x.v * y.d1 - y.v * x.d1  # theta' = (x y' - y x') / r^2
    d2 = (x.v * y.d2 - y.v * x.d2) / r2 - n * 2.0 * (x.v * x.d1 + y.v * y.d1) / (r2 * r2)
    return _Jet(np.arctan2(y.v, x.v), n / r2, d2)


def _f_min(*args):
    out = args[0]
    for a in args[1:]:
        out = _select(_value(out) <= _value(a), out, a)
    return out


def _f_max(*args):
    out = args[0]
    for a in args[1:]:
        out = _select(_value(out) >= _value(a), out, a)
    return out


_LN10 = math.log(10.0)

#: name -> (fewest arguments, most arguments or None, function on numbers and jets)
FUNCTIONS: dict[str, tuple[int, int | None, Callable]] = {
    "sin": (1, 1, _unary(np.sin, np.cos, lambda x: -np.sin(x))),
    "cos": (1, 1, _unary(np.cos, lambda x: -np.sin(x), lambda x: -np.cos(x))),
    "tan": (1, 1, _unary(np.tan, lambda x: 1.0 + np.tan(x) ** 2,
                         lambda x: 2.0 * np.tan(x) * (1.0 + np.tan(x) ** 2))),
    "asin": (1, 1, _unary(np.arcsin, lambda x: 1.0 / np.sqrt(1.0 - x * x), lambda x: x / (1.0 - x * x) ** 1.5)),
    "acos": (1, 1, _unary(np.arccos, lambda x: -1.0 / np.sqrt(1.0 - x * x), lambda x: -x / (1.0 - x * x) ** 1.5)),
    "atan": (1, 1, _unary(np.arctan, lambda x: 1.0 / (1.0 + x * x), lambda x: -2.0 * x / (1.0 + x * x) ** 2)),
    "atan2": (2, 2, _f_atan2),
    "sinh": (1, 1, _unary(np.sinh, np.cosh, np.sinh)),
    "cosh": (1, 1, _unary(np.cosh, np.sinh, np.cosh)),
    "tanh": (1, 1, _unary(np.tanh, lambda x: 1.0 - np.tanh(x) ** 2,
                          lambda x: -2.0 * np.tanh(x) * (1.0 - np.tanh(x) ** 2))),
    "exp": (1, 1, _f_exp),
    "log": (1, 1, _f_log),
    "log10": (1, 1, _unary(np.log10, lambda x: 1.0 / (x * _LN10), lambda x: -1.0 / (x * x * _LN10))),
    "sqrt": (1, 1, _unary(np.sqrt, lambda x: 0.5 / np.sqrt(x), lambda x: -0.25 / (x * np.sqrt(x)))),
    "abs": (1, 1, _unary(np.abs, np.sign, _zero)),
    "floor": (1, 1, _unary(np.floor, _zero, _zero)),
    "ceil": (1, 1, _unary(np.ceil, _zero, _zero)),
    "min": (2, None, _f_min),
    "max": (2, None, _f_max),
}

_BINOPS = {
    ast.Add: ("+", lambda a, b: a + b),
    ast.Sub: ("-", lambda a, b: a - b),
    ast.Mult: ("*", lambda a, b: a * b),
    ast.Div: ("/", lambda a, b: a / b),
    ast.Pow: ("**", lambda a, b: a ** b),
}
_UNARY = {ast.UAdd: lambda a: +a, ast.USub: lambda a: -a}
_COMPARE = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater, ast.GtE: np.greater_equal,
            ast.Eq: np.equal, ast.NotEq: np.not_equal}
_REJECTED_OPS = {ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.LShift: "<<", ast.RShift: ">>",
                 ast.BitOr: "|", ast.BitAnd: "&", ast.BitXor: "^", ast.Invert: "~"}


def allowed_summary(variables: Iterable[str]) -> str:
    """One line naming everything a formula may contain (appended to every ExprError)."""
    v = ", ".join(sorted(variables)) or "none"
    return (f"allowed: numbers, variables ({v}), constants ({', '.join(sorted(CONSTANTS))}), "
            f"+ - * / ** and parentheses, functions {' '.join(sorted(FUNCTIONS))}, "
            f"and 'a if test else b' with comparisons < <= > >= == != and, or, not")


# ------------------------------------------------------------------------------ the compiler


def _quote(source: str, limit: int = 120) -> str:
    return repr(source if len(source) <= limit else source[:limit] + "...")


class _Compiler:
    """Walks a parsed formula into closures env -> value; folds constant sub-trees."""

    def __init__(self, source: str, variables: frozenset[str], label: str):
        self.source = source
        self.variables = variables
        self.label = label
        self.used: set[str] = set()

    def fail(self, node, what: str, hint: str = "", verdict: str = " is not allowed"):
        seg = ast.get_source_segment(self.source, node) if node is not None else None
        col = f" at column {node.col_offset + 1}" if node is not None and hasattr(node, "col_offset") else ""
        token = seg if seg is not None else what
        msg = f"{self.label}{_quote(self.source)}: {what}{col}{verdict}{hint}; {allowed_summary(self.variables)}"
        raise ExprError(msg, token)

    def fold(self, node, fn, children):
        """Closure for fn over child closures; evaluated now when every child is a constant."""
        if all(c[1] for c in children):
            with np.errstate(all="raise"):
                try:
                    val = fn(*[c[0](None) for c in children])
                except (FloatingPointError, OverflowError, ZeroDivisionError) as exc:
                    raise ExprError(f"{self.label}{_quote(self.source)}: the constant part "
                                    f"'{ast.get_source_segment(self.source, node)}' has no finite value "
                                    f"({exc})", ast.get_source_segment(self.source, node)) from None
            if not np.all(np.isfinite(val)):
                raise ExprError(f"{self.label}{_quote(self.source)}: the constant part "
                                f"'{ast.get_source_segment(self.source, node)}' has no finite value",
                                ast.get_source_segment(self.source, node))
            return (lambda env, _v=val: _v), True
        fs = [c[0] for c in children]
        if len(fs) == 1:
            f0 = fs[0]
            return (lambda env: fn(f0(env))), False
        if len(fs) == 2:
            f0, f1 = fs
            return (lambda env: fn(f0(env), f1(env))), False
        return (lambda env: fn(*[f(env) for f in fs])), False

    def visit(self, node, depth: int = 0, in_test: bool = False):
        """(closure, is_constant) for one node; ``in_test``: inside the test of a conditional."""
        if depth > MAX_DEPTH:
            raise ExprError(f"{self.label}formula nested deeper than {MAX_DEPTH} levels", None)
        d = depth + 1
        if isinstance(node, ast.Constant):
            val = node.value
            if isinstance(val, bool) or not isinstance(val, (int, float)):
                kind = {bool: "boolean", str: "string", complex: "complex number", bytes: "bytes"}.get(
                    type(val), type(val).__name__)
                self.fail(node, f"{kind} {node.value!r}")
            try:
                f = np.float64(float(val))
            except OverflowError:
                self.fail(node, f"number {ast.get_source_segment(self.source, node)} (too large for float64)")
            if not np.isfinite(f):
                self.fail(node, f"number {ast.get_source_segment(self.source, node)} (not finite in float64)")
            return (lambda env, _v=f: _v), True
        if isinstance(node, ast.Name):
            name = node.id
            if name in self.variables:
                self.used.add(name)
                return (lambda env: env[name]), False
            if name in CONSTANTS:
                c = np.float64(CONSTANTS[name])
                return (lambda env, _v=c: _v), True
            if name in FUNCTIONS:
                self.fail(node, f"function '{name}' used as a value", f" (call it: {name}(...))")
            self.fail(node, f"unknown name '{name}'", verdict="")
        if isinstance(node, ast.BinOp):
            if type(node.op) not in _BINOPS:
                sym = _REJECTED_OPS.get(type(node.op), type(node.op).__name__)
                self.fail(node, f"operator '{sym}'", " (use ** for powers)" if sym == "^" else "")
            _, fn = _BINOPS[type(node.op)]
            return self.fold(node, fn, [self.visit(node.left, d), self.visit(node.right, d)])
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.Not):
                if not in_test:
                    self.fail(node, "'not' outside the test of 'a if test else b'")
                return self.fold(node, np.logical_not, [self.visit(node.operand, d, True)])
            if type(node.op) not in _UNARY:
                self.fail(node, f"operator '{_REJECTED_OPS.get(type(node.op), type(node.op).__name__)}'")
            return self.fold(node, _UNARY[type(node.op)], [self.visit(node.operand, d)])
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                self.visit(node.func, d)  # names the culprit first (attribute access, ...)
                self.fail(node.func, "calling something that is not a function name")
            name = node.func.id
            if name not in FUNCTIONS:
                kind = "variable" if name in self.variables else "constant" if name in CONSTANTS else "function"
                if kind == "function":
                    self.fail(node.func, f"unknown function '{name}'", verdict="")
                self.fail(node.func, f"calling the {kind} '{name}'")
            if node.keywords:
                k = node.keywords[0]
                self.fail(k, f"keyword argument '{k.arg}='" if k.arg else "'**' argument")
            for a in node.args:
                if isinstance(a, ast.Starred):
                    self.fail(a, "starred argument")
            lo, hi, fn = FUNCTIONS[name]
            n = len(node.args)
            if n < lo or (hi is not None and n > hi):
                want = f"{lo}" if lo == hi else f"at least {lo}" if hi is None else f"{lo} to {hi}"
                raise ExprError(f"{self.label}{_quote(self.source)}: {name}() takes {want} argument(s), got {n}; "
                                f"{allowed_summary(self.variables)}", name)
            return self.fold(node, fn, [self.visit(a, d) for a in node.args])
        if isinstance(node, ast.IfExp):
            test = self.visit(node.test, d, True)
            return self.fold(node, _select, [test, self.visit(node.body, d), self.visit(node.orelse, d)])
        if isinstance(node, ast.Compare):
            if not in_test:
                self.fail(node, "comparison outside the test of 'a if test else b'")
            parts = [self.visit(node.left, d)] + [self.visit(c, d) for c in node.comparators]
            ops = [_COMPARE[type(o)] if type(o) in _COMPARE else None for o in node.ops]
            if None in ops:
                self.fail(node, "comparison 'is'/'in'")

            def compare(*vals, _ops=ops):  # a < b < c is (a < b) and (b < c)
                vals = [_value(v) for v in vals]
                out = _ops[0](vals[0], vals[1])
                for k in range(1, len(_ops)):
                    out = np.logical_and(out, _ops[k](vals[k], vals[k + 1]))
                return out
            return self.fold(node, compare, parts)
        if isinstance(node, ast.BoolOp):
            if not in_test:
                self.fail(node, "'and'/'or' outside the test of 'a if test else b'")
            combine = np.logical_and if isinstance(node.op, ast.And) else np.logical_or

            def boolop(*vals, _c=combine):
                out = vals[0]
                for v in vals[1:]:
                    out = _c(out, v)
                return out
            return self.fold(node, boolop, [self.visit(v, d, True) for v in node.values])
        names = {ast.Attribute: "attribute access", ast.Subscript: "subscript", ast.Lambda: "lambda",
                 ast.ListComp: "comprehension", ast.SetComp: "comprehension", ast.DictComp: "comprehension",
                 ast.GeneratorExp: "comprehension", ast.List: "list", ast.Tuple: "tuple", ast.Dict: "dict",
                 ast.Set: "set", ast.NamedExpr: "assignment ':='", ast.JoinedStr: "f-string",
                 ast.Starred: "starred expression", ast.Slice: "slice"}
        what = names.get(type(node), f"'{type(node).__name__}' expression")
        if isinstance(node, ast.Attribute):
            what = f"attribute access '.{node.attr}'"
        self.fail(node, what)


class Expr:
    """A compiled formula: call it with values of its variables (scalars or broadcastable arrays).

    ``expr(t=0.1)`` or ``expr(0.1)`` (positional in the order of ``variables``) returns a float
    for scalar inputs, else a float64 array of the inputs' broadcast shape. Only the variables the
    formula uses (``names``) must be given."""

    def __init__(self, source: str, variables: tuple[str, ...], fn, names: frozenset[str], constant: bool):
        self.source = source
        self.variables = variables
        self.names = names
        self.is_constant = constant
        self._fn = fn

    def __repr__(self) -> str:
        return f"Expr({self.source!r}, variables={self.variables})"

    def _env(self, args, values) -> dict:
        if len(args) > len(self.variables):
            raise TypeError(f"formula '{self.source}' takes at most {len(self.variables)} positional values "
                            f"({', '.join(self.variables)}), got {len(args)}")
        env = dict(zip(self.variables, args))
        for k, v in values.items():
            if k not in self.variables:
                raise TypeError(f"formula '{self.source}' has no variable '{k}' "
                                f"(variables: {', '.join(self.variables)})")
            if k in env:
                raise TypeError(f"formula '{self.source}': value of '{k}' given twice")
            env[k] = v
        missing = sorted(self.names - env.keys())
        if missing:
            raise TypeError(f"formula '{self.source}' needs a value for {', '.join(missing)}")
        return {k: np.asarray(v, dtype=np.float64) for k, v in env.items()}

    @staticmethod
    def _shaped(r, shape):
        if shape == ():
            return float(r)
        return np.array(np.broadcast_to(r, shape), dtype=np.float64)

    def __call__(self, *args, **values):
        env = self._env(args, values)
        shape = np.broadcast_shapes(*(np.shape(v) for v in env.values()))
        with np.errstate(all="ignore"):
            return self._shaped(self._fn(env), shape)

    def derivatives(self, var: str = "t", **values):
        """(f, df/dvar, d2f/dvar2) at the given values, exact to round-off (jets; module docstring)."""
        if var not in self.variables:
            raise TypeError(f"formula '{self.source}' has no variable '{var}'")
        env = self._env((), values)
        if var not in env:
            raise TypeError(f"formula '{self.source}': give a value for '{var}'")
        shape = np.broadcast_shapes(*(np.shape(v) for v in env.values()))
        x = env[var]
        env[var] = _Jet(x, np.ones_like(x), np.zeros_like(x))
        with np.errstate(all="ignore"):
            r = self._fn(env)
        r = _lift(r)
        return tuple(self._shaped(c, shape) for c in (r.v, r.d1, r.d2))


def compile_expr(source, variables: Iterable[str] = ("t",), what: str | None = None) -> Expr:
    """Parse, check and compile a formula once; ``what`` names it in errors (e.g. a dotted path).

    ``source`` is a string or a plain number (YAML reads ``0`` as an int). Raises ExprError, whose
    message names the offending token and lists what is allowed."""
    variables = tuple(variables)
    clash = [v for v in variables if v in FUNCTIONS or v in CONSTANTS]
    if clash:
        raise ValueError(f"variable names {clash} clash with formula functions or constants")
    label = f"{what}: " if what else "formula "
    if isinstance(source, (int, float)) and not isinstance(source, bool):
        source = repr(float(source))
    if not isinstance(source, str):
        raise ExprError(f"{label}expected a formula string or a number, got {type(source).__name__} {source!r}")
    src = source.strip()
    if not src:
        raise ExprError(f"{label}empty formula; {allowed_summary(variables)}", "")
    if len(src) > MAX_LENGTH:
        raise ExprError(f"{label}formula of {len(src)} characters is longer than {MAX_LENGTH}", None)
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError as exc:
        col = f" at column {exc.offset}" if exc.offset else ""
        raise ExprError(f"{label}{_quote(src)}: syntax error{col} ({exc.msg}); {allowed_summary(variables)}",
                        exc.text) from None
    except (RecursionError, MemoryError, ValueError) as exc:  # ValueError: null bytes
        raise ExprError(f"{label}{_quote(src)}: cannot be parsed ({type(exc).__name__})", None) from None
    comp = _Compiler(src, frozenset(variables), label)
    try:
        fn, constant = comp.visit(tree.body)
    except RecursionError:
        raise ExprError(f"{label}formula nested too deeply", None) from None
    return Expr(src, variables, fn, frozenset(comp.used), constant)


def derivatives(f, t, dt: float | None = None):
    """(f(t), f'(t), f''(t)) of a function of time.

    An ``Expr`` (in ``t``) gives exact derivatives (jets, module docstring) and ``dt`` is ignored.
    Any other callable f(t) uses central differences with step dt:

        f'  ~ (f(t+dt) - f(t-dt)) / (2 dt)           error dt^2 f'''/6   + round-off ~ eps |f| / dt
        f'' ~ (f(t+dt) - 2 f(t) + f(t-dt)) / dt^2    error dt^2 f''''/12 + round-off ~ 4 eps |f| / dt^2

    so for a law of time scale T a step dt ~ 1e-3 T keeps both errors near 1e-6 relative (round-off
    in f'' grows as dt shrinks: do not go below ~1e-4 T)."""
    if isinstance(f, Expr):
        return f.derivatives("t", t=t)
    if dt is None or not dt > 0:
        raise ValueError("derivatives of a plain callable need a step dt > 0")
    fm, f0, fp = f(t - dt), f(t), f(t + dt)
    return f0, (fp - fm) / (2.0 * dt), (fp - 2.0 * f0 + fm) / (dt * dt)
