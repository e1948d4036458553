"""The safe expression reader: text from a file or the command line -> SymPy, never eval.

Spec files, published-equation files and command-line values are data that users
exchange, so they are read by walking Python's `ast` of the text and building the
SymPy expression node by node. Accepted: numbers, names (declared ones, or any
identifier where the caller allows new symbols), + - * / ** and unary minus, calls of
a fixed table of functions, and (only where the caller allows) [a, b] vectors.
Everything else (attributes, subscripts, strings, lambdas, comprehensions, keyword
arguments, dunder names, ...) is refused with one line naming what was found.

Size is bounded before SymPy sees anything: the text length, the number of tree
nodes, the nesting depth, and numeric powers (`9**9**9**9` would otherwise hang).
"""
from __future__ import annotations

import ast
import math
from typing import Callable, Mapping

import sympy as sp

MAX_LENGTH = 4000        # characters of one expression
MAX_NODES = 2000         # ast nodes of one expression
MAX_DEPTH = 50           # nesting of the tree
MAX_EXPONENT = 100       # |numeric exponent| of a power
MAX_DIGITS = 400         # decimal digits of a number computed from numeric powers


class ExpressionError(ValueError):
    """An expression that the safe reader refuses; the message is one line."""


# name -> (sympy callable, allowed argument counts)
FUNCTIONS: dict = {
    "sin": (sp.sin, (1,)), "cos": (sp.cos, (1,)), "tan": (sp.tan, (1,)),
    "asin": (sp.asin, (1,)), "acos": (sp.acos, (1,)), "atan": (sp.atan, (1,)),
    "atan2": (sp.atan2, (2,)), "sqrt": (sp.sqrt, (1,)), "exp": (sp.exp, (1,)),
    "log": (sp.log, (1,)), "Abs": (sp.Abs, (1,)), "abs": (sp.Abs, (1,)),
}
CONSTANTS: dict = {"pi": sp.pi}

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}

# what a refused node is called in the message
_WHAT = {
    ast.Attribute: "attribute access", ast.Subscript: "subscript", ast.Lambda: "lambda",
    ast.ListComp: "comprehension", ast.SetComp: "comprehension", ast.DictComp: "comprehension",
    ast.GeneratorExp: "comprehension", ast.JoinedStr: "f-string", ast.Dict: "dict", ast.Set: "set",
    ast.Compare: "comparison", ast.BoolOp: "boolean operator", ast.IfExp: "conditional expression",
    ast.Starred: "starred argument", ast.NamedExpr: "assignment expression", ast.Await: "await",
    ast.Yield: "yield", ast.YieldFrom: "yield", ast.Slice: "slice",
}


def _shorten(text, n=60):
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[:n - 3] + "..."


def _number_literal(node, source):
    v = node.value
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        if isinstance(v, str):
            raise ExpressionError("strings are not allowed in an expression")
        raise ExpressionError(f"constant {_shorten(repr(v))} is not a real number")
    if isinstance(v, int):
        return sp.Integer(v)
    if not math.isfinite(v):
        raise ExpressionError(f"number {v!r} is not finite")
    # the literal's own digits (as sympy's parser reads them), not the binary float
    seg = ast.get_source_segment(source, node) if source is not None else None
    return sp.Float(seg if seg else repr(v))


def _magnitude(x):
    """|x| of a constant expression as a float (inf when it does not fit), or None."""
    try:
        v = complex(sp.N(x, 15))
    except (TypeError, ValueError, OverflowError):
        return None
    return abs(v)


def _check_power(base, exp):
    if not exp.is_number:
        return
    e = _magnitude(exp)
    if e is None or e > MAX_EXPONENT:
        raise ExpressionError(f"exponent {_shorten(exp)} is too large (|exponent| <= {MAX_EXPONENT})")
    if base.is_number:
        try:
            lg = abs(float(sp.N(sp.log(sp.Abs(base)), 15))) / math.log(10) if base != 0 else 0.0
        except (TypeError, ValueError, OverflowError):
            lg = math.inf
        if e * lg > MAX_DIGITS:
            raise ExpressionError(f"the number {_shorten(base)}**{_shorten(exp)} is too large "
                                  f"(more than {MAX_DIGITS} digits)")


