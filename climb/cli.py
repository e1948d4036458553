"""`climb`: the command-line tool, a thin layer over modelgen and planner.

Errors are one line on stderr and a non-zero exit; --debug shows the traceback.
With --json a command prints exactly one JSON object on stdout.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from climb import cli_metastable


# Exit codes of every command (docs/errors.md is generated from these and the classes below)
EXIT_OK = 0
EXIT_STALE = 1
EXIT_BAD_INPUT = 2
EXIT_NO_ORBIT = 3
EXIT_OUTCOME = 4
EXIT_NOT_VERIFIED = 5
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130
EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_STALE: "`climb derive --check`: the generated files are not what the specs give",
    EXIT_BAD_INPUT: "bad input: a malformed or unsafe spec or published file, an unknown model, section or "
                    "parameter, a value that is not finite or outside its admissible range, a mass matrix "
                    "that is not positive definite, a usage error",
    EXIT_NO_ORBIT: "`climb fixed-point`: no periodic orbit was found (the message gives the reason, often an outcome)",
    EXIT_OUTCOME: "`climb simulate`: the run ended with a named outcome before completing its leaps",
    EXIT_NOT_VERIFIED: "`climb fixed-point`: an orbit was found but its independent verification did not "
                       "reach --rtol/--atol",
    EXIT_INTERNAL: "internal error (a bug): one line; rerun with --debug for the traceback",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C)",
}


def exit_code_for(exc_type) -> int:
    """The exit code main() gives an exception class (CliError carries its own)."""
    from climb.planner.sim.accuracy import AccuracyError
    from climb.planner.sim.poincare import NoOrbit
    if issubclass(exc_type, AccuracyError):
        return EXIT_NOT_VERIFIED
    if issubclass(exc_type, NoOrbit):
        return EXIT_NO_ORBIT
    if issubclass(exc_type, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if issubclass(exc_type, (ValueError, KeyError, RuntimeError, OSError, ArithmeticError)):
        return EXIT_BAD_INPUT
    return EXIT_INTERNAL


class CliError(Exception):
    """A command-line error with its exit code; the message is one line."""

    def __init__(self, msg, code=EXIT_BAD_INPUT, payload=None):
        super().__init__(msg)
        self.code = code
        self.payload = payload


def _one_line(msg) -> str:
    """A message as one printable line: control characters and line breaks (which a user's
    file or --set text may carry into it) are shown escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(msg))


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
    from climb.modelgen.spec import load_spec, model_names, spec_path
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
    from climb.modelgen.emit import write_model
    from climb.modelgen.spec import model_names
    if args.model and args.model.endswith(".toml"):
        # a user's own spec: validate and derive it into --out (default generated/)
        from pathlib import Path

        from climb.modelgen.emit import GENERATED, write_spec
        t = time.perf_counter()
        spec_file = Path(args.model)
        out_root = Path(args.out) if args.out else GENERATED
        stale = write_spec(spec_file, out_root, check=args.check)
        print(f"{spec_file}: {len(stale)} file(s) {'stale' if args.check else 'written'} under {out_root} "
              f"({time.perf_counter() - t:.1f} s)", file=sys.stderr)
        if args.json:
            _emit_json({"check": args.check, "stale": {str(spec_file): stale}})
        if args.check and stale:
            raise CliError(f"generated files are stale: {', '.join(stale)}", code=EXIT_STALE)
        return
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
        raise CliError(f"generated/ is stale: {', '.join(files)} (run climb derive --all)", code=EXIT_STALE)


