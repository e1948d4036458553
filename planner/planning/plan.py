"""Plans on a transition graph (Sec 6.3-6.5): Dijkstra or A*, waypoints, known terrain sequences
with height-aware switching, and verification of every plan by closed-loop simulation.

Costs per edge (networkx weights): "switches" (1 each), "leaps" (leaps to converge to the target),
"time" (those leaps times the target gait's leap duration), "energy" (times its motor work per
leap) and "risk" (1 + 1/margin: switches that land near a basin's edge cost more).

Height-aware planning (`plan_sequence`): the climber goes through the file's segments in order.
Inside a segment it may switch controller (a controlled edge) only where it can converge to the
new attractor within the height left in the segment (leaps to converge x climb per leap), and the
terrain changes (a passive edge) at the segment's top. Gaits that do not climb are refused: the
sequence has to be climbed (the start node may be one; the plan then leaves it at once). The
search is a label-setting Dijkstra over (segment, node, waypoint count, height used).

Verification: the plan is run on the true hybrid dynamics (planner.sim.poincare.poincare_map, leap by
leap, closed loop on height: the terrain follows the climber's height, each controller switch
fires at its planned height). A plan that fails is reported with the leap and the outcome, the
edge it was executing is marked failed and the search runs again without it. A verified plan
keeps what it takes to run it again with its trajectories recorded (planner.planning.replay; the
JSON's "replay", read by `climb animate --plan`).
"""
from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from .cellmap import Chart, base_coordinate, parse_grid
from .graph import TransitionGraph, build_graph, fmt, load_graph
from .replay import replay_record
from .terrain import load_terrain
from ..sim.model import ModelError, load_model, parse_value, section_name
from ..sim.poincare import poincare_map
from ..sim.hybrid import Simulator

COSTS = ("switches", "leaps", "time", "energy", "risk")


class NoPlan(ModelError):
    """No plan exists; the message names the missing node or edge."""


@dataclass
class Plan:
    found: bool
    reason: str
    path: list
    switches: list
    cost: float | None
    verified: bool
    simulation: dict
    attempts: list = field(default_factory=list)
    run: dict = field(default_factory=dict, repr=False)
    replay: dict = field(default_factory=dict, repr=False)   # planner.planning.replay.replay_record

    def to_dict(self, model):
        d = {"model": model, "found": self.found, "reason": self.reason, "path": self.path,
             "switches": self.switches, "n_switches": len(self.switches), "cost": self.cost,
             "verified": self.verified, "simulation": self.simulation, "attempts": self.attempts}
        if self.replay:
            d["replay"] = self.replay
        return d


# -- node references -------------------------------------------------------------------------------
def parse_node(tg: TransitionGraph, text: str):
    """'A=0.5,d_wall=0.03' (either order) -> the graph's node."""
    vals = {}
    for item in str(text).split(","):
        if "=" not in item:
            raise ModelError(f"a node is NAME=VALUE,NAME=VALUE ({tg.controller}=..,{tg.terrain}=..), got '{text}'")
        k, v = (s.strip() for s in item.split("=", 1))
        if k not in (tg.controller, tg.terrain):
            raise ModelError(f"unknown name '{k}' in node '{text}' (the graph's controller is {tg.controller}, "
                             f"its terrain {tg.terrain})")
        vals[k] = parse_value(k, v, allow_inf=k in tg.model.infinite_params())
    if tg.controller not in vals or tg.terrain not in vals:
        missing = tg.controller if tg.controller not in vals else tg.terrain
        raise ModelError(f"node '{text}' needs a value for {missing}")
    return tg.find(vals[tg.controller], vals[tg.terrain])


