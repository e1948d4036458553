"""Audit of published equations against the derived model (GitHub issue 3).

A published-equations file (``modelgen/published/<model>.toml``, format in
docs/audit-format.md) transcribes a paper's equations and table cells *as printed*.
Each item names the model quantity it is compared with. ``audit_model`` decides
for every item:

* ``equal``          -- symbolically equal after the declared substitutions, or,
                         where simplification is inconclusive, equal at 50 seeded
                         random admissible points to 1e-10 relative;
* ``differs``        -- with the smallest differing parts (term by term: a sign, a
                         factor, sin<->cos, an argument, a swapped symbol, an extra or
                         a missing term), the corrected expression and a numeric
                         counterexample;
* ``not_comparable`` -- with the reason.

Table cells are recomputed from the printed formula and the printed dimensional
values; a mismatch is explained, where possible, by a simple variant of the formula.
Everything is deterministic: the random points come from a RNG seeded by the item's
reference, and all iteration orders are sorted.
"""
from __future__ import annotations

import re
from decimal import Decimal
from fractions import Fraction
from itertools import combinations
from pathlib import Path

import numpy as np
import sympy as sp

from ..spec import model_names
from .. import units as U
from ..safe_expr import evaluate_numeric
from .printed import _IDENT, PUBLISHED_DIR, AuditError, S, _build_subs, load_published, parse
from .compare import REL_TOL, _Evaluator, canon, close, evaluate, fmt_num, is_zero_symbolic, nice, sstr
from .context import _ACC, _COORD_NAMES, _VEL, N_POINTS, ModelContext, _dtar_admissible, _seed, sample_points

ERRATA_PATH = Path(__file__).resolve().parent.parent.parent / "docs" / "errata.md"
MODELS = ("dsac", "parkourbot", "slip_hopper", "dtar")

N_EXPLAIN = 10   # points used to test candidate edits


# ------------------------------------------------------------- difference analysis
def split_terms(e):
    """Top-level terms of an expression in the printed grouping: sums are split and
    products distribute over a sum factor; powers and functions stay whole."""
    e = sp.sympify(e, strict=True)
    if e.is_Add:
        out = []
        for a in e.args:
            out += split_terms(a)
        return out
    if e.is_Mul:
        adds = [a for a in e.args if a.is_Add and not _rate_bracket(a)]
        if adds:
            first = adds[0]
            rest = sp.Mul(*[a for a in e.args if a is not first])
            out = []
            for t in split_terms(first):
                out += split_terms(rest * t)
            return out
    return [e]


def _rate_bracket(a):
    """A bracket of velocities or accelerations such as (theta_dot - phi_dot)."""
    return all(any(_VEL.match(s.name) or _ACC.match(s.name) for s in t.free_symbols) and len(t.free_symbols) == 1
               for t in a.args)


def _trig_calls(e):
    return sorted(e.atoms(sp.sin, sp.cos, sp.tan), key=sp.default_sort_key)


def _term_candidates(t, allsyms, angle_syms):
    """(kind, description, replacement) alternatives of one printed term."""
    out = [("extra_term", "extra term", sp.Integer(0)), ("sign", "sign flipped", -t)]
    for f in _trig_calls(t):
        if isinstance(f, (sp.sin, sp.cos)):
            g = (sp.cos if isinstance(f, sp.sin) else sp.sin)(f.args[0])
            out.append(("sin_cos", f"{sstr(f)} printed for {sstr(g)}", t.xreplace({f: g})))
        arg = f.args[0]
        parts = sp.Add.make_args(arg)
        if len(parts) > 1:
            for i in range(len(parts)):
                g = f.func(sp.Add(*[(-q if j == i else q) for j, q in enumerate(parts)]))
                out.append(("argument", f"{sstr(f)} printed for {sstr(g)}", t.xreplace({f: g})))
                g = f.func(sp.Add(*[q for j, q in enumerate(parts) if j != i]))
                out.append(("argument", f"{sstr(f)} printed for {sstr(g)}", t.xreplace({f: g})))
        for a in angle_syms:
            if a not in arg.free_symbols:
                g = f.func(arg + a)
                out.append(("argument", f"{sstr(f)} printed for {sstr(g)}", t.xreplace({f: g})))
                for s in sorted(arg.free_symbols, key=lambda x: x.name):
                    g = f.func(arg.xreplace({s: a}))
                    out.append(("argument", f"{sstr(f)} printed for {sstr(g)}", t.xreplace({f: g})))
    for a in angle_syms:
        if a in t.free_symbols:
            base = a.name[:-4] if a.name.endswith("_hat") else a.name
            hat = "_hat" if a.name.endswith("_hat") else ""
            flip = {S(base + suf + hat): -S(base + suf + hat) for suf in ("", "_dot", "_ddot")}
            out.append(("angle_sign", f"sign of {base} flipped", t.xreplace(flip)))
    swaps = []
    for s in sorted(t.free_symbols, key=lambda x: x.name):
        for p in allsyms:
            if p != s and (_sym_class(p) == _sym_class(s) or _base_name(p) == _base_name(s)):
                swaps.append((f"{s} printed for {p}", t.xreplace({s: p})))
    out += [("symbol", d, r) for d, r in swaps]
    trig = [f for f in _trig_calls(t) if isinstance(f, (sp.sin, sp.cos))]
    if trig:
        sc = {f: (sp.cos if isinstance(f, sp.sin) else sp.sin)(f.args[0]) for f in trig}
        for d, r in swaps:
            out.append(("symbol", d + " and sin/cos swapped", r.xreplace(sc)))
    return out


