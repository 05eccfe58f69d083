"""The safe formula evaluator (parsph.expr): valid formulas agree with Python's math on a grid,
everything outside the whitelist is rejected with a message that names it, resource guards hold,
nothing reaches eval/exec/compile, and the jet derivatives are exact."""
import ast
import builtins
import math
import time

import numpy as np
import pytest

from parsph.expr import ExprError, compile_expr, derivatives

T = np.linspace(0.05, 0.95, 37)  # inside every function's domain below

VALID = [
    ("1 + 2*t - t**2/3", lambda t: 1 + 2 * t - t ** 2 / 3),
    ("-t + +t - (-(t))", lambda t: -t + t + t),
    ("sin(t) + cos(2*t) - tan(t/2)", lambda t: math.sin(t) + math.cos(2 * t) - math.tan(t / 2)),
    ("asin(t) + acos(t) + atan(3*t)", lambda t: math.asin(t) + math.acos(t) + math.atan(3 * t)),
    ("atan2(t - 0.5, 0.3)", lambda t: math.atan2(t - 0.5, 0.3)),
    ("sinh(t) * cosh(t) / tanh(t)", lambda t: math.sinh(t) * math.cosh(t) / math.tanh(t)),
    ("exp(-t) + log(t) + log10(t) + sqrt(t)", lambda t: math.exp(-t) + math.log(t) + math.log10(t) + math.sqrt(t)),
    ("abs(t - 0.5) + floor(10*t) + ceil(10*t)", lambda t: abs(t - 0.5) + math.floor(10 * t) + math.ceil(10 * t)),
    ("min(t, 0.5) + max(t, 0.2, 0.7)", lambda t: min(t, 0.5) + max(t, 0.2, 0.7)),
    ("pi * e * t", lambda t: math.pi * math.e * t),
    ("2**t + t**0.5 + t**-1", lambda t: 2 ** t + t ** 0.5 + t ** -1),
    ("2**3**0.5", lambda t: 2 ** 3 ** 0.5),  # right-associative like Python
    ("-285.115*t**3 + 72.305*t**2 + 0.1463*t", lambda t: -285.115 * t ** 3 + 72.305 * t ** 2 + 0.1463 * t),
    ("0 if t < 0.5 else 1", lambda t: 0.0 if t < 0.5 else 1.0),
    ("t if 0.2 < t <= 0.6 and not t > 0.5 or t == 0.95 else -t",
     lambda t: t if (0.2 < t <= 0.6 and not t > 0.5) or t == 0.95 else -t),
]


@pytest.mark.parametrize("src,ref", VALID, ids=[v[0] for v in VALID])
def test_valid_formulas_match_python_math_on_a_grid(src, ref):
    f = compile_expr(src)
    want = np.array([ref(float(t)) for t in T])
    np.testing.assert_allclose(f(T), want, rtol=1e-14, atol=1e-14)  # vectorised
    assert all(isinstance(f(t=float(t)), float) for t in T[:3])  # scalars give floats
    np.testing.assert_allclose([f(float(t)) for t in T], want, rtol=1e-14, atol=1e-14)


def test_space_variables_broadcast_and_calling_conventions():
    f = compile_expr("x + 2*y - z*t", variables=("t", "x", "y", "z"))
    x = np.linspace(0, 1, 5)
    np.testing.assert_allclose(f(t=2.0, x=x, y=1.0, z=0.5), x + 2.0 - 1.0)
    np.testing.assert_allclose(f(2.0, x, 1.0, 0.5), x + 1.0)
    g = compile_expr("3", variables=("x", "y"))
    assert g.is_constant and g() == 3.0
    assert g(x=x).shape == x.shape  # a constant initial field still fills the particle array
    assert compile_expr(0)(t=1.0) == 0.0  # YAML reads `0` as an int
    assert compile_expr("2*x", ("x", "y", "z")).names == {"x"}
    with pytest.raises(TypeError, match="needs a value for x"):
        compile_expr("2*x", ("x", "y"))(y=1.0)
    with pytest.raises(TypeError, match="no variable 'q'"):
        compile_expr("t")(t=1.0, q=2.0)