# -- costs ------------------------------------------------------------------------------------------
def weight_function(tg: TransitionGraph, cost: str):
    if cost not in COSTS:
        raise ModelError(f"unknown cost '{cost}' (valid: {', '.join(COSTS)})")
    nodes = {n.id: n for n in tg.nodes}

    def w(u, v, e):
        if e.get("failed") or e.get("metastable"):
            return None            # networkx: a None weight hides the edge (metastable ones: planner.planning.risk)
        leaps = max(int(e.get("leaps") or 1), 1)
        a = nodes[v].attractor
        if cost == "switches":
            return 1.0
        if cost == "leaps":
            return float(leaps)
        if cost == "time":
            return leaps * a["leap_time"]
        if cost == "energy":
            return leaps * max(a["work_per_leap"], 0.0)
        m = e.get("margin")
        return 1.0 + 1.0 / max(m if m is not None else 0.5, 0.5)
    return w


def _min_weight(tg, w):
    vals = [w(u, v, e) for u, v, e in tg.G.edges(data=True)]
    vals = [x for x in vals if x is not None]
    return min(vals) if vals else 0.0


def _shortest(tg, src, dst, w, method):
    nodes = {n.id: n for n in tg.nodes}
    if method == "astar":
        wmin = _min_weight(tg, w)

        def h(a, b):
            # admissible: a different terrain needs a passive edge, a different controller a controlled one
            na, nb = nodes[a], nodes[b]
            return wmin * ((na.terrain != nb.terrain) + (na.controller != nb.controller))
        path = nx.astar_path(tg.G, src, dst, heuristic=h, weight=w)
    elif method == "dijkstra":
        path = nx.dijkstra_path(tg.G, src, dst, weight=w)
    else:
        raise ModelError(f"unknown search '{method}' (valid: dijkstra, astar)")
    return path, sum(w(a, b, tg.G.edges[a, b]) for a, b in zip(path, path[1:]))


def _no_path_reason(tg, src, dst):
    reach = nx.descendants(tg.G, src)
    if not tg.G.out_degree(src):
        return f"node {src} has no outgoing edge"
    if not tg.G.in_degree(dst):
        return f"no edge enters node {dst}"
    return (f"no path from {src} to {dst}: from {src} the graph reaches only "
            f"{', '.join(sorted(reach)) or 'nothing'}")


def _check_gait(node, role):
    if node.attractor is None:
        raise NoPlan(f"the {role} node {node.id} has no gait: {node.reason}")


# -- plans on the graph alone (Sec 6.3-6.4) ----------------------------------------------------------
def plan_path(tg: TransitionGraph, start, goal, via=(), cost="switches", method="dijkstra"):
    """(path of node ids, cost) from start through every via node in order to goal."""
    w = weight_function(tg, cost)
    stops = [start] + list(via) + [goal]
    for i, n in enumerate(stops):
        _check_gait(n, "start" if i == 0 else "goal" if i == len(stops) - 1 else "via")
    path, total = [start.id], 0.0
    for a, b in zip(stops, stops[1:]):
        if a.id == b.id:
            continue
        try:
            seg, c = _shortest(tg, a.id, b.id, w, method)
        except nx.NetworkXNoPath:
            raise NoPlan(_no_path_reason(tg, a.id, b.id)) from None
        path += seg[1:]
        total += c
    return path, total


# -- simulation -----------------------------------------------------------------------------------------
class Runner:
    """Leap-by-leap true-map runs that keep the climber's height (the section drops it); the events
    of each leap are enough for the height, so nothing is recorded (the compiled engine's map)."""

    def __init__(self, tg: TransitionGraph, coordinate="y"):
        self.tg, self.model, self.section = tg, tg.model, tg.chart.section
        self.sim = Simulator(tg.model, strict_entry=tg.strict_entry)
        self.coord = coordinate

    def leap(self, s, p):
        r = poincare_map(self.model, self.section, s, p, leaps=1, sim=self.sim)
        x0 = np.array(self.section.to_state(s, p)).ravel()
        h0 = base_coordinate(self.model, self.section.phase, x0, p, self.coord)
        if not r.ok:
            return None, 0.0, r.outcome, r.trajectory
        last = r.trajectory.events[-1]
        h1 = base_coordinate(self.model, last.next_phase, last.x_plus, last.p, self.coord)
        return r.s, h1 - h0, "completed", r.trajectory


