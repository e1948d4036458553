"""`climb graph` and `climb plan` (Chapter 6, issue 9): basins and the transition graph over
controller x terrain, and plans on it verified by simulation (planner.planning.plan)."""
from __future__ import annotations

import os

from . import metastable
from .errors import CliError
from .output import emit_json


def _graph_options(args):
    """The graph options as planner.planning.plan.graph_from_options takes them."""
    if not args.controller or not args.terrain:
        raise CliError("a graph needs --controller NAME=V1,V2,... and --terrain NAME=V1,V2,... (or --graph FILE)")
    from climb.planner.sim.model import parse_settings
    return dict(controller=args.controller, terrain=args.terrain, settings=parse_settings(args.set),
                section=args.section, chart=args.chart, chart_ref=args.chart_ref, grid=args.grid, region=args.region,
                maps=args.maps, erosion=args.erosion, check=args.check, scheduler=args.scheduler,
                workers=args.workers, cache=args.cache, strict_entry=not args.thesis_contact, passive=args.passive,
                **metastable.build_options(args))


def cmd_graph(args):
    from climb.planner.figures.planning import plot_graph_figures
    from climb.planner.planning.plan import graph_from_options
    tg = graph_from_options(args.model, models=args.models, **_graph_options(args))
    metastable.augment(tg, args)                  # issue 18: noise, uncertainty
    d = tg.to_dict()
    if args.out:
        tg.write(args.out)
        d["out"] = args.out
    if args.plot:
        d["plots"] = plot_graph_figures(tg, args.plot)
    if args.json:
        emit_json(d)
        return
    st = d["stats"]
    sec = d["section"]
    guard = sec.get("from_guard")
    if sec.get("sliding_guards"):         # planner.planning.chart: the slip modes' release where mu is finite
        sg = sec["sliding_guards"]
        guard = f"{sg['positive']} / {sg['negative']} ({guard} where {sg['friction']} = inf)"
    sec_text = f"{sec['name']} in ({', '.join(sec['chart'])})" + (
        f", {sec['solved']} from guard {guard} = 0 nearest {sec['reference']:.4g}" if sec.get("solved") else "")
    print(f"{tg.model.desc['title']}: {len(tg.nodes)} nodes ({st['nodes_with_gait']} with a gait), "
          f"{tg.G.number_of_edges()} edges; section {sec_text}; grid {'x'.join(map(str, d['grid']['shape']))} "
          f"({tg.maps} maps a cell, erosion {tg.erosion}); {st['maps']} maps in {st['seconds']:.1f} s "
          f"({', '.join(st['engine'])})")
    for n in d["nodes"]:
        g = n["gait"]
        if g:
            print(f"  {n['id']:<28} period {g['period']}, max|mu| {g['max_abs_multiplier']:.3f}, "
                  f"climb {g['climb_per_leap'] * 1e3:+.1f} mm/leap, basin {n['basin_cells']} cells "
                  f"({n['eroded_basin_cells']} eroded), {n['spurious_groups']} spurious group(s)"
                  + metastable.print_node(n))
        else:
            print(f"  {n['id']:<28} no gait: {n['reason']}" + metastable.print_node(n))
    line = f"edges: {st['edges_by_cells']} by the cell mapping"
    if "edges_by_simulation" in st:
        line += (f", {st['edges_by_simulation']} by simulation ({st['edges_by_both']} both, "
                 f"{st['edges_cells_only']} cells only, {st['edges_simulation_only']} simulation only)")
    print(line)
    for e in d["edges"]:
        mg = "-" if e["margin"] is None else f"{e['margin']:.1f}"
        print(f"  {e['from']:<28} -> {e['to']:<28} {e['kind']:<10} margin {mg} cells, {e['leaps']} leaps"
              + metastable.print_edge(e))
    for k in ("out", "plots"):
        if k in d:
            print(f"  {k}: {d[k]}")


def cmd_plan(args):
    from climb.planner.planning.plan import plan_from_options
    if not args.to and not args.terrain_sequence:
        raise CliError("--to is needed without --terrain-sequence")
    tg, pl, seq = plan_from_options(args.model, getattr(args, "from"), args.to, args.via, graph_file=args.graph,
                                    graph_options=None if args.graph else _graph_options(args),
                                    terrain_sequence=args.terrain_sequence, cost=args.cost, search=args.search,
                                    models=args.models, transients=args.transients,
                                    prepare=lambda tg: metastable.augment(tg, args, plan=True),
                                    planner=lambda tg, start, via, goal: metastable.plan(tg, args, start, via, goal),
                                    check_terrain=metastable.check_terrain_file)
    metastable.after_plan(tg, args, pl, seq)      # issue 18: success over --uncertain
    d = pl.to_dict(tg.model.name)
    if args.plot and pl.found:
        from climb.planner.figures.planning import plot_graph_figures, plot_run
        folder = os.path.dirname(os.path.abspath(args.plot))
        os.makedirs(folder, exist_ok=True)
        d["plots"] = [plot_run(tg, pl, args.plot, seq)] + plot_graph_figures(tg, folder, pl.path)
    if not pl.found:
        raise CliError(f"no plan: {pl.reason}", code=3, payload=d if args.json else None)
    if args.json:
        emit_json(d)
        return
    print(f"plan ({args.cost}, cost {pl.cost:g}): " + " -> ".join(pl.path))
    for s in pl.switches:
        at = "" if s["at_height"] is None else f" at {s['at_height']:.3f} m"
        print(f"  {s['kind']:<10} {s['from']} -> {s['to']}{at}")
    sim = pl.simulation
    print(f"verified by simulation: {sim['leaps']} leaps, outcome {sim['outcome']}, "
          f"gained {sim['height_gained']:.3f} m")
    for line in metastable.print_plan(d):
        print(line)
    for a in pl.attempts:
        print(f"  rejected: {' -> '.join(a['path'])}: edge {a['failed_edge']} fails ({a['outcome']} at leap {a['leap']})")
    for f in d.get("plots", []):
        print(f"  figure: {f}")
