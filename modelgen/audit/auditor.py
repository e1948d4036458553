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

from pathlib import Path

import sympy as sp

from ..spec import model_names
from .context import ModelContext
from .equations import EquationChecks
from .printed import PUBLISHED_DIR, AuditError, S, _build_subs, load_published, parse
from .tables import TableChecks

ERRATA_PATH = Path(__file__).resolve().parent.parent.parent / "docs" / "errata.md"
MODELS = ("dsac", "parkourbot", "slip_hopper", "dtar")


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
