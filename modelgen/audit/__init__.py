"""Audit of published equations against the derived model (GitHub issue 3)."""
from .printed import PUBLISHED_DIR, AuditError, load_published
from .context import ModelContext
from .auditor import ERRATA_PATH, MODELS, audit_model, format_report, write_errata

__all__ = ["AuditError", "ERRATA_PATH", "MODELS", "ModelContext", "PUBLISHED_DIR", "audit_model", "format_report",
           "load_published", "write_errata"]
