"""The auditor of one published-equations file: its items, read, and the result of each.

A published-equations file (``modelgen/published/<model>.toml``, format in
docs/audit-format.md) transcribes a paper's equations and table cells *as printed*.
Each item names the model quantity it is compared with. ``Auditor.run_item`` decides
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
reference, and all iteration orders are sorted. The checks themselves are the Auditor's
parts ``EquationChecks`` (equations.py) and ``TableChecks`` (tables.py); this module holds
what they share: the item, the symbol mappings and the printed and derived sides.
"""
from __future__ import annotations

import sympy as sp

from .equations import EquationChecks
from .printed import AuditError, S, _build_subs, parse
from .tables import TableChecks


class Item:
    """One [[items]] entry of a published-equations file, its fields read."""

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


class Auditor(EquationChecks, TableChecks):
    """The audit of one file's items against one model: symbol mappings and conventions, the
    printed and the derived side of an item, and the dispatch to its kind of check."""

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
        """The result dict of one item; an item that cannot be audited is not_comparable, with why."""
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