def _base_name(s):
    return re.sub(r"(_d+dot|_dot)?(_hat)?$", "", s.name)


def _sym_class(s):
    n = s.name
    if _ACC.match(n):
        return "acc"
    if _VEL.match(n):
        return "vel"
    return "other"


def _factor_candidates(symbols):
    facs = []
    syms = sorted(symbols, key=lambda x: x.name)
    for s in syms:
        facs += [s, 1 / s, s ** 2, 1 / s ** 2]
    for a, b in combinations(syms, 2):
        facs += [a * b, 1 / (a * b), a / b, b / a]
    facs += [sp.Integer(2), sp.Rational(1, 2), sp.Integer(-2), sp.Rational(-1, 2)]
    return facs


def _trivial_den(den):
    """A denominator made of parameters only, such as (1 + mu): analyse term by term."""
    return not any(s.name in _COORD_NAMES or _VEL.match(s.name) or _ACC.match(s.name)
                   or s.name.endswith("_hat") for s in den.free_symbols) and True


def _const_ratio(a, b):
    ok = np.isfinite(a) & np.isfinite(b) & (abs(b) > 1e-300)
    if ok.sum() < 3:
        return None
    r = a[ok] / b[ok]
    if np.allclose(r, r[0], rtol=1e-9, atol=0) and abs(r[0].imag) < 1e-12 * abs(r[0]):
        return sp.nsimplify(float(r[0].real), rational=True, tolerance=1e-9)
    return None


def explain_difference(P, D, ev, ctx):
    """Smallest parts in which printed P differs from derived D, by numeric test of
    single and paired term edits. Returns (changes, fixed printed expression or None)."""
    vP, vD = ev(P), ev(D)
    terms, chosen = _search(P, D, ev, ctx, pairs=False)
    if chosen:
        return _changes(terms, chosen, [])
    k = _const_ratio(vP, vD)
    if k is not None and k != 0:
        if k == -1:
            return [{"kind": "global_sign", "printed": sstr(P), "corrected": sstr(-P),
                     "detail": "global sign flip: printed = -(derived)"}], -P
        return [{"kind": "global_factor", "printed": sstr(P), "corrected": sstr(P / k),
                 "detail": f"constant factor: printed = {sstr(k)} * derived"}], P / k
    swapped = P.xreplace({f: (sp.cos if isinstance(f, sp.sin) else sp.sin)(f.args[0])
                          for f in P.atoms(sp.sin, sp.cos)})
    if swapped != P and np.all(close(ev(swapped), vD)):
        return [{"kind": "sin_cos", "printed": sstr(P), "corrected": sstr(swapped),
                 "detail": "sin and cos swapped throughout"}], swapped
    # rational expressions: compare numerators and denominators
    num_p, den_p = sp.fraction(sp.together(P))
    if not _trivial_den(den_p):
        num_d, den_d = sp.fraction(sp.cancel(sp.together(D.xreplace(ev.binds) if ev.binds else D)))
        c = _const_ratio(ev(num_p), ev(num_d))
        if c is not None and c != 0:
            ch, fixed = explain_difference_terms(den_p, sp.expand(c * den_d), ev, ctx)
            for x in ch:
                x["where"] = "denominator"
            return ([{"kind": "denominator", "printed": sstr(den_p), "corrected": sstr(nice(c * den_d)),
                      "detail": "the numerator agrees; the denominator differs"}] + ch,
                    (num_p / fixed) if fixed is not None else None)
        c = _const_ratio(ev(den_p), ev(den_d))
        if c is not None and c != 0:
            ch, fixed = explain_difference_terms(num_p, sp.expand(c * num_d), ev, ctx)
            for x in ch:
                x["where"] = "numerator"
            return ([{"kind": "numerator", "printed": sstr(num_p), "corrected": sstr(nice(c * num_d)),
                      "detail": "the denominator agrees; the numerator differs"}] + ch,
                    (fixed / den_p) if fixed is not None else None)
    return explain_difference_terms(P, D, ev, ctx)


