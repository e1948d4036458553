"""Benchmark of the thesis-size transition graphs (issue 9), against one careful scipy map.

    .venv/bin/python benchmarks/graph_bench.py                       # thesis size: 30x30 cells, 10 maps
    .venv/bin/python benchmarks/graph_bench.py --grid 10x10 --maps 3 # a quick look

Graphs (both with the true-map check of every group and --check simulation):
  ParkourBot Sec 6.4: psi0 = 0.2, 0.35, 0.5, 0.65 rad x d = 0.35, 0.5167, 0.6833, 0.85 m (16 nodes)
  DSAC Sec 6.3: A = 0.5 ... 1.8 rad (6) x d_wall = 0.03 ... 0.07 m (5), I1 = 1e-3, omega = 8 (30 nodes)

The baseline is one DSAC release-to-release map by the careful scipy code of climb.bench
(`careful_scipy_dsac`: sympy-lambdified dynamics, solve_ivp DOP853 at rtol 1e-11 with directed events), measured in
the same run; each graph's time is printed in seconds and as a multiple of that map. Targets
(with the compiled engine, on 2 cores): ParkourBot <= 5 s, DSAC <= 10 s. Which engine ran is printed:
without the compiled engine the CasADi Simulator path takes minutes.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np


def scipy_map_seconds(repeats=5):
    from climb.bench import CASE, careful_scipy_dsac
    from climb.planner.sim.model import load_model
    from climb.planner.sim.shooting import find_fixed_point
    m = load_model("dsac")
    p = m.with_params(CASE)
    s = np.array(find_fixed_point(m, "release", p).points[0])
    f = careful_scipy_dsac(p)
    f(s)
    t0 = time.perf_counter()
    for _ in range(repeats):
        f(s)
    return (time.perf_counter() - t0) / repeats


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="30x30")
    ap.add_argument("--maps", type=int, default=10)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--only", choices=("parkourbot", "dsac"))
    args = ap.parse_args()
    from climb.planner.planning.cellmap import parse_grid
    from climb.planner.planning.graph import build_graph
    from climb.planner.sim.model import load_model

    t_scipy = scipy_map_seconds()
    print(f"one scipy DSAC map (baseline, this run): {t_scipy * 1e3:.1f} ms")
    shape = parse_grid(args.grid, 2)
    cases = {
        "parkourbot": dict(section="touchdown", controller=("psi0", [0.2, 0.35, 0.5, 0.65]),
                           terrain=("d", [0.35, 0.5167, 0.6833, 0.85]),
                           # the spec's default drag reading of Eq 5.3 (reproduces Fig 5.6)
                           settings={"zeta0_hat": 0.85}),
        "dsac": dict(section="release", controller=("A", [0.5, 0.76, 1.02, 1.28, 1.54, 1.8]),
                     terrain=("d_wall", [0.03, 0.04, 0.05, 0.06, 0.07]), settings={"I1": 1e-3, "omega": 8},
                     region=([0.0, -12.0], [1.0, 0.0]), strict_entry=False),
    }
    out = {"scipy_map_s": t_scipy}
    for name, c in cases.items():
        if args.only and name != args.only:
            continue
        m = load_model(name)
        t0 = time.perf_counter()
        tg = build_graph(m, c["section"], c["controller"], c["terrain"], c["settings"], grid_shape=shape,
                         region=c.get("region"), maps=args.maps, erosion=1, check="simulation",
                         workers=args.workers, strict_entry=c.get("strict_entry", True))
        dt = time.perf_counter() - t0
        st = tg.stats
        out[name] = {"seconds": dt, "scipy_maps": dt / t_scipy, "engine": st["engine"], "maps": st["maps"],
                     "nodes": len(tg.nodes), "with_gait": st["nodes_with_gait"], "edges_by_cells": st["edges_by_cells"],
                     "edges_by_simulation": st["edges_by_simulation"]}
        print(f"{name}: {len(tg.nodes)} nodes ({st['nodes_with_gait']} with a gait), grid {args.grid}, "
              f"{args.maps} maps a cell: {dt:.1f} s = {dt / t_scipy:.0f} scipy maps; {st['maps']} maps "
              f"({', '.join(st['engine'])}, {dt / max(st['maps'], 1) * 1e6:.0f} us a map); edges {st['edges_by_cells']} "
              f"by cells, {st['edges_by_simulation']} by simulation")
    print(json.dumps(out, default=float))



if __name__ == "__main__":
    main()
