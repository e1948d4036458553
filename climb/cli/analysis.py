"""`climb continue`, `climb sweep`, `climb reproduce`: nonlinear analysis (issue 10) by
continuation (planner.analysis.bifurcation), orbit diagrams (planner.analysis.sweep) and the
thesis's bifurcation figures recomputed (planner.figures.gallery)."""
from __future__ import annotations

from .errors import CliError
from .output import emit_json, log


def cmd_continue(args):
    from climb.planner.analysis.bifurcation import continuation_diagram
    from climb.planner.sim.model import (model_with_settings, parse_guesses, parse_interval, parse_settings,
                                         parse_value, section_name)
    if args.param2 and not args.range2:
        raise CliError("--param2 needs --range2 C:D")
    if args.range2 and not args.param2:
        raise CliError("--range2 needs --param2 NAME")
    m, p, controls = model_with_settings(args.model, parse_settings(args.set), models=args.models)
    if controls and args.period % 2:
        raise CliError("alternating _L/_R controls need an even --period")
    section = section_name(m, args.section, p, varies=[args.param] + ([args.param2] if args.param2 else []))
    lo, hi = sorted(parse_interval(args.range, "--range"))
    interval2 = parse_interval(args.range2, "--range2") if args.range2 else None
    d = continuation_diagram(m, section, p, args.param, (lo, hi), period=args.period,
                             guesses=parse_guesses(args.guess), controls=controls,
                             strict_entry=not args.thesis_contact, switch=not args.no_switch, param2=args.param2,
                             interval2=interval2, at=[parse_value("--at", v) for v in args.at or []], log=log)
    if args.plot:
        from climb.planner.figures.analysis import plot_branches
        plot_branches(d, args.plot)
        log(f"figure: {args.plot}")
    if args.json:
        emit_json(d)
        return
    print(f"{m.desc['title']}: period-{args.period} orbits on section {section}, {args.param} in [{lo:g}, {hi:g}]")
    for b in d["branches"]:
        pts = b["points"]
        st = [q for q in pts if q["stable"]]
        span = f"{pts[0]['value']:.6g} .. {pts[-1]['value']:.6g}" if pts else "-"
        print(f"  period-{b['period']} branch: {len(pts)} points, {args.param} {span}, "
              f"{len(st)} stable; ends: {b['end']}")
    for bf in d["bifurcations"]:
        crit = f" ({bf['criticality']})" if bf["criticality"] else ""
        print(f"  {bf['type'].replace('_', ' ')}{crit} of the period-{bf['period']} branch at "
              f"{args.param} = {bf['value']:.8g}: {bf['detail']}")
    from climb.planner.analysis.stability_ranges import describe
    for line in describe(args.param, d["stable_ranges"]):
        print("  " + line)
    for c in d.get("curves", []):
        lam, mu = c["parameters"]
        pts = c["points"]
        print(f"  {c['type'].replace('_', ' ')} curve in ({lam}, {mu}): {len(pts)} points, {mu} "
              f"{pts[0][mu]:.6g} .. {pts[-1][mu]:.6g}; ends: {c['end']}")
        for q in pts[::max(1, len(pts) // 12)]:
            print(f"    {mu} = {q[mu]:.6g}  {lam} = {q[lam]:.6g}")
        for x in c["crossings"]:
            where = "not on the computed curve" if x[mu] is None else f"{mu} = {x[mu]:.8g}"
            print(f"    {lam} = {x[lam]:g}: {where}")


def cmd_sweep(args):
    from climb.planner.analysis.sweep import sweep_diagram
    from climb.planner.sim.model import (model_with_settings, parse_guesses, parse_interval, parse_settings,
                                         section_name)
    m, p, controls = model_with_settings(args.model, parse_settings(args.set), models=args.models)
    if controls:
        raise CliError("sweep does not take per-leg _L/_R controls yet")
    section = section_name(m, args.section, p, varies=[args.param])
    interval = parse_interval(args.range, "--range", step=True)
    if args.discard >= args.leaps:
        raise CliError(f"--discard ({args.discard}) must be less than --leaps ({args.leaps})")
    d, n_ics = sweep_diagram(m, section, p, args.param, interval, ics=args.ics, guesses=parse_guesses(args.guess),
                             leaps=args.leaps, discard=args.discard, lyapunov_leaps=args.lyapunov_leaps,
                             strict_entry=not args.thesis_contact)
    if args.plot:
        from climb.planner.figures.analysis import plot_sweep
        plot_sweep(d, args.plot)
        log(f"figure: {args.plot}")
    if args.json:
        emit_json(d)
        return
    print(f"{m.desc['title']}: orbit diagram in {args.param}, {n_ics} initial conditions, "
          f"{args.leaps} leaps ({args.discard} discarded), engine {d.get('engine')}")
    for q in d["points"]:
        parts = []
        for at in q["attractors"]:
            per = "no period" if at["period"] is None else f"period {at['period']}"
            climb = "" if at["climb_per_leap"] is None else f", climb {at['climb_per_leap'] * 1e3:.3f} mm/leap"
            lyap = ""
            if at["lyapunov"] is not None:
                per_s = at["lyapunov_exponents_per_second"]
                lyap = (f", Lyapunov {at['lyapunov']:.4f}/leap"
                        + ("" if not per_s or per_s[0] is None else f" ({per_s[0]:.4f}/s)")
                        + f" [{at['lyapunov_method']}]")
            parts.append(f"{per} x{at['count']}{climb}{lyap}")
        lost = ", ".join(f"{k} x{v}" for k, v in q["lost"].items())
        print(f"  {args.param} = {q['value']:.6g}: " + ("; ".join(parts) or "no attractor")
              + (f" (lost: {lost})" if lost else ""))


def cmd_reproduce(args):
    from climb.planner.figures.gallery import ENTRIES, build_gallery
    only = None
    if args.only:
        only = [x.strip() for x in args.only.split(",")]
        bad = [x for x in only if x not in ENTRIES]
        if bad:
            raise CliError(f"unknown gallery entry '{bad[0]}' (valid: {', '.join(ENTRIES)})")
    entries = build_gallery(args.out, fast=args.fast, log=log, only=only)
    if args.json:
        emit_json({"out": args.out, "entries": [{k: e[k] for k in ("id", "title", "figure", "verdict", "seconds")}
                                                for e in entries]})
        return
    print(f"gallery: {args.out}/gallery.md ({len(entries)} entries)")
