"""Comparison of a printed and a derived expression: canonical forms and numeric values.

``is_zero_symbolic`` tests a difference on a canonical form (sin/cos polynomial, angle sums
expanded); where that is inconclusive, ``evaluate`` (a memoised tree walk, ``_tree_eval``)
gives values at sample points and ``close`` compares them to a relative tolerance. ``nice``,
``sstr`` and ``fmt_num`` write expressions and numbers for the report.
"""
from __future__ import annotations

import numpy as np
import sympy as sp
from sympy.simplify.fu import TR10, TR10i

from .printed import AuditError

REL_TOL = 1e-10   # relative tolerance of a numeric equality


def canon(e):
    """Expanded polynomial form in sin/cos with angle sums expanded (for zero tests)."""
    e = sp.expand(TR10(sp.expand(e)))
    for f in sorted(e.atoms(sp.cos), key=sp.default_sort_key):
        e = e.subs(sp.cos(f.args[0]) ** 2, 1 - sp.sin(f.args[0]) ** 2)
    return sp.expand(e)


def is_zero_symbolic(e):
    """Whether e is zero by its canonical numerator; False where that cannot tell."""
    try:
        e = sp.together(sp.sympify(e, strict=True))
        num, _den = sp.fraction(e)
        return canon(num) == 0
    except Exception:  # noqa: BLE001 - simplification is best effort
        return False


def nice(e):
    """Readable form of a derived expression (angle sums recombined)."""
    if isinstance(e, sp.MatrixBase):
        return e.applyfunc(nice)
    try:
        num, den = sp.fraction(sp.cancel(sp.together(e)))
        if den == 1:
            return sp.factor_terms(TR10i(sp.expand(num)))
        return sp.factor_terms(TR10i(sp.expand(num))) / sp.factor_terms(TR10i(sp.expand(den)))
    except Exception:  # noqa: BLE001
        return e


def sstr(e):
    """An expression (a Matrix as '[a, b]') as text in a fixed term order."""
    if isinstance(e, sp.MatrixBase):
        return "[" + ", ".join(sstr(x) for x in e) + "]"
    return sp.sstr(e, order="lex")


def evaluate(expr, pts):
    """Evaluate an expression (or a callable of a dict env) at the sample points."""
    n = len(next(iter(pts.values()))) if pts else 1
    if callable(expr) and not isinstance(expr, sp.Basic):
        vals = []
        for i in range(n):
            env = {k: v[i] for k, v in pts.items()}
            try:
                r = expr(env)
            except (ValueError, ZeroDivisionError, OverflowError):
                r = None
            vals.append(np.nan if r is None else float(r))
        return np.array(vals, dtype=complex)
    expr = sp.sympify(expr, strict=True)
    missing = sorted(s.name for s in expr.free_symbols if s.name not in pts)
    if missing:
        raise AuditError(f"no values for {', '.join(missing)}")
    with np.errstate(all="ignore"):
        v = _tree_eval(expr, pts, {})
    return np.broadcast_to(np.asarray(v, dtype=complex), (n,)).copy()


# numpy functions of the sympy ones a printed expression may hold (_tree_eval)
_NP_FUNCS = {
    sp.sin: np.sin, sp.cos: np.cos, sp.tan: np.tan, sp.asin: np.arcsin, sp.acos: np.arccos,
    sp.atan: np.arctan, sp.exp: np.exp, sp.log: np.log, sp.Abs: np.abs,
    sp.sec: lambda x: 1 / np.cos(x), sp.csc: lambda x: 1 / np.sin(x), sp.cot: lambda x: 1 / np.tan(x),
}


def _tree_eval(e, pts, cache):
    """Numeric value of a sympy tree at the points (complex numpy arrays), memoised."""
    hit = cache.get(e)
    if hit is not None:
        return hit
    if e.is_Symbol:
        v = pts[e.name].astype(complex)
    elif e.is_Number or e.is_NumberSymbol:
        v = complex(e)
    elif e.is_Add:
        v = 0
        for a in e.args:
            v = v + _tree_eval(a, pts, cache)
    elif e.is_Mul:
        v = 1
        for a in e.args:
            v = v * _tree_eval(a, pts, cache)
    elif e.is_Pow:
        b = _tree_eval(e.args[0], pts, cache)
        x = e.args[1]
        if x.is_Integer:
            k = int(x)
            v = b ** k if k >= 0 else 1 / (b ** (-k))
        elif x == sp.S.Half:
            v = np.sqrt(b)
        else:
            v = b ** _tree_eval(x, pts, cache)
    elif isinstance(e, sp.atan2):
        y, x = (np.real(_tree_eval(a, pts, cache)) for a in e.args)
        v = np.arctan2(y, x).astype(complex)
    elif e.func in _NP_FUNCS:
        v = _NP_FUNCS[e.func](_tree_eval(e.args[0], pts, cache))
    else:
        f = sp.lambdify(sorted(e.free_symbols, key=lambda s: s.name), e, "numpy")
        v = f(*[pts[s.name].astype(complex) for s in sorted(e.free_symbols, key=lambda s: s.name)])
    cache[e] = v
    return v


def close(a, b, tol=REL_TOL):
    """Elementwise: both finite and equal to tol relative (or 1e-14 absolute)."""
    a, b = np.asarray(a, dtype=complex), np.asarray(b, dtype=complex)
    scale = np.maximum(np.maximum(abs(a), abs(b)), 1e-300)
    ok = np.isfinite(a) & np.isfinite(b) & ((abs(a - b) <= tol * scale) | (abs(a - b) <= 1e-14))
    return ok


def fmt_num(z):
    """A value as the report writes it (10 significant digits; 'nan' when not finite)."""
    z = complex(z)
    if not np.isfinite(z):
        return "nan"
    if abs(z.imag) > 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.10g}{z.imag:+.10g}j"
    return f"{z.real:.10g}"


class _Evaluator:
    """Values of expressions at fixed points, with the scalar binds substituted."""

    def __init__(self, pts, binds):
        self.pts = pts
        self.binds = binds
        self.cache = {}
        self.tree = {}

    def __call__(self, e):
        e = sp.sympify(e, strict=True)
        if e not in self.cache:
            x = e.xreplace(self.binds) if self.binds else e
            missing = sorted(s.name for s in x.free_symbols if s.name not in self.pts)
            if missing:
                raise AuditError(f"no values for {', '.join(missing)}")
            n = len(next(iter(self.pts.values()))) if self.pts else 1
            with np.errstate(all="ignore"):
                v = _tree_eval(x, self.pts, self.tree)
            self.cache[e] = np.broadcast_to(np.asarray(v, dtype=complex), (n,)).copy()
        return self.cache[e]
