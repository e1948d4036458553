"""`climb models`, `climb derive`, `climb params`: the specs, their derivation into generated/
(climb.modelgen) and a model's parameters and groups (planner.sim.model)."""
from __future__ import annotations

import sys
import time

from .errors import EXIT_STALE, CliError
from .output import emit_json, log


def cmd_models(args):
    from climb.modelgen.spec import load_spec, model_names, spec_path
    rows = []
    for name in model_names():
        s = load_spec(spec_path(name))
        rows.append({"name": name, "title": s.title, "thesis": s.thesis, "phases": list(s.phases),
                     "parameters": len(s.parameters), "groups": len(s.groups)})
    if args.json:
        emit_json({"models": rows})
        return
    for r in rows:
        print(f"{r['name']:<12} {r['title']} ({r['thesis']}): phases {', '.join(r['phases'])}; "
              f"{r['parameters']} parameters, {r['groups']} groups")


def cmd_derive(args):
    if args.model and args.model.endswith(".toml"):
        return _derive_spec_file(args)
    from pathlib import Path

    from climb.modelgen.emit import GENERATED, write_model
    from climb.modelgen.spec import model_names
    if args.model and args.model not in model_names():
        raise CliError(f"unknown model '{args.model}' (available: {', '.join(model_names())})")
    names = model_names() if args.all or not args.model else [args.model]
    verb = "stale" if args.check else "written"
    out_root = Path(args.out) if args.out else GENERATED
    where = f" under {out_root}" if args.out else ""
    stale_all = {}
    t0 = time.perf_counter()
    for name in names:
        t = time.perf_counter()
        stale_all[name] = write_model(name, out_root, check=args.check, log=sys.stderr)
        log(f"{name}: {len(stale_all[name])} file(s) {verb}{where} ({time.perf_counter() - t:.1f} s)")
    if args.json:
        emit_json({"check": args.check, "stale": stale_all, "seconds": round(time.perf_counter() - t0, 2)})
    if args.check and any(stale_all.values()):
        files = [f for v in stale_all.values() for f in v]
        raise CliError(f"generated/ is stale: {', '.join(files)} (run climb derive --all)", code=EXIT_STALE)


def _derive_spec_file(args):
    """A user's own spec: validated and derived into --out (default generated/)."""
    from pathlib import Path

    from climb.modelgen.emit import GENERATED, write_spec
    t = time.perf_counter()
    spec_file = Path(args.model)
    out_root = Path(args.out) if args.out else GENERATED
    stale = write_spec(spec_file, out_root, check=args.check, log=sys.stderr)
    log(f"{spec_file}: {len(stale)} file(s) {'stale' if args.check else 'written'} under {out_root} "
        f"({time.perf_counter() - t:.1f} s)")
    if args.json:
        emit_json({"check": args.check, "stale": {str(spec_file): stale}})
    if args.check and stale:
        raise CliError(f"generated files are stale: {', '.join(stale)}", code=EXIT_STALE)


def cmd_params(args):
    from climb.planner.sim.model import load_model, parse_settings
    m = load_model(args.model, models=args.models)
    p = m.with_params(parse_settings(args.set))
    g = m.groups(p)
    if args.json:
        emit_json({"model": m.name,
                   "parameters": {pd["name"]: {"value": float(v), "unit": pd["unit"]}
                                  for pd, v in zip(m.desc["parameters"], p)},
                   "groups": {gd["name"]: float(v) for gd, v in zip(m.desc["groups"], g)}})
        return
    print(f"{m.desc['title']} ({m.name}), thesis {m.desc['thesis']}")
    print("\nparameters:")
    for pd, v in zip(m.desc["parameters"], p):
        print(f"  {pd['name']:<12} {v:<14.6g} {pd['unit']:<10} {pd['description']}")
    b = m.desc["buckingham"]
    print(f"\nnondimensional groups ({b['parameters']} parameters, {b['rank']} base units -> {b['groups']}):")
    for gd, v in zip(m.desc["groups"], g):
        print(f"  {gd['name']:<12} {v:<14.6g} {gd['expr']:<28} {gd['description']}")


