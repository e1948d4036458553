"""Algorithm 1 (thesis Sec 6.2): the transition graph over (controller value, terrain value).

Nodes: one per (controller, terrain) pair, each with its basins (planner.planning.cellmap, one task per
node: planner.planning.tasks runs them locally or on Dask, with a resumable cache) and its attractor
(the true attractor with the largest basin). Edges:

- controlled (same terrain, new controller): every point of the node's attractor lies in the
  target's eroded basin;
- passive (same controller, new terrain): the attractor mapped once with the new terrain's
  parameters (Fig 6.7) lies in the target's eroded basin.

Edge margin: the distance (in cells) from the point's cell to the eroded basin's edge, the
smallest over the attractor's points. `check="simulation"` iterates the true map from every
switched state (every candidate pair, not only the cell edges) and keeps the edges whose run
converges to the target's attractor: it confirms the cell edges and finds those the cell
mapping missed; the graph then holds the simulated edges, each marked with how it was found.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from ..sim.batch import compiled_engine
from .cellmap import Attractor, Chart, Grid, basins_many, erode, margin_at
from ..sim.model import Model, ModelError, load_model, model_reference, parse_value
from ..sim.progress import Progress
from .leaps import map_rows
from .tasks import run_batched, run_tasks


def fmt(v: float) -> str:
    return f"{v:.6g}"


def same_value(a: float, b: float) -> bool:
    """Two parameter values of a graph are the same node's (to 1e-9 relative; inf equals inf)."""
    return a == b or abs(a - b) <= 1e-9 * max(1, abs(b))


def node_id(cname, cval, tname, tval):
    return f"{cname}={fmt(cval)},{tname}={fmt(tval)}"


# -- the per-node task (runs in workers: plain data in, plain data out) -------------------------
def node_task(task: dict) -> dict:
    return node_tasks([task])[0]


def node_tasks(tasks: list) -> list:
    """node_task of several tasks of one model and section at once (planner.planning.cellmap.basins_many:
    the same results, the engine's threads busy); each result's seconds is its share of the batch."""
    if not tasks:
        return []
    t0 = time.perf_counter()
    models, items = {}, []
    for task in tasks:
        key = (task["model"], task.get("root"))
        m = models.get(key)
        if m is None:
            m = models[key] = load_model(task["model"], root=task.get("root"))
        chart = Chart(m, task["section"], keep=task.get("keep"), ref=task.get("ref"))
        g = task["grid"]
        items.append((chart, np.asarray(task["params"], float), Grid(g["lo"], g["hi"], g["shape"])))
    first = tasks[0]
    same = all((t["model"], t.get("root"), t["section"], t.get("keep"), t.get("ref"), t["maps"], t["strict_entry"],
                t.get("iterations", 60)) == (first["model"], first.get("root"), first["section"], first.get("keep"),
                                              first.get("ref"), first["maps"], first["strict_entry"],
                                              first.get("iterations", 60)) for t in tasks)
    if not same:
        return [r for t in tasks for r in node_tasks([t])]
    bs = basins_many(items, maps=first["maps"], strict_entry=first["strict_entry"],
                     iterations=first.get("iterations", 60))
    share = (time.perf_counter() - t0) / len(tasks)
    return [{
        "label": b.label.tolist(),
        "steps": b.cellmap.steps.tolist(),
        "attractors": [attractor_to_dict(a) for a in b.attractors],
        "groups": len(b.cellmap.groups),
        "spurious": list(b.spurious),
        "notes": {str(k): v for k, v in b.notes.items()},
        "sink_outcomes": b.cellmap.sink_outcomes,
        "engine": b.cellmap.engine,
        "maps": b.cellmap.n_maps,
        "seconds": share,
    } for b in bs]


def attractor_to_dict(a: Attractor):
    return {"period": a.period, "points": np.asarray(a.points).tolist(),
            "chart_points": np.asarray(a.chart_points).tolist(),
            "multipliers": [[float(np.real(mu)), float(np.imag(mu))] for mu in a.multipliers],
            "max_abs_multiplier": a.max_abs_multiplier, "climb_per_leap": a.climb_per_leap,
            "leap_time": a.leap_time, "work_per_leap": a.work_per_leap, "groups": list(a.groups),
            "advance_per_leap": a.advance}


