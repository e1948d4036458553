"""`climb export-c` (a model's compiled engine as a C package, planner.export) and `climb bench`
(speed against a plain scipy implementation, climb.bench)."""
from __future__ import annotations

from .errors import CliError
from .output import emit_json, log


def cmd_export_c(args):
    from climb.planner.export.c_package import export_c
    from climb.planner.sim.model import load_model, parse_settings
    m = load_model(args.model, models=args.models)
    if m.desc.get("phases") is None:
        raise CliError(f"model {m.name} has no phases")
    summary = export_c(m, args.out, parse_settings(args.set))
    if args.json:
        emit_json(summary)
        return
    print(f"exported {m.name} to {summary['out']}: {len(summary['files'])} files, "
          f"{summary['golden_maps']} golden maps, {summary['cli_cases']} program runs; "
          f"make -C {summary['out']} test sanitize")
    for n in summary["notes"]:
        log(f"  note: {n}")


def cmd_bench(args):
    from climb.bench import run_bench
    res = run_bench(repeats=args.repeats)
    if args.json:
        emit_json(res)
        return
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