REJECTED = [
    ("__import__('os')", "__import__"),
    ("__import__('os').system('true')", "attribute access '.system'"),
    ("t.real", "attribute access '.real'"),
    ("(1).__class__", "'.__class__'"),
    ("x[0]", "subscript"),
    ("lambda: 1", "lambda"),
    ("[t for t in (1, 2)]", "comprehension"),
    ("sum(t for t in (1, 2))", "unknown function 'sum'"),
    ("foo + 1", "unknown name 'foo'"),
    ("x + 1", "unknown name 'x'"),  # x not in this caller's variable set
    ("open('/etc/passwd')", "unknown function 'open'"),
    ("t^2", "use ** for powers"),
    ("t % 2", "operator '%'"),
    ("'abc'", "string 'abc'"),
    ("True + t", "boolean True"),
    ("1j * t", "complex number"),
    ("sin", "function 'sin' used as a value"),
    ("t(2)", "calling the variable 't'"),
    ("sin(t, 2)", "sin() takes 1 argument"),
    ("min(t)", "min() takes at least 2"),
    ("sin(x=t)", "keyword argument 'x='"),
    ("sin(*t)", "starred"),
    ("(t := 2)", "assignment ':='"),
    ("t < 1", "comparison outside the test"),
    ("t and 1", "outside the test"),
    ("(1, 2)", "tuple"),
    ("t +", "syntax error"),
    ("", "empty formula"),
    ("1e999 * t", "not finite"),
]


@pytest.mark.parametrize("src,needle", REJECTED, ids=[r[0] or "empty" for r in REJECTED])
def test_rejects_everything_outside_the_whitelist_and_says_what(src, needle):
    with pytest.raises(ExprError) as info:
        compile_expr(src, variables=("t",))
    msg = str(info.value)
    assert needle in msg
    assert "allowed: numbers, variables (t)" in msg and "sin" in msg  # lists what is allowed
    assert isinstance(info.value, ValueError)


def test_error_names_the_path_given_by_the_caller():
    with pytest.raises(ExprError, match=r"^walls\.boxes\[0\]\.motion\.angle: 'sin\(tt\)': unknown name 'tt'"):
        compile_expr("sin(tt)", what="walls.boxes[0].motion.angle")


def test_huge_exponents_and_deep_nesting_cannot_hang():
    t0 = time.perf_counter()
    for src in ("10**10**10", "9**9**9**9", "2**(2**2000)"):
        with pytest.raises(ExprError, match="no finite value"):
            compile_expr(src)
    f = compile_expr("t**10**10 + 10**(10**10*t)")  # not constant: float power, overflows to inf
    assert math.isinf(f(2.0))
    with pytest.raises(ExprError):
        compile_expr("(" * 500 + "t" + ")" * 500)
    with pytest.raises(ExprError, match="nested deeper"):
        compile_expr("+".join(["t"] * 300))
    with pytest.raises(ExprError, match="longer than"):
        compile_expr("t+" * 3000 + "t")
    assert time.perf_counter() - t0 < 2.0


def test_never_uses_eval_exec_or_compile(monkeypatch):
    """Parsing to an AST (ast.parse: compile with PyCF_ONLY_AST) is the only use of the compiler."""
    real_compile = builtins.compile

    def banned(*a, **k):
        raise AssertionError("the evaluator must not call eval/exec")

    def ast_only(source, filename, mode, flags=0, *a, **k):
        if not flags & ast.PyCF_ONLY_AST:
            raise AssertionError("the evaluator must not compile code objects")
        return real_compile(source, filename, mode, flags, *a, **k)
    monkeypatch.setattr(builtins, "eval", banned)
    monkeypatch.setattr(builtins, "exec", banned)
    monkeypatch.setattr(builtins, "compile", ast_only)
    f = compile_expr("sin(t)**2 + (1 if t > 0 else 2)")
    assert f(0.3) == pytest.approx(math.sin(0.3) ** 2 + 1)
    f.derivatives(t=0.3)