class _Builder:
    def __init__(self, source, names, functions, constants, new_symbol, allow_lists, opaque=False):
        self.opaque = opaque     # check only: calls and vector arithmetic give placeholders
        self.source = source
        self.names = names
        self.functions = functions
        self.constants = constants
        self.new_symbol = new_symbol
        self.allow_lists = allow_lists

    def build(self, node, depth=0):
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression nested too deeply (more than {MAX_DEPTH} levels)")
        d = depth + 1
        if isinstance(node, ast.Expression):
            return self.build(node.body, d)
        if isinstance(node, ast.Constant):
            return _number_literal(node, self.source)
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -self.build(node.operand, d)
            if isinstance(node.op, ast.UAdd):
                return self.build(node.operand, d)
            raise ExpressionError(f"operator '{type(node.op).__name__}' is not allowed (use + - * / **)")
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                raise ExpressionError(f"operator '{type(node.op).__name__}' is not allowed (use + - * / **)")
            a, b = self.build(node.left, d), self.build(node.right, d)
            return self.binop(op, a, b)
        if isinstance(node, ast.Call):
            return self.call(node, d)
        if isinstance(node, (ast.List, ast.Tuple)) and self.allow_lists:
            return [self.build(e, d) for e in node.elts]
        what = _WHAT.get(type(node), "tuple or list" if isinstance(node, (ast.List, ast.Tuple)) else
                         type(node).__name__)
        raise ExpressionError(f"{what} is not allowed in an expression")

    def name(self, ident):
        if ident.startswith("__") or ident.endswith("__"):
            raise ExpressionError(f"name '{ident}' is not allowed")
        if ident in self.names:
            return self.names[ident]
        if ident in self.constants:
            return self.constants[ident]
        if ident in self.functions:
            raise ExpressionError(f"function '{ident}' used without arguments")
        if self.new_symbol is None:
            raise ExpressionError(f"unknown name '{ident}'")
        return self.new_symbol(ident)

    def binop(self, op, a, b):
        if self.opaque and (isinstance(a, list) or isinstance(b, list) or isinstance(a, sp.Dummy)
                            or isinstance(b, sp.Dummy)):
            return sp.Dummy()
        if isinstance(a, list) or isinstance(b, list):
            raise ExpressionError(f"'{op}' on a vector is not allowed")
        if op == "**":
            _check_power(a, b)
        try:
            if op == "+":
                return a + b
            if op == "-":
                return a - b
            if op == "*":
                return a * b
            if op == "/":
                return a / b
            return a ** b
        except Exception as exc:  # noqa: BLE001 - sympy's errors on odd operands vary
            raise ExpressionError(f"cannot apply '{op}' ({type(exc).__name__})") from None

    def call(self, node, d):
        if not isinstance(node.func, ast.Name):
            raise ExpressionError(f"only calls of named functions are allowed "
                                  f"({', '.join(sorted(self.functions))})")
        fname = node.func.id
        if fname.startswith("__") or fname.endswith("__"):
            raise ExpressionError(f"name '{fname}' is not allowed")
        if fname not in self.functions:
            raise ExpressionError(f"unknown function '{fname}' (allowed: {', '.join(sorted(self.functions))})")
        if node.keywords:
            raise ExpressionError(f"keyword arguments are not allowed in {fname}()")
        fn, arities = self.functions[fname]
        if len(node.args) not in arities:
            want = " or ".join(str(a) for a in arities)
            raise ExpressionError(f"{fname}() takes {want} argument(s), got {len(node.args)}")
        args = [self.build(a, d) for a in node.args]
        if self.opaque:
            return sp.Dummy()
        try:
            return fn(*args)
        except ExpressionError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise ExpressionError(f"cannot evaluate {fname}() ({type(exc).__name__})") from None


def parse_expression(text, names: Mapping | None = None, *, functions: Mapping | None = None,
                     constants: Mapping | None = None, new_symbol: Callable | None = None,
                     allow_lists: bool = False, caret_is_power: bool = False, check_only: bool = False):
    """Text -> SymPy expression (or, with allow_lists, a list for '[a, b]').

    names: identifier -> SymPy object for the names the file declares. An identifier
    outside names, constants and functions is an error unless new_symbol(name) makes one.
    Raises ExpressionError (one line) on anything the grammar does not accept.
    check_only: apply every rule of the grammar without giving the calls their meaning
    (for checking a whole file before the names of its vectors are known); returns None.
    """
    if isinstance(text, bool):
        raise ExpressionError(f"expected an expression, got {text!r}")
    if isinstance(text, int):
        return sp.Integer(text)
    if isinstance(text, float):
        if not math.isfinite(text):
            raise ExpressionError(f"number {text!r} is not finite")
        return sp.Float(repr(text))
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    src = text.strip()
    if not src:
        raise ExpressionError("empty expression")
    if len(src) > MAX_LENGTH:
        raise ExpressionError(f"expression too long ({len(src)} characters, at most {MAX_LENGTH})")
    if caret_is_power:
        src = src.replace("^", "**")
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"cannot parse expression '{_shorten(text)}' (SyntaxError: {exc.msg})") from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ExpressionError(f"cannot parse expression '{_shorten(text)}' ({type(exc).__name__})") from None
    count = 0
    for node in ast.walk(tree):
        count += 1
        if count > MAX_NODES:
            raise ExpressionError(f"expression too large (more than {MAX_NODES} terms)")
        # name the dangerous constructs first, wherever they sit in the tree
        if isinstance(node, ast.Attribute):
            raise ExpressionError(f"attribute access '.{_shorten(node.attr, 30)}' is not allowed in an expression")
        if isinstance(node, ast.Name) and (node.id.startswith("__") or node.id.endswith("__")):
            raise ExpressionError(f"name '{_shorten(node.id, 30)}' is not allowed")
        if type(node) in _WHAT:
            raise ExpressionError(f"{_WHAT[type(node)]} is not allowed in an expression")
    b = _Builder(src, dict(names or {}), dict(FUNCTIONS if functions is None else functions),
                 dict(CONSTANTS if constants is None else constants),
                 sp.Symbol if check_only else new_symbol, allow_lists, opaque=check_only)
    try:
        out = b.build(tree)
        return None if check_only else out
    except RecursionError:
        raise ExpressionError("expression nested too deeply") from None


def evaluate_numeric(text, values: Mapping, functions: Mapping):
    """Evaluate text with numeric values (floats, numpy arrays or matrices), never eval.

    The same grammar as parse_expression, checked the same way; names must be in
    values, calls in functions (name -> (callable, arities)). For the published
    matrix formulas (Eq 2.6) evaluated with the model's M, h, A.
    """
    parse_expression(text, functions=functions, check_only=True)
    tree = ast.parse(text.strip(), mode="eval")
    ops = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
           ast.Div: lambda a, b: a / b, ast.Pow: lambda a, b: a ** b}

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id not in values:
                raise ExpressionError(f"unknown name '{node.id}' (bound: {', '.join(sorted(values))})")
            return values[node.id]
        if isinstance(node, ast.UnaryOp):
            v = ev(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp):
            return ops[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.Call):
            return functions[node.func.id][0](*[ev(a) for a in node.args])
        raise ExpressionError(f"{type(node).__name__} is not allowed in an expression")
    return ev(tree)
