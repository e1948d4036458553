"""Explanation of a difference: the smallest parts in which a printed expression differs.

The printed expression is split into its printed terms (``split_terms``); each term has
candidate edits (a sign, a factor, sin<->cos, an argument, a swapped symbol, an extra term).
``_search`` tests every single edit, and ``_pair_search`` every pair of edits in two different
terms, numerically against the residual derived - printed. ``explain_difference`` also tries a
global sign or factor, sin/cos swapped throughout, and numerator or denominator alone; what no
edit explains is reported as the missing terms or as a rewrite. ``_change_line`` writes one
change for the report.
"""
from __future__ import annotations

import re
from itertools import combinations

import numpy as np
import sympy as sp

from .compare import canon, close, nice, sstr
from .context import _ACC, _COORD_NAMES, _VEL
from .printed import S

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


# the preferred kind of edit where several explain a difference (lowest first)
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
