"""Reading a published-equations file: the file as a whole, and each printed expression in it.

``load_published`` reads the TOML and refuses the whole file if one expression breaks the
grammar (``check_published_expressions``); ``parse`` turns one printed expression into SymPy
through the safe reader (never eval). ``AuditError`` is the one error of the audit.
"""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

import sympy as sp

from ..safe_expr import FUNCTIONS, ExpressionError, parse_expression

PUBLISHED_DIR = Path(__file__).resolve().parent.parent / "published"


def S(name):
    """The symbol of a printed name: every quantity of the audit is real."""
    return sp.Symbol(name, real=True)


def _cross(a, b):
    """z-component of the planar cross product of two 2-vectors."""
    a, b = sp.Matrix(a), sp.Matrix(b)
    return a[0] * b[1] - a[1] * b[0]


def _matrix(rows):
    return sp.Matrix(rows)


def _rational(p, q):
    if not (getattr(p, "is_Integer", False) and getattr(q, "is_Integer", False)):
        raise ExpressionError("Rational() takes two integers")
    return sp.Rational(p, q)


# the functions a published-equations file may call (the safe reader's table: name -> (fn, arities))
_FUNCS = {
    **FUNCTIONS,
    "sec": (sp.sec, (1,)), "csc": (sp.csc, (1,)), "cot": (sp.cot, (1,)),
    "Matrix": (_matrix, (1,)), "cross": (_cross, (2,)), "Rational": (_rational, (2,)), "Eq": (sp.Eq, (2,)),
}

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class AuditError(ValueError):
    """A published-equations file that cannot be read or audited; the message is one line."""


def parse(text, where="", extra=None):
    """A printed expression (SymPy syntax; '[a, b]' is a vector) -> sympy object.

    Every identifier that is not a known function is a real Symbol, so paper names
    such as gamma, beta, E or Omega stay symbols.
    """
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return sp.nsimplify(text) if isinstance(text, int) else sp.Float(text)
    if not isinstance(text, str):
        raise AuditError(f"{where}: expected an expression string, got {text!r}")
    try:
        # never eval: the safe reader builds the expression from Python's ast
        e = parse_expression(text, dict(extra or {}), functions=_FUNCS, new_symbol=S, allow_lists=True,
                             caret_is_power=True)
    except ExpressionError as exc:
        raise AuditError(f"{where}: {exc}") from None
    if isinstance(e, list):
        try:
            return sp.Matrix(e)
        except Exception as exc:  # noqa: BLE001 - ragged or nested lists
            raise AuditError(f"{where}: cannot read {text!r} as a vector ({type(exc).__name__})") from None
    return e


def _split_top(s):
    """The comma-separated parts of a bracket's inside, at bracket depth 0."""
    parts, depth, cur = [], 0, ""
    for ch in s:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return [p for p in (q.strip() for q in parts) if p]


def _build_subs(raw_map, where):
    """A file's substitution table (name -> printed expression) -> {Symbol: expression}."""
    return {S(k): parse(v, f"{where}: {k}") for k, v in sorted((raw_map or {}).items())}


def load_published(path):
    """The TOML document of a published-equations file, every expression in it checked."""
    path = Path(path)
    if not path.exists():
        raise AuditError(f"{path}: no such published-equations file")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise AuditError(f"{path.name}: not valid TOML ({str(exc).splitlines()[0]})") from None
    check_published_expressions(doc, path.name)
    return doc


def _expression_fields(doc):
    """(key, text) of every expression a published-equations file holds."""
    def table(v):
        return v if isinstance(v, dict) else {}
    for k, v in table(doc.get("symbols")).items():
        yield f"symbols.{k}", v
    for cname, c in table(doc.get("conventions")).items():
        for k, v in table(table(c).get("subs")).items():
            yield f"conventions.{cname}.subs.{k}", v
    items = doc.get("items", [])
    for i, it in enumerate(items if isinstance(items, list) else []):
        it = table(it)
        if "printed" in it:
            yield f"items[{i}].printed", it["printed"]
        for sub in ("symbols", "define"):
            for k, v in table(it.get(sub)).items():
                yield f"items[{i}].{sub}.{k}", v
        t = table(it.get("table"))
        if "formula" in t:
            yield f"items[{i}].table.formula", t["formula"]


# functions only the numeric matrix items use (evaluated by Auditor._run_numeric, equations.py)
_NUMERIC_ONLY = {"inv": (None, (1,)), "transpose": (None, (1,))}


def check_published_expressions(doc, filename):
    """Refuse the whole file, before anything is audited, if one expression breaks the grammar."""
    for key, text in _expression_fields(doc):
        if isinstance(text, (int, float)) and not isinstance(text, bool):
            continue
        try:
            parse_expression(text, functions={**_FUNCS, **_NUMERIC_ONLY}, allow_lists=True, caret_is_power=True, check_only=True)
        except ExpressionError as exc:
            raise AuditError(f"{filename}: {key}: {exc}") from None