_ORDER = {"sign": 0, "sin_cos": 1, "argument": 2, "angle_sign": 2, "symbol": 3, "factor": 4, "extra_term": 5,
          "group_factor": 6}


def _candidates(terms, ev, ctx, syms):
    angle_syms = sorted([s for s in syms if re.fullmatch(r"(theta|phi|psi|alpha|tau)(_hat)?", s.name)],
                        key=lambda x: x.name)
    allsyms = sorted(syms, key=lambda x: x.name)
    facs = _factor_candidates([s for s in syms if not _VEL.match(s.name) and not _ACC.match(s.name)])
    facs += [s for s in allsyms if _VEL.match(s.name) or _ACC.match(s.name)]
    fac_vals = [(f, ev(f)) for f in facs]
    cands = []
    seen = set()
    for i, t in enumerate(terms):
        vt = ev(t)
        for kind, desc, rep in _term_candidates(t, allsyms, angle_syms):
            key = (i, rep)
            if key in seen:
                continue
            seen.add(key)
            cands.append((i, kind, desc, rep, ev(rep) - vt))
        for f, vf in fac_vals:
            cands.append((i, "factor", f"missing factor {sstr(f)}", _Lazy(t, f), vt * vf - vt))
    return cands


class _Lazy:
    """A term times a factor, built only when the edit is reported."""

    def __init__(self, t, f):
        self.t, self.f = t, f

    def build(self):
        return self.t * self.f


def _built(r):
    return r.build() if isinstance(r, _Lazy) else r


def _search(P, D, ev, ctx, pairs=True):
    terms = split_terms(P)
    resid = ev(D) - ev(P)
    syms = set(P.free_symbols) | set(D.free_symbols) | set().union(*[set(v.free_symbols) for v in ev.binds.values()]) \
        if ev.binds else set(P.free_symbols) | set(D.free_symbols)
    syms = {s for s in syms if s not in ev.binds}
    cands = _candidates(terms, ev, ctx, syms)
    mask = np.isfinite(resid)
    for c in cands:
        mask &= np.isfinite(c[4])
    if mask.sum() < 3:
        return terms, []

    def fits(delta):
        return bool(np.all(close(delta[mask], resid[mask], 1e-9)))
    singles = sorted([c for c in cands if fits(c[4])], key=lambda c: (_ORDER[c[1]], c[0]))
    if singles:
        return terms, [singles[0]]
    return terms, (_pair_search(cands, resid, mask) if pairs else [])


def _changes(terms, chosen, prefix):
    rep = {i: _built(r) for i, _k, _d, r, _v in chosen}
    fixed = sp.Add(*[rep.get(i, t) for i, t in enumerate(terms)])
    changes = list(prefix)
    for i, kind, desc, r, _v in chosen:
        changes.append({"kind": kind, "printed": sstr(terms[i]), "corrected": sstr(rep[i]), "detail": desc})
    return changes, fixed


