"""Audit of published equations against the derived model (GitHub issue 3): a published-equations
file (modelgen/published/<model>.toml, format in docs/audit-format.md) transcribes a paper's
equations and table cells as printed, and every item is found equal to the model's quantity,
different (with the smallest differing parts, the corrected form and a counterexample) or not
comparable. The package reads the files (printed), derives and samples the model (context),
compares (compare), explains differences (explain), checks equations and table cells
(equations, tables, both parts of the Auditor in auditor) and writes reports and
docs/errata.md (report); this module re-exports the entry points the rest of climb uses.
"""
from .printed import PUBLISHED_DIR, AuditError, load_published
from .context import ModelContext
from .report import ERRATA_PATH, MODELS, audit_model, format_report, write_errata

__all__ = ["AuditError", "ERRATA_PATH", "MODELS", "ModelContext", "PUBLISHED_DIR", "audit_model", "format_report",
           "load_published", "write_errata"]
