"""Robust plans: success probabilities of the graph's edges and of a plan over a parameter
uncertainty set (a real robot differs from its spec by a few percent).

**The set**: `NAME=VALUE±PCT%` (or `+-`), several: each parameter uniform in VALUE (1 ± PCT/100),
independent of the others. N samples of it are drawn once from a seed (a Latin hypercube,
scipy.stats.qmc), so every edge and the plan are judged on the same N robots.

**An edge** succeeds for a sampled robot when, starting from the source node's nominal attractor,
the robot first settles on its own gait in the source node (`pre` leaps with the source's
controls) and then survives the switch's schedule (the edge's leaps plus `settle`) with the
target's, ending settled (its last two points of the target's period apart lie within
`converge_tol` cells of each other) inside the grid. One task per source node, plain data in and
out, run here or on a dask.distributed scheduler (planner.planning.tasks): the same results.

**A plan** succeeds for a robot when it survives the whole schedule and ends settled; its success
probability is the rate over the N robots with a binomial interval. `plan_robust` maximises the
product of its edges' success probabilities (Dijkstra on -ln p) and then runs the plan itself.
"""
from __future__ import annotations

import math
import re

import networkx as nx
import numpy as np
from scipy.stats import qmc

from ..sim.model import ModelError, load_model
from .cellmap import Chart, Grid
from .leaps import map_rows
from .plan import Plan, _check_gait
from .risk import binomial, schedule_of
from .tasks import run_tasks

_SPEC = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*([^±+]+?)\s*(?:±|\+-|\+/-)\s*([0-9.eE+-]+)\s*%\s*$")


def parse_uncertain(items, model, exclude=()):
    """{name: (value, fraction)} of `NAME=VALUE±PCT%` items; every problem is one ModelError line."""
    out = {}
    for item in items or []:
        m = _SPEC.match(str(item))
        if not m:
            raise ModelError(f"--uncertain expects NAME=VALUE±PCT% (or NAME=VALUE+-PCT%), got '{item}'")
        name, val, pct = m.group(1), m.group(2), m.group(3)
        if name not in model.param_names:
            raise ModelError(f"--uncertain {name}: not a parameter of {model.name} "
                             f"(valid: {', '.join(model.param_names)})")
        if name in exclude:
            raise ModelError(f"--uncertain {name}: it is the graph's controller or terrain (its values are the nodes')")
        if name in out:
            raise ModelError(f"--uncertain {name} is given twice")
        try:
            v, f = float(val), float(pct) / 100.0
        except ValueError:
            raise ModelError(f"--uncertain {name}: '{val}' or '{pct}' is not a number") from None
        if not (math.isfinite(v) and math.isfinite(f)) or f < 0 or f >= 1:
            raise ModelError(f"--uncertain {name}: the value must be finite and the percentage in [0, 100), "
                             f"got {val}±{pct}%")
        out[name] = (v, f)
    return out


def sample_set(unc, n, seed=0):
    """(n, len(unc)) samples of the set: a scrambled Latin hypercube scaled to each interval."""
    if int(n) < 1:
        raise ModelError(f"--samples must be at least 1, got {n}")
    if not unc:
        return np.zeros((int(n), 0))
    u = qmc.LatinHypercube(d=len(unc), seed=int(seed)).random(int(n))
    lo = np.array([v * (1 - f) for v, f in unc.values()])
    hi = np.array([v * (1 + f) for v, f in unc.values()])
    return lo + u * (hi - lo)


def robots(model, params, names, values):
    """One parameter row per sample: `params` with the sampled values of `names` substituted."""
    P = np.repeat(np.asarray(params, float)[None], len(values), 0)
    for j, name in enumerate(names):
        P[:, model.param_names.index(name)] = values[:, j]
    return P


def _settled(chart, grid, a, b, tol):
    return np.all(np.abs(chart.diff(a, b)) <= tol * grid.cell, axis=1)


def _run(m, chart, grid, C, schedule, strict_entry, tol, period):
    """Runs from chart points C through schedule [(rows, start rows, leaps)]: alive and settled."""
    alive = np.ones(len(C), bool)
    hist = [C.copy()]
    for rows, start, leaps in schedule:
        for j in range(leaps):
            idx = np.nonzero(alive)[0]
            if not len(idx):
                return alive
            S = chart.lift(C[idx], rows[idx[0]])
            r = map_rows(m, chart.section, S, (start if j == 0 else rows)[idx], rows[idx], strict_entry=strict_entry,
                         heights=False)
            Ci = chart.into(chart.project(r.images), grid)
            bad = ~r.ok | (grid.index(Ci) < 0)
            alive[idx[bad]] = False
            C[idx[~bad]] = Ci[~bad]
            hist.append(C.copy())
    if len(hist) > period:
        alive &= _settled(chart, grid, hist[-1], hist[-1 - period], tol)
    return alive


def edge_task(task: dict) -> dict:
    """Success of each sampled robot on each switch out of one source node (plain data)."""
    m = load_model(task["model"], root=task.get("root"))
    chart = Chart(m, task["section"], keep=task.get("keep"), ref=task.get("ref"))
    g = task["grid"]
    grid = Grid(g["lo"], g["hi"], g["shape"])
    src = np.asarray(task["source"], float)
    out = []
    for sw in task["switches"]:
        n = len(src)
        C = np.repeat(np.asarray(task["start"], float)[None], n, 0)
        dst = np.asarray(sw["rows"], float)
        first = np.asarray(sw["start_rows"], float)
        ok = _run(m, chart, grid, C, [(src, src, task["pre"]), (dst, first, sw["leaps"])], task["strict_entry"],
                  task["tol"], sw["period"])
        out.append(ok.tolist())
    return {"success": out}