def explain_difference_terms(P, D, ev, ctx):
    terms, chosen = _search(P, D, ev, ctx)
    prefix = []
    if not chosen:
        # a factor printed on a whole bracket, then one or two edits inside
        for a in sp.Add.make_args(P):
            if not a.is_Mul or not any(x.is_Add for x in a.args):
                continue
            for s in sorted([x for x in a.args if x.is_Symbol], key=lambda x: x.name):
                P1 = P - a + a / s
                t1, ch1 = _search(P1, D, ev, ctx) if not np.all(close(ev(P1), ev(D))) else (None, "done")
                if ch1:
                    prefix = [{"kind": "group_factor", "printed": sstr(a), "corrected": sstr(a / s),
                               "detail": f"extra factor {s} on a bracket"}]
                    if ch1 == "done":
                        return prefix, P1
                    terms, chosen, P = t1, ch1, P1
                    break
            if prefix:
                break
    if chosen:
        return _changes(terms, chosen, prefix)
    # not one or two term edits: report the residual itself (missing/extra terms)
    Dv = D.xreplace(ev.binds) if ev.binds else D
    Pv = P.xreplace(ev.binds) if ev.binds else P
    diff = nice(sp.expand(canon(Dv) - canon(Pv)))
    if sp.count_ops(diff) < 80:
        return [{"kind": "missing_terms", "printed": "", "corrected": sstr(diff),
                 "detail": f"no one or two term edit explains it; derived - printed = {sstr(diff)}"}], None
    return [{"kind": "rewrite", "printed": sstr(P), "corrected": sstr(nice(Dv)),
             "detail": "no single or paired term edit reproduces the derived expression"}], None


def _dedupe(cands, mask):
    """Drop edits that change nothing and keep one edit per distinct effect."""
    best = {}
    for k, c in enumerate(cands):
        d = c[4][mask]
        if not np.all(np.isfinite(d)) or np.all(abs(d) < 1e-13):
            continue
        key = tuple(float(f"{x:.9g}") for x in np.concatenate([d.real, d.imag]))
        rank = (_ORDER[c[1]], c[0], k)
        if key not in best or rank < best[key][0]:
            best[key] = (rank, c)
    return [v[1] for _, v in sorted(best.items(), key=lambda kv: kv[1][0])]


def _pair_search(cands, resid, mask):
    """Two edits in two different terms whose deltas add up to the residual."""
    cands = _dedupe(cands, mask)
    if len(cands) < 2:
        return []
    V = np.array([c[4][mask] for c in cands])
    r = resid[mask]
    terms = np.array([c[0] for c in cands])
    rng = np.random.RandomState(12345)
    w = rng.normal(size=V.shape[1])
    s = (V @ w).real
    target = float((r @ w).real)
    idx = np.argsort(s, kind="stable")
    sr = s[idx]
    scale = max(abs(target), 1e-300)
    best = None
    rscale = np.maximum(abs(r), 1e-300)
    for a in range(len(cands)):
        need = target - s[a]
        tol = 1e-7 * (scale + abs(s[a]))
        lo = np.searchsorted(sr, need - tol)
        hi = np.searchsorted(sr, need + tol)
        if hi <= lo:
            continue
        js = idx[lo:hi]
        js = js[(js != a) & (terms[js] != terms[a])]
        if not len(js):
            continue
        err = abs(V[js] + V[a] - r) / np.maximum(rscale, np.maximum(abs(V[js]), abs(V[a])))
        ok = js[np.all(err <= 1e-8, axis=1)]
        for j in ok:
            key = (_ORDER[cands[a][1]] + _ORDER[cands[j][1]], min(cands[a][0], cands[j][0]),
                   max(cands[a][0], cands[j][0]), min(a, j))
            if best is None or key < best[0]:
                best = (key, sorted([cands[a], cands[j]], key=lambda c: c[0]))
    return best[1] if best else []


# ------------------------------------------------------------------ item evaluation
class Item:
    def __init__(self, raw, file_defaults, where):
        self.raw = raw
        self.ref = str(raw.get("ref", ""))
        if not self.ref:
            raise AuditError(f"{where}: item without 'ref'")
        self.part = str(raw.get("part", ""))
        self.where = f"{where} ({self.ref}{'/' + self.part if self.part else ''})"
        self.quantity = raw.get("quantity")
        self.phase = raw.get("phase", file_defaults.get("phase"))
        self.note = raw.get("note", "")
        self.printed = raw.get("printed")
        self.table = raw.get("table")
        self.solve_for = raw.get("solve_for")
        self.numeric = bool(raw.get("numeric", False))
        self.reason = raw.get("not_comparable")

    @property
    def key(self):
        return f"{self.ref}/{self.part}" if self.part else self.ref


