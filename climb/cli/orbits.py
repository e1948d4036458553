"""`climb fixed-point` (a verified periodic orbit, planner.sim.accuracy) and `climb simulate`
(N verified leaps, planner.sim.simulate; `climb simulate dtar` is the DTAR's, .dtar)."""
from __future__ import annotations

from .errors import EXIT_OUTCOME, CliError
from .output import emit_json


def cmd_fixed_point(args):
    from climb.planner.sim.accuracy import find_verified_fixed_point
    from climb.planner.sim.model import model_with_settings, parse_guesses, parse_settings, section_name
    from climb.planner.sim.shooting import orbit_to_dict
    m, p, controls = model_with_settings(args.model, parse_settings(args.set), models=args.models)
    section = section_name(m, args.section, p)
    if controls and args.period % 2:
        raise CliError("alternating _L/_R controls need an even --period")
    # every reported orbit is verified by an independent error-controlled integration
    orbit = find_verified_fixed_point(m, section, p, period=args.period, guesses=parse_guesses(args.guess),
                                      controls=controls, strict_entry=not args.thesis_contact,
                                      rtol=args.rtol, atol=args.atol,
                                      search="all" if args.all else None, verify_others=args.all)
    d = orbit_to_dict(m, orbit, all_orbits=args.all)
    if args.json:
        emit_json(d)
        return
    print(f"{m.desc['title']}: period-{args.period} orbit on section {section} "
          f"({'stable' if orbit.stable else 'unstable'}, max |multiplier| {orbit.max_abs_multiplier:.4f})")
    for i, pt in enumerate(orbit.points):
        print(f"  point {i + 1}: " + ", ".join(f"{n}={v:.6g}" for n, v in zip(orbit.state_names, pt)))
    print("  multipliers: " + ", ".join(f"{mu.real:.5f}{mu.imag:+.5f}j" for mu in orbit.multipliers))
    modes = d.get("contact_modes") or []
    if any(mo != "stick" for mo in modes):
        print(f"  stance modes: {' -> '.join(modes + ['release'])}")
    print(f"  climb per leap {orbit.climb_per_leap:.5g} m, flight {orbit.flight_time:.4g} s, "
          f"stance {orbit.stance_time:.4g} s per leap")
    _print_touches(d.get("touches"))
    if orbit.work:
        eff = "n/a" if orbit.efficiency is None else f"{orbit.efficiency:.4g}"
        print(f"  motor work {orbit.work:.5g} J per period, efficiency {eff}")
    acc = orbit.accuracy
    print(f"  verified: an independent solve_ivp map agrees to {acc['map_difference']:.2g} "
          f"({acc['error_over_tolerance']:.2g} of atol + rtol|s|, rtol {acc['rtol']:g}, atol {acc['atol']:g}; "
          f"step refinement x{acc['step_refinement']})")
    print(f"  per period: height change {d['height_change_per_period']:.5g} m; "
          + ", ".join(f"{ph} {t:.4g} s" for ph, t in d["phase_durations"].items()))
    if acc.get("reference_note"):
        print(f"  note: {acc['reference_note']}")
    for k, o in enumerate(orbit.others if args.all else []):
        print(f"  other orbit {k + 1}: " + ", ".join(f"{n}={v:.6g}" for n, v in zip(orbit.state_names, o.points[0]))
              + f" ({'stable' if o.stable else 'unstable'}, max |multiplier| {o.max_abs_multiplier:.4f})")
    if orbit.others and not args.all:
        print(f"  {len(orbit.others)} other, less stable orbit(s) found in the search (--all lists them)")


def cmd_simulate(args):
    if args.model == "dtar":
        from .dtar import cmd_simulate_dtar
        return cmd_simulate_dtar(args)
    from climb.planner.figures.trajectory import plot_trajectory
    from climb.planner.sim.model import model_with_settings, parse_guesses, parse_settings, section_name
    from climb.planner.sim.simulate import simulate_leaps
    m, p, controls = model_with_settings(args.model, parse_settings(args.set), models=args.models)
    guesses = parse_guesses(args.guess)
    out, tr, section = simulate_leaps(m, section_name(m, args.section, p), p, args.leaps,
                                      start=guesses[0] if guesses else None, controls=controls,
                                      friction=args.friction, step=args.step, step_leap=args.step_leap,
                                      strict_entry=not args.thesis_contact, rtol=args.rtol, atol=args.atol)
    if args.plot:
        plot_trajectory(m, tr, args.plot, section=section.guard)
        out["plot"] = args.plot
    if args.json:
        emit_json(out)
    else:
        _print_simulation(m, args, out, section)
    if not tr.ok:
        raise CliError(tr.message or tr.outcome, code=EXIT_OUTCOME)


def _print_simulation(m, args, out, section):
    print(f"{m.desc['title']}: {out['leaps_completed']} of {args.leaps} leaps, outcome {out['outcome']}"
          + (f" ({out['message']})" if out["message"] else ""))
    for pt in out["section_points"][-5:]:
        print("  " + ", ".join(f"{n}={v:.6g}" for n, v in zip(section.state_names, pt)))
    _print_touches(out.get("touches"))
    if out["stances"]:
        last = out["stances"][-1]
        ratio = last["max_abs_lambda_t_over_lambda_n"]
        print(f"  last stance: {' -> '.join(last['modes'] + ['release'])}"
              + (f", largest loaded |lambda_t/lambda_n| {ratio:.4g}" if ratio is not None else ""))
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


def _print_touches(td):
    """The smallest gap of each other point that may touch a surface ([touches]; issue 16 item 3)."""
    if not td:
        return
    parts = [f"{pr['point']}-{pr['surface']} {1e3 * pr['min_gap']:.4g} mm" for pr in td["pairs"]]
    print(f"  smallest gaps ({td['reading']}, {td['check_parameter']}; negative: past the surface): " + ", ".join(parts))
