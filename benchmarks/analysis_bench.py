"""Benchmark of the nonlinear analysis (issue 10), as multiples of one careful scipy map.

The baseline is climb.bench's hand-written scipy DSAC map (sympy-lambdified equations,
solve_ivp DOP853 at rtol 1e-11 with directed terminal events), measured in the same run.
Targets (issue 10): the DSAC continuation in omega over [8, 30] at I1 = 1e-3 with branch
switching at the doubling in <= 10 s; an orbit diagram of 200 values x 20 initial conditions
x 300 leaps in <= 30 s with the compiled engine. The orbit diagram runs as `climb sweep` does
by default: the Lyapunov exponent of every attractor over 100 leaps (the compiled engine's
monodromy) and its climb. By default it is measured at 20 of the 200 values (the same range,
all 20 x 300) and extrapolated by values; --full runs the full size. The Lyapunov exponents
are also timed alone on one attractor, compiled-engine monodromy against the CasADi one.
Times on a shared machine vary; the ratios (measured in the same run) are what to compare.

    python benchmarks/analysis_bench.py [--full] [--json]
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from climb.bench import careful_scipy_dsac
    from climb.planner.analysis.continuation import continue_branch
    from climb.planner.analysis.problems import model_problem
    from climb.planner.sim.model import load_model
    from climb.planner.sim.shooting import find_fixed_point
    from climb.planner.analysis.sweep import orbit_diagram

    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10.0})
    orbit = find_fixed_point(m, "release", p, guesses=[[0.4708, -2.4174, 3.4994]])
    s = orbit.points[0]
    scipy_map = careful_scipy_dsac(p)
    scipy_map(s)
    t0 = time.perf_counter()
    n = 5
    for _ in range(n):
        scipy_map(s)
    t_map = (time.perf_counter() - t0) / n

    t0 = time.perf_counter()
    pb, z0, lam0 = model_problem(m, "release", p, "omega", guesses=[s])
    branches, bifs = continue_branch(pb, z0, lam0, 8.0, 30.0)
    t_cont = time.perf_counter() - t0
    pd = [b.value for b in bifs if b.type == "period_doubling" and b.period == 1]

    V, N, L = (200, 20, 300) if args.full else (20, 20, 300)
    t0 = time.perf_counter()
    _pts, engine = orbit_diagram(m, "release", p, "omega", np.linspace(10, 20, V), ics=N, leaps=L,
                                 discard=200, lyapunov_leaps=100)
    t_sweep = time.perf_counter() - t0
    per_map = t_sweep / (V * N * L)
    full_est = t_sweep * 200 / V

    from climb.planner.analysis.lyapunov import lyapunov_spectrum, section_step
    from climb.planner.sim.poincare import Section
    sec = Section(m, "release")
    t_ly = {}
    for eng_name in ("auto", "casadi"):
        t0 = time.perf_counter()
        lyapunov_spectrum(section_step(m, sec, p, engine=eng_name), s, 100)
        t_ly[eng_name] = time.perf_counter() - t0
    res = {
        "scipy_map_ms": t_map * 1e3,
        "continuation_s": t_cont, "continuation_in_scipy_maps": t_cont / t_map,
        "continuation_points": sum(len(b.points) for b in branches), "doubling_at": pd,
        "sweep_size": [V, N, L], "sweep_engine": engine, "sweep_s": t_sweep, "sweep_in_scipy_maps": t_sweep / t_map,
        "sweep_per_map_ms": per_map * 1e3, "sweep_per_map_in_scipy_maps": per_map / t_map,
        "sweep_full_size_estimate_s": full_est,
        "lyapunov_100_leaps_s": {"compiled": t_ly["auto"], "casadi": t_ly["casadi"]},
        "lyapunov_casadi_over_compiled": t_ly["casadi"] / t_ly["auto"],
        "targets": {"continuation_s": 10.0, "sweep_full_size_s": 30.0},
    }
    if args.json:
        json.dump(res, sys.stdout, indent=1)
        print()
        return
    print(f"scipy baseline: one DSAC map {t_map * 1e3:.1f} ms")
    print(f"continuation omega in [8, 30] with branch switching: {t_cont:.1f} s = {t_cont / t_map:.0f} scipy maps "
          f"({res['continuation_points']} points, doubling at {', '.join(f'{v:.6f}' for v in pd)}); target 10 s")
    print(f"orbit diagram {V} x {N} x {L} with exponents ({engine}): {t_sweep:.1f} s = {t_sweep / t_map:.0f} scipy maps, {per_map * 1e6:.1f} us per map = "
          f"{per_map / t_map:.3f} scipy maps; full size 200 x 20 x 300 "
          f"{'measured' if args.full else 'estimated'} {full_est:.0f} s; target 30 s (compiled engine)")
    print(f"Lyapunov spectrum over 100 leaps: {t_ly['auto']:.2f} s with the compiled monodromy, "
          f"{t_ly['casadi']:.2f} s with the CasADi one ({t_ly['casadi'] / t_ly['auto']:.0f}x); "
          f"{t_ly['auto'] / t_map:.0f} and {t_ly['casadi'] / t_map:.0f} scipy maps")


if __name__ == "__main__":
    main()
