"""Translate sympy expressions into CasADi SX graphs (one shared node per subexpression)."""
from __future__ import annotations

import casadi as ca
import sympy as sp

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.asin: ca.asin, sp.acos: ca.acos,
    sp.atan: ca.atan, sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign,
    sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh,
}


class SympyToCasadi:
    def __init__(self, env: dict):
        """env: sympy Symbol -> casadi SX (scalar)."""
        self.env = dict(env)
        self.cache: dict = {}

    def __call__(self, expr):
        expr = sp.sympify(expr, strict=True)
        hit = self.cache.get(expr)
        if hit is not None:
            return hit
        out = self._convert(expr)
        self.cache[expr] = out
        return out

    def _convert(self, e):
        if e.is_Symbol:
            if e not in self.env:
                raise KeyError(f"no value bound for symbol {e}")
            return self.env[e]
        if e.is_Integer:
            return ca.SX(float(int(e)))
        if e.is_Rational:
            return ca.SX(float(e.p) / float(e.q))
        if e.is_Number:
            return ca.SX(float(e))
        if e is sp.pi:
            return ca.SX(float(sp.pi.evalf(20)))
        if e.is_Add:
            args = sorted(e.args, key=sp.default_sort_key)
            out = self(args[0])
            for a in args[1:]:
                out = out + self(a)
            return out
        if e.is_Mul:
            args = sorted(e.args, key=sp.default_sort_key)
            out = self(args[0])
            for a in args[1:]:
                out = out * self(a)
            return out
        if e.is_Pow:
            base, exp = e.args
            b = self(base)
            if exp.is_Integer:
                k = int(exp)
                if k == 2:
                    return b * b
                if k == -1:
                    return 1 / b
                if k == -2:
                    return 1 / (b * b)
                return ca.constpow(b, k)
            if exp == sp.Rational(1, 2):
                return ca.sqrt(b)
            if exp == sp.Rational(-1, 2):
                return 1 / ca.sqrt(b)
            return ca.power(b, self(exp))
        if isinstance(e, sp.atan2):
            return ca.atan2(self(e.args[0]), self(e.args[1]))
        if isinstance(e, (sp.Min, sp.Max)):
            fold = ca.fmin if isinstance(e, sp.Min) else ca.fmax
            args = sorted(e.args, key=sp.default_sort_key)
            out = self(args[0])
            for a in args[1:]:
                out = fold(out, self(a))
            return out
        f = _UNARY.get(e.func)
        if f is not None:
            return f(self(e.args[0]))
        raise NotImplementedError(f"cannot translate {e.func.__name__} to CasADi")

    def matrix(self, m):
        m = sp.Matrix(m)
        out = ca.SX(m.rows, m.cols)
        for i in range(m.rows):
            for j in range(m.cols):
                out[i, j] = self(m[i, j])
        return out
