"""Printed table cells: each is recomputed from the printed formula and the printed values.

``TableChecks.run_table`` (a part of ``Auditor``) checks a cell's printed number against the
value of its printed formula and of the model's quantity, to the printed precision
(``_printed_value``, ``_matches``), checks that a group's formula is dimensionless, and where a
cell does not match looks for a simple variant of the formula that reproduces it (``_variants``).
"""
from __future__ import annotations

from decimal import Decimal
from fractions import Fraction

import numpy as np
import sympy as sp

from .. import units as U
from .compare import close, evaluate, fmt_num, is_zero_symbolic, sstr
from .context import _seed, sample_points
from .printed import AuditError, S, _build_subs, parse


class TableChecks:
    """The table-cell items of an Auditor (which supplies ctx and mapping_for)."""

    def run_table(self, item):
        """The result of a table-cell item: equal, or differs with the variants that reproduce it."""
        t = item.table
        where = item.where
        if "printed" not in t:
            raise AuditError(f"{where}: table without 'printed'")
        printed_txt = str(t["printed"])
        printed_val, tol = _printed_value(printed_txt)
        inputs = {k: float(v) for k, v in sorted(t.get("inputs", {}).items())}
        units = dict(t.get("units", {}))
        mapping_raw = self.mapping_for(item)
        formula = None
        problems = []
        info = {"printed": printed_txt}
        # the formula in the paper's symbols (evaluated with the paper's inputs)
        if "formula" in t:
            formula = parse(t["formula"], where)
            defs = {S(k): parse(v, where) for k, v in sorted(item.raw.get("define", {}).items())}
            for _ in range(5):
                formula = formula.xreplace(defs)
            info["formula"] = t["formula"]
        # dimensions of the paper symbols
        dims = {}
        for name in sorted({s.name for s in (formula.free_symbols if formula is not None else [])} | set(inputs)):
            if name in units:
                dims[name] = U.parse_unit(units[name])
            elif name in mapping_raw and mapping_raw[name] in self.ctx.params:
                dims[name] = self.ctx.params[mapping_raw[name]].dim
            elif name in self.ctx.params:
                dims[name] = self.ctx.params[name].dim
        dimensionless_expected = bool(t.get("dimensionless", str(item.quantity or "").startswith("group.")))
        if formula is not None and dimensionless_expected:
            try:
                d = U.dimension_of(formula, dims)
                if d != U.DIMENSIONLESS:
                    problems.append(f"the printed formula {t['formula']} is not dimensionless "
                                    f"(units {U.format_dim(d)})")
            except U.UnitError as exc:
                problems.append(f"units: {exc}")
        # compare the formula with the model's quantity
        derived_expr = None
        fn = None
        if item.quantity:
            D = self.ctx.resolve(item.quantity, item.phase)
            if callable(D) and not isinstance(D, sp.Basic):
                fn = D
            else:
                derived_expr = sp.sympify(D, strict=True)
        mapping = _build_subs(mapping_raw, where)
        inv = {v: k for k, v in mapping.items() if isinstance(v, sp.Symbol)}
        if formula is not None and derived_expr is not None and derived_expr.free_symbols:
            fm = formula.xreplace(mapping)
            if not is_zero_symbolic(sp.cancel(fm - derived_expr)) and not _num_equal(fm, derived_expr, self.ctx, item.key):
                problems.append(f"the printed formula {t['formula']} is not the model's "
                                f"{item.quantity} = {sstr(derived_expr.xreplace(inv))}")
        # value from the printed formula
        env = {S(k): v for k, v in inputs.items()}
        val = None
        if formula is not None:
            missing = sorted(s.name for s in formula.free_symbols if s.name not in inputs)
            if missing:
                problems.append(f"the formula uses {', '.join(missing)}, which the table does not print")
            else:
                val = complex(sp.N(formula.xreplace(env), 15))
                info["formula_value"] = fmt_num(val)
        dval = None
        if derived_expr is not None:
            de = derived_expr.xreplace(inv)
            miss = sorted(s.name for s in de.free_symbols if s.name not in inputs)
            if not miss:
                dval = complex(sp.N(de.xreplace(env), 15))
                info["derived_value"] = fmt_num(dval)
        elif fn is not None:
            penv = {mapping_raw.get(k, k): v for k, v in inputs.items()}
            try:
                r = fn(penv)
                dval = complex(r) if r is not None else None
            except ValueError as exc:
                problems.append(f"{item.quantity}: {exc}")
            if dval is not None:
                info["derived_value"] = fmt_num(dval)
        matches = val is not None and _matches(val, printed_val, tol)
        if val is not None and not matches:
            problems.append(f"the printed value {printed_txt} does not match the formula's value {fmt_num(val)}")
        if dval is not None and not _matches(dval, printed_val, tol):
            if matches:
                problems.append(f"the printed value matches the printed formula but not the model's "
                                f"{item.quantity} = {fmt_num(dval)}")
        variants = []
        if problems:
            base_exprs = []
            if formula is not None:
                base_exprs.append(("printed formula", formula))
            if derived_expr is not None:
                base_exprs.append((f"model {item.quantity}", derived_expr.xreplace(inv)))
            for label, f in base_exprs:
                for vname, vexpr in _variants(f, {k: v for k, v in inputs.items() if abs(abs(v) - 1) > 1e-12 and v != 0}):
                    if vexpr.free_symbols - set(env):
                        continue
                    try:
                        v = complex(sp.N(vexpr.xreplace(env), 15))
                    except (TypeError, ValueError):
                        continue
                    if _matches(v, printed_val, tol):
                        variants.append({"of": label, "variant": vname, "expression": sstr(vexpr),
                                         "value": fmt_num(v)})
                        if len([x for x in variants if x["of"] == label]) >= 3:
                            break
            info["variants"] = variants
        if not problems:
            return {**info, "status": "equal",
                    "detail": f"printed {printed_txt} = {t.get('formula', item.quantity)} = "
                              f"{fmt_num(val if val is not None else dval)} (to the printed precision)"}
        detail = "; ".join(problems)
        if variants:
            detail += "; " + "; ".join(f"{v['variant']} of the {v['of']}, {v['expression']} = {v['value']}, "
                                       f"reproduces {printed_txt}" for v in variants)
        elif val is not None and not matches:
            detail += "; no simple variant of the formula reproduces the printed value"
        corrected = None
        if derived_expr is not None:
            corrected = sstr(derived_expr.xreplace(inv))
            if dval is not None:
                corrected += f" = {_round_like(dval, printed_txt)}"
        elif dval is not None:
            corrected = f"{item.quantity} = {_round_like(dval, printed_txt)}"
        out = {**info, "status": "differs", "detail": detail}
        if corrected:
            out["corrected"] = corrected
        out["counterexample"] = {"point": {k: inputs[k] for k in sorted(inputs)}, "printed": printed_txt,
                                 "derived": fmt_num(dval) if dval is not None else (fmt_num(val) if val is not None else "n/a")}
        return out