def _near(tg, node, s):
    att = np.asarray(node.attractor["chart_points"])
    c = tg.chart.project(np.atleast_2d(s))[0]
    return bool(np.min(np.max(np.abs(tg.chart.diff(att, c)) / (0.5 * tg.grid.cell), axis=1)) <= 1.0)


def simulate_path(tg, path, settle=3, max_leaps=60):
    """Run a plan of node switches: after each switch, leaps until the state is within half a
    cell of the target attractor (then `settle` more). Returns the run and the failing edge."""
    nodes = {n.id: n for n in tg.nodes}
    run = Runner(tg)
    s = np.asarray(nodes[path[0]].attractor["points"][0], float)
    h, leaps, log = 0.0, 0, []
    for a, b in zip(path, path[1:]):
        nb = nodes[b]
        k_conv = None
        for k in range(max_leaps):
            s1, dh, outcome, _tr = run.leap(s, nb.params)
            leaps += 1
            if outcome != "completed":
                return _sim_result(leaps, outcome, h, log), (a, b)
            s, h = s1, h + dh
            log.append({"leap": leaps, "node": b, "height": h, "point": s.tolist()})
            if not _near(tg, nb, s):
                k_conv = None
            elif k_conv is None:
                k_conv = k          # the first leap of the current streak near the attractor
            if k_conv is not None and k - k_conv >= settle:
                break
        if k_conv is None:
            return _sim_result(leaps, "did_not_converge", h, log), (a, b)
    return _sim_result(leaps, "completed", h, log), None


def _sim_result(leaps, outcome, h, log):
    return {"leaps": leaps, "outcome": outcome, "height_gained": h, "log": log}


def _verified(tg, attempts, search, simulate, heights_of=None):
    """Search a path, simulate it in closed loop, and on a failed edge mark it and search again.

    search() -> (path, heights or None, cost); simulate(path, heights) -> (sim, bad) with bad None,
    an edge (a, b), or a string naming a failure no other route avoids."""
    tried, failed = [], []
    try:
        for _ in range(attempts):
            path, heights, total = search()
            sim, bad = simulate(path, heights)
            if bad is None:
                return Plan(True, "", path, _switches(tg, path, heights), total, True, _public(sim), tried, sim)
            entry = {"path": path, "failed_edge": bad if isinstance(bad, str) else f"{bad[0]} -> {bad[1]}",
                     "leap": sim["leaps"], "outcome": sim["outcome"]}
            if heights is not None:
                entry["height"] = sim["height_gained"]
            tried.append(entry)
            if isinstance(bad, str):
                raise NoPlan(f"the plan fails in simulation at leap {sim['leaps']}: {sim['outcome']} ({bad})")
            tg.G.edges[bad]["failed"] = True
            failed.append(bad)
        raise NoPlan(f"no plan survived simulation in {attempts} attempts (last: edge {tried[-1]['failed_edge']}, "
                     f"{tried[-1]['outcome']} at leap {tried[-1]['leap']})")
    except NoPlan as exc:
        return Plan(False, str(exc), [], [], None, False, {}, tried)
    finally:
        for e in failed:
            tg.G.edges[e]["failed_in_simulation"] = True


def plan(tg, start, goal, via=(), cost="switches", method="dijkstra", attempts=5):
    """A verified plan on the graph alone (no terrain sequence)."""
    def search():
        path, total = plan_path(tg, start, goal, via, cost, method)
        return path, None, total
    pl = _verified(tg, attempts, search, lambda path, _h: simulate_path(tg, path))
    if pl.found:
        pl.replay = replay_record(tg, pl)     # what `climb animate --plan` runs again
    return pl


def _public(sim):
    return {k: v for k, v in sim.items() if k != "log"}


def _switches(tg, path, heights):
    out = []
    for i, (a, b) in enumerate(zip(path, path[1:])):
        out.append({"from": a, "to": b, "kind": tg.G.edges[a, b]["kind"],
                    "at_height": None if heights is None else heights[i]})
    return out


