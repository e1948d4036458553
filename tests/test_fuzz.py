"""Property-based tests (hypothesis): fuzzed inputs give a result or a one-line named refusal.

* the safe reader on arbitrary text: an expression or ExpressionError, nothing else; on
  generated arithmetic: the value Python's float arithmetic gives (the independent source);
* mutated specs (deleted lines, truncation, wrong types, unknown symbols, unbalanced units,
  unicode, empty files): a Spec or one SpecError line 'file: key: problem';
* CLI values for --set (NaN, inf, negative, huge, empty, malformed): exit 0 or exit 2 with one
  line, never a traceback;
* random section points and parameters (within the admissible ranges) for every model's map:
  an image or a named outcome listed in docs/errors.md, never an exception, never a hang.

Examples are derandomized (the same in every CI run); about 2300 in all; `--full` derives
40 loadable mutated specs instead of 3.
"""
from __future__ import annotations

import contextlib
import io
import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import ROOT, model

from climb.modelgen.safe_expr import ExpressionError, parse_expression
from climb.modelgen.spec import SpecError, load_spec

_BASE = settings(derandomize=True, database=None, deadline=None, print_blob=False,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])


def fuzz(n):
    return settings(_BASE, max_examples=n)


SPECS = {name: (ROOT / "modelgen" / "specs" / f"{name}.toml").read_text()
         for name in ("dsac", "parkourbot", "slip_hopper", "dtar")}
EXPR_CHARS = "abAB01239.e+-*/()^_, []'\"{}:;=<>!@#$%&|~`\\ \t\nsincoqrtxpl" + "θλ√∞é中\u200b"


# -- the reader ---------------------------------------------------------------------------------
@fuzz(1200)
@given(st.one_of(st.text(max_size=120), st.text(alphabet=EXPR_CHARS, max_size=120)))
def test_reader_gives_an_expression_or_one_line_refusal(text):
    import sympy as sp
    a, b = sp.symbols("a b", real=True)
    try:
        out = parse_expression(text, {"a": a, "b": b})
    except ExpressionError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert isinstance(out, sp.Basic)
    assert out.free_symbols <= {a, b}


def _arith():
    """(text, float value) pairs of random arithmetic in a = 0.7, b = -1.3."""
    leaf = st.one_of(
        st.integers(0, 50).map(lambda i: (str(i), float(i))),
        st.floats(0.01, 100, allow_nan=False).map(lambda f: (repr(f), f)),
        st.sampled_from([("a", 0.7), ("b", -1.3), ("pi", math.pi)]))

    def grow(children):
        def binop(t):
            (x, vx), op, (y, vy) = t
            if op == "/":
                assume(abs(vy) > 1e-2)
                return f"({x})/({y})", vx / vy
            return f"({x}){op}({y})", {"+": vx + vy, "-": vx - vy, "*": vx * vy}[op]

        def power(t):
            (x, vx), k = t
            return f"({x})**{k}", vx ** k

        def call(t):
            fn, (x, vx) = t
            if fn == "sqrt":
                return f"sqrt(Abs({x}))", math.sqrt(abs(vx))
            if fn == "atan2":
                return f"atan2({x}, a)", math.atan2(vx, 0.7)
            return f"{fn}({x})", getattr(math, fn)(vx)
        return st.one_of(
            st.tuples(children, st.sampled_from("+-*/"), children).map(binop),
            st.tuples(children, st.integers(0, 3)).map(power),
            st.tuples(st.sampled_from(["sin", "cos", "atan", "sqrt", "atan2"]), children).map(call),
            children.map(lambda c: (f"-({c[0]})", -c[1])))
    return st.recursive(leaf, grow, max_leaves=12)


@fuzz(300)
@given(_arith())
def test_reader_value_matches_python_float_arithmetic(pair):
    import sympy as sp
    text, value = pair
    assume(math.isfinite(value) and abs(value) < 1e12)
    a, b = sp.symbols("a b", real=True)
    e = parse_expression(text, {"a": a, "b": b})
    got = complex(sp.N(e.subs({a: sp.Float("0.7"), b: sp.Float("-1.3")}), 30))
    assert abs(got.imag) <= 1e-12 * max(1.0, abs(value))
    assert got.real == pytest.approx(value, rel=1e-9, abs=1e-9)