# -- the graph ------------------------------------------------------------------------------------
@dataclass
class Node:
    id: str
    controller: float
    terrain: float
    params: np.ndarray
    result: dict
    erosion: int
    grid: Grid

    @property
    def attractor(self):
        a = self.result["attractors"]
        return a[0] if a else None

    @property
    def label(self):
        return np.asarray(self.result["label"], int)

    def basin(self, eroded=True):
        mask = (self.label == 0).reshape(self.grid.shape) if self.attractor else np.zeros(self.grid.shape, bool)
        return erode(mask, self.erosion) if eroded else mask

    @property
    def reason(self):
        r = self.result
        if r["attractors"]:
            return None
        if not r["groups"]:
            outs = ", ".join(f"{k} {v}" for k, v in sorted(r["sink_outcomes"].items(), key=lambda kv: -kv[1]))
            extra = "; the true attractor lies outside the region" if "probe" in r["notes"] else ""
            return f"every cell maps to the sink ({outs}){extra}"
        notes = sorted(set(v.replace("outside_region: ", "") for v in r["notes"].values()))
        return f"{r['groups']} periodic group(s) of the cell map, none an attractor of the true map: " + "; ".join(notes)

    def leaps_to_converge(self):
        """Median over the basin of pointer steps x maps per step (the cell-map estimate)."""
        if not self.attractor:
            return None
        st = np.asarray(self.result["steps"])[self.label == 0]
        return int(np.median(st)) * self.maps if len(st) else None

    maps: int = 1


@dataclass
class TransitionGraph:
    model: Model
    chart: Chart
    grid: Grid
    controller: str
    terrain: str
    controllers: list
    terrains: list
    nodes: list
    G: nx.DiGraph
    settings: dict
    maps: int
    erosion: int
    strict_entry: bool
    stats: dict = field(default_factory=dict)
    passive_reading: str = "mapped"
    switch: str = "section"
    converge_tol: float = 0.5

    def node(self, nid) -> Node:
        for n in self.nodes:
            if n.id == nid:
                return n
        raise ModelError(f"no node {nid} in the graph (nodes: {', '.join(n.id for n in self.nodes)})")

    def find(self, cval, tval) -> Node:
        for n in self.nodes:
            if same_value(n.controller, cval) and same_value(n.terrain, tval):
                return n
        raise ModelError(f"node {node_id(self.controller, cval, self.terrain, tval)} is not in the graph: "
                         f"{self.controller} in {{{', '.join(fmt(v) for v in self.controllers)}}}, "
                         f"{self.terrain} in {{{', '.join(fmt(v) for v in self.terrains)}}}")

    def to_dict(self, full=False):
        nodes = []
        for n in self.nodes:
            a = n.attractor
            d = {"id": n.id, "controller": n.controller, "terrain": n.terrain,
                 "gait": None if a is None else {
                     "period": a["period"], "section_point": a["points"][0], "points": a["points"],
                     "max_abs_multiplier": a["max_abs_multiplier"], "multipliers": a["multipliers"],
                     "climb_per_leap": a["climb_per_leap"], "leap_time": a["leap_time"],
                     "work_per_leap": a["work_per_leap"], "advance_per_leap": a.get("advance_per_leap", {}),
                     "leaps_to_converge": n.leaps_to_converge()},
                 "reason": n.reason,
                 "basin_cells": int(np.sum(n.basin(eroded=False))),
                 "eroded_basin_cells": int(np.sum(n.basin())),
                 "attractors": len(n.result["attractors"]),
                 "spurious_groups": len(n.result["spurious"])}
            if "metastability" in n.result:         # planner.planning.metastable
                d["expected_leaps"] = n.result["metastability"]["expected_leaps"]
                d["metastability"] = n.result["metastability"]
            if full:
                d["params"] = [float(v) for v in n.params]
                d["result"] = n.result
            nodes.append(d)
        edges = [{"from": u, "to": v, **{k: val for k, val in e.items()}} for u, v, e in self.G.edges(data=True)]
        return {"model": self.model.name, "controller": self.controller, "terrain": self.terrain,
                "controllers": self.controllers, "terrains": self.terrains, "settings": self.settings,
                "nodes": nodes, "edges": edges, "section": self.chart.describe(),
                "grid": {**self.grid.to_dict(), "maps": self.maps, "erosion": self.erosion},
                "passive_reading": self.passive_reading, "switch": self.switch, "converge_tol": self.converge_tol,
                "strict_entry": self.strict_entry, "stats": self.stats}

    def write(self, path):
        path = str(path)
        if path.endswith(".graphml"):
            H = nx.DiGraph()
            for n in self.to_dict()["nodes"]:
                H.add_node(n["id"], **{k: (json.dumps(v) if isinstance(v, (dict, list)) or v is None else v)
                                       for k, v in n.items() if k != "id"})
            for u, v, e in self.G.edges(data=True):
                H.add_edge(u, v, **{k: (json.dumps(val) if isinstance(val, (dict, list)) or val is None else val)
                                    for k, val in e.items()})
            nx.write_graphml(H, path)
        else:
            with open(path, "w") as fh:
                json.dump(self.to_dict(full=True), fh)