# -- known terrain sequences (height-aware) -------------------------------------------------------------
def plan_sequence(tg: TransitionGraph, seq, start, goal=None, via=(), cost="switches", attempts=5, max_leaps=5000,
                  transients="rate"):
    """A verified height-aware plan through the terrain sequence `seq` (planner.planning.terrain).

    transients: "rate" (a switch converges within its leaps at the target's climb rate) or
    "simulated" (the edge's simulated transient: the height gained or lost until it converges, and
    its lowest and highest points, so a transient that would descend below the wall change it has
    passed, or pass the next one before converging, is rejected)."""
    if transients not in ("rate", "simulated"):
        raise ModelError(f"unknown transient model '{transients}' (valid: rate, simulated)")
    if seq.parameter != tg.terrain:
        raise ModelError(f"the terrain file varies {seq.parameter}, the graph's terrain is {tg.terrain}")
    tvals = np.asarray(tg.terrains, float)
    for i, sgm in enumerate(seq.segments, 1):
        if np.min(np.abs(tvals - sgm.value)) > 1e-9 * max(1.0, abs(sgm.value)):
            raise ModelError(f"segment {i} ({sgm.start:g}-{sgm.end:g}) has {seq.parameter} = {fmt(sgm.value)}, "
                             f"not a terrain of the graph ({', '.join(fmt(v) for v in tg.terrains)})")
    if abs(start.terrain - seq.segments[0].value) > 1e-9 * max(1.0, abs(start.terrain)):
        raise ModelError(f"the start node {start.id} is not in the first segment's terrain "
                         f"({seq.parameter} = {fmt(seq.segments[0].value)})")
    if goal is not None and abs(goal.terrain - seq.segments[-1].value) > 1e-9 * max(1.0, abs(goal.terrain)):
        raise ModelError(f"the goal node {goal.id} is not in the last segment's terrain "
                         f"({seq.parameter} = {fmt(seq.segments[-1].value)})")
    try:
        _check_gait(start, "start")
        for n in via:
            _check_gait(n, "via")
        if goal is not None:
            _check_gait(goal, "goal")
    except NoPlan as exc:
        return Plan(False, str(exc), [], [], None, False, {}, [])
    pl = _verified(tg, attempts, lambda: _search_sequence(tg, seq, start, goal, via, cost, transients),
                   lambda path, heights: simulate_sequence(tg, seq, path, heights, max_leaps=max_leaps))
    if pl.found:
        pl.replay = replay_record(tg, pl, seq)
    return pl