def _rows(tg, node, names, values):
    return robots(tg.model, node.params, names, values)


def robust_edges(tg, unc, samples=100, seed=0, scheduler=None, workers=1, pre=20, settle=3):
    """Success probability of every edge over the sampled robots (module doc), written into the
    edges (success_probability, robust_successes) and tg.stats["robust"]."""
    names = list(unc)
    values = sample_set(unc, samples, seed)
    tol = 2.0 * tg.converge_tol
    by_src = {}
    for u, v, e in tg.G.edges(data=True):
        if tg.node(u).attractor is None or tg.node(v).attractor is None:
            continue
        by_src.setdefault(u, []).append((v, e))
    tasks = []
    for u, outs in by_src.items():
        s = tg.node(u)
        switches = []
        for v, e in outs:
            d = tg.node(v)
            rows = _rows(tg, d, names, values)
            start = rows
            if tg.switch == "flight" and s.terrain == d.terrain:
                start = _rows(tg, s, names, values)
            switches.append({"rows": rows.tolist(), "start_rows": start.tolist(), "period": int(d.attractor["period"]),
                             "leaps": int(e.get("schedule_leaps") or max(int(e.get("leaps") or 1), 1) + settle)})
        tasks.append({"model": tg.model.name, "section": tg.chart.section.name,
                      "keep": tg.chart.keep if tg.chart.solve else None, "ref": tg.chart.ref,
                      "grid": tg.grid.to_dict(), "strict_entry": tg.strict_entry, "tol": tol, "pre": int(pre),
                      "start": np.asarray(s.attractor["chart_points"][0], float).tolist(),
                      "source": _rows(tg, s, names, values).tolist(), "switches": switches})
    results = run_tasks(edge_task, tasks, scheduler=scheduler, workers=workers if scheduler is None else None)
    for (u, outs), res in zip(by_src.items(), results):
        for (v, e), ok in zip(outs, res["success"]):
            e["success_probability"] = float(np.mean(ok))
            e["robust_successes"] = [int(i) for i in np.nonzero(ok)[0]]
    tg.stats["robust"] = {"uncertain": {k: {"value": v, "plus_minus": f} for k, (v, f) in unc.items()},
                          "samples": int(samples), "seed": int(seed), "pre_leaps": int(pre),
                          "distribution": "uniform on each interval, a Latin hypercube of the set",
                          "scheduler": None if scheduler is None else str(scheduler)}
    return tg.stats["robust"]


def plan_success(tg, path, unc, samples=100, seed=0, pre=20, settle=3):
    """The plan's success over the sampled robots: the whole schedule from the start node's
    nominal attractor (after `pre` leaps settling in the start node), ending settled."""
    names = list(unc)
    values = sample_set(unc, samples, seed)
    start = tg.node(path[0])
    C = np.repeat(np.asarray(start.attractor["chart_points"][:1], float), samples, 0)
    sched = [(_rows(tg, start, names, values), _rows(tg, start, names, values), int(pre))]
    prev = start
    for b, L in schedule_of(tg, path, settle):
        node = tg.node(b)
        rows = _rows(tg, node, names, values)
        first = _rows(tg, prev, names, values) if tg.switch == "flight" and prev.terrain == node.terrain else rows
        sched.append((rows, first, L))
        prev = node
    ok = _run(tg.model, tg.chart, tg.grid, C, sched, tg.strict_entry, 2.0 * tg.converge_tol,
              int(tg.node(path[-1]).attractor["period"]))
    return binomial(int(ok.sum()), samples)


def plan_robust(tg, start, goal, via=(), samples=100, seed=0, unc=None, pre=20, settle=3):
    """The plan that maximises the product of its edges' success probabilities, with its own
    success over the same robots (a Plan; simulation["robust"])."""
    if not any("success_probability" in e for _u, _v, e in tg.G.edges(data=True)):
        raise ModelError("the graph has no success probabilities: give --uncertain")
    for i, n in enumerate([start, *via, goal]):
        _check_gait(n, "start" if i == 0 else "goal" if i == len(via) + 1 else "via")

    def w(u, v, e):
        p = e.get("success_probability")
        if p is None or p <= 0 or e.get("metastable"):
            return None
        return -math.log(p) + 1e-9       # the tie-break: fewer switches
    stops, path = [start, *via, goal], [start.id]
    try:
        for a, b in zip(stops, stops[1:]):
            if a.id != b.id:
                path += nx.dijkstra_path(tg.G, a.id, b.id, weight=w)[1:]
    except nx.NetworkXNoPath:
        return Plan(False, f"no route from {start.id} to {goal.id} that any sampled robot survives", [], [], None,
                    False, {}, [])
    edges = [tg.G.edges[a, b] for a, b in zip(path, path[1:])]
    product = float(np.prod([e["success_probability"] for e in edges]))
    common = set(range(samples))
    for e in edges:
        common &= set(e.get("robust_successes", []))
    res = plan_success(tg, path, unc, samples, seed, pre, settle)
    switches = [{"from": a, "to": b, "kind": tg.G.edges[a, b]["kind"], "at_height": None,
                 "success_probability": tg.G.edges[a, b]["success_probability"]} for a, b in zip(path, path[1:])]
    from .risk import schedule_height
    outcome, height = schedule_height(tg, path, settle)
    sim = {"robust": {**res, "edges_product": product, "edges_all_succeed": len(common) / samples,
                      **tg.stats.get("robust", {})}, "outcome": outcome, "height_gained": height,
           "leaps": int(sum(L for _b, L in schedule_of(tg, path, settle)))}
    return Plan(True, "", path, switches, -math.log(max(product, 1e-300)), res["successes"] > 0, sim, [])