def _region(chart, plist, region):
    if region is not None:
        lo, hi = region
        return np.asarray(lo, float), np.asarray(hi, float)
    los, his = zip(*(chart.default_region(p) for p in plist))
    return np.min(los, axis=0), np.max(his, axis=0)


def build_graph(model: Model, section: str, controller, terrain, settings=None, grid_shape=(30, 30), region=None,
                maps=10, erosion=1, check=None, scheduler=None, workers=None, cache=None, keep=None, ref=None,
                strict_entry=True, iterations=60, sim_leaps=40, root=None, progress=True, passive="mapped",
                switch="section", converge_tol=0.5):
    """controller, terrain: (NAME, [values]). Returns a TransitionGraph (see the module doc).

    switch: "section" (a controlled switch re-embeds the section point with the new controller)
    or "flight" (the controller changes in flight: the first leap starts from the section point
    embedded with the old one, e.g. a leg length or angle set during the flight). converge_tol:
    the distance to the target's attractor, in cells, within which a simulated switch has
    converged (its transient: leaps and the height gained or lost meanwhile)."""
    t0 = time.perf_counter()
    settings = dict(settings or {})
    cname, cvals = controller
    tname, tvals = terrain
    valid = model.param_names + model.group_names
    for what, name in (("controller", cname), ("terrain", tname)):
        if name not in valid:
            raise ModelError(f"unknown {what} parameter '{name}' for model {model.name} (valid: {', '.join(valid)})")
    if cname == tname:
        raise ModelError("the controller and the terrain must be different parameters")
    infinite = model.infinite_params()           # a friction coefficient's inf: the no-slip pin
    cvals = [parse_value(cname, v, allow_inf=cname in infinite) for v in cvals]
    tvals = [parse_value(tname, v, allow_inf=tname in infinite) for v in tvals]
    for what, vals in (("controller", cvals), ("terrain", tvals)):
        if len(set(vals)) != len(vals) or not vals:
            raise ModelError(f"the {what} values must be distinct and at least one, got {vals}")
    if passive not in PASSIVE_READINGS:
        raise ModelError(f"unknown passive reading '{passive}' (valid: {', '.join(PASSIVE_READINGS)})")
    if check not in (None, "cells", "simulation"):
        raise ModelError(f"unknown check '{check}' (valid: cells, simulation)")
    if switch not in SWITCHES:
        raise ModelError(f"unknown switch convention '{switch}' (valid: {', '.join(SWITCHES)})")
    if not (np.isfinite(converge_tol) and converge_tol > 0):
        raise ModelError(f"the convergence tolerance must be a number of cells > 0, got {converge_tol}")
    base = model.with_params(settings)
    chart = Chart(model, section, keep=keep, ref=ref)
    pairs = [(c, t) for t in tvals for c in cvals]
    plist = [model.with_params({cname: c, tname: t}, base=base) for c, t in pairs]
    lo, hi = _region(chart, plist, region)
    if len(lo) != chart.ndim:
        raise ModelError(f"--region needs {chart.ndim} ranges ({', '.join(chart.keep)}), got {len(lo)}")
    grid = Grid(lo, hi, grid_shape)
    mname, root = model_reference(model) if root is None else (model.name, str(root))
    tasks = [{"model": mname, "root": root, "params": [float(v) for v in p],
              "section": section, "keep": chart.keep if chart.solve else None, "ref": chart.ref,
              "grid": grid.to_dict(), "maps": int(maps), "strict_entry": bool(strict_entry),
              "iterations": int(iterations)} for p in plist]
    # on this machine with the compiled engine: all nodes in one process, a few large batches that
    # the engine's threads share; else one task per node (local processes or Dask)
    batched = scheduler is None and (workers is None or int(workers) <= 1) and compiled_engine(model) is not None
    with Progress(len(tasks), f"basins of {len(tasks)} nodes", ) as bar:
        if batched:
            results = run_batched(node_tasks, tasks, cache=cache, progress=bar if progress else None)
        else:
            results = run_tasks(node_task, tasks, scheduler=scheduler, workers=workers, cache=cache,
                                progress=bar if progress else None)
    nodes = [Node(node_id(cname, c, tname, t), c, t, p, r, int(erosion), grid, maps=int(maps))
             for (c, t), p, r in zip(pairs, plist, results)]
    G = nx.DiGraph()
    for n in nodes:
        G.add_node(n.id)
    tg = TransitionGraph(model, chart, grid, cname, tname, cvals, tvals, nodes, G, settings, int(maps), int(erosion),
                         bool(strict_entry), passive_reading=passive, switch=switch, converge_tol=float(converge_tol))
    cells = cell_edges(tg, passive)
    sim = simulated_edges(tg, leaps=sim_leaps, scheduler=scheduler, workers=workers, cache=cache, root=root,
                          batched=batched) if check == "simulation" else None
    _assemble(tg, cells, sim)
    outside = [n.id for n in nodes if any("outside_region" in v for v in n.result["notes"].values())]
    outside = [n.id for n in nodes if n.id in outside and not n.attractor]
    # a region that holds no node's attractor is an input error; single nodes say why in their reason
    if region is not None and outside and not any(n.attractor for n in nodes):
        raise ModelError(f"the region {lo.tolist()} .. {hi.tolist()} does not contain the attractor of "
                         f"{', '.join(outside)}: widen --region")
    extra = dict(tg.stats)            # passive_maps, sim_maps, refuted_cell_edges
    tg.stats = {"maps": int(sum(r["maps"] for r in results)) + tg.stats.get("sim_maps", 0),
                "seconds": round(time.perf_counter() - t0, 3),
                "basin_seconds": round(sum(r["seconds"] for r in results), 3),
                "engine": sorted({r["engine"] for r in results}),
                "nodes_with_gait": sum(1 for n in nodes if n.attractor),
                "edges_by_cells": len(cells), **({} if sim is None else {
                    "edges_by_simulation": len(sim),
                    "edges_by_both": len(set(cells) & set(sim)),
                    "edges_cells_only": len(set(cells) - set(sim)),
                    "edges_simulation_only": len(set(sim) - set(cells))}),
                "regions_missing_attractor": outside, **extra}
    return tg


