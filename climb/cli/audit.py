"""`climb audit`: a paper's printed equations and tables checked against the derived model
(climb.modelgen.audit)."""
from __future__ import annotations

import json

from .errors import CliError
from .output import emit_json


def cmd_audit(args):
    from climb.modelgen.audit import audit_model, format_report
    from climb.modelgen.spec import model_names
    if args.model not in model_names():
        raise CliError(f"unknown model '{args.model}' (available: {', '.join(model_names())})")
    res = audit_model(args.model, args.published)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(format_report(res))
    if args.json:
        emit_json(res)
        return
    counts = {}
    for it in res["items"]:
        counts[it["status"]] = counts.get(it["status"], 0) + 1
    print(f"audit of {args.model}: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
    for it in res["items"]:
        detail = it.get("detail", "")
        detail = detail if isinstance(detail, str) else json.dumps(detail)
        print(f"  {it['ref']:<22} {it['status']:<15} {detail.splitlines()[0][:110] if detail else ''}")
    if args.out:
        print(f"  report: {args.out}")
