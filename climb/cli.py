"""`climb`: the command-line tool, a thin layer over modelgen and planner.

Errors are one line on stderr and a non-zero exit; --debug shows the traceback.
With --json a command prints exactly one JSON object on stdout.
"""
from __future__ import annotations

import argparse
import json
import sys
import time


class CliError(Exception):
    def __init__(self, msg, code=2, payload=None):
        super().__init__(msg)
        self.code = code
        self.payload = payload


def _emit_json(obj):
    sys.stdout.write(json.dumps(obj, indent=1, sort_keys=False, default=float) + "\n")


def _settings(pairs):
    out = {}
    for item in pairs or []:
        if "=" not in item:
            raise CliError(f"--set expects NAME=VALUE, got '{item}'")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


# -- commands ----------------------------------------------------------------------
def cmd_models(args):
    from modelgen.spec import load_spec, model_names, spec_path
    rows = []
    for name in model_names():
        s = load_spec(spec_path(name))
        rows.append({"name": name, "title": s.title, "thesis": s.thesis, "phases": list(s.phases),
                     "parameters": len(s.parameters), "groups": len(s.groups)})
    if args.json:
        _emit_json({"models": rows})
    else:
        for r in rows:
            print(f"{r['name']:<12} {r['title']} ({r['thesis']}): phases {', '.join(r['phases'])}; "
                  f"{r['parameters']} parameters, {r['groups']} groups")


def cmd_derive(args):
    from modelgen.emit import write_model
    from modelgen.spec import model_names
    names = model_names() if args.all or not args.model else [args.model]
    if args.model and args.model not in model_names():
        raise CliError(f"unknown model '{args.model}' (available: {', '.join(model_names())})")
    stale_all = {}
    t0 = time.perf_counter()
    for name in names:
        t = time.perf_counter()
        stale = write_model(name, check=args.check)
        stale_all[name] = stale
        verb = "stale" if args.check else "written"
        print(f"{name}: {len(stale)} file(s) {verb} ({time.perf_counter() - t:.1f} s)", file=sys.stderr)
    if args.json:
        _emit_json({"check": args.check, "stale": stale_all, "seconds": round(time.perf_counter() - t0, 2)})
    if args.check and any(stale_all.values()):
        files = [f for v in stale_all.values() for f in v]
        raise CliError(f"generated/ is stale: {', '.join(files)} (run climb derive --all)", code=1)


def cmd_params(args):
    from planner.model import load_model
    m = load_model(args.model)
    p = m.with_params(_settings(args.set))
    g = m.groups(p)
    if args.json:
        _emit_json({"model": m.name,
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


def _summary(model):
    """Text summary of a model's derived equations (for the main job)."""
    from planner.model import load_model
    m = load_model(model)
    lines = [f"{m.desc['title']} ({model}): {', '.join(m.desc['phases'])} phases; "
             f"equations in generated/{model}/equations.md"]
    for name, ph in m.desc["phases"].items():
        lines.append(f"  phase {name}: state ({', '.join(ph['state'])})"
                     + (f", contacts {', '.join(c['name'] for c in ph['contacts'])}" if ph["contacts"] else ""))
    for name, gd in m.desc["guards"].items():
        then = f"-> {gd['next']} (reset {gd['reset']})" if gd["outcome"] is None else f"-> outcome {gd['outcome']}"
        lines.append(f"  guard {name}: {gd['expr']} crossing {'up' if gd['direction'] > 0 else 'down'} in {gd['phase']} {then}")
    g = m.groups()
    lines.append("  groups at thesis defaults: " + ", ".join(f"{n}={v:.4g}" for n, v in zip(m.group_names, g)))
    return "\n".join(lines)


def cmd_run(args):
    """The main job on the built-in defaults."""
    from modelgen.emit import write_model
    from modelgen.spec import model_names
    t = time.perf_counter()
    for name in model_names():
        write_model(name)
    print(f"derived {len(model_names())} models in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    print(_summary("dsac"))


def build_parser():
    ap = argparse.ArgumentParser(prog="climb", description="Dynamics toolchain for dynamic climbing robots.")
    ap.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = ap.add_subparsers(dest="command", required=True)

    s = sub.add_parser("models", help="list the models and their specs")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_models)

    s = sub.add_parser("derive", help="derive models from their specs into generated/")
    s.add_argument("model", nargs="?")
    s.add_argument("--all", action="store_true")
    s.add_argument("--check", action="store_true", help="exit 1 if generated/ is not what the specs give")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_derive)

    s = sub.add_parser("params", help="dimensional parameters and nondimensional groups of a model")
    s.add_argument("model")
    s.add_argument("--set", action="append", metavar="NAME=VALUE", help="SI value; angles also as 30deg")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_params)

    s = sub.add_parser("run", help="the main job on the built-in default model")
    s.set_defaults(func=cmd_run)
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        args.func(args)
    except CliError as exc:
        if args.debug:
            raise
        if exc.payload is not None:
            _emit_json(exc.payload)
        print(f"climb: error: {exc}", file=sys.stderr)
        return exc.code
    except (ValueError, KeyError, RuntimeError, OSError, ArithmeticError) as exc:
        if args.debug:
            raise
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if getattr(args, "json", False):
            _emit_json({"error": msg})
        print(f"climb: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("climb: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # anything else is a bug: still one line unless --debug
        if args.debug:
            raise
        print(f"climb: internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
              "(rerun with --debug for the traceback)", file=sys.stderr)
        return 70
    return 0


if __name__ == "__main__":
    sys.exit(main())