# -- mutated specs ----------------------------------------------------------------------------------
_VALUES = st.sampled_from(['1', '-1', 'true', '[]', '{}', '"x"', '1.5', '"zz"', '""', '"kg*m"', 'nan', 'inf',
                           '"9**9**9**9"', '"__import__(\'os\')"', '[1, 2, 3]', '{ a = 1 }', '"θ + λ"'])


@st.composite
def mutated_spec(draw):
    name = draw(st.sampled_from(sorted(SPECS)))
    text = SPECS[name]
    lines = text.split("\n")
    op = draw(st.sampled_from(["delete_line", "truncate", "replace_string", "replace_value", "unknown_symbol",
                               "unit", "unicode", "empty", "duplicate_line"]))
    if op == "empty":
        return name, op, draw(st.sampled_from(["", "\n", "# only a comment\n", "\ufeff"]))
    if op == "truncate":
        return name, op, text[:draw(st.integers(0, len(text)))]
    i = draw(st.integers(0, len(lines) - 1))
    line = lines[i]
    if op == "delete_line":
        del lines[i]
    elif op == "duplicate_line":
        lines.insert(i, line)
    elif op == "replace_string":
        spans = [m.span(1) for m in re.finditer(r'"([^"\\]*)"', line)]
        assume(spans)
        a, b = draw(st.sampled_from(spans))
        new = draw(st.text(alphabet=EXPR_CHARS.replace('"', "").replace("\\", "").replace("\n", ""), max_size=30))
        lines[i] = line[:a] + new + line[b:]
    elif op == "replace_value":
        spans = [m.span(1) for m in re.finditer(r'=\s*("[^"\\]*"|[-+0-9.e]+|\[[^\]]*\])', line)]
        assume(spans)
        a, b = draw(st.sampled_from(spans))
        lines[i] = line[:a] + draw(_VALUES) + line[b:]
    elif op == "unknown_symbol":
        spans = [m.end(1) for m in re.finditer(r'"([^"\\]+)"', line)]
        assume(spans)
        a = draw(st.sampled_from(spans))
        lines[i] = line[:a] + draw(st.sampled_from([" + zz", "*qq", " + m1*kg", "+ 1/0", " + x_dot_dot"])) + line[a:]
    elif op == "unit":
        assume('unit = "' in line)
        lines[i] = re.sub(r'unit = "[^"]*"', f'unit = "{draw(st.sampled_from(["kg", "m/s", "N*m", "furlong", "s^-1", "kg^0.5", "", "1"]))}"', line)
    elif op == "unicode":
        lines.insert(i, draw(st.text(max_size=40)))
    return name, op, "\n".join(lines)


@fuzz(250)
@given(mutated_spec())
def test_mutated_spec_is_a_spec_or_one_spec_error_line(tmp_path_factory, case):
    name, op, text = case
    path = tmp_path_factory.mktemp("mut") / f"{name}.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass") if isinstance(text, str) else None
    try:
        spec = load_spec(path)
    except SpecError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith(f"{path.name}: "), (op, msg)
        return
    assert spec.name


# -- CLI values -----------------------------------------------------------------------------------
def _run(argv):
    from climb.cli import main
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
    return rc, so.getvalue(), se.getvalue()


_NAMES = st.sampled_from(["m1", "I1", "A", "omega", "Omega", "mu", "g", "d_wall", "nosuch", "", "I1 ", "A=1"])
_VALUES_CLI = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["nan", "-inf", "inf", "1e400", "-1e400", "", " ", "30deg", "-30deg", "1e-400", "0x10",
                     "1_000", "--1", "1,5", "deg", "nandeg", "infdeg", "1e308deg", "=", "1=2"]),
    st.text(max_size=12))


