"""Printed equations: a printed expression or matrix formula compared with the model's quantity.

``EquationChecks`` (a part of ``Auditor``) compares symbolic items (component by component,
symbolically and else at random points, with the explanation of a difference and the
model's alternative readings), numeric items (a DTAR condition, a printed matrix formula such
as Eq 2.6) and writes the result in the paper's own symbols (``_inverse_mapping``, ``_paperize``).
"""
from __future__ import annotations

import re

import numpy as np
import sympy as sp

from ..safe_expr import evaluate_numeric
from .compare import REL_TOL, _Evaluator, close, evaluate, fmt_num, is_zero_symbolic, nice, sstr
from .context import N_POINTS, _dtar_admissible, _seed, sample_points
from .explain import _change_line, explain_difference
from .printed import _IDENT, AuditError, S, _build_subs, parse

N_EXPLAIN = 10   # points used to test candidate edits


class EquationChecks:
    """The equation items of an Auditor (which supplies ctx, printed_expr and derived)."""

    # -- symbolic items
    def run_symbolic(self, item):
        P, mapping, binds = self.printed_expr(item, item.printed)
        D = self.derived(item)
        if callable(D) and not isinstance(D, sp.Basic):
            return self.compare_numeric_fn(item, P.xreplace(binds), D)
        if isinstance(D, sp.MatrixBase) or isinstance(P, sp.MatrixBase):
            P = sp.Matrix(P) if isinstance(P, sp.MatrixBase) else sp.Matrix([P])
            D = sp.Matrix(D) if isinstance(D, sp.MatrixBase) else sp.Matrix([D])
            if P.shape != D.shape:
                return {"status": "not_comparable",
                        "detail": f"printed has shape {P.shape}, {item.quantity} has shape {D.shape}"}
            comps = []
            for i in range(len(P)):
                r = self.compare(item, P[i], D[i], mapping, binds, suffix=f"[{i}]")
                r["component"] = i
                comps.append(r)
            st = "differs" if any(c["status"] == "differs" for c in comps) else \
                ("equal" if all(c["status"] == "equal" for c in comps) else "not_comparable")
            bad = [c for c in comps if c["status"] != "equal"]
            detail = "all components equal" if not bad else \
                "; ".join(f"component {c['component']}: {c['detail']}" for c in bad)
            out = {"status": st, "detail": detail, "components": comps}
            if st == "differs":
                out["corrected"] = "[" + ", ".join(c.get("corrected", c.get("printed", "")) for c in comps) + "]"
                ce = next(c["counterexample"] for c in comps if c["status"] == "differs")
                out["counterexample"] = ce
            return out
        return self.compare(item, P, D, mapping, binds)

    # -- readings (issue 10, item 7): a printed term may be a different but consistent model.
    # An item's `fix` (symbol -> expression) is applied to the derived side for the default
    # comparison (e.g. a model option the paper does not have, switched off); each of its
    # `readings` ({name, description, fix}) is another model option. A printed form equal to
    # a reading is "alternative_reading", not an error; one that a reading explains with fewer
    # changes is reported with that reading's remaining changes.
    def compare(self, item, P, D, mapping, binds=None, suffix=""):
        fix = _build_subs(item.raw.get("fix"), item.where)
        res = self._compare_one(item, P, sp.sympify(D, strict=True).xreplace(fix) if fix else D, mapping, binds, suffix)
        readings = item.raw.get("readings") or []
        if res["status"] != "differs" or not readings:
            return res
        for rd in readings:
            name = str(rd.get("name", "reading"))
            label = f"the alternative reading '{name}'" + (f" ({rd['description']})" if rd.get("description") else "")
            Dr = sp.sympify(D, strict=True).xreplace(_build_subs(rd.get("fix"), f"{item.where} readings.{name}"))
            rr = self._compare_one(item, P, Dr, mapping, binds, f"{suffix}/{name}")
            if rr["status"] == "equal":
                return {**rr, "status": "alternative_reading", "reading": name,
                        "detail": f"as printed it is {label}; the default model differs: {res['detail']}"}
            if rr["status"] == "differs" and len(rr.get("changes") or [0]) < len(res.get("changes") or [0, 0]):
                return {**rr, "reading": name,
                        "detail": f"under {label}: {rr['detail']} (the default model: {res['detail']})"}
        return res

    def _compare_one(self, item, P, D, mapping, binds=None, suffix=""):
        binds = binds or {}
        item_symbols = {S(n) for n in _IDENT.findall(str(item.printed))}
        if item.solve_for:
            if isinstance(P, sp.Equality) or True:
                var = S(item.solve_for)
                var = mapping.get(var, var)
                eq = P if isinstance(P, sp.Equality) else sp.Eq(P, 0)
                sol = sp.solve(eq, var, dict=True)
                if len(sol) != 1:
                    return {"status": "not_comparable",
                            "detail": f"the printed equation has {len(sol)} solutions for {item.solve_for}"}
                P = sol[0][var]
        elif isinstance(P, sp.Equality):
            P = P.lhs - P.rhs
        inv, expr_inv = _inverse_mapping(mapping, item_symbols)

        def to_paper(e):
            e = sp.sympify(e, strict=True)
            e = e.subs(expr_inv) if expr_inv else e
            return e.xreplace(inv)
        out = {"printed": sstr(to_paper(P))}
        Pv = sp.sympify(P, strict=True).xreplace(binds)
        diff = Pv - sp.sympify(D, strict=True)
        rng = np.random.RandomState(_seed(item.key + suffix))
        syms = set(Pv.free_symbols) | set(sp.sympify(D, strict=True).free_symbols)
        if is_zero_symbolic(diff):
            return {**out, "status": "equal", "detail": "symbolically equal" +
                    (" after the declared substitutions" if mapping else ""), "method": "symbolic"}
        pts = sample_points(syms, self.ctx, rng)
        vP, vD = evaluate(Pv, pts), evaluate(D, pts)
        ok = close(vP, vD)
        if np.all(ok):
            return {**out, "status": "equal", "method": "numeric",
                    "detail": f"equal at {N_POINTS} random points to {REL_TOL:g} relative "
                              "(simplification inconclusive)"}
        k = int(np.argmin(ok))
        ce = {"point": {s: float(f"{pts[s][k]:.6g}") for s in sorted(pts)},
              "printed": fmt_num(vP[k]), "derived": fmt_num(vD[k])}
        ev = _Evaluator({k: v[:N_EXPLAIN] for k, v in pts.items()}, binds)
        changes, fixed = explain_difference(sp.sympify(P, strict=True), sp.sympify(D, strict=True), ev, self.ctx)
        if fixed is not None and np.all(close(evaluate(fixed.xreplace(binds), pts), vD)):
            corrected = to_paper(fixed)
        else:
            corrected = to_paper(nice(D))
        for c in changes:
            for fld in ("printed", "corrected"):
                if c.get(fld):
                    try:
                        c[fld] = sstr(to_paper(parse(c[fld])))
                    except AuditError:
                        pass
            c["detail"] = _paperize(c["detail"], inv)
        detail = "; ".join(_change_line(c) for c in changes)
        return {**out, "status": "differs", "detail": detail, "changes": changes,
                "corrected": sstr(corrected), "counterexample": ce}

    def compare_numeric_fn(self, item, P, fn):
        rng = np.random.RandomState(_seed(item.key))
        syms = set(P.free_symbols) if isinstance(P, sp.Basic) else set()
        adm = _dtar_admissible if self.ctx.name == "dtar" else None
        pts = sample_points(syms, self.ctx, rng, admissible=adm)
        vP = evaluate(P, pts)
        keep = {s.name for s in syms} | {"w", "h", "d_wall", "mu", "m", "e", "M", "l_e", "omega", "g"}
        vD = evaluate(fn, {k: v for k, v in pts.items() if k in keep})
        ok = close(vP, vD)
        out = {"printed": sstr(P)}
        if np.all(ok):
            return {**out, "status": "equal", "method": "numeric",
                    "detail": f"equal to {item.quantity} at {N_POINTS} random admissible points to {REL_TOL:g} relative"}
        k = int(np.argmin(ok))
        ce = {"point": {s: float(f"{pts[s][k]:.6g}") for s in sorted(pts)},
              "printed": fmt_num(vP[k]), "derived": fmt_num(vD[k])}
        notes = []
        if not np.isfinite(vP[k]) or abs(complex(vP[k]).imag) > 0:
            notes.append("the printed expression is not real there")
        elif np.all(np.real(vP) < 0) and np.all(np.real(vD) > 0):
            notes.append("the printed value is negative where the derived one is positive")
        r = vP / vD
        if np.all(np.isfinite(r)) and np.allclose(r, r[0], rtol=1e-6):
            notes.append(f"printed = {fmt_num(r[0])} * derived (constant ratio)")
        else:
            rel = np.abs(vP - vD) / np.maximum(abs(vD), 1e-300)
            good = np.isfinite(rel)
            if good.any():
                notes.append(f"relative error {np.min(rel[good]):.3g} to {np.max(rel[good]):.3g}")
        return {**out, "status": "differs", "method": "numeric",
                "detail": f"differs from {item.quantity} ({'; '.join(notes) or 'see counterexample'})",
                "corrected": f"{item.quantity} (numeric)", "counterexample": ce}

    # -- numeric structural items (matrix formulas such as Eq 2.6)
    def run_numeric(self, item):
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            return self._run_numeric(item)

    def _run_numeric(self, item):
        binds = {k: self.ctx.resolve(q, item.raw.get("bind_phase", item.phase))
                 for k, q in sorted(item.raw.get("bind", {}).items())}
        D = self.ctx.resolve(item.quantity, item.phase)
        Dm = sp.Matrix(D) if isinstance(D, sp.MatrixBase) else sp.Matrix([D])
        syms = set(Dm.free_symbols)
        for v in binds.values():
            syms |= set(sp.Matrix(v).free_symbols) if isinstance(v, sp.MatrixBase) else set(sp.sympify(v, strict=True).free_symbols)
        rng = np.random.RandomState(_seed(item.key))
        pts = sample_points(syms, self.ctx, rng)
        n = N_POINTS
        # numeric functions of the printed matrix formulas (np.matrix: * is the matrix product)
        ns = {"inv": (lambda a: np.linalg.inv(a), (1,)), "sin": (np.sin, (1,)), "cos": (np.cos, (1,)),
              "sqrt": (np.sqrt, (1,)), "transpose": (lambda a: a.T, (1,))}

        names = sorted(pts)
        args = [S(k) for k in names]
        # compiled once: evaluating sympy matrices point by point is what made this slow
        compiled = {k: sp.lambdify(args, v, "numpy") for k, v in binds.items()}
        compiled_d = sp.lambdify(args, Dm, "numpy")

        def mat_at(f, is_matrix, i):
            val = f(*[float(pts[k][i]) for k in names])
            return np.matrix(np.array(val, dtype=float)) if is_matrix else float(np.asarray(val, dtype=float))
        fails = []
        vp_all, vd_all = [], []
        for i in range(n):
            loc = {}
            for k, v in binds.items():
                loc[k] = mat_at(compiled[k], isinstance(v, sp.MatrixBase), i)
            try:
                # never eval: the safe reader's numeric evaluator
                vp = np.asarray(evaluate_numeric(item.printed, loc, ns), dtype=float).ravel()
            except Exception as exc:  # noqa: BLE001 - shape errors, singular matrices
                return {"status": "not_comparable", "detail": f"cannot evaluate the printed formula: {exc}"}
            vd = np.asarray(mat_at(compiled_d, True, i), dtype=float).ravel()
            vp_all.append(vp)
            vd_all.append(vd)
            if vp.shape != vd.shape or not np.all(close(vp, vd)):
                fails.append(i)
        if not fails:
            return {"status": "equal", "method": "numeric", "printed": item.printed,
                    "detail": f"equal to {item.quantity} at {n} random states "
                              f"(formula evaluated with the model's {', '.join(sorted(binds))})"}
        i = fails[0]
        ce = {"point": {s: float(f"{pts[s][i]:.6g}") for s in sorted(pts)},
              "printed": "[" + ", ".join(fmt_num(x) for x in vp_all[i]) + "]",
              "derived": "[" + ", ".join(fmt_num(x) for x in vd_all[i]) + "]"}
        extra = ""
        if vp_all[i].shape == vd_all[i].shape and np.allclose(vp_all[i], -vd_all[i], rtol=1e-9):
            extra = " (global sign flip)"
        return {"status": "differs", "method": "numeric", "printed": item.printed,
                "detail": f"differs from {item.quantity}{extra}", "corrected": item.quantity,
                "counterexample": ce}


def _inverse_mapping(mapping, printed_symbols):
    """spec symbol -> paper symbol (only for paper symbols used in the printed text;
    a paper symbol spelled like the spec symbol wins), spec expression -> paper symbol."""
    inv, expr_inv = {}, {}
    for k in sorted(mapping, key=lambda x: x.name):
        v = mapping[k]
        if k not in printed_symbols:
            continue
        if isinstance(v, sp.Symbol):
            if v not in inv or k.name == v.name:
                inv[v] = k
        elif not v.is_Number and v not in expr_inv and not v.could_extract_minus_sign():
            expr_inv[v] = k
    for v in list(inv):
        if v in printed_symbols and v not in mapping:
            inv[v] = v
    return inv, expr_inv


def _paperize(text, inv):
    for spec_sym, paper_sym in sorted(inv.items(), key=lambda kv: -len(kv[0].name)):
        if spec_sym.name != paper_sym.name:
            text = re.sub(rf"\b{re.escape(spec_sym.name)}\b", paper_sym.name, text)
    return text
