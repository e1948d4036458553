"""Units and dimensional analysis for spec expressions.

A dimension is a vector of exponents of (mass, length, time). Radians are
dimensionless, as in the thesis's nondimensionalisation (Appendix A).
"""
from __future__ import annotations

from fractions import Fraction

import sympy as sp

from .safe_expr import ExpressionError, parse_expression

BASE = ("kg", "m", "s")

_kg, _m, _s = sp.symbols("kg m s", positive=True)
_NAMED = {
    "kg": _kg, "m": _m, "s": _s,
    "g_mass": _kg / 1000,
    "N": _kg * _m / _s**2,
    "J": _kg * _m**2 / _s**2,
    "W": _kg * _m**2 / _s**3,
    "rad": sp.Integer(1),
    "deg": sp.Integer(1),
    "1": sp.Integer(1),
}


class UnitError(ValueError):
    """A unit string that cannot be read, or an expression whose units do not balance."""


Dim = tuple  # (Fraction mass, Fraction length, Fraction time)
DIMENSIONLESS: Dim = (Fraction(0), Fraction(0), Fraction(0))


def parse_unit(text: str) -> Dim:
    """'kg*m^2', 'N*s/m', 'rad/s', '1' -> exponents of (kg, m, s)."""
    if not isinstance(text, str) or not text.strip():
        raise UnitError(f"empty unit {text!r}")
    src = text.strip().replace("^", "**").replace(" ", "*")
    try:
        # unit strings come from files: the safe reader, no functions, never eval
        expr = parse_expression(src, {k: v for k, v in _NAMED.items() if k.isidentifier()},
                                functions={}, constants={}, new_symbol=sp.Symbol)
    except ExpressionError as exc:
        raise UnitError(f"cannot read unit {text!r} ({exc})") from None
    unknown = expr.free_symbols - {_kg, _m, _s}
    if unknown:
        raise UnitError(f"unknown unit {', '.join(sorted(map(str, unknown)))} in {text!r}")
    powers = sp.Mul.make_args(sp.powsimp(expr))
    dims = [Fraction(0)] * 3
    for factor in powers:
        base, exp = factor.as_base_exp()
        if base.is_Number:
            continue  # numeric prefactors (g_mass) do not change the dimension
        if base not in (_kg, _m, _s) or not exp.is_Rational:
            raise UnitError(f"cannot read unit {text!r}")
        dims[(_kg, _m, _s).index(base)] += Fraction(int(exp.p), int(exp.q))
    return tuple(dims)


def format_dim(dim: Dim) -> str:
    parts = []
    for name, exp in zip(BASE, dim):
        if exp == 0:
            continue
        parts.append(name if exp == 1 else f"{name}^{exp}")
    return "*".join(parts) if parts else "1"


def _add(a: Dim, b: Dim) -> Dim:
    return tuple(x + y for x, y in zip(a, b))


def _scale(a: Dim, k: Fraction) -> Dim:
    return tuple(x * k for x in a)


def dimension_of(expr: sp.Expr, dims: dict) -> Dim:
    """Dimension of a sympy expression given the dimension of each free symbol.

    Raises UnitError naming the offending sub-expression when a sum mixes
    dimensions or a transcendental function gets a dimensional argument.
    """
    if expr.is_Number or expr in (sp.pi, sp.E):
        return DIMENSIONLESS
    if expr.is_Symbol:
        if expr.name not in dims:
            raise UnitError(f"symbol {expr.name} has no unit")
        return dims[expr.name]
    if expr.is_Add:
        terms = [t for t in expr.args if not t.is_zero]
        first = dimension_of(terms[0], dims)
        for term in terms[1:]:
            d = dimension_of(term, dims)
            if d != first:
                raise UnitError(
                    f"units do not balance in '{expr}': '{terms[0]}' is {format_dim(first)} "
                    f"but '{term}' is {format_dim(d)}")
        return first
    if expr.is_Mul:
        out = DIMENSIONLESS
        for factor in expr.args:
            out = _add(out, dimension_of(factor, dims))
        return out
    if expr.is_Pow:
        base, exp = expr.args
        if dimension_of(exp, dims) != DIMENSIONLESS:
            raise UnitError(f"exponent of '{expr}' must be dimensionless")
        bdim = dimension_of(base, dims)
        if bdim == DIMENSIONLESS:
            return DIMENSIONLESS
        if not exp.is_Rational:
            raise UnitError(f"dimensional base raised to a non-rational power in '{expr}'")
        return _scale(bdim, Fraction(int(exp.p), int(exp.q)))
    if isinstance(expr, (sp.Abs, sp.sign)) or expr.func.__name__ in ("Max", "Min"):
        ds = {dimension_of(a, dims) for a in expr.args}
        if len(ds) != 1:
            raise UnitError(f"units do not balance in '{expr}'")
        return DIMENSIONLESS if isinstance(expr, sp.sign) else ds.pop()
    if isinstance(expr, sp.atan2):
        a, b = (dimension_of(arg, dims) for arg in expr.args)
        if a != b:
            raise UnitError(f"atan2 arguments of '{expr}' differ in units")
        return DIMENSIONLESS
    if isinstance(expr, sp.Function):
        for arg in expr.args:
            d = dimension_of(arg, dims)
            if d != DIMENSIONLESS:
                raise UnitError(f"argument of {expr.func.__name__} in '{expr}' has units {format_dim(d)}")
        return DIMENSIONLESS
    raise UnitError(f"cannot determine the units of '{expr}'")


def dimension_matrix(dims: list) -> sp.Matrix:
    """3 x n matrix of exponents, rows (mass, length, time)."""
    return sp.Matrix([[sp.Rational(d[i].numerator, d[i].denominator) for d in dims] for i in range(3)])


def buckingham_count(dims: list) -> int:
    """Number of independent dimensionless groups of n quantities (Buckingham pi)."""
    return len(dims) - dimension_matrix(dims).rank()
