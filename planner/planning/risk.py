"""Plans with risk: routes that may pass through metastable nodes within a failure budget, the
failure probability of a whole plan from the cell chains, and its Monte-Carlo verification.

A plan is run as a **schedule**: after each switch the climber stays `schedule_leaps` leaps in the
new node (an edge's leaps to converge plus the settling leaps, or a metastable node's dwell),
then the next switch fires. Failure is what the chains count: a named outcome, or a state that
leaves the graph's grid.

- **Search** (`plan_risk`): a label-setting search over (node, waypoints visited) that keeps every
  label not dominated in (cost, risk), risk = sum over the edges of -ln(1 - failure_probability),
  and drops labels over the budget -ln(1 - P). `cost="risk"` minimises the risk itself. Edges into
  and out of metastable nodes are used only when a budget is given.
- **Prediction** (`predicted_failure`): the start node's attractor cell propagated through the
  chain of every node of the schedule for its leaps (the distribution at each switch is the one
  the previous node left, not its attractor): one minus the mass that survives.
- **Verification** (`monte_carlo_plan`): `runs` runs of the true map through the same schedule
  from the start node's attractor under the noise model (or, for planner.planning.robust, one
  parameter sample a run), all runs one map call a leap; the success rate with its binomial
  interval (Clopper-Pearson, and Wilson's).
"""
from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
from scipy.stats import binomtest

from ..sim.model import ModelError
from . import markov
from .metastable import ChainSpec, Noise, _leap, sampled_chains
from .plan import NoPlan, Plan, _check_gait, weight_function


def risk_of(p):
    """-ln(1 - p): additive along a path; infinite for a certain failure."""
    p = float(p)
    return math.inf if p >= 1.0 else -math.log1p(-max(p, 0.0))


def _weights(tg, cost, allow_metastable):
    nodes = {n.id: n for n in tg.nodes}
    base = None if cost == "risk" else weight_function(tg, cost)

    def w(u, v, e):
        if e.get("failed") or (e.get("metastable") and not allow_metastable):
            return None
        if cost == "risk":
            return risk_of(e.get("failure_probability", 0.0))
        if not e.get("metastable"):
            return base(u, v, e)
        leaps = max(int(e.get("leaps") or 1), 1)
        gait = nodes[v].attractor or nodes[u].attractor
        if cost == "switches":
            return 1.0
        if cost == "leaps":
            return float(leaps)
        if cost == "time":
            return leaps * gait["leap_time"]
        if cost == "energy":
            return leaps * max(gait["work_per_leap"], 0.0)
        return 1.0 + 1.0 / 0.5          # the margin-based risk: a metastable edge has no margin
    return w


def plan_risk(tg, start, goal, via=(), cost="switches", risk_budget=None):
    """(path, cost, risk) of the cheapest route whose risk stays within -ln(1 - risk_budget)."""
    if not any("failure_probability" in e for _u, _v, e in tg.G.edges(data=True)):
        raise ModelError("the graph has no failure probabilities: build it with a noise model (--noise)")
    if risk_budget is not None and not (0.0 < float(risk_budget) < 1.0):
        raise ModelError(f"--risk-budget is a failure probability between 0 and 1, got {risk_budget}")
    # the ends need gaits; a waypoint may be a metastable node
    _check_gait(start, "start")
    _check_gait(goal, "goal")
    allow = risk_budget is not None
    w = _weights(tg, cost, allow)
    budget = math.inf if risk_budget is None else risk_of(risk_budget)
    via_ids = [n.id for n in via]
    counter = itertools.count()
    v0 = 1 if via_ids and via_ids[0] == start.id else 0
    heap = [(0.0, 0.0, next(counter), start.id, v0, (start.id,))]
    labels = {}
    while heap:
        c, r, _i, nid, vi, path = heapq.heappop(heap)
        if any(c2 <= c and r2 <= r for c2, r2 in labels.get((nid, vi), [])):
            continue
        labels.setdefault((nid, vi), []).append((c, r))
        if nid == goal.id and vi == len(via_ids):
            return list(path), c, r
        for _u, v, e in tg.G.out_edges(nid, data=True):
            wt = w(nid, v, e)
            if wt is None:
                continue
            r2 = r + risk_of(e.get("failure_probability", 0.0))
            if r2 > budget + 1e-12:
                continue
            vj = vi + 1 if vi < len(via_ids) and via_ids[vi] == v else vi
            heapq.heappush(heap, (c + wt, r2, next(counter), v, vj, path + (v,)))
    within = "" if risk_budget is None else f" within a failure probability of {risk_budget:g}"
    raise NoPlan(f"no route from {start.id} to {goal.id}{within}")