def _search_sequence(tg, seq, start, goal, via, cost, transients="rate"):
    nodes = {n.id: n for n in tg.nodes}
    w = weight_function(tg, cost)
    segs = seq.segments
    via_ids = [n.id for n in via]

    def rate(nid):
        # progress per leap along the sequence's coordinate (the climb, or a runner's distance)
        a = nodes[nid].attractor
        if a is None:
            return 0.0
        return a.get("advance_per_leap", {}).get(seq.coordinate, a["climb_per_leap"] if seq.coordinate == "y" else 0.0)

    def climbs(nid):
        return rate(nid) > 0

    def need(e, nid):
        return max(int(e.get("leaps") or 1), 1) * rate(nid)

    def transient(e, nid):
        """(lowest, highest, final) height of the switch's transient relative to where it starts:
        simulated (graph.simulated_edges), or the leaps to converge at the target's climb rate."""
        if transients == "simulated" and "transient_rise" in e:
            return e["transient_low"], e["transient_high"], e["transient_rise"]
        h = need(e, nid)
        return min(h, 0.0), max(h, 0.0), h

    counter = itertools.count()
    v0 = 1 if via_ids and via_ids[0] == start.id else 0
    heap = [(0.0, 0.0, next(counter), 0, start.id, v0, None)]
    labels = {}          # (segment, node, via) -> list of (cost, used)
    parents = {}
    best = None
    refused = set()
    too_high = {}        # (from, to, segment) -> (height needed to converge, height left)
    too_low = {}         # (from, to, segment) -> how far the transient goes below the segment's bottom
    while heap:
        c, used, lid, k, nid, vi, parent = heapq.heappop(heap)
        key = (k, nid, vi)
        if any(c2 <= c and u2 <= used for c2, u2 in labels.get(key, [])):
            continue
        labels.setdefault(key, []).append((c, used))
        parents[lid] = (parent, nid, k, used)
        done = k == len(segs) - 1 and vi == len(via_ids) and (goal is None or nid == goal.id) and climbs(nid)
        if done:
            best = (c, lid)
            break
        for _u, v, e in tg.G.out_edges(nid, data=True):
            wt = w(nid, v, e)
            if wt is None:
                continue
            if not climbs(v):
                refused.add(v)
                continue
            vj = vi + 1 if vi < len(via_ids) and via_ids[vi] == v else vi
            low, high, rise = transient(e, v)
            if e["kind"] == "controlled":
                if used + high > segs[k].length:
                    too_high.setdefault((nid, v, k), (high, segs[k].length - used))
                elif k > 0 and used + low < 0:
                    # a descending transient would take the climber back below the wall change it passed
                    too_low.setdefault((nid, v, k), -(used + low))
                else:
                    heapq.heappush(heap, (c + wt, used + rise, next(counter), k, v, vj, lid))
            elif k + 1 < len(segs) and abs(nodes[v].terrain - segs[k + 1].value) <= 1e-9 * max(1, abs(segs[k + 1].value)) \
                    and climbs(nid):
                if high > segs[k + 1].length:
                    too_high.setdefault((nid, v, k + 1), (high, segs[k + 1].length))
                elif low < 0:
                    too_low.setdefault((nid, v, k + 1), -low)
                else:
                    heapq.heappush(heap, (c + wt, rise, next(counter), k + 1, v, vj, lid))
    if best is None:
        reason = _sequence_reason(tg, seq, start, goal, nodes, refused, too_high, too_low)
        raise NoPlan(reason)
    # unwind
    chain = []
    lid = best[1]
    while lid is not None:
        parent, nid, k, used = parents[lid]
        chain.append((nid, k, used))
        lid = parent
    chain.reverse()
    path = [c[0] for c in chain]
    heights = []
    for (a, ka, ua), (b, kb, ub) in zip(chain, chain[1:]):
        heights.append(segs[ka].start + ua if kb == ka else segs[ka].end)
    return path, heights, best[0]


def _sequence_reason(tg, seq, start, goal, nodes, refused, too_high, too_low=None):
    vals = [s.value for s in seq.segments]
    for k in range(len(vals) - 1):
        a, b = vals[k], vals[k + 1]
        have = [(u, v) for u, v, e in tg.G.edges(data=True)
                if e["kind"] == "passive" and nodes[u].terrain == a and nodes[v].terrain == b and not e.get("failed")]
        if not have:
            return (f"no passive edge from {tg.terrain} = {fmt(a)} to {tg.terrain} = {fmt(b)} "
                    f"(segment {k + 1} to {k + 2})")
    extra = f"; refused descending gaits: {', '.join(sorted(refused))}" if refused else ""
    if too_high:
        (u, v, k), (h_need, h_left) = min(too_high.items(), key=lambda kv: kv[1][0] - kv[1][1])
        extra += (f"; closest: {tg.G.edges[u, v]['kind']} {u} -> {v} needs {h_need:.3f} m to converge, "
                  f"segment {k + 1} leaves {h_left:.3f} m")
    if too_low:
        (u, v, k), depth = min(too_low.items(), key=lambda kv: kv[1])
        extra += (f"; descending transients rejected: {tg.G.edges[u, v]['kind']} {u} -> {v} would drop "
                  f"{depth:.3f} m below the wall change at the bottom of segment {k + 1}")
    tgt = goal.id if goal is not None else f"the last segment ({tg.terrain} = {fmt(vals[-1])})"
    return (f"no height-aware plan from {start.id} to {tgt}: every route needs a switch that cannot converge "
            f"within the height left in its segment, or a gait that does not climb{extra}")