def test_ieee_results_instead_of_exceptions_at_run_time():
    assert math.isnan(compile_expr("log(t)")(-1.0)) and compile_expr("1/t")(0.0) == math.inf
    assert math.isnan(compile_expr("t**0.5")(-8.0))  # never a complex number


def test_gate_polynomial_derivatives_are_exact():
    f = compile_expr("-285.115*t**3 + 72.305*t**2 + 0.1463*t")
    t = np.linspace(0.0, 0.15, 101)
    h, dh, ddh = f.derivatives(t=t)
    np.testing.assert_allclose(h, -285.115 * t ** 3 + 72.305 * t ** 2 + 0.1463 * t, rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(dh, -3 * 285.115 * t ** 2 + 2 * 72.305 * t + 0.1463, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(ddh, -6 * 285.115 * t + 2 * 72.305, rtol=1e-13, atol=1e-12)
    assert derivatives(f, 0.0) == (0.0, 0.1463, 2 * 72.305)


DIFFERENTIABLE = [
    ("sin(2*t)*exp(-t)", lambda t: (2 * math.cos(2 * t) - math.sin(2 * t)) * math.exp(-t),
     lambda t: (-3 * math.sin(2 * t) - 4 * math.cos(2 * t)) * math.exp(-t)),
    ("t**t", lambda t: t ** t * (math.log(t) + 1), lambda t: t ** t * ((math.log(t) + 1) ** 2 + 1 / t)),
    ("2**t", lambda t: math.log(2) * 2 ** t, lambda t: math.log(2) ** 2 * 2 ** t),
    ("1/(1 + t**2)", lambda t: -2 * t / (1 + t * t) ** 2, lambda t: (6 * t * t - 2) / (1 + t * t) ** 3),
    ("sqrt(1 + t**2)", lambda t: t / math.sqrt(1 + t * t), lambda t: (1 + t * t) ** -1.5),
    ("atan2(sin(t), 2 + cos(t))", None, None),
    ("tan(t) + tanh(t) + asin(t/2) + acos(t/3) + atan(t) + log10(t) + sinh(t) + cosh(t)", None, None),
    ("abs(t - 0.5)**3 + min(t, 1 - t)*max(t**2, 0.3)", None, None),
    ("sin(t) if t < 0.5 else 1 - t**3", None, None),
]


@pytest.mark.parametrize("src,d1,d2", DIFFERENTIABLE, ids=[d[0] for d in DIFFERENTIABLE])
def test_jet_derivatives_match_analytic_or_richardson_differences(src, d1, d2):
    f = compile_expr(src)
    t = np.array([0.13, 0.37, 0.61, 0.88])  # away from kinks and branch switches
    v, dv, ddv = f.derivatives(t=t)
    np.testing.assert_allclose(v, f(t), rtol=1e-15)
    if d1 is not None:
        np.testing.assert_allclose(dv, [d1(x) for x in t], rtol=1e-13)
        np.testing.assert_allclose(ddv, [d2(x) for x in t], rtol=1e-12)
    # Richardson-extrapolated central differences: error O(h^4)
    h = 1e-3
    _, a1, a2 = derivatives(f, t, h)   # plain-callable path is used via a lambda below
    _, b1, b2 = derivatives(lambda s: f(s), t, h)
    _, c1, c2 = derivatives(lambda s: f(s), t, h / 2)
    np.testing.assert_array_equal(a1, dv)  # an Expr ignores dt: exact
    np.testing.assert_allclose(dv, (4 * c1 - b1) / 3, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ddv, (4 * c2 - b2) / 3, rtol=1e-6, atol=1e-6)


def test_derivatives_hold_other_variables_fixed():
    f = compile_expr("x*sin(t) + y*t**2", ("t", "x", "y"))
    v, d1, d2 = f.derivatives("t", t=0.3, x=np.array([1.0, 2.0]), y=3.0)
    np.testing.assert_allclose(d1, [math.cos(0.3) + 1.8, 2 * math.cos(0.3) + 1.8])
    np.testing.assert_allclose(d2, [-math.sin(0.3) + 6, -2 * math.sin(0.3) + 6])
    c = compile_expr("5")
    assert c.derivatives(t=1.0) == (5.0, 0.0, 0.0)