class Auditor:
    def __init__(self, ctx, doc, path):
        self.ctx = ctx
        self.doc = doc
        self.path = path
        self.symbols = dict(doc.get("symbols", {}))
        self.conventions = doc.get("conventions", {})
        self.defaults = {"phase": doc.get("model", {}).get("phase")}

    def mapping_for(self, item):
        raw = dict(self.symbols)
        raw.update(self.convention_raw(item))
        raw.update(item.raw.get("symbols", {}))
        return raw

    def convention_raw(self, item):
        raw = {}
        for cname in item.raw.get("conventions", []):
            if cname not in self.conventions:
                raise AuditError(f"{item.where}: unknown convention '{cname}'")
            raw.update(self.conventions[cname].get("subs", {}))
        return raw

    def derived(self, item):
        """The model quantity, with the item's convention substitutions applied."""
        D = self.ctx.resolve(item.quantity, item.phase)
        conv = _build_subs(self.convention_raw(item), item.where)
        if conv and isinstance(D, (sp.Basic, sp.MatrixBase)):
            D = D.xreplace(conv) if isinstance(D, sp.Basic) else D.applyfunc(lambda e: e.xreplace(conv))
        return D

    def printed_expr(self, item, text):
        """(printed expr in spec symbols with scalar binds kept as symbols, mapping, binds)."""
        where = item.where
        extra = {}
        binds = {}
        for k, q in item.raw.get("bind", {}).items():
            v = self.ctx.resolve(q, item.raw.get("bind_phase", item.phase))
            if isinstance(v, sp.MatrixBase):
                extra[k] = sp.Matrix(v)
            else:
                binds[S(k)] = sp.sympify(v, strict=True)
        for k, v in item.raw.get("define", {}).items():
            extra[k] = parse(v, f"{where}: define {k}", extra)
        e = parse(text, where, extra)
        mapping = _build_subs(self.mapping_for(item), where)

        def apply(x):
            return sp.sympify(x, strict=True).xreplace(mapping)
        if isinstance(e, sp.MatrixBase):
            return e.applyfunc(apply), mapping, binds
        return apply(e), mapping, binds

    def run_item(self, item):
        base = {"ref": item.ref}
        if item.part:
            base["part"] = item.part
        if item.quantity:
            base["quantity"] = item.quantity
        if item.note:
            base["note"] = item.note
        try:
            if item.reason:
                return {**base, "status": "not_comparable", "detail": item.reason}
            if item.table is not None:
                return {**base, **self.run_table(item)}
            if item.printed is None or not item.quantity:
                return {**base, "status": "not_comparable", "detail": "item has no printed expression or no quantity"}
            if item.numeric:
                return {**base, **self.run_numeric(item)}
            return {**base, **self.run_symbolic(item)}
        except (AuditError, ValueError) as exc:
            return {**base, "status": "not_comparable", "detail": str(exc)}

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

    # -- table cells
    def run_table(self, item):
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
    rng = np.random.RandomState(_seed(key + "#formula"))
    pts = sample_points(set(a.free_symbols) | set(b.free_symbols), ctx, rng, n=20)
    try:
        return bool(np.all(close(evaluate(a, pts), evaluate(b, pts))))
    except AuditError:
        return False


def _round_like(z, printed):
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


def _change_line(c):
    kind = c["kind"]
    where = f" in the {c['where']}" if c.get("where") else ""
    if kind in ("denominator", "numerator"):
        return f"{kind} differs: printed {c['printed']}, derived {c['corrected']}"
    if kind == "extra_term":
        return f"extra term{where}: {c['printed']}"
    if kind in ("missing_terms", "rewrite", "extra_term?", "global_sign", "global_factor"):
        return c["detail"]
    return f"{c['detail']}{where}: printed {c['printed']}, should be {c['corrected']}"


# ------------------------------------------------------------------------- API


def audit_model(model, published_path=None, _ctx=None) -> dict:
    """Audit the published equations of ``model`` (default: modelgen/published/<model>.toml)."""
    if model not in model_names():
        raise AuditError(f"unknown model '{model}' (available: {', '.join(model_names())})")
    path = Path(published_path) if published_path else PUBLISHED_DIR / f"{model}.toml"
    doc = load_published(path)
    declared = doc.get("model", {}).get("name")
    if declared and declared != model:
        raise AuditError(f"{path.name}: transcribes model '{declared}', not '{model}'")
    ctx = _ctx or ModelContext(model)
    aud = Auditor(ctx, doc, path)
    items = []
    for i, raw in enumerate(doc.get("items", [])):
        it = Item(raw, aud.defaults, f"{path.name}: items[{i}]")
        items.append(aud.run_item(it))
    counts = {k: sum(1 for x in items if x["status"] == k)
              for k in ("equal", "differs", "not_comparable", "alternative_reading")}
    paper = doc.get("paper", {})
    return {"model": model, "published": path.name, "paper": paper.get("title", ""),
            "counts": counts, "items": items}


