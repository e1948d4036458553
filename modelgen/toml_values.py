"""The checked reading of a spec's TOML values (modelgen.spec_reader): names, references, tables,
units and expressions (through the safe reader, never eval), each failure one SpecError line
naming the file and the key."""
from __future__ import annotations

from pathlib import Path

import sympy as sp

from . import units as U
from .safe_expr import ExpressionError, parse_expression
from .spec import _FUNCTIONS, SpecError


class Reader:
    """Helpers that turn raw TOML values into checked sympy objects."""

    def __init__(self, path: Path, raw: dict):
        self.path = path
        self.raw = raw
        self.dims: dict = {}
        self.symbols: dict = {}
        self.where = "(top level)"   # the key being read, for the safety net of load_spec

    def ref(self, key, value, valid, what, optional=False):
        """A name that refers to something the spec declares (a phase, reset, guard...)."""
        self.where = key
        if value is None and optional:
            return None
        if not isinstance(value, str) or value not in valid:
            shown = value if isinstance(value, str) else repr(value)
            self.fail(key, f"unknown {what} '{shown}' (valid: {', '.join(valid) or 'none'})")
        return value

    def name(self, key, value, optional=True):
        """An outcome or other identifier-like string."""
        self.where = key
        if value is None and optional:
            return None
        if not isinstance(value, str) or not value.isidentifier():
            self.fail(key, f"expected a name (letters, digits, _), got {value!r}")
        return value

    def fail(self, key, msg):
        raise SpecError(f"{self.path.name}: {key}: {msg}")

    def table(self, key, value, required=False):
        self.where = key
        if value is None:
            if required:
                self.fail(key, "missing section")
            return {}
        if not isinstance(value, dict):
            self.fail(key, f"expected a table, got {type(value).__name__}")
        return value

    def text(self, key, value, required=True):
        self.where = key
        if value is None and not required:
            return ""
        if not isinstance(value, str) or not value.strip():
            self.fail(key, "expected a non-empty string")
        return value

    def declare(self, key, name, dim):
        if not isinstance(name, str) or not name.isidentifier():
            self.fail(key, f"'{name}' is not a valid name")
        if name in _FUNCTIONS:
            self.fail(key, f"'{name}' is a reserved function name")
        if name in self.symbols:
            self.fail(key, f"duplicate name '{name}'")
        self.symbols[name] = sp.Symbol(name, real=True)
        self.dims[name] = dim

    def unit(self, key, text):
        self.where = key
        try:
            return U.parse_unit(self.text(key, text))
        except U.UnitError as exc:
            self.fail(key, str(exc))

    def expr(self, key, value, allowed=None, unit=None):
        self.where = key
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = repr(value)
        text = self.text(key, value)
        try:
            # never eval: the safe reader builds the expression from Python's ast
            out = parse_expression(text, self.symbols, new_symbol=sp.Symbol)
        except ExpressionError as exc:
            self.fail(key, str(exc))
        if not isinstance(out, sp.Expr):
            self.fail(key, f"'{text}' is not an expression")
        names = {s.name for s in out.free_symbols}
        pool = self.symbols if allowed is None else allowed
        unknown = sorted(n for n in names if n not in pool)
        if unknown:
            self.fail(key, f"unknown symbol {', '.join(unknown)} in '{text}'")
        out = out.subs({s: self.symbols[s.name] for s in out.free_symbols})
        if unit is not None and not out.is_zero:
            try:
                got = U.dimension_of(out, self.dims)
            except U.UnitError as exc:
                self.fail(key, str(exc))
            if got != unit:
                self.fail(key, f"'{text}' has units {U.format_dim(got)}, expected {U.format_dim(unit)}")
        return out

    def dim_of(self, key, expr):
        try:
            return U.dimension_of(expr, self.dims)
        except U.UnitError as exc:
            self.fail(key, str(exc))


def _d(t):
    from fractions import Fraction
    return tuple(Fraction(x) for x in t)