def schedule_of(tg, path, settle=3):
    """[(node id, leaps)]: the leaps spent in each node after the switch into it."""
    out = []
    for a, b in zip(path, path[1:]):
        e = tg.G.edges[a, b]
        out.append((b, int(e.get("schedule_leaps") or (max(int(e.get("leaps") or 1), 1) + settle))))
    return out


def _node_chains(tg, ids):
    """The chains of the nodes `ids` under the graph's noise model (those graph_metastability kept,
    or rebuilt with its seed and samples: a graph read from a file keeps no chains)."""
    have = getattr(tg, "metastable_chains", None) or {}
    missing = [i for i in ids if i not in have]
    if missing:
        st = tg.stats.get("metastability")
        if not st:
            raise ModelError("the graph has no noise model: build it with --noise")
        noise = noise_from_dict(st["noise"], tg.chart)
        index = {n.id: k for k, n in enumerate(tg.nodes)}
        specs = [ChainSpec(tg.chart, tg.grid, [tg.node(i).params], noise, (int(st["seed"]), index[i])) for i in missing]
        have = dict(have)
        have.update(zip(missing, sampled_chains(specs, int(st["samples_per_cell"]), tg.strict_entry)))
        tg.metastable_chains = have
    return have


def noise_from_dict(d, chart) -> Noise:
    return Noise(np.array([float(d["state"].get(c, 0.0)) for c in chart.keep]), dict(d.get("params", {})),
                 tuple(chart.keep))


def _start_cell(tg, node):
    cp = tg.chart.into(np.asarray(node.attractor["chart_points"], float)[:1], tg.grid)
    return int(tg.grid.index(cp)[0])


def predicted_failure(tg, path, settle=3):
    """Failure probability of the whole schedule from the chains (see the module doc)."""
    sched = schedule_of(tg, path, settle)
    chains = _node_chains(tg, [b for b, _L in sched])
    p = np.zeros(tg.grid.size)
    p[_start_cell(tg, tg.node(path[0]))] = 1.0
    for b, L in sched:
        p = markov.propagate(chains[b], p, L) if p.sum() > 0 else p
    return float(np.clip(1.0 - p.sum(), 0.0, 1.0))


def binomial(successes, runs, level=0.95):
    """The success rate and its Clopper-Pearson and Wilson intervals."""
    t = binomtest(int(successes), int(runs))
    cp = t.proportion_ci(confidence_level=level, method="exact")
    wi = t.proportion_ci(confidence_level=level, method="wilson")
    return {"successes": int(successes), "runs": int(runs), "rate": successes / runs if runs else None,
            "clopper_pearson95": [float(cp.low), float(cp.high)], "wilson95": [float(wi.low), float(wi.high)]}


def run_schedule(tg, path, noise, runs, rng, params=None, settle=3):
    """Runs through a plan's schedule from the start node's attractor point: a boolean array of the
    runs that survive it. params: a callable node -> (runs, n_params) rows, one robot a run (the
    sampled parameters of planner.planning.robust); default every run has the node's own."""
    sched = schedule_of(tg, path, settle)
    start = tg.node(path[0])
    C = np.repeat(tg.chart.into(np.asarray(start.attractor["chart_points"], float)[:1], tg.grid), runs, 0)
    # (noise is applied inside each leap; the runs share one generator, drawn in their order)
    alive = np.ones(runs, bool)
    prev = start
    for b, L in sched:
        node = tg.node(b)
        rows = np.repeat(node.params[None], runs, 0) if params is None else params(node)
        flight = tg.switch == "flight" and prev.terrain == node.terrain
        first = (np.repeat(prev.params[None], runs, 0) if params is None else params(prev)) if flight else rows
        if flight:       # the old controller embeds the start, in the new node's terrain
            t = tg.model.param_names.index(tg.terrain) if tg.terrain in tg.model.param_names else None
            if t is not None:
                first = first.copy()
                first[:, t] = rows[:, t]
        for j in range(L):
            idx = np.nonzero(alive)[0]
            if not len(idx):
                return alive
            spec = ChainSpec(tg.chart, tg.grid, [rows[idx], (first if j == 0 else rows)[idx]], noise, (0,))
            Y = _leap([spec], np.zeros(len(idx), int), C[idx], 1, [rng], tg.strict_entry)
            dead = ~np.all(np.isfinite(Y), axis=1)
            alive[idx[dead]] = False
            C[idx[~dead]] = Y[~dead]
        prev = node
    return alive


