"""`climb optimize`: optimal design and control of a gait (planner.optimize), a thin layer:
parse, call planner.optimize.solve.optimize (or planner.optimize.pareto.pareto_front), print."""
from __future__ import annotations

import argparse
import sys


def add_parser(sub):
    s = sub.add_parser("optimize", help="the best verified gait over a box of parameters: multiple-shooting NLP "
                                        "(IPOPT), stability by Schur-Cohn conditions, Pareto fronts")
    s.add_argument("model")
    sense = s.add_mutually_exclusive_group()
    sense.add_argument("--maximize", metavar="QUANTITY", help="objective to maximise (e.g. climb_rate)")
    sense.add_argument("--minimize", metavar="QUANTITY", help="objective to minimise (e.g. max_abs_multiplier)")
    s.add_argument("--vary", action="append", metavar="NAME=LO:HI", help="parameter or group and its range (repeatable)")
    s.add_argument("--constraint", action="append", metavar="'QUANTITY<=VALUE'",
                   help="bound on a gait quantity, <= or >= (repeatable)")
    s.add_argument("--period", type=_positive_int, default=1)
    s.add_argument("--section", help="Poincare section (default: the model's first)")
    s.add_argument("--set", action="append", metavar="NAME=VALUE", help="SI value; angles also as 30deg")
    s.add_argument("--motor", metavar="PROFILE", help="sinusoid or fourier:K (odd harmonics up to 2K-1); "
                   "on a model that declares a DC motor, also its limits (motor_voltage <= 1)")
    s.add_argument("--pareto", metavar="OBJ1,OBJ2", help="epsilon-constraint Pareto front of two quantities")
    s.add_argument("--points", type=_positive_int, default=8, help="points of the Pareto front (default 8)")
    s.add_argument("--starts", type=_positive_int, default=6, help="design points sampled for starting gaits")
    s.add_argument("--json", action="store_true")
    s.add_argument("--plot", metavar="FILE.png", help="the Pareto front (with --pareto) or the optimal gait")
    s.set_defaults(func=run)


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got '{text}'") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got '{text}'")
    return v


def run(args):
    from climb.planner.sim.model import parse_settings as _settings

    from .errors import CliError
    from .output import emit_json as _emit_json
    from climb.planner.optimize.quantities import QUANTITIES
    objective, sense = (args.maximize, 1) if args.maximize else (args.minimize, -1) if args.minimize else (None, 1)
    if not args.vary:
        raise CliError("give at least one --vary NAME=LO:HI")
    common = dict(vary=args.vary, constraints=args.constraint or [], period=args.period, section=args.section,
                  settings=_settings(args.set), motor=args.motor, starts=args.starts)
    if args.pareto:
        from climb.planner.optimize.pareto import pareto_front
        names = [n.strip() for n in args.pareto.split(",")]
        if len(names) != 2 or not all(names):
            raise CliError(f"--pareto expects OBJ1,OBJ2, got '{args.pareto}' (quantities: {', '.join(QUANTITIES)})")
        if objective is not None and objective != names[0]:
            raise CliError(f"--pareto {args.pareto}: --maximize/--minimize must name its first quantity {names[0]}")
        d = pareto_front(args.model, names[0], names[1], points=args.points,
                         sense=sense if objective is not None else None, **common)
        if args.plot:
            from climb.planner.figures.optimize import plot_pareto
            plot_pareto(d, args.plot)
            print(f"figure: {args.plot}", file=sys.stderr)
        if args.json:
            _emit_json(d)
            return
        _print_front(d)
        return
    if objective is None:
        raise CliError(f"give --maximize or --minimize QUANTITY (valid: {', '.join(QUANTITIES)})")
    from climb.planner.optimize.solve import optimize
    d = optimize(args.model, objective, sense, **common)
    if args.plot:
        from climb.planner.figures.optimize import plot_optimum
        plot_optimum(d, args.plot)
        print(f"figure: {args.plot}", file=sys.stderr)
    if args.json:
        _emit_json(d)
        return
    _print_optimum(d)


def _print_optimum(d):
    ob = d["objective"]
    print(f"{d['model']}: {ob['sense']} {ob['quantity']} = {ob['value']:.6g} {ob['unit']} "
          f"(period-{d['period']} gait on section {d['section']}, verified)")
    print("  optimum: " + ", ".join(f"{n} = {v:.6g}" for n, v in d["optimum"].items()))
    for a in d["active_constraints"]:
        if a["kind"] == "event_sequence":
            print(f"  binds: {a['detail']} (the event sequence ends here; multiplier {a['multiplier']:.3g})")
        else:
            print(f"  binds: {a['quantity']} {a['op']} {a['bound']:g} ({a['kind']}); {ob['quantity']} gains "
                  f"{a['objective_per_unit']:.4g} per unit of the bound")
    g = d["gait"]
    print("  multipliers: " + ", ".join(f"{re:.5f}{im:+.5f}j" for re, im in g["multipliers"]))
    print(f"  climb per leap {g['climb_per_leap']:.5g} m, climb rate {g['climb_rate']:.5g} m/s, "
          f"leap time {g['leap_time']:.4g} s")
    v = d["verification"]
    acc = g.get("accuracy") or {}
    print(f"  verified: shooting from the NLP's point (gap {v['shooting']['relative_gap_to_nlp_point']:.1g}), "
          f"{v['simulation']['leaps']} simulated leaps ({v['simulation']['outcome']}), independent map agrees to "
          f"{acc.get('map_difference', float('nan')):.2g}")
    n = d["nlp"]
    print(f"  NLP: {n['variables']} variables, {n['constraints']} constraints, {n['iterations']} IPOPT iterations, "
          f"{n['solves']} solve(s) from {n['starts_found']} starting gait(s); {n['seconds_total']:.1f} s")


def _print_front(d):
    a, b = d["objectives"]
    print(f"{d['model']}: Pareto front of {a['quantity']} ({a['sense']}) and {b['quantity']} ({b['sense']}), "
          f"{len(d['points'])} verified points")
    for q in d["points"]:
        design = ", ".join(f"{n}={v:.4g}" for n, v in q["optimum"].items())
        print(f"  {a['quantity']} = {q[a['quantity']]:.6g}  {b['quantity']} = {q[b['quantity']]:.6g}  ({design}; "
              f"{q['seconds']:.1f} s)")
