"""Benchmark of planning beyond Chapter 6 (issue 18), against one careful scipy map.

    .venv/bin/python benchmarks/metastable_bench.py            # the targets' sizes
    .venv/bin/python benchmarks/metastable_bench.py --json

1. The ParkourBot's 16-node graph of Sec 6.4 (30 x 30 cells, 10 maps a cell, --check simulation)
   with metastability under noise (state sigma 0.01 m/s, 20 sampled maps a cell: 288,000 maps):
   target <= 20 s on 2 cores for the graph with its chains.
2. Monte-Carlo verification of plans over 1,000 noisy runs each (the compiled engine, one batch a
   leap): a plan that dwells in a metastable node within a risk budget, and the 5-switch plan of
   Sec 6.4 (62 leaps): target <= 30 s each.
3. For scale: the success probabilities of every edge over 100 robots of an uncertainty set.

The baseline is one DSAC release-to-release map by climb.bench's careful scipy code (solve_ivp
DOP853 at rtol 1e-11 with directed events), measured in the same run; every time is printed in
seconds and as a multiple of that map (the machine is shared: compare the multiples).
"""
from __future__ import annotations

import argparse
import json
import time

from graph_bench import scipy_map_seconds


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="30x30")
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from climb.planner.planning.cellmap import parse_grid
    from climb.planner.planning.graph import build_graph
    from climb.planner.planning.metastable import graph_metastability, parse_noise
    from climb.planner.planning.plan import parse_node, plan
    from climb.planner.planning.risk import monte_carlo_plan, verified_risk_plan
    from climb.planner.planning.robust import parse_uncertain, robust_edges
    from climb.planner.sim.model import load_model

    t_scipy = scipy_map_seconds()
    out = {"scipy_map_s": t_scipy}

    def report(key, seconds, target=None, extra=""):
        out[key] = {"seconds": seconds, "scipy_maps": seconds / t_scipy, **({"target_s": target} if target else {})}
        verdict = "" if target is None else (" (target <= %g s: %s)" % (target, "met" if seconds <= target else "MISSED"))
        if not args.json:
            print(f"{key}: {seconds:.2f} s = {seconds / t_scipy:.0f} scipy maps{verdict}{extra}")

    if not args.json:
        print(f"one scipy DSAC map (baseline, this run): {t_scipy * 1e3:.1f} ms")
    m = load_model("parkourbot")
    t0 = time.perf_counter()
    tg = build_graph(m, "touchdown", ("psi0", [0.2, 0.35, 0.5, 0.65]), ("d", [0.35, 0.5167, 0.6833, 0.85]),
                     {"zeta0_hat": 0.85}, grid_shape=parse_grid(args.grid, 2), maps=10, erosion=1, check="simulation",
                     progress=False)
    t_graph = time.perf_counter() - t0
    t1 = time.perf_counter()
    st = graph_metastability(tg, parse_noise(["state=0.01"], m, tg.chart), samples=20, seed=0)
    t_meta = time.perf_counter() - t1
    report("parkourbot_graph", t_graph, extra=f" ({tg.stats['maps']} maps, {', '.join(tg.stats['engine'])})")
    report("parkourbot_metastability", t_meta, extra=f" ({st['chain_maps']} sampled maps, chains "
                                                     f"{st['chain_seconds']:.2f} s; metastable: "
                                                     f"{', '.join(st['metastable_nodes'])})")
    report("parkourbot_graph_with_metastability", t_graph + t_meta, target=20.0)

    a, b = parse_node(tg, "psi0=0.65,d=0.85"), parse_node(tg, "psi0=0.35,d=0.5167")
    t2 = time.perf_counter()
    pl = verified_risk_plan(tg, a, b, risk_budget=0.3, runs=args.runs, seed=0)
    mc = pl.simulation["monte_carlo"]
    report("monte_carlo_risk_plan", time.perf_counter() - t2, target=30.0,
           extra=f" ({' -> '.join(pl.path)}: {mc['successes']}/{mc['runs']} succeed over "
                 f"{pl.simulation['leaps']} leaps)")
    six4 = plan(tg, parse_node(tg, "psi0=0.35,d=0.6833"), parse_node(tg, "psi0=0.65,d=0.35"),
                via=[parse_node(tg, "psi0=0.5,d=0.85")])
    t3 = time.perf_counter()
    mc2 = monte_carlo_plan(tg, six4.path, parse_noise(["state=0.01"], m, tg.chart), runs=args.runs, seed=0)
    report("monte_carlo_sec_6_4_plan", time.perf_counter() - t3, target=30.0,
           extra=f" ({len(six4.path) - 1} switches: {mc2['successes']}/{mc2['runs']} succeed)")
    t4 = time.perf_counter()
    robust_edges(tg, parse_uncertain(["k=525±5%", "c_zeta=1.54±20%"], m, exclude=("psi0", "d")), samples=100, seed=0)
    report("robust_edges_100_robots", time.perf_counter() - t4,
           extra=f" ({tg.G.number_of_edges()} edges)")
    if args.json:
        print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