def _candidates(tg):
    by = {(n.controller, n.terrain): n for n in tg.nodes}
    out = []
    for n in tg.nodes:
        if not n.attractor:
            continue
        for c in tg.controllers:
            if c != n.controller and by[(c, n.terrain)].attractor:
                out.append((n, by[(c, n.terrain)], "controlled"))
        for t in tg.terrains:
            if t != n.terrain and by[(n.controller, t)].attractor:
                out.append((n, by[(n.controller, t)], "passive"))
    return out


PASSIVE_READINGS = ("mapped", "direct")


def cell_edges(tg, passive_reading="mapped"):
    """{(from, to): attributes} of Algorithm 1 on the eroded basins.

    passive_reading: "mapped" (Fig 6.7: the attractor mapped once with the new terrain's
    parameters must land in the target's basin) or "direct" (the attractor's section point itself
    must lie in the target's basin, Algorithm 1's text read literally)."""
    if passive_reading not in PASSIVE_READINGS:
        raise ModelError(f"unknown passive reading '{passive_reading}' (valid: {', '.join(PASSIVE_READINGS)})")
    cands = _candidates(tg)
    edges = {}
    passive = [(s, d) for s, d, k in cands if (k == "passive" and passive_reading == "mapped")
               or (k == "controlled" and tg.switch == "flight")]
    # the passive switch: the attractor's points mapped once with the new terrain (Fig 6.7)
    mapped = {}
    if passive:
        S = np.concatenate([np.asarray(s.attractor["points"]) for s, _d in passive])
        P = np.concatenate([np.repeat(d.params[None, :], s.attractor["period"], 0) for s, d in passive])
        P0 = np.concatenate([np.repeat(start_params(tg, s, d)[None, :], s.attractor["period"], 0) for s, d in passive])
        res = map_rows(tg.model, tg.chart.section, S, P0, P, strict_entry=tg.strict_entry, heights=False)
        tg.stats["passive_maps"] = len(S)
        k = 0
        for s, d in passive:
            q = s.attractor["period"]
            mapped[(s.id, d.id)] = tg.chart.into(tg.chart.project(res.images[k:k + q]), tg.grid)
            k += q
    for s, d, kind in cands:
        pts = mapped[(s.id, d.id)] if (s.id, d.id) in mapped else np.asarray(s.attractor["chart_points"])
        cells = tg.grid.index(pts)
        eroded = d.basin()
        if np.all(cells >= 0) and np.all(eroded.ravel()[cells]):
            steps = np.asarray(d.result["steps"])[cells]
            edges[(s.id, d.id)] = {"kind": kind, "margin": min(margin_at(eroded, c) for c in cells),
                                   "leaps_estimate": int(np.max(steps)) * tg.maps + 1}
    return edges