def cmd_params(args):
    from climb.planner.sim.model import load_model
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
    from climb.planner.sim.model import load_model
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
    """The main job on the built-in defaults: derive, summarise, find the gaits, draw them."""
    import os

    from climb.modelgen.emit import write_model
    from climb.modelgen.spec import model_names
    from climb.planner.sim.model import load_model
    from climb.planner.figures.trajectory import plot_trajectory
    from climb.planner.sim.accuracy import find_verified_fixed_point as find_fixed_point
    from climb.planner.sim.poincare import NoOrbit, poincare_map

    t = time.perf_counter()
    for name in model_names():
        write_model(name)
    print(f"derived {len(model_names())} models in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    print(_summary("dsac"))
    os.makedirs(args.out, exist_ok=True)
    rows = []
    for model, section in (("dsac", "release"), ("parkourbot", "touchdown")):
        m = load_model(model)
        p = m.default_params()
        strict = True
        try:
            orbit = find_fixed_point(m, section, p)
        except NoOrbit as exc:
            print(f"{model}: {exc}; retrying with the thesis's contact reading (--thesis-contact)",
                  file=sys.stderr)
            strict = False
            try:
                orbit = find_fixed_point(m, section, p, strict_entry=False)
            except NoOrbit as exc2:
                rows.append((model, "-", str(exc2)))
                continue
        model_label = model if strict else model + " (thesis contact)"
        res = poincare_map(m, orbit_section(m, section), orbit.points[0], p, leaps=6, record=True,
                           strict_entry=strict)
        fig = os.path.join(args.out, f"{model}_gait.png")
        plot_trajectory(m, res.trajectory, fig, section=m.desc["sections"][section]["guard"],
                        title=f"{m.desc['title']}: period-1 gait at the thesis defaults, 6 leaps")
        pt = ", ".join(f"{n}={v:.4g}" for n, v in zip(orbit.state_names, orbit.points[0]))
        eff = "" if orbit.efficiency is None else f"{orbit.efficiency:.3g}"
        rows.append((model_label, pt, f"{orbit.max_abs_multiplier:.4f}", "yes" if orbit.stable else "no",
                     f"{orbit.climb_per_leap * 1e3:.3f}", f"{orbit.flight_time:.4f}", f"{orbit.stance_time:.4f}",
                     f"{orbit.work:.4g}" if orbit.work else "", eff,
                     f"{orbit.accuracy['map_difference']:.1e}", fig))
    print("\ngaits at the thesis defaults (Table 3.1, Table 5.1 with psi0 = 30 deg, zeta0_hat = 0.93):")
    head = ("model", "section point", "max|mu|", "stable", "climb/leap [mm]", "flight [s]", "stance [s]",
            "work [J]", "efficiency", "map vs solve_ivp", "figure")
    print(" | ".join(head))
    for r in rows:
        print(" | ".join(r))
    _run_plan(args.out)


# Sec 6.4: zeta0_hat = 0.85; the damping is the spec's default drag reading of Eq 5.3 (reproduces Fig 5.6)
PARKOURBOT_CH6 = {"zeta0_hat": 0.85}
MAIN_JOB_UNCERTAIN = ("k=525±5%", "m=1.54±3%", "c_zeta=1.54±20%", "c_t=1.54±20%")


def _run_plan(out):
    """The main job's ending (issue 9): a verified ParkourBot plan for the known terrain sequence
    planner/terrains/parkourbot_narrowing.toml (d = 0.5167 m to 1.2 m, then 0.35 m), with figures."""
    import os
    from pathlib import Path

    import climb.planner as planner_pkg
    from climb.planner.planning.graph import build_graph
    from climb.planner.sim.model import load_model
    from climb.planner.planning.plan import parse_node, plan_sequence
    from climb.planner.figures.planning import plot_run
    from climb.planner.planning.terrain import load_terrain

    t = time.perf_counter()
    m = load_model("parkourbot")
    seq = load_terrain(Path(planner_pkg.__file__).parent / "terrains" / "parkourbot_narrowing.toml")
    # Eq 5.3's damping as Table 5.1 prints it (the groups that reproduce Fig 5.6, docs/reproduction.md)
    tg = build_graph(m, "touchdown", ("psi0", [0.35, 0.5, 0.65]), ("d", [0.35, 0.5167]), PARKOURBOT_CH6,
                     grid_shape=(10, 10), maps=5, erosion=1, check="simulation")
    pl = plan_sequence(tg, seq, parse_node(tg, "psi0=0.35,d=0.5167"))
    st = tg.stats
    print(f"\nplan for a known terrain sequence (ParkourBot, zeta0_hat = 0.85, the drag reading of Eq 5.3; "
          f"d = 0.5167 m up to 1.2 m, then 0.35 m up to 2.5 m): graph of {len(tg.nodes)} nodes, {tg.G.number_of_edges()} edges "
          f"({st['edges_by_cells']} by cell mapping, {st['edges_by_simulation']} by simulation), "
          f"{time.perf_counter() - t:.1f} s")
    if not pl.found:
        print(f"  no plan: {pl.reason}")
        return
    for s in pl.switches:
        print(f"  {s['kind']:<10} {s['from']} -> {s['to']} at {s['at_height']:.3f} m")
    sim = pl.simulation
    print(f"  verified by simulation: {sim['leaps']} leaps, outcome {sim['outcome']}, "
          f"height gained {sim['height_gained']:.3f} m")
    from climb.planner.planning.beyond import sequence_success     # issue 18: a robot a few % off its spec
    r = sequence_success(tg, seq, pl, MAIN_JOB_UNCERTAIN, samples=100)
    print(f"  success over {', '.join(MAIN_JOB_UNCERTAIN)} ({r['runs']} robots): {r['rate']:.2f} "
          f"(Clopper-Pearson 95 % {r['clopper_pearson95'][0]:.2f}-{r['clopper_pearson95'][1]:.2f})")
    figs = _graph_plots(tg, out, pl.path) + [plot_run(tg, pl, os.path.join(out, "parkourbot_plan_run.png"), seq)]
    print("  figures: " + ", ".join(figs))


def orbit_section(m, name):
    from climb.planner.sim.poincare import Section
    return Section(m, name)


def _split_controls(model, settings):
    """NAME_L / NAME_R settings become alternating per-leap controls (odd jumps L, even R)."""
    base, left, right = {}, {}, {}
    for k, v in settings.items():
        if k not in model.param_names and k not in model.group_names and k[-2:] in ("_L", "_R") \
                and (k[:-2] in model.param_names or k[:-2] in model.group_names):
            (left if k.endswith("_L") else right)[k[:-2]] = v
        else:
            base[k] = v
    if not left and not right:
        return base, None
    return base, [left, right]


def _guesses(args):
    out = []
    for g in args.guess or []:
        try:
            out.append([float(v) for v in g.replace(",", " ").split()])
        except ValueError:
            raise CliError(f"--guess expects numbers separated by commas, got '{g}'") from None
    return out or None


def _model_and_params(args):
    from climb.planner.sim.model import load_model
    m = load_model(args.model)
    settings, controls = _split_controls(m, _settings(args.set))
    p = m.with_params(settings)
    if controls:
        # validate the controls now, for a clear error
        for c in controls:
            m.with_params(c, base=p)
    return m, p, controls


def _default_section(m, name):
    secs = list(m.desc.get("section_order") or m.desc["sections"])
    if not secs:
        raise CliError(f"model {m.name} has no Poincare section")
    if name:
        if name not in secs:
            raise CliError(f"model {m.name} has no section '{name}' (valid: {', '.join(secs)})")
        return name
    return secs[0]


def cmd_fixed_point(args):
    from climb.planner.sim.accuracy import AccuracyError, find_verified_fixed_point
    from climb.planner.sim.poincare import NoOrbit
    from climb.planner.sim.shooting import orbit_to_dict
    m, p, controls = _model_and_params(args)
    section = _default_section(m, args.section)
    period = args.period
    if controls and period % 2:
        raise CliError("alternating _L/_R controls need an even --period")
    try:
        # every reported orbit is verified by an independent error-controlled integration
        orbit = find_verified_fixed_point(m, section, p, period=period, guesses=_guesses(args), controls=controls,
                                          strict_entry=not args.thesis_contact, rtol=args.rtol, atol=args.atol)
    except AccuracyError as exc:
        raise CliError(str(exc), code=exit_code_for(AccuracyError), payload={"error": str(exc)} if args.json else None) from None
    except NoOrbit as exc:
        raise CliError(str(exc), code=exit_code_for(NoOrbit), payload={"error": str(exc)} if args.json else None) from None
    d = orbit_to_dict(m, orbit)
    if args.json:
        _emit_json(d)
        return
    print(f"{m.desc['title']}: period-{period} orbit on section {section} "
          f"({'stable' if orbit.stable else 'unstable'}, max |multiplier| {orbit.max_abs_multiplier:.4f})")
    for i, pt in enumerate(orbit.points):
        print(f"  point {i + 1}: " + ", ".join(f"{n}={v:.6g}" for n, v in zip(orbit.state_names, pt)))
    print("  multipliers: " + ", ".join(f"{mu.real:.5f}{mu.imag:+.5f}j" for mu in orbit.multipliers))
    print(f"  climb per leap {orbit.climb_per_leap:.5g} m, flight {orbit.flight_time:.4g} s, "
          f"stance {orbit.stance_time:.4g} s per leap")
    if orbit.work:
        eff = "n/a" if orbit.efficiency is None else f"{orbit.efficiency:.4g}"
        print(f"  motor work {orbit.work:.5g} J per period, efficiency {eff}")
    acc = orbit.accuracy
    print(f"  verified: an independent solve_ivp map agrees to {acc['map_difference']:.2g} "
          f"({acc['error_over_tolerance']:.2g} of atol + rtol|s|, rtol {acc['rtol']:g}, atol {acc['atol']:g}; "
          f"step refinement x{acc['step_refinement']})")


def cmd_simulate(args):
    if args.model == "dtar":
        return _simulate_dtar(args)
    import numpy as np
    from climb.planner.sim.poincare import Section, poincare_map
    from climb.planner.figures.trajectory import plot_trajectory
    m, p, controls = _model_and_params(args)
    section = Section(m, _default_section(m, args.section))
    guesses = _guesses(args)
    if guesses:
        s0 = np.array(guesses[0], dtype=float)
    else:
        from climb.planner.sim.shooting import default_guesses
        starts = default_guesses(m, section, p)
        if not starts:
            raise CliError(f"no point of the {section.name} section's search box completes a single map of "
                           f"{m.name} at these parameters; give a starting point with --guess", code=3)
        s0 = np.array(starts[0], dtype=float)
    if len(s0) != len(section.state_names):
        raise CliError(f"--guess needs {len(section.state_names)} values ({', '.join(section.state_names)})")
    changes = None
    if args.step is not None:
        if "dy" not in m.param_names:
            raise CliError(f"model {m.name} has no ground step parameter dy")
        changes = [(args.step_leap, {"dy": args.step})]
    res = poincare_map(m, section, s0, p, leaps=args.leaps, controls=controls, record=True, friction=args.friction,
                       strict_entry=not args.thesis_contact, changes=changes)
    tr = res.trajectory
    crossings = [e for e in tr.events if e.guard == section.guard]
    pts = [[float(v) for v in section.from_state(e.x_plus, e.p).full().ravel()] for e in crossings]
    out = {"model": m.name, "section": section.name, "state_names": section.state_names,
           "start": [float(v) for v in s0], "leaps_requested": args.leaps, "leaps_completed": len(crossings),
           "outcome": tr.outcome, "message": tr.message,
           "events": [{"t": float(e.t), "guard": e.guard, "phase": e.phase, "next": e.next_phase} for e in tr.events],
           "section_points": pts, "t_end": float(tr.t_end),
           "trajectory": [{"phase": seg.phase, "state_names": m.phase_state(seg.phase),
                           "t": [float(v) for v in seg.t], "x": [[float(v) for v in row] for row in seg.x]}
                          for seg in tr.segments]}
    if args.friction is None:
        # the section points' accuracy: an independent error-controlled re-integration
        from climb.planner.sim.accuracy import verify_simulation
        out["accuracy"] = verify_simulation(m, section, s0, p, pts, tr.outcome, args.leaps, controls=controls,
                                            changes=changes, strict_entry=not args.thesis_contact,
                                            rtol=args.rtol, atol=args.atol)
    else:
        out["accuracy"] = {"method": "not verified: friction-cone events are not part of the reference integration"}
    if args.plot:
        plot_trajectory(m, tr, args.plot, section=section.guard)
        out["plot"] = args.plot
    if args.json:
        _emit_json(out)
    else:
        print(f"{m.desc['title']}: {len(crossings)} of {args.leaps} leaps, outcome {tr.outcome}"
              + (f" ({tr.message})" if tr.message else ""))
        for i, pt in enumerate(pts[-5:]):
            print("  " + ", ".join(f"{n}={v:.6g}" for n, v in zip(section.state_names, pt)))
        acc = out["accuracy"]
        if "section_point_differences" in acc:
            worst = max(acc["section_point_differences"], default=0.0)
            print(f"  accuracy: section points within {worst:.2g} of an independent solve_ivp run"
                  + ("" if acc["within_tolerance"] else
                     f" (outside rtol {acc['rtol']:g}/atol {acc['atol']:g} from leap "
                     f"{acc['first_leap_outside_tolerance'] or acc['reference_leaps'] + 1}; "
                     f"reference outcome {acc['reference_outcome']})"))
        if args.plot:
            print(f"  figure: {args.plot}")
    if not tr.ok:
        raise CliError(tr.message or tr.outcome, code=EXIT_OUTCOME)


def _dtar_params(args):
    from climb.modelgen import dtar
    from climb.planner.sim.model import parse_value
    out = {}
    for k, v in _settings(args.set).items():
        if k not in dtar.PARAMETERS:
            raise CliError(f"unknown parameter '{k}' for model dtar (valid: {', '.join(dtar.PARAMETERS)})")
        out[k] = parse_value(k, v)
    return out


def cmd_dtar(args):
    from climb.modelgen import dtar
    params = _dtar_params(args)
    if args.map:
        names = [n.strip() for n in args.map.split(",")]
        if len(names) != 2:
            raise CliError("--map expects two parameter names, e.g. --map d_wall,h")
        for n in names:
            if n not in dtar.PARAMETERS:
                raise CliError(f"unknown parameter '{n}' for --map (valid: {', '.join(dtar.PARAMETERS)})")
        out = args.out or f"dtar_map_{names[0]}_{names[1]}.png"
        from climb.planner.figures.dtar import plot_map
        plot_map(path=out, params=params, xname=names[0], yname=names[1])
        if args.json:
            _emit_json({"model": "dtar", "map": names, "out": out})
        else:
            print(f"map of {names[1]} against {names[0]} written to {out}")
        return
    res = dtar.analyse(params)
    if args.json:
        _emit_json({"model": "dtar", **{k: (float(v) if isinstance(v, float) else v) for k, v in res.items()}})
        return
    for k, v in res.items():
        print(f"  {k:<20} {v}")


def _simulate_dtar(args):
    from climb.planner.dtar import simulation as dtar_sim
    params = _dtar_params(args)
    from climb.modelgen import dtar
    res = dtar_sim.simulate_placements(params)
    if args.plot:
        from climb.planner.figures.dtar import plot_simulation
        plot_simulation(res, args.plot)
    rows = {k: v["climb_rate"] for k, v in res.items()}
    predicted = dtar.analyse(params).get("climb_rate")
    if args.json:
        _emit_json({"model": "dtar", "climb_rates": rows, "eq_4_13": predicted, "measured_sec_4_4_1": 0.14,
                    "plot": args.plot})
    else:
        print("DTAR contact simulation, Fig 4.5 placements of the eccentric mass:")
        for k, v in rows.items():
            print(f"  {k:<10} climb rate {v:+.4f} m/s")
        print(f"  Eq 4.13 predicts {predicted if predicted is None else round(predicted, 4)} m/s; "
              "measured 0.14 m/s (Sec 4.4.1)")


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
        _emit_json(res)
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


# -- compiled engine (issue 8): export-c ---------------------------------------------------
def cmd_export_c(args):
    from climb.planner.export.c_package import export_c
    from climb.planner.sim.model import load_model
    m = load_model(args.model)
    if m.desc.get("phases") is None:
        raise CliError(f"model {m.name} has no phases")
    summary = export_c(m, args.out, _settings(args.set))
    if args.json:
        _emit_json(summary)
    else:
        print(f"exported {m.name} to {summary['out']}: {len(summary['files'])} files, "
              f"{summary['golden_maps']} golden maps, {summary['cli_cases']} program runs; "
              f"make -C {summary['out']} test sanitize")
        for n in summary["notes"]:
            print(f"  note: {n}", file=sys.stderr)


def cmd_bench(args):
    from climb.bench import run_bench
    res = run_bench(repeats=args.repeats)
    if args.json:
        _emit_json(res)
    else:
        engine = "compiled" if res.get("compiled_map_us") else "casadi"
        ours = res["compiled_map_us"] or res["map_us"]
        print(f"DSAC Poincare map: {ours:.0f} us ({engine} engine) vs {res['scipy_map_us']:.0f} us "
              f"(careful scipy: solve_ivp DOP853, cse'd lambdified rhs, directed events): "
              f"speed-up x{res['map_speedup_vs_scipy']:.1f}, agreement {res['map_agreement']:.1e}")
        print(f"poincare_map (default engine): {res['map_us']:.0f} us; CasADi path {res['casadi_map_us']:.0f} us")
        if res.get("batch_maps_per_s"):
            lo, hi = res["batch_speedup_spread"]
            print(f"batch: {res['batch_maps_per_s']:.0f} maps/s on all cores, "
                  f"x{res['batch_speedup_vs_one_core']:.2f} vs one core (paired rounds {lo:.2f}-{hi:.2f})")
            if res.get("two_process_speedup"):
                print(f"this machine gives two independent processes x{res['two_process_speedup']:.2f} "
                      f"(the ceiling of any two-core speedup here); the threaded batch reaches "
                      f"{100 * res['batch_vs_two_processes']:.0f} % of it in the same rounds")
        print(f"fixed point with exact multipliers (warm): {res['fixed_point_ms']:.1f} ms")


# -- nonlinear analysis (issue 10): continue, sweep, reproduce ------------------------------
def _range(text, what, step=False):
    from climb.planner.sim.model import ModelError, parse_value
    parts = text.split(":")
    try:
        vals = [parse_value(what, v) for v in parts]      # SI values; angles also as 30deg
    except ModelError as exc:
        if "finite" in str(exc):
            raise CliError(f"{what}: the ends must be finite and different, got '{text}'") from None
        raise CliError(f"{what} expects A:B{':STEP' if step else ''} with numbers (angles also as 30deg), "
                       f"got '{text}'") from None
    if len(vals) != (3 if step else 2) and not (step and len(vals) == 2):
        raise CliError(f"{what} expects A:B{':STEP' if step else ''}, got '{text}'")
    import math
    if not all(math.isfinite(v) for v in vals) or vals[0] == vals[1]:
        raise CliError(f"{what}: the ends must be finite and different, got '{text}'")
    if step and len(vals) == 3 and not vals[2] > 0:
        raise CliError(f"{what}: STEP must be positive, got '{text}'")
    return vals


def _param_value(m, p, name):
    from climb.planner.sim.model import ModelError
    if name in m.param_names:
        return float(p[m.param_index(name)])
    if name in m.group_names:
        return float(m.groups(p)[m.group_names.index(name)])
    valid = m.param_names + [g for g in m.group_names if g not in m.param_names]
    raise ModelError(f"unknown parameter '{name}' for model {m.name} (valid: {', '.join(valid)})")


def cmd_continue(args):
    from climb.planner.analysis.continuation import branches_to_dict, continue_branch
    from climb.planner.analysis.problems import model_problem
    from climb.planner.sim.poincare import NoOrbit
    from climb.planner.sim.progress import Progress
    m, p, controls = _model_and_params(args)
    section = _default_section(m, args.section)
    lo, hi = sorted(_range(args.range, "--range"))
    v0 = _param_value(m, p, args.param)
    if not lo <= v0 <= hi:
        v0 = lo if abs(v0 - lo) <= abs(v0 - hi) else hi
        p = m.with_params({args.param: v0}, base=p)
        print(f"starting at {args.param} = {v0:g} (the range's nearer end)", file=sys.stderr)
    if controls and args.period % 2:
        raise CliError("alternating _L/_R controls need an even --period")
    if args.param2 and not args.range2:
        raise CliError("--param2 needs --range2 C:D")
    if args.range2 and not args.param2:
        raise CliError("--range2 needs --param2 NAME")
    if args.param2:
        _param_value(m, p, args.param2)
        lo2, hi2 = sorted(_range(args.range2, "--range2"))
    from climb.planner.sim.model import parse_value
    at_values = [parse_value('--at', v) for v in (args.at or [])]
    try:
        pb, z0, lam0 = model_problem(m, section, p, args.param, period=args.period, guesses=_guesses(args),
                                     controls=controls, strict_entry=not args.thesis_contact)
        with Progress(0, f"continuing in {args.param}") as bar:
            branches, bifs = continue_branch(pb, z0, lam0, lo, hi, switch=not (args.no_switch or args.param2),
                                             progress=bar)
        d = branches_to_dict(m.name, args.param, branches, bifs, state_names=pb.section.state_names)
        if args.param2:
            from climb.planner.analysis.bifurcation import continue_curve, crossing, curve_to_dict
            located = [b for b in bifs if b.type in ("period_doubling", "fold") and b.period == args.period]
            if not located:
                raise CliError(f"no period doubling or fold of the period-{args.period} branch in "
                               f"{args.param} [{lo:g}, {hi:g}] to continue in {args.param2}", code=3)
            d["curves"] = []
            for b in located:
                with Progress(0, f"continuing the {b.type.replace('_', ' ')} in {args.param2}") as bar:
                    curve, cont = continue_curve(pb, b, args.param2, lo2, hi2, progress=bar)
                cross = []
                for v in at_values:
                    c = crossing(curve, cont, v)
                    cross.append({args.param: v, args.param2: None if c is None else c[0]})
                d["curves"].append(curve_to_dict(curve, cross))
    except NoOrbit as exc:
        raise CliError(str(exc), code=3, payload={"error": str(exc)} if args.json else None) from None
    if args.plot:
        from climb.planner.figures.analysis import plot_branches
        plot_branches(d, args.plot)
        print(f"figure: {args.plot}", file=sys.stderr)
    if args.json:
        _emit_json(d)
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
    import numpy as np

    from climb.planner.sim.progress import Progress
    from climb.planner.analysis.sweep import initial_conditions, orbit_diagram, sweep_to_dict
    m, p, controls = _model_and_params(args)
    if controls:
        raise CliError("sweep does not take per-leg _L/_R controls yet")
    section = _default_section(m, args.section)
    _param_value(m, p, args.param)
    a, b, step = _range(args.range, "--range", step=True) if len(args.range.split(":")) == 3 else \
        (None, None, None)
    if step is None:
        raise CliError(f"--range expects A:B:STEP, got '{args.range}'")
    if args.discard >= args.leaps:
        raise CliError(f"--discard ({args.discard}) must be less than --leaps ({args.leaps})")
    lo, hi = min(a, b), max(a, b)
    values = np.arange(lo, hi + step * 1e-9, step)
    if len(values) > 100000:
        raise CliError(f"--range gives {len(values)} values; use a larger STEP")
    from climb.planner.sim.poincare import Section
    sec = Section(m, section)
    guesses = _guesses(args) or []
    for g in guesses:
        if len(g) != len(sec.state_names):
            raise CliError(f"a guess needs {len(sec.state_names)} values ({', '.join(sec.state_names)}), got {len(g)}")
    n_box = max(args.ics - len(guesses), 0)
    ics = np.array(guesses, dtype=float).reshape(-1, len(sec.state_names))
    if n_box:
        ics = np.vstack([ics, initial_conditions(m, sec, p, n_box)])
    with Progress(args.leaps, f"sweeping {args.param}") as bar:
        pts, engine = orbit_diagram(m, sec, p, args.param, values, ics=ics, leaps=args.leaps, discard=args.discard,
                                    lyapunov_leaps=args.lyapunov_leaps, strict_entry=not args.thesis_contact,
                                    progress=bar)
    d = sweep_to_dict(m.name, args.param, pts, engine=engine, state_names=sec.state_names)
    if args.plot:
        from climb.planner.figures.analysis import plot_sweep
        plot_sweep(d, args.plot)
        print(f"figure: {args.plot}", file=sys.stderr)
    if args.json:
        _emit_json(d)
        return
    print(f"{m.desc['title']}: orbit diagram in {args.param}, {len(ics)} initial conditions, "
          f"{args.leaps} leaps ({args.discard} discarded), engine {engine}")
    for q in d["points"]:
        parts = []
        for at in q["attractors"]:
            per = "no period" if at["period"] is None else f"period {at['period']}"
            climb = "" if at["climb_per_leap"] is None else f", climb {at['climb_per_leap'] * 1e3:.3f} mm/leap"
            lyap = "" if at["lyapunov"] is None else f", Lyapunov {at['lyapunov']:.4f}"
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
    entries = build_gallery(args.out, fast=args.fast, log=lambda msg: print(msg, file=sys.stderr), only=only)
    if args.json:
        _emit_json({"out": args.out, "entries": [{k: e[k] for k in ("id", "title", "figure", "verdict", "seconds")}
                                                 for e in entries]})
        return
    print(f"gallery: {args.out}/gallery.md ({len(entries)} entries)")
# -- end of nonlinear analysis commands ------------------------------------------------------
# -- basins, transition graphs and plans (issue 9: planner/cellmap, graph, plan, terrain, tasks) ------
def _name_values(text, what):
    if not text or "=" not in text:
        raise CliError(f"--{what} expects NAME=V1,V2,..., got '{text}'")
    name, vals = text.split("=", 1)
    vals = [v.strip() for v in vals.split(",") if v.strip()]
    if not vals:
        raise CliError(f"--{what} {name}: no values")
    return name.strip(), vals


def _region(text, ndim):
    if text is None:
        return None
    parts = [p for p in text.split(",") if p.strip()]
    lo, hi = [], []
    for part in parts:
        if ":" not in part:
            raise CliError(f"--region expects LO:HI per chart coordinate, comma separated, got '{text}'")
        a, b = part.split(":", 1)
        try:
            lo.append(float(a))
            hi.append(float(b))
        except ValueError:
            raise CliError(f"--region: '{part}' is not LO:HI numbers") from None
    if len(lo) != ndim:
        raise CliError(f"--region needs {ndim} ranges LO:HI, got {len(lo)}")
    return lo, hi


def _graph_from_args(args):
    from climb.planner.planning.cellmap import Chart, parse_grid
    from climb.planner.planning.graph import build_graph
    from climb.planner.sim.model import load_model
    m = load_model(args.model)
    section = _default_section(m, args.section)
    keep = [k.strip() for k in args.chart.split(",")] if args.chart else None
    chart = Chart(m, section, keep=keep, ref=args.chart_ref)
    if not args.controller or not args.terrain:
        raise CliError("a graph needs --controller NAME=V1,V2,... and --terrain NAME=V1,V2,... (or --graph FILE)")
    controller, terrain = _name_values(args.controller, "controller"), _name_values(args.terrain, "terrain")
    valid = m.param_names + [g for g in m.group_names if g not in m.param_names]
    for what, (name, _vals) in (("controller", controller), ("terrain", terrain)):
        if name not in valid:
            raise CliError(f"unknown {what} parameter '{name}' for model {m.name} (valid: {', '.join(valid)})")
    grid = parse_grid(args.grid, chart.ndim) if args.grid else (30,) * chart.ndim
    tg = build_graph(m, section, controller, terrain,
                     settings=_settings(args.set), grid_shape=grid,
                     region=_region(args.region, chart.ndim), maps=args.maps, erosion=args.erosion,
                     check=args.check, scheduler=args.scheduler, workers=args.workers, cache=args.cache,
                     keep=keep, ref=args.chart_ref, strict_entry=not args.thesis_contact, passive=args.passive,
                     **cli_metastable.build_options(args))
    cli_metastable.augment(tg, args, plan=hasattr(args, "risk_budget"))      # issue 18: noise, uncertainty
    return tg


def _graph_plots(tg, folder, plan_path=None):
    import os

    from climb.planner.figures.planning import plot_basins, plot_graph
    os.makedirs(folder, exist_ok=True)
    return [plot_basins(tg, os.path.join(folder, f"{tg.model.name}_basins.png")),
            plot_graph(tg, os.path.join(folder, f"{tg.model.name}_graph.png"), plan_path)]


def cmd_graph(args):
    tg = _graph_from_args(args)
    d = tg.to_dict()
    if args.out:
        tg.write(args.out)
        d["out"] = args.out
    if args.plot:
        d["plots"] = _graph_plots(tg, args.plot)
    if args.json:
        _emit_json(d)
        return
    st = d["stats"]
    sec = d["section"]
    sec_text = f"{sec['name']} in ({', '.join(sec['chart'])})" + (
        f", {sec['solved']} from guard {sec['from_guard']} = 0 nearest {sec['reference']:.4g}" if sec.get("solved") else "")
    print(f"{tg.model.desc['title']}: {len(tg.nodes)} nodes ({st['nodes_with_gait']} with a gait), "
          f"{tg.G.number_of_edges()} edges; section {sec_text}; grid {'x'.join(map(str, d['grid']['shape']))} "
          f"({tg.maps} maps a cell, erosion {tg.erosion}); {st['maps']} maps in {st['seconds']:.1f} s ({', '.join(st['engine'])})")
    for n in d["nodes"]:
        g = n["gait"]
        if g:
            print(f"  {n['id']:<28} period {g['period']}, max|mu| {g['max_abs_multiplier']:.3f}, "
                  f"climb {g['climb_per_leap'] * 1e3:+.1f} mm/leap, basin {n['basin_cells']} cells "
                  f"({n['eroded_basin_cells']} eroded), {n['spurious_groups']} spurious group(s)"
                  + cli_metastable.print_node(n))
        else:
            print(f"  {n['id']:<28} no gait: {n['reason']}" + cli_metastable.print_node(n))
    line = f"edges: {st['edges_by_cells']} by the cell mapping"
    if "edges_by_simulation" in st:
        line += (f", {st['edges_by_simulation']} by simulation ({st['edges_by_both']} both, "
                 f"{st['edges_cells_only']} cells only, {st['edges_simulation_only']} simulation only)")
    print(line)
    for e in d["edges"]:
        mg = "-" if e["margin"] is None else f"{e['margin']:.1f}"
        print(f"  {e['from']:<28} -> {e['to']:<28} {e['kind']:<10} margin {mg} cells, {e['leaps']} leaps"
              + cli_metastable.print_edge(e))
    for k in ("out", "plots"):
        if k in d:
            print(f"  {k}: {d[k]}")


def cmd_plan(args):
    from climb.planner.planning.graph import load_graph
    from climb.planner.planning.plan import parse_node, plan, plan_sequence
    from climb.planner.planning.terrain import load_terrain
    if args.graph:
        tg = load_graph(args.graph)
        if tg.model.name != args.model:
            raise CliError(f"graph file {args.graph} is a graph of {tg.model.name}, not {args.model}")
        cli_metastable.augment(tg, args, plan=True)
    else:
        if args.terrain_sequence:
            cli_metastable.check_terrain_file(args.terrain_sequence)     # a bad file fails before any basin
        tg = _graph_from_args(args)
    start = parse_node(tg, getattr(args, "from"))
    via = [parse_node(tg, v) for v in args.via or []]
    goal = parse_node(tg, args.to) if args.to else None
    seq = None
    pl = cli_metastable.plan(tg, args, start, via, goal)        # issue 18: risk, robust, measured profiles
    if pl is not None:
        pass
    elif args.terrain_sequence:
        seq = load_terrain(args.terrain_sequence, parameter=tg.terrain)
        pl = plan_sequence(tg, seq, start, goal, via, cost=args.cost, transients=args.transients)
    else:
        if goal is None:
            raise CliError("--to is needed without --terrain-sequence")
        pl = plan(tg, start, goal, via, cost=args.cost, method=args.search)
    cli_metastable.after_plan(tg, args, pl, seq)          # issue 18: success over --uncertain
    d = pl.to_dict(tg.model.name)
    if args.plot and pl.found:
        import os

        from climb.planner.figures.planning import plot_run
        os.makedirs(os.path.dirname(os.path.abspath(args.plot)), exist_ok=True)
        d["plots"] = [plot_run(tg, pl, args.plot, seq)] + _graph_plots(tg, os.path.dirname(os.path.abspath(args.plot)),
                                                                       pl.path)
    if not pl.found:
        raise CliError(f"no plan: {pl.reason}", code=3, payload=d if args.json else None)
    if args.json:
        _emit_json(d)
        return
    print(f"plan ({args.cost}, cost {pl.cost:g}): " + " -> ".join(pl.path))
    for s in pl.switches:
        at = "" if s["at_height"] is None else f" at {s['at_height']:.3f} m"
        print(f"  {s['kind']:<10} {s['from']} -> {s['to']}{at}")
    sim = pl.simulation
    print(f"verified by simulation: {sim['leaps']} leaps, outcome {sim['outcome']}, "
          f"gained {sim['height_gained']:.3f} m")
    for line in cli_metastable.print_plan(d):
        print(line)
    for a in pl.attempts:
        print(f"  rejected: {' -> '.join(a['path'])}: edge {a['failed_edge']} fails ({a['outcome']} at leap {a['leap']})")
    for f in d.get("plots", []):
        print(f"  figure: {f}")


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


def _nonnegative_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return v


def _positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not (v > 0 and v != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def _orbit_arguments(s):
    """Arguments shared by the commands that run a model from a section point."""
    s.add_argument("model")
    s.add_argument("--set", action="append", metavar="NAME=VALUE", help="SI value; angles also as 30deg")
    s.add_argument("--section")
    s.add_argument("--guess", action="append", metavar="V1,V2,...", help="starting section state (repeatable)")
    s.add_argument("--thesis-contact", action="store_true",
                   help="a stance may begin with the normal force pulling (the thesis's reading); "
                        "default: that is the outcome zero_length_stance")
    s.add_argument("--json", action="store_true")


class _Parser(argparse.ArgumentParser):
    """Usage errors are one line too (argparse would print the whole usage first)."""

    def error(self, message):
        sys.stderr.write(f"climb: error: {self.prog.split()[-1]}: {_one_line(message)} (see {self.prog} --help)\n")
        sys.exit(EXIT_BAD_INPUT)


def build_parser():
    ap = _Parser(prog="climb", description="Dynamics toolchain for dynamic climbing robots.")
    ap.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = ap.add_subparsers(dest="command", required=True)

    s = sub.add_parser("models", help="list the models and their specs")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_models)

    s = sub.add_parser("derive", help="derive models from their specs into generated/")
    s.add_argument("model", nargs="?", help="a built-in model name, or a spec file (.toml)")
    s.add_argument("--all", action="store_true")
    s.add_argument("--check", action="store_true", help="exit 1 if generated/ is not what the specs give")
    s.add_argument("--out", metavar="DIR", help="output root for a spec given as a file (default generated/)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_derive)

    s = sub.add_parser("params", help="dimensional parameters and nondimensional groups of a model")
    s.add_argument("model")
    s.add_argument("--set", action="append", metavar="NAME=VALUE", help="SI value; angles also as 30deg")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_params)

    s = sub.add_parser("run", help="the main job on the built-in default model")
    s.add_argument("--out", default="climb-out", help="folder for the figures")
    s.set_defaults(func=cmd_run)

    s = sub.add_parser("fixed-point", help="periodic orbit of a Poincare map by shooting, with exact multipliers")
    _orbit_arguments(s)
    s.add_argument("--period", type=_positive_int, default=1)
    # -- trust (issue 11): accuracy of the reported orbit
    s.add_argument("--rtol", type=_positive_float, default=1e-8,
                   help="relative tolerance the orbit is verified to (independent solve_ivp map; default 1e-8)")
    s.add_argument("--atol", type=_positive_float, default=1e-10,
                   help="absolute tolerance of the verification (default 1e-10)")
    s.set_defaults(func=cmd_fixed_point)

    s = sub.add_parser("simulate", help="event-located hybrid simulation over N leaps")
    _orbit_arguments(s)
    s.add_argument("--leaps", type=_positive_int, default=10)
    s.add_argument("--friction", type=_nonnegative_float, help="friction coefficient: leaving the cone ends the run")
    s.add_argument("--step", type=float, help="ground step dy [m] (models with dy)")
    s.add_argument("--step-leap", type=_positive_int, default=1, help="leap from which --step applies")

    s.add_argument("--plot", metavar="FILE.png")
    # -- trust (issue 11): accuracy of the reported section points
    s.add_argument("--rtol", type=_positive_float, default=1e-8, help="tolerance the section points are checked to")
    s.add_argument("--atol", type=_positive_float, default=1e-10)
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("dtar", help="DTAR climbing conditions, climb rate and parameter maps")
    s.add_argument("--set", action="append", metavar="NAME=VALUE")
    s.add_argument("--map", metavar="P1,P2")
    s.add_argument("--out", metavar="FILE.png")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_dtar)

    s = sub.add_parser("audit", help="check a paper's printed equations and tables against the derived model")
    s.add_argument("model")
    s.add_argument("--published", metavar="FILE.toml", help="transcribed equations (default: the thesis)")
    s.add_argument("--out", metavar="REPORT.md")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_audit)

    # -- compiled engine (issue 8) --
    s = sub.add_parser("export-c", help="a self-contained C package of a model's compiled engine "
                       "(Makefile, CMake, example program, golden tests)")
    s.add_argument("model")
    s.add_argument("--out", required=True, help="directory to write the package into")
    s.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="parameters of the golden vectors (SI; angles also 30deg)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_export_c)
    # -- end compiled engine --
    s = sub.add_parser("bench", help="benchmarks against a plain scipy implementation, same run")
    s.add_argument("--repeats", type=_positive_int, default=20)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_bench)
    # -- nonlinear analysis (issue 10) --
    s = sub.add_parser("continue", help="pseudo-arclength continuation of periodic orbits, bifurcations, "
                                        "branch switching at period doublings")
    _orbit_arguments(s)
    s.add_argument("--param", required=True, help="parameter or nondimensional group to continue")
    s.add_argument("--range", required=True, metavar="A:B")
    s.add_argument("--period", type=_positive_int, default=1)
    s.add_argument("--no-switch", action="store_true", help="do not follow the period-2k branches")
    s.add_argument("--param2", help="continue the located doublings and folds in this second parameter")
    s.add_argument("--range2", metavar="C:D")
    s.add_argument("--at", action="append", metavar="VALUE",
                   help="with --param2: where the curve crosses --param = VALUE (repeatable)")
    s.add_argument("--plot", metavar="FILE.png")
    s.set_defaults(func=cmd_continue)

    s = sub.add_parser("sweep", help="orbit diagram by forward iteration: attractors, periods, climb, "
                                     "Lyapunov exponents")
    _orbit_arguments(s)
    s.add_argument("--param", required=True, help="parameter or nondimensional group to sweep")
    s.add_argument("--range", required=True, metavar="A:B:STEP")
    s.add_argument("--ics", type=_positive_int, default=20, help="initial conditions per value "
                   "(the --guess points first, the rest a Sobol sample of the section's search box)")
    s.add_argument("--leaps", type=_positive_int, default=300)
    s.add_argument("--discard", type=int, default=200, help="transient leaps not recorded")
    s.add_argument("--lyapunov-leaps", type=int, default=100, help="leaps for each attractor's exponent (0: none)")
    s.add_argument("--plot", metavar="FILE.png")
    s.set_defaults(func=cmd_sweep)

    s = sub.add_parser("reproduce", help="recompute the thesis's bifurcation figures into a gallery (gallery.md + PNGs)")
    s.add_argument("--fast", action="store_true", help="smaller sweeps: minutes on 2 cores")
    s.add_argument("--out", default="docs", metavar="DIR", help="writes DIR/gallery.md and DIR/gallery/*.png")
    s.add_argument("--only", metavar="ENTRY,...", help="a partial gallery of these entries only (use with --out)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_reproduce)
    # -- end of nonlinear analysis --

    # -- basins, transition graphs and plans (issue 9) --
    def graph_options(s, required):
        s.add_argument("--controller", required=required, metavar="NAME=V1,V2,...")
        s.add_argument("--terrain", required=required, metavar="NAME=V1,V2,...")
        s.add_argument("--set", action="append", metavar="NAME=VALUE", help="SI value; angles also as 30deg")
        s.add_argument("--section", help="Poincare section (default: the model's first)")
        s.add_argument("--chart", metavar="C1,C2", help="coordinates kept of a 3-D section (the clock is solved)")
        s.add_argument("--chart-ref", type=float, metavar="TAU", help="solve the clock nearest this value (default pi)")
        s.add_argument("--grid", metavar="NxM", help="cells per chart coordinate (default 30 each)")
        s.add_argument("--region", metavar="LO:HI,LO:HI", help="grid region per chart coordinate")
        s.add_argument("--maps", type=_positive_int, default=10, help="section maps per cell")
        s.add_argument("--erosion", type=int, default=1, choices=range(0, 20), metavar="CELLS")
        s.add_argument("--check", choices=("cells", "simulation"), default="cells")
        s.add_argument("--passive", choices=("mapped", "direct"), default="mapped",
                       help="passive edge: the attractor mapped once in the new terrain (Fig 6.7, default) "
                            "or the attractor itself in the new basin")
        s.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler (default: local processes)")
        s.add_argument("--workers", type=_positive_int, help="local processes, one node a task (default: one process that batches every node through the compiled engine, which uses both cores; the CPU count without it)")
        s.add_argument("--cache", metavar="DIR", help="keep finished basins here; a rerun resumes")
        s.add_argument("--thesis-contact", action="store_true",
                       help="a stance may begin with the normal force pulling (the thesis's reading)")
        s.add_argument("--json", action="store_true")
        cli_metastable.add_graph_options(s)

    s = sub.add_parser("graph", help="basins and the transition graph over controller x terrain (Ch 6)")
    s.add_argument("model")
    graph_options(s, True)
    s.add_argument("--out", metavar="FILE.json|FILE.graphml")
    s.add_argument("--plot", metavar="DIR", help="basin mosaic and graph figures")
    s.set_defaults(func=cmd_graph)

    s = sub.add_parser("plan", help="a plan on a transition graph, verified by simulation (Ch 6)")
    s.add_argument("model")
    s.add_argument("--graph", metavar="FILE.json", help="a graph written by climb graph --out")
    graph_options(s, False)
    s.add_argument("--from", required=True, metavar="NAME=V,NAME=V")
    s.add_argument("--via", action="append", metavar="NAME=V,NAME=V")
    s.add_argument("--to", metavar="NAME=V,NAME=V")
    s.add_argument("--terrain-sequence", metavar="FILE.toml")
    s.add_argument("--cost", default="switches", choices=("switches", "leaps", "time", "energy", "risk", "robust"))
    cli_metastable.add_plan_options(s)
    s.add_argument("--search", default="dijkstra", choices=("dijkstra", "astar"))
    s.add_argument("--plot", metavar="FILE.png", help="the simulated run (graph figures beside it)")
    s.set_defaults(func=cmd_plan)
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
        print(f"climb: error: {_one_line(exc)}", file=sys.stderr)
        return exc.code
    except (ValueError, KeyError, RuntimeError, OSError, ArithmeticError) as exc:
        if args.debug:
            raise
        msg = _one_line(str(exc).splitlines()[0]) if str(exc).strip() else type(exc).__name__
        if getattr(args, "json", False):
            _emit_json({"error": msg})
        print(f"climb: error: {msg}", file=sys.stderr)
        return exit_code_for(type(exc))
    except KeyboardInterrupt:
        print("climb: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # anything else is a bug: still one line unless --debug
        if args.debug:
            raise
        print(f"climb: internal error: {type(exc).__name__}: {_one_line(str(exc).splitlines()[0]) if str(exc).strip() else ''} "
              "(rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