def schedule_height(tg, path, settle=3):
    """(outcome, height gained) of the plan's schedule without noise, the nominal robot."""
    from .leaps import map_rows
    start = tg.node(path[0])
    s = np.asarray(start.attractor["points"][0], float)
    h, prev = 0.0, start
    for b, L in schedule_of(tg, path, settle):
        node = tg.node(b)
        first = prev.params
        if not (tg.switch == "flight" and prev.terrain == node.terrain):
            first = node.params
        for j in range(L):
            r = map_rows(tg.model, tg.chart.section, s[None], (first if j == 0 else node.params)[None],
                         node.params[None], strict_entry=tg.strict_entry)
            c = tg.chart.into(tg.chart.project(r.images), tg.grid)
            if not r.ok[0] or tg.grid.index(c)[0] < 0:
                return (r.outcomes[0] if not r.ok[0] else "left_the_grid"), h
            s, h = r.images[0], h + float(r.rise[0])
        prev = node
    return "completed", h


def monte_carlo_plan(tg, path, noise, runs=1000, seed=0, settle=3):
    """The plan's success rate by Monte Carlo of the true map through its schedule (module doc)."""
    rng = np.random.default_rng([int(seed), 7])
    alive = run_schedule(tg, path, noise, runs, rng, settle=settle)
    return binomial(int(alive.sum()), runs)


def verified_risk_plan(tg, start, goal, via=(), cost="switches", risk_budget=None, runs=1000, seed=0, settle=3,
                       noise=None):
    """A risk-aware plan with its chain prediction and Monte-Carlo verification (a Plan)."""
    try:
        path, c, r = plan_risk(tg, start, goal, via, cost, risk_budget)
    except NoPlan as exc:
        return Plan(False, str(exc), [], [], None, False, {}, [])
    if noise is None:
        noise = noise_from_dict(tg.stats["metastability"]["noise"], tg.chart)
    switches = [{"from": a, "to": b, "kind": tg.G.edges[a, b]["kind"], "at_height": None,
                 "metastable": bool(tg.G.edges[a, b].get("metastable")),
                 "failure_probability": tg.G.edges[a, b].get("failure_probability"),
                 "leaps": L} for (a, b), (_n, L) in zip(zip(path, path[1:]), schedule_of(tg, path, settle))]
    sim = {"edges_failure": float(-math.expm1(-r)), "predicted_failure": predicted_failure(tg, path, settle),
           "leaps": int(sum(s["leaps"] for s in switches)), "noise": noise.to_dict()}
    outcome, height = schedule_height(tg, path, settle)
    det = [outcome == "completed"]
    sim.update({"outcome": outcome if det[0] else f"failed_without_noise: {outcome}", "height_gained": height})
    if runs:
        sim["monte_carlo"] = monte_carlo_plan(tg, path, noise, runs, seed, settle)
    verified = bool(det[0]) and (not runs or risk_budget is None or
                                 sim["monte_carlo"]["clopper_pearson95"][0] >= 1 - risk_budget - 1e-12 or
                                 sim["monte_carlo"]["rate"] >= 1 - risk_budget)
    reason = "" if verified else ("the plan fails without noise" if not det[0] else
                                  f"Monte Carlo success {sim['monte_carlo']['rate']:.3f} is below 1 - budget")
    return Plan(True, reason, path, switches, float(c), verified, sim, [])