def simulate_sequence(tg, seq, path, heights, max_leaps=5000, stall=200, robot=None):
    """Closed loop over the whole sequence: the terrain follows the climber's height, the plan's
    controller switches fire at their planned heights. robot: other parameter values ({name:
    value}) of the robot that climbs (planner.planning.robust's samples)."""
    robot_params = {}
    nodes = {n.id: n for n in tg.nodes}
    run = Runner(tg, seq.coordinate)
    cur = nodes[path[0]]
    s = np.asarray(cur.attractor["points"][0], float)
    h = seq.start
    controls = [(heights[i], path[i + 1]) for i in range(len(path) - 1)
                if tg.G.edges[path[i], path[i + 1]]["kind"] == "controlled"]
    edge_of = {path[i + 1]: (path[i], path[i + 1]) for i in range(len(path) - 1)}
    ci = 0
    controller = cur.controller
    log = []
    best_h, best_leap = h, 0
    last_edge = None
    for leap in range(1, max_leaps + 1):
        while ci < len(controls) and h >= controls[ci][0] - 1e-12:
            controller = nodes[controls[ci][1]].controller
            last_edge = edge_of[controls[ci][1]]
            ci += 1
        k = seq.segment_at(h)
        try:
            node = tg.find(controller, seq.segments[k].value)
        except ModelError:
            return _sim_result(leap - 1, "no_node_for_terrain", h - seq.start, log), last_edge or "no node"
        if node.id in edge_of and edge_of[node.id] != last_edge and tg.G.edges[edge_of[node.id]]["kind"] == "passive":
            last_edge = edge_of[node.id]
        p = node.params
        if robot:
            p = robot_params.get(node.id)
            if p is None:
                p = robot_params[node.id] = tg.model.with_params(robot, base=node.params)
        s1, dh, outcome, _tr = run.leap(s, p)
        if outcome != "completed":
            return _sim_result(leap, outcome, h - seq.start, log), last_edge or f"start node {path[0]}"
        s, h = s1, h + dh
        log.append({"leap": leap, "node": node.id, "height": h, "point": s.tolist()})
        if h >= seq.end:
            return _sim_result(leap, "completed", h - seq.start, log), None
        if h > best_h + 1e-9:
            best_h, best_leap = h, leap
        elif leap - best_leap > stall:
            return _sim_result(leap, "stalled", h - seq.start, log), last_edge or f"start node {path[0]}"
    return _sim_result(max_leaps, "leap_limit", h - seq.start, log), last_edge or f"start node {path[0]}"


# -- graphs and plans from option text (`climb graph`, `climb plan`) --------------------------------------
def parse_name_values(text: str, what: str):
    """'NAME=V1,V2,...' (--controller, --terrain) -> (NAME, ['V1', 'V2', ...]); values parsed later."""
    if not text or "=" not in text:
        raise ModelError(f"--{what} expects NAME=V1,V2,..., got '{text}'")
    name, vals = text.split("=", 1)
    vals = [v.strip() for v in vals.split(",") if v.strip()]
    if not vals:
        raise ModelError(f"--{what} {name}: no values")
    return name.strip(), vals


def parse_region(text, ndim: int):
    """'LO:HI,LO:HI' (--region, one range per chart coordinate) -> ([LO, ...], [HI, ...]); None -> None."""
    if text is None:
        return None
    parts = [p for p in text.split(",") if p.strip()]
    lo, hi = [], []
    for part in parts:
        if ":" not in part:
            raise ModelError(f"--region expects LO:HI per chart coordinate, comma separated, got '{text}'")
        a, b = part.split(":", 1)
        try:
            lo.append(float(a))
            hi.append(float(b))
        except ValueError:
            raise ModelError(f"--region: '{part}' is not LO:HI numbers") from None
    if len(lo) != ndim:
        raise ModelError(f"--region needs {ndim} ranges LO:HI, got {len(lo)}")
    return lo, hi