def _num_equal(a, b, ctx, key):
    """Whether a and b agree at 20 seeded random points (where simplification cannot tell)."""
    rng = np.random.RandomState(_seed(key + "#formula"))
    pts = sample_points(set(a.free_symbols) | set(b.free_symbols), ctx, rng, n=20)
    try:
        return bool(np.all(close(evaluate(a, pts), evaluate(b, pts))))
    except AuditError:
        return False


def _round_like(z, printed):
    """z written with as many decimals as the printed number has."""
    z = complex(z).real
    if "." in printed and "e" not in printed.lower() and "/" not in printed:
        nd = len(printed.split(".")[1])
        return f"{z:.{nd}f}"
    return f"{z:.6g}"


def _matches(v, printed_val, tol):
    """The printed number is v rounded, or v truncated, to the printed precision."""
    v = complex(v)
    if not np.isfinite(v) or abs(v.imag) > 1e-12 * max(1.0, abs(v.real)):
        return False
    v = v.real
    if abs(v - printed_val) <= tol:
        return True
    ulp = 2 * tol / (1 + 1e-9)
    return ulp > 1e-12 and 0 <= (abs(v) - abs(printed_val)) < ulp and np.sign(v) == np.sign(printed_val)


def _printed_value(txt):
    """Printed number and its tolerance (half a unit of the last printed digit)."""
    s = txt.strip()
    if "/" in s:  # an exact fraction such as 7/3 ('2 1/3' in the table)
        v = float(Fraction(s.replace(" ", "")))
        return v, 1e-9 * max(1.0, abs(v))
    d = Decimal(s)
    exp = d.as_tuple().exponent
    tol = 0.5 * 10.0 ** exp if isinstance(exp, int) else 0.0
    return float(d), tol * (1 + 1e-9) + 1e-15


def _variants(f, inputs):
    """Simple variants of a formula: powers, a missing or extra factor, a swapped symbol."""
    out = [("inverse", 1 / f), ("square root", sp.sqrt(f)), ("inverse square root", 1 / sp.sqrt(f)),
           ("square", f ** 2), ("inverse square", 1 / f ** 2)]
    names = sorted(inputs)
    for k in names:
        s = S(k)
        out += [(f"missing factor {k}", f * s), (f"extra factor {k}", f / s),
                (f"missing factor {k}^2", f * s ** 2), (f"extra factor {k}^2", f / s ** 2)]
    for s in sorted(f.free_symbols, key=lambda x: x.name):
        for k in names:
            if k != s.name:
                out.append((f"{s.name} replaced by {k}", f.xreplace({s: S(k)})))
    for k, c in (("2", sp.Integer(2)), ("pi", sp.pi), ("2*pi", 2 * sp.pi)):
        out += [(f"missing factor {k}", f * c), (f"extra factor {k}", f / c)]
    return out
