"""Pareto fronts of two gait quantities by the epsilon-constraint method with warm starts.

The two ends of the front are the verified optima of each quantity alone (planner.optimize.solve,
under the user's own bounds). In between, the first quantity is optimised with the second bounded
by epsilon, epsilon stepping from its value at the first optimum towards its own optimum: one NLP
(the bound is an NLP parameter), each point solved from the previous point's primal and dual
solution, each verified like any optimum before it is reported.
"""
from __future__ import annotations

import copy
import time

import numpy as np

from .quantities import QUANTITIES
from .solve import NoFeasibleGait, Optimizer, Problem, optimize, verified_result
from .transcription import Guess
from .verify import NotVerified


def pareto_front(model, first, second, points=8, sense=None, vary=(), constraints=(), period=1, section=None,
                 settings=None, motor=None, starts=6, expand=True):
    """The front as a JSON-ready dict: its two anchors and `points` verified points in all."""
    t0 = time.perf_counter()
    for name in (first, second):
        if name not in QUANTITIES:
            from ..sim.model import ModelError
            raise ModelError(f"--pareto: unknown quantity '{name}' (valid: {', '.join(QUANTITIES)})")
    s1 = sense if sense is not None else QUANTITIES[first].natural
    s2 = QUANTITIES[second].natural
    pb1 = Problem(model, first, s1, vary, constraints, period, section, settings, motor)
    opt1 = Optimizer(pb1, expand=expand)
    a = optimize(None, None, problem=pb1, optimizer=opt1, starts=starts)
    pb2 = Problem(pb1.model, second, s2, vary, constraints, period, section, settings, motor)
    b = optimize(None, None, problem=pb2, optimizer=Optimizer(pb2, expand=expand), starts=starts)
    e_from, e_to = a["gait"][second], b["gait"][second]
    op = "<=" if s2 < 0 else ">="
    front = [_point(a, first, second, None, a["nlp"]["seconds_total"])]
    eps = np.linspace(e_from, e_to, max(points, 2))[1:-1]
    pb_eps = copy.copy(pb1)
    pb_eps.constraints = pb1.constraints + [(second, op, float(eps[0]) if len(eps) else e_to)]
    best = max((r for r in opt1.solves if r["res"]["success"]), key=lambda r: s1 * r["objective"])
    theta, s, T, _rest = best["nlp"].unpack(best["res"]["z"])
    guess = Guess(s, T, theta, best["nlp"].sequence)
    opt_eps = Optimizer(pb_eps, expand=expand)
    warm, skipped = None, []
    for e in eps:
        t = time.perf_counter()
        pb_eps.constraints[-1] = (second, op, float(e))
        rec = opt_eps.solve_from(guess, warm=warm)
        if not rec["res"]["success"]:
            skipped.append({"epsilon": float(e), "status": rec["res"]["status"]})
            continue
        try:
            r = verified_result(pb_eps, rec)
        except NotVerified as exc:
            skipped.append({"epsilon": float(e), "status": f"not verified: {exc}"})
            continue
        warm = rec
        front.append(_point(r, first, second, float(e), time.perf_counter() - t))
    front.append(_point(b, first, second, None, b["nlp"]["seconds_total"]))
    if len(front) < 2:
        raise NoFeasibleGait("no point of the Pareto front could be verified")
    return {
        "model": pb1.model.name, "section": pb1.section.name, "period": period,
        "objectives": [{"quantity": first, "sense": "maximize" if s1 > 0 else "minimize", "unit": QUANTITIES[first].unit},
                       {"quantity": second, "sense": "maximize" if s2 > 0 else "minimize",
                        "unit": QUANTITIES[second].unit}],
        "box": a["box"], "constraints": a["constraints"], "motor": a["motor"],
        "points": front, "skipped": skipped,
        "seconds_total": time.perf_counter() - t0,
        "seconds_per_warm_point": float(np.mean([q["seconds"] for q in front[1:-1]])) if len(front) > 2 else None,
    }


def _point(res, first, second, epsilon, seconds):
    g = res["gait"]
    return {first: g[first], second: g[second], "epsilon": epsilon, "optimum": res["optimum"],
            "multipliers": g["multipliers"], "active_constraints": res["active_constraints"],
            "verified": bool(g.get("accuracy", {}).get("verified")), "seconds": seconds}