@fuzz(300)
@given(_NAMES, _VALUES_CLI, st.booleans())
def test_cli_set_values_exit_0_or_one_line_2(name, value, with_equals):
    item = f"{name}={value}" if with_equals else f"{name}{value}"
    assume("\x00" not in item)
    rc, so, se = _run(["params", "dsac", "--set", item, "--json"])
    assert rc in (0, 2), (rc, se)
    assert "Traceback" not in se
    if rc == 2:
        lines = [ln for ln in se.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("climb: error:"), se
    else:
        import json
        obj = json.loads(so)
        # finite, or "inf" for a friction coefficient (its range admits it: the no-slip pin); JSON has no inf
        assert all(v["value"] == "inf" and k == "mu_wall" if isinstance(v["value"], str) else math.isfinite(v["value"])
                   for k, v in obj["parameters"].items())


# -- random section points and parameters for every model's map --------------------------------------
def _known_outcomes():
    from climb.errors_doc import outcomes
    return set(outcomes())


MAP_CASES = {"dsac": "release", "parkourbot": "touchdown", "slip_hopper": "apex"}


@st.composite
def map_case(draw, name):
    from climb.planner.sim.model import in_range
    m = model(name)
    p = m.default_params().copy()
    for i, pd in enumerate(m.desc["parameters"]):
        f = draw(st.floats(0.5, 2.0))
        v = p[i] * f if p[i] != 0 else draw(st.floats(-0.01, 0.01))
        if pd.get("range") and not in_range(v, pd["range"]):
            v = p[i]
        p[i] = v
    box = m.functions.get(f"section_{MAP_CASES[name]}_search_box")
    a, b = (np.array(v).ravel() for v in box(p))
    lo, hi = np.minimum(a, b), np.maximum(a, b)     # random parameters may invert the box
    w = hi - lo
    s = [draw(st.floats(float(a - 0.5 * d), float(b + 0.5 * d))) for a, b, d in zip(lo, hi, w)]
    return p, np.array(s)


@pytest.mark.parametrize("name", sorted(MAP_CASES))
def test_random_maps_give_an_image_or_a_named_outcome(name):
    from climb.planner.sim.batch import batch_map
    from climb.planner.sim.model import ModelError
    m = model(name)
    known = _known_outcomes()

    @fuzz(40)
    @given(map_case(name))
    def check(case):
        p, s = case
        try:
            res = batch_map(m, MAP_CASES[name], s[None, :], p)
        except ModelError as exc:     # a one-line refusal of the input (e.g. a mass matrix)
            assert "\n" not in str(exc)
            return
        out = res.outcomes[0]
        assert out in known, out
        if out == "completed":
            assert np.all(np.isfinite(res.images[0]))
        else:
            assert np.all(np.isnan(res.images[0]))
    check()


_GUESS_ITEM = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                        st.floats(0.5, 2.0).map(repr),
                        st.sampled_from(["", "x", "1e400", "-1", "0", "1,1", "nan", "1 2", "1;2"]))


@fuzz(40)
@given(_GUESS_ITEM)
def test_cli_guess_values_end_in_a_result_an_outcome_or_one_line(value):
    """simulate --guess with arbitrary values: exit 0, exit 4 (a named outcome) or exit 2, one line."""
    assume("\x00" not in value)
    rc, so, se = _run(["simulate", "slip_hopper", "--leaps", "1", "--guess", value, "--json"])
    assert rc in (0, 2, 4), (rc, se)
    assert "Traceback" not in se
    if rc != 0:
        lines = [ln for ln in se.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("climb: error:"), se
    if rc in (0, 4):
        import json
        obj = json.loads(so)
        assert obj["outcome"] in _known_outcomes()


def test_mutated_specs_that_load_also_derive_or_fail_in_one_line(tmp_path_factory, full):
    """The derivation after a successful load: files written, or one SpecError/NondimError line.
    (--full: 40 loadable mutants; default: 3, a derivation takes seconds.)"""
    from climb.modelgen.emit import write_spec
    from climb.modelgen.nondim import NondimError
    d = tmp_path_factory.mktemp("derive")
    derived = []

    @fuzz(400 if full else 30)
    @given(mutated_spec())
    def check(case):
        name, op, text = case
        if len(derived) >= (40 if full else 3):
            return
        path = d / f"{name}.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            load_spec(path)
        except SpecError:
            return
        try:
            written = write_spec(path, d / "out")
        except (SpecError, NondimError) as exc:
            assert "\n" not in str(exc) and str(exc).startswith(f"{path.name}: ")
            written = None
        derived.append((op, written))
    check()
    assert derived, "no mutant loaded"