SWITCHES = ("section", "flight")


def start_params(tg, source, target):
    """The parameters that embed the section point where a switch from source to target starts:
    the target's, or with the in-flight convention the source's controller in the target's terrain."""
    if tg.switch != "flight" or source.terrain != target.terrain:
        return target.params
    return tg.model.with_params({tg.controller: source.controller}, base=target.params)


def switch_task(task: dict) -> dict:
    """Iterate the true map `leaps` times from each switched state (a worker task: plain data): the
    chart path and the height gained at each leap (the first leap embedded with start_params)."""
    m = load_model(task["model"], root=task.get("root"))
    chart = Chart(m, task["section"], keep=task.get("keep"), ref=task.get("ref"))
    S = np.asarray(task["starts"], float)
    P = np.asarray(task["params"], float)
    P0 = np.asarray(task.get("start_params") or task["params"], float)
    coord = task.get("coordinate", "y")
    path, rise = [chart.project(S)], []
    ok = np.ones(len(S), bool)
    for k in range(task["leaps"]):
        res = map_rows(m, chart.section, S, P0 if k == 0 else P, P, strict_entry=task["strict_entry"],
                       coordinate=coord)
        ok &= res.ok
        S = np.where(np.isfinite(res.images), res.images, S)
        path.append(chart.project(S))
        rise.append(np.where(res.ok, res.rise, 0.0))
    return {"ok": ok.tolist(), "path": np.stack(path, axis=1).tolist(),
            "rise": (np.stack(rise, axis=1) if rise else np.zeros((len(S), 0))).tolist()}


def switch_tasks(tasks: list) -> list:
    """switch_task of several tasks of one model and section: all their starts in one task."""
    if not tasks:
        return []
    keys = {(t["model"], t.get("root"), t["section"], json.dumps(t.get("keep")), t.get("ref"), t["strict_entry"],
             t["leaps"]) for t in tasks}
    if len(keys) > 1:
        return [switch_task(t) for t in tasks]
    one = dict(tasks[0], starts=[s for t in tasks for s in t["starts"]], params=[q for t in tasks for q in t["params"]],
               start_params=[q for t in tasks for q in (t.get("start_params") or t["params"])])
    r = switch_task(one)
    out, k = [], 0
    for t in tasks:
        n = len(t["starts"])
        out.append({"ok": r["ok"][k:k + n], "path": r["path"][k:k + n], "rise": r["rise"][k:k + n]})
        k += n
    return out