def graph_from_options(model: str, controller: str, terrain: str, settings=None, section=None, chart=None,
                       chart_ref=None, grid=None, region=None, maps=10, erosion=1, check="cells", scheduler=None,
                       workers=None, cache=None, strict_entry=True, passive="mapped", models=None,
                       **build_options) -> TransitionGraph:
    """build_graph from the options of `climb graph` as text: controller and terrain 'NAME=V1,V2,...',
    chart 'C1,C2' (the coordinates kept), grid 'NxM' (default 30 cells each), region 'LO:HI,...';
    models: further folders of derived models (planner.sim.model.resolve_model)."""
    m = load_model(model, models=models)
    controller, terrain = parse_name_values(controller, "controller"), parse_name_values(terrain, "terrain")
    # a finite friction coefficient (set, or among the controller or terrain values) releases while
    # sliding: the section's sliding sibling (release -> release_sliding, charted in 3-D)
    section = section_name(m, section, p=m.with_params(dict(settings or {})), varies=(controller[0], terrain[0]))
    keep = [k.strip() for k in chart.split(",")] if chart else None
    ch = Chart(m, section, keep=keep, ref=chart_ref)
    valid = m.param_names + [g for g in m.group_names if g not in m.param_names]
    for what, (name, _vals) in (("controller", controller), ("terrain", terrain)):
        if name not in valid:
            raise ModelError(f"unknown {what} parameter '{name}' for model {m.name} (valid: {', '.join(valid)})")
    shape = parse_grid(grid, ch.ndim) if grid else (30,) * ch.ndim
    return build_graph(m, section, controller, terrain, settings=settings, grid_shape=shape,
                       region=parse_region(region, ch.ndim), maps=maps, erosion=erosion, check=check,
                       scheduler=scheduler, workers=workers, cache=cache, keep=keep, ref=chart_ref,
                       strict_entry=strict_entry, passive=passive, **build_options)


def plan_from_options(model: str, start: str, goal=None, via=(), graph_file=None, graph_options=None,
                      terrain_sequence=None, cost="switches", search="dijkstra", models=None,
                      transients="simulated", prepare=None, planner=None, check_terrain=None):
    """(graph, Plan, terrain sequence or None) of `climb plan`: the graph read from graph_file or
    built by graph_from_options(model, **graph_options); nodes as text 'NAME=V,NAME=V'; with a
    terrain-sequence file the height-aware plan_sequence, else plan (goal needed).

    Hooks of the planning beyond Chapter 6 (planner.planning.beyond): prepare(tg) once the graph
    is there (noise, uncertainty), planner(tg, start, via, goal) a plan of its own or None (then
    the Chapter 6 planner runs), check_terrain(path) reads the terrain file before any basin."""
    if graph_file:
        tg = load_graph(graph_file, model=load_model(model, models=models))
    else:
        if terrain_sequence:
            (check_terrain or load_terrain)(terrain_sequence)     # a bad file fails before any basin is computed
        tg = graph_from_options(model, models=models, **(graph_options or {}))
    if prepare is not None:
        prepare(tg)
    start = parse_node(tg, start)
    via = [parse_node(tg, v) for v in via or ()]
    goal = parse_node(tg, goal) if goal else None
    pl = planner(tg, start, via, goal) if planner is not None else None
    if pl is not None:
        return tg, pl, None
    if terrain_sequence:
        seq = load_terrain(terrain_sequence, parameter=tg.terrain)
        return tg, plan_sequence(tg, seq, start, goal, via, cost=cost, transients=transients), seq
    if goal is None:
        raise ModelError("a plan without a terrain sequence needs a goal node")
    return tg, plan(tg, start, goal, via, cost=cost, method=search), None