def _md_escape(s):
    return str(s).replace("|", "\\|").replace("\n", " ")


def format_report(result) -> str:
    """Markdown report of one audit (for `climb audit MODEL --out REPORT.md`)."""
    lines = [f"# Audit of `{result['model']}` against {result.get('published', '')}", ""]
    if result.get("paper"):
        lines += [f"Paper: {result['paper']}", ""]
    c = result["counts"]
    lines += [f"{len(result['items'])} items: {c['equal']} equal, {c['differs']} differ, "
              f"{c['not_comparable']} not comparable.", "",
              "| ref | part | quantity | status | detail |", "|---|---|---|---|---|"]
    for it in result["items"]:
        lines.append(f"| {_md_escape(it['ref'])} | {_md_escape(it.get('part', ''))} | "
                     f"`{_md_escape(it.get('quantity', ''))}` | {it['status']} | {_md_escape(it['detail'])} |")
    diffs = [it for it in result["items"] if it["status"] == "differs"]
    if diffs:
        lines += ["", "## Differences", ""]
        for it in diffs:
            name = it["ref"] + (f" ({it['part']})" if it.get("part") else "")
            lines += [f"### {name}", ""]
            if it.get("printed"):
                lines.append(f"- printed: `{it['printed']}`")
            if it.get("formula"):
                lines.append(f"- printed formula: `{it['formula']}`")
            lines.append(f"- what differs: {it['detail']}")
            if it.get("corrected"):
                lines.append(f"- corrected: `{it['corrected']}`")
            ce = it.get("counterexample")
            if ce:
                pt = ", ".join(f"{k}={v}" for k, v in ce["point"].items())
                lines.append(f"- counterexample: at {pt}: printed {ce['printed']}, derived {ce['derived']}")
            if it.get("note"):
                lines.append(f"- note: {it['note']}")
            lines.append("")
    nc = [it for it in result["items"] if it["status"] == "not_comparable"]
    if nc:
        lines += ["", "## Not comparable", ""]
        for it in nc:
            lines.append(f"- {it['ref']}{' (' + it['part'] + ')' if it.get('part') else ''}: {it['detail']}")
    return "\n".join(lines).rstrip() + "\n"


def write_errata(path=None, models=MODELS) -> str:
    """Generate docs/errata.md from the audits of the four models; returns the text."""
    path = Path(path) if path else ERRATA_PATH
    out = ["# Errata: printed equations of *Minimalistic Dynamic Climbing*", "",
           "Generated by `modelgen.audit.write_errata()` from the audits of the transcriptions in",
           "`modelgen/published/*.toml` (format: docs/audit-format.md). Every item below was found",
           "to differ from the derived model; the corrected form is the derived one, written in the",
           "thesis's symbols. Do not edit by hand: rerun `write_errata()`.", ""]
    for m in models:
        res = audit_model(m)
        c = res["counts"]
        diffs = [it for it in res["items"] if it["status"] == "differs"]
        out += [f"## {m} ({res['published']})", "",
                f"{len(res['items'])} printed items audited: {c['equal']} correct as printed, "
                f"{c['differs']} wrong, {c['not_comparable']} not comparable.", ""]
        if not diffs:
            out += ["No printed errors found.", ""]
            continue
        for it in diffs:
            name = f"Eq {it['ref']}" if not it["ref"].startswith("Table") else it["ref"]
            if it.get("part"):
                name += f" ({it['part']})"
            out.append(f"- **{name}** — {it['detail']}.")
            if it.get("printed") and not it.get("formula"):
                out.append(f"  - printed: `{it['printed']}`")
            if it.get("corrected"):
                out.append(f"  - corrected: `{it['corrected']}`")
            if it.get("note"):
                out.append(f"  - note: {it['note']}")
        out.append("")
        alt = [it for it in res["items"] if it["status"] == "alternative_reading"]
        if alt:
            out += ["Alternative readings (a different but consistent model, selectable in the spec): " + "; ".join(
                it["ref"] + (f" ({it['part']})" if it.get("part") else "") + f": {it['detail']}" for it in alt) + ".", ""]
        eq = [it for it in res["items"] if it["status"] == "equal"]
        if eq:
            out += ["Correct as printed: " + ", ".join(
                it["ref"] + (f" ({it['part']})" if it.get("part") else "") for it in eq) + ".", ""]
    text = "\n".join(out).rstrip() + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return text