def simulated_edges(tg, leaps=40, scheduler=None, workers=None, cache=None, root=None, batched=False):
    """{(from, to): attributes} of the candidate switches whose true-map run from the switched
    state converges to the target's attractor (within half a cell, and stays). One task per
    source node (local processes or Dask, cached like the basins), or with batched=True every
    switch in one task, run here (one batch_map call per leap)."""
    cands = _candidates(tg)
    if not cands:
        return {}
    by_source = {}
    for c in cands:
        by_source.setdefault(c[0].id, []).append(c)
    groups = list(by_source.values())
    mname, root = model_reference(tg.model) if root is None else (tg.model.name, str(root))
    tasks = [{"model": mname, "root": root, "section": tg.chart.section.name,
              "keep": tg.chart.keep if tg.chart.solve else None, "ref": tg.chart.ref, "strict_entry": tg.strict_entry,
              "leaps": int(leaps), "starts": [list(map(float, s.attractor["points"][0])) for s, _d, _k in grp],
              "params": [[float(v) for v in d.params] for _s, d, _k in grp],
              "start_params": [[float(v) for v in start_params(tg, s, d)] for s, d, _k in grp],
              "coordinate": "y", "heights": True} for grp in groups]
    with Progress(len(tasks), f"simulating {len(cands)} switches") as bar:
        if batched:
            results = run_batched(switch_tasks, tasks, cache=cache, progress=bar)
        else:
            results = run_tasks(switch_task, tasks, scheduler=scheduler, workers=workers, cache=cache, progress=bar)
    tg.stats["sim_maps"] = len(cands) * leaps
    edges = {}
    tol = tg.converge_tol * tg.grid.cell
    for grp, res in zip(groups, results):
        for (s, d, kind), ok, path, rise in zip(grp, res["ok"], res["path"], res["rise"]):
            if not ok:
                continue
            att = np.asarray(d.attractor["chart_points"])
            near = np.array([np.min(np.max(np.abs(tg.chart.diff(att, np.asarray(c))) / tol, axis=1)) <= 1.0
                             for c in path])
            if not near[-1]:
                continue
            first = len(near) - int(np.argmin(near[::-1])) if not np.all(near) else 0
            h = np.concatenate([[0.0], np.cumsum(rise)])[:first + 1]
            edges[(s.id, d.id)] = {"kind": kind, "leaps": int(first), "transient_rise": float(h[-1]),
                                   "transient_low": float(np.min(h)), "transient_high": float(np.max(h))}
    return edges


def _assemble(tg, cells, sim):
    keys = set(cells) if sim is None else set(sim)
    for key in sorted(keys):
        u, v = key
        c = cells.get(key)
        s = None if sim is None else sim.get(key)
        attrs = {"kind": (c or s)["kind"],
                 "margin": None if c is None else c["margin"],
                 "by_cells": c is not None,
                 "by_simulation": None if sim is None else s is not None,
                 "leaps": s["leaps"] if s is not None else c["leaps_estimate"]}
        if s is not None:          # the transient to within converge_tol of the target's attractor
            attrs.update({k: s[k] for k in ("transient_rise", "transient_low", "transient_high")})
        tg.G.add_edge(u, v, **attrs)
    if sim is not None:
        # cell edges the simulation refutes stay visible in the stats, not in the graph
        tg.stats["refuted_cell_edges"] = [f"{u} -> {v}" for u, v in sorted(set(cells) - set(sim))]


def load_graph(path, model=None) -> TransitionGraph:
    """A graph written by TransitionGraph.write (JSON)."""
    try:
        with open(path) as fh:
            d = json.load(fh)
    except OSError as exc:
        raise ModelError(f"graph file {path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ModelError(f"graph file {path} is not JSON: {exc}") from None
    try:
        if model is not None and d["model"] != model.name:
            raise ModelError(f"graph file {path} is a graph of {d['model']}, not {model.name}")
        m = model or load_model(d["model"])
        sec = d["section"]
        chart = Chart(m, sec["name"], keep=sec["chart"] if sec.get("solved") else None, ref=sec.get("reference"))
        g = d["grid"]
        grid = Grid(g["lo"], g["hi"], g["shape"])
        nodes = [Node(n["id"], float(n["controller"]), float(n["terrain"]), np.asarray(n["params"], float),
                      n["result"], int(g["erosion"]), grid, maps=int(g["maps"])) for n in d["nodes"]]
        G = nx.DiGraph()
        G.add_nodes_from(n.id for n in nodes)
        for e in d["edges"]:
            G.add_edge(e["from"], e["to"], **{k: v for k, v in e.items() if k not in ("from", "to")})
        return TransitionGraph(m, chart, grid, d["controller"], d["terrain"], d["controllers"], d["terrains"], nodes,
                               G, d.get("settings", {}), int(g["maps"]), int(g["erosion"]), bool(d["strict_entry"]),
                               d.get("stats", {}), d.get("passive_reading", "mapped"), d.get("switch", "section"),
                               float(d.get("converge_tol", 0.5)))
    except (KeyError, TypeError) as exc:
        raise ModelError(f"graph file {path} is not a climb graph (missing {exc})") from None
