"""Metastable gaits (Byl and Tedrake 2009; thesis Sec 7.1.5): expected leaps before failure of the
graph's nodes under a stated noise model, failure probabilities of its edges, and the check of
both against Monte Carlo of the true map.

**Noise model** (stated in every result): independent Gaussian draws at every leap,

- `state=SIGMA` (or one SIGMA per chart coordinate, comma separated): added to the section
  point's chart coordinates before the leap (SI units of the coordinates: m/s for the ParkourBot's
  touch-down velocities);
- `NAME=SIGMA`: the model parameter NAME drawn around the node's value for that leap (the wall
  width `d=0.005`: a wall that is not quite straight).

**The chain** (planner.planning.markov): over the graph's grid, `samples` sampled maps a cell (a
point drawn uniformly in the cell, the noise drawn, one leap; all cells of all nodes in one
batch_map call). Failure: a named outcome or an image that leaves the grid. With a control cycle
(alternating legs: leap j runs with cycle[j], its start embedded with cycle[j - 1]) the states are
(cell, leap of the cycle).

**Starts.** A node with a stable gait starts at its attractor's cell. A node without one starts
from its chain's quasi-stationary distribution (the long-lived distribution of the runs that have
not failed): its expected leaps are then 1 / (1 - lambda). A stable node with zero noise reports
infinity (the true map stays on its attractor).

**Edges** get `failure_probability`: the probability that the switch's schedule (the edge's leaps
to converge plus `settle`) fails, from the source's attractor cell through the target's chain.
Nodes without a stable gait that last at least `min_leaps` become **metastable nodes**: edges
into them dwell there for `dwell` leaps, edges out of them start from their quasi-stationary
distribution; all such edges are marked `metastable` and plans use them only within a risk budget
(planner.planning.risk).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..sim.model import ModelError
from . import markov
from .cellmap import Chart, Grid, balanced_batch_map
from .leaps import map_rows


# -- the noise model ------------------------------------------------------------------------------
@dataclass
class Noise:
    state: np.ndarray            # standard deviation per chart coordinate
    params: dict                 # parameter name -> standard deviation per leap
    coordinates: tuple = ()      # the chart coordinates' names

    @property
    def zero(self):
        return not np.any(self.state > 0) and not any(v > 0 for v in self.params.values())

    def to_dict(self):
        return {"distribution": "gaussian, independent at every leap",
                "state": {c: float(s) for c, s in zip(self.coordinates, self.state)},
                "params": {k: float(v) for k, v in self.params.items()}}


def parse_noise(items, model, chart: Chart) -> Noise:
    """`state=SIGMA[,SIGMA2]` and `NAME=SIGMA` items (--noise); every problem is one ModelError line."""
    state = np.zeros(chart.ndim)
    params, seen = {}, set()
    for item in items or []:
        text = str(item).strip()
        if "=" not in text:
            raise ModelError(f"--noise expects state=SIGMA or NAME=SIGMA (NAME a parameter), got '{item}'")
        name, val = (s.strip() for s in text.split("=", 1))
        if name in seen:
            raise ModelError(f"--noise {name} is given twice")
        seen.add(name)
        parts = [v.strip() for v in val.split(",")]
        try:
            sig = [float(v) for v in parts]
        except ValueError:
            raise ModelError(f"--noise {name}: '{val}' is not a standard deviation (a number >= 0)") from None
        if not sig or any(not math.isfinite(s) or s < 0 for s in sig):
            raise ModelError(f"--noise {name}: a standard deviation must be a finite number >= 0, got '{val}'")
        if name == "state":
            if len(sig) not in (1, chart.ndim):
                raise ModelError(f"--noise state takes 1 or {chart.ndim} values (the chart's "
                                 f"{', '.join(chart.keep)}), got {len(sig)}")
            state[:] = sig if len(sig) == chart.ndim else sig[0]
        elif name in model.param_names:
            if len(sig) != 1:
                raise ModelError(f"--noise {name} takes one standard deviation, got {len(sig)}")
            params[name] = sig[0]
        else:
            raise ModelError(f"--noise {name}: not a parameter of {model.name} "
                             f"(valid: state, {', '.join(model.param_names)})")
    return Noise(state, params, tuple(chart.keep))


def _perturb_params(model, P, noise, rng):
    P = np.array(P, float)
    for name, sig in noise.params.items():
        if sig > 0:
            P[:, model.param_names.index(name)] += rng.normal(0.0, sig, len(P))
    return P


def _perturb_points(C, noise, rng):
    if np.any(noise.state > 0):
        return C + rng.normal(0.0, 1.0, C.shape) * noise.state
    return C


# -- chains of sampled maps -------------------------------------------------------------------------
@dataclass
class ChainSpec:
    """One node's stochastic map: leap j of the cycle runs with cycle[j], embedded with cycle[j - 1]."""
    chart: Chart
    grid: Grid
    cycle: list
    noise: Noise
    seed: tuple

    @property
    def period(self):
        return len(self.cycle)


def _rows(entry, idx):
    """A cycle entry's parameter rows for the runs idx: one vector for all, or one row per run."""
    a = np.asarray(entry, float)
    return np.repeat(a[None], len(idx), 0) if a.ndim == 1 else a[idx]


def _leap(specs, owner, C, k, rngs, strict_entry):
    """Leap k (1, 2, ...) of runs at chart points C (rows; owner: the spec of each row), with the
    noise of each spec drawn from its own generator: the chart points of the images, NaN rows for
    failures (a named outcome or an image outside the grid). A cycle entry may hold one parameter
    row per run of its spec (in the order of the runs)."""
    model = specs[0].chart.model
    chart0 = specs[0].chart
    S, P0, P1, rows = [], [], [], []
    for s, spec in enumerate(specs):
        idx = np.nonzero(owner == s)[0]
        if not len(idx):
            continue
        j = (k - 1) % spec.period
        Cn = _perturb_points(C[idx], spec.noise, rngs[s])
        local = np.arange(len(idx)) if np.ndim(spec.cycle[j]) == 2 else idx
        p_leap = _rows(spec.cycle[j], local)
        S.append(spec.chart.lift(Cn, p_leap[0]))
        P1.append(_perturb_params(model, p_leap, spec.noise, rngs[s]))
        P0.append(_rows(spec.cycle[j - 1], local) if spec.period > 1 else P1[-1])
        rows.append(idx)
    out = np.full(C.shape, np.nan)
    if not rows:
        return out
    images = _map(chart0, np.concatenate(S), np.concatenate(P0), np.concatenate(P1),
                  any(sp.period > 1 for sp in specs), strict_entry)
    rows = np.concatenate(rows)
    for s, spec in enumerate(specs):
        sel = owner[rows] == s
        Ci = spec.chart.into(spec.chart.project(images[sel]), spec.grid)
        inside = spec.grid.index(Ci) >= 0
        Ci[~inside] = np.nan
        out[rows[sel]] = Ci
    return out


def _map(chart, S, P0, P1, cycles, strict_entry):
    if cycles:
        return map_rows(chart.model, chart.section, S, P0, P1, strict_entry=strict_entry, heights=False).images
    return balanced_batch_map(chart.model, chart.section, S, P1, 1, strict_entry).images


def sampled_chains(specs, samples=20, strict_entry=True) -> list:
    """The chain of every spec (see the module doc): all their sampled maps in one map call."""
    if not specs:
        return []
    model = specs[0].chart.model
    S, P0, P1, meta = [], [], [], []
    for spec in specs:
        rng = np.random.default_rng(list(spec.seed))
        g = spec.grid
        ijk = np.stack(np.unravel_index(np.arange(g.size), g.shape), axis=1)
        for j in range(spec.period):
            cell = np.repeat(np.arange(g.size), samples)
            C = g.lo + (ijk[cell] + rng.random((len(cell), g.ndim))) * g.cell
            C = _perturb_points(C, spec.noise, rng)
            p_leap = np.asarray(spec.cycle[j], float)
            S.append(spec.chart.lift(C, p_leap))
            P1.append(_perturb_params(model, np.repeat(p_leap[None], len(C), 0), spec.noise, rng))
            P0.append(np.repeat(np.asarray(spec.cycle[j - 1], float)[None], len(C), 0) if spec.period > 1 else P1[-1])
            meta.append((spec, j, cell))
    images = _map(specs[0].chart, np.concatenate(S), np.concatenate(P0), np.concatenate(P1),
                  any(sp.period > 1 for sp in specs), strict_entry)
    chains, k, parts = [], 0, {}
    for spec, j, cell in meta:
        img = images[k:k + len(cell)]
        k += len(cell)
        n = spec.grid.size
        tgt = spec.grid.index(spec.chart.into(spec.chart.project(img), spec.grid))
        tgt = np.where(tgt >= 0, tgt + ((j + 1) % spec.period) * n, -1)
        parts.setdefault(id(spec), []).append((cell + j * n, tgt))
    for spec in specs:
        src = np.concatenate([a for a, _b in parts[id(spec)]])
        tgt = np.concatenate([b for _a, b in parts[id(spec)]])
        chains.append(markov.chain_from_samples(src, np.where(tgt >= 0, tgt, spec.grid.size * spec.period),
                                                spec.grid.size * spec.period))
    return chains


def monte_carlo_runs(specs, starts, runs=1000, max_leaps=2000, seed=0, strict_entry=True) -> list:
    """Monte Carlo of the true noisy map: `runs` runs per spec from chart points drawn uniformly in
    its start cell (starts[i]: a cell index, or an array of cell weights: the cells drawn from it),
    all live runs of all specs one map call per leap. A list of markov.MonteCarlo."""
    rngs = [np.random.default_rng(list(spec.seed) + [int(seed), 1]) for spec in specs]
    C0, owner = [], []
    for s, (spec, st) in enumerate(zip(specs, starts)):
        g = spec.grid
        cells = np.full(runs, int(st)) if np.ndim(st) == 0 else rngs[s].choice(g.size, runs, p=np.asarray(st) / np.sum(st))
        ijk = np.stack(np.unravel_index(cells, g.shape), axis=1)
        C0.append(g.lo + (ijk + rngs[s].random((runs, g.ndim))) * g.cell)
        owner.append(np.full(runs, s))
    C0, owner = np.concatenate(C0), np.concatenate(owner)
    X = C0.copy()
    leaps = np.zeros(len(X), int)
    alive = np.ones(len(X), bool)
    for k in range(1, int(max_leaps) + 1):
        idx = np.nonzero(alive)[0]
        if not len(idx):
            break
        Y = _leap(specs, owner[idx], X[idx], k, rngs, strict_entry)
        dead = ~np.all(np.isfinite(Y), axis=1)
        leaps[idx] = k
        alive[idx[dead]] = False
        X[idx[~dead]] = Y[~dead]
    return [markov.MonteCarlo(leaps[owner == s], alive[owner == s].copy()) for s in range(len(specs))]


# -- a node's numbers ---------------------------------------------------------------------------------
def leaps_json(v):
    """Expected leaps for JSON: a number, or the string "inf"."""
    return "inf" if not np.isfinite(v) else float(v)


def chain_summary(chain, start, deterministic_stable=False):
    """Expected leaps from `start` (a state or a distribution) with its 95 % interval, and the
    escape rate of the states it reaches."""
    if deterministic_stable:
        return {"expected_leaps": "inf", "interval95": [None, None], "escape_eigenvalue": 1.0,
                "escape_rate": 0.0, "leaps_from_qsd": "inf", "basis": "a stable gait without noise"}
    m = markov.expected_leaps(chain)
    val, half = markov.expected_leaps_interval(chain, start, m)
    esc = markov.escape(chain, start)
    return {"expected_leaps": leaps_json(val),
            "interval95": [None, None] if not np.isfinite(val) else [max(val - half, 1.0), val + half],
            "escape_eigenvalue": esc.eigenvalue, "escape_rate": esc.rate if np.isfinite(esc.rate) else None,
            "leaps_from_qsd": leaps_json(esc.leaps_from_qsd), "basis": "cell chain"}


def _start_cell(tg, node):
    cp = tg.chart.into(np.asarray(node.attractor["chart_points"], float)[:1], tg.grid)
    return int(tg.grid.index(cp)[0])


def graph_metastability(tg, noise: Noise, samples=20, seed=0, mc_runs=0, mc_max_leaps=2000, dwell=3, settle=3,
                        min_leaps=2.0, mc_nodes=None):
    """Expected leaps of every node, failure probabilities of every edge, metastable nodes and their
    edges (see the module doc), written into the graph: node.result["metastability"], edge attributes,
    tg.stats["metastability"]. mc_runs > 0: each node (or those of mc_nodes) is also run by Monte
    Carlo of the true map from the same start, up to mc_max_leaps. Returns the stats."""
    t0 = time.perf_counter()
    tg.G.remove_edges_from([(u, v) for u, v, e in tg.G.edges(data=True) if e.get("metastable")])
    specs = [ChainSpec(tg.chart, tg.grid, [n.params], noise, (int(seed), k)) for k, n in enumerate(tg.nodes)]
    chains = sampled_chains(specs, samples, tg.strict_entry)
    t_chain = time.perf_counter() - t0
    info, starts = {}, []
    for n, chain in zip(tg.nodes, chains):
        if n.attractor is not None:
            start = _start_cell(tg, n)
            d = chain_summary(chain, start, deterministic_stable=noise.zero)
            d.update({"kind": "stable", "start": "attractor", "start_cell": start})
        else:
            esc_all = markov.escape(chain, np.ones(chain.n))
            start = esc_all.qsd if esc_all.qsd.sum() > 0 else np.ones(chain.n)
            d = chain_summary(chain, start)
            lasting = isinstance(d["expected_leaps"], float) and d["expected_leaps"] >= min_leaps
            d.update({"kind": "metastable" if lasting else "fails", "start": "quasi-stationary distribution",
                      "qsd_mean_point": (np.asarray(start) @ tg.grid.centres()).tolist() if np.sum(start) else None})
        info[n.id] = (d, chain, start)
        starts.append(start)
    if mc_runs:
        pick = [k for k, n in enumerate(tg.nodes) if mc_nodes is None or n.id in mc_nodes]
        # each node's leap limit: 20 times the chain's estimate (at least 100), 200 where the chain
        # says it lasts forever (Monte Carlo can then only confirm no failure), at most mc_max_leaps
        caps = {}
        for k in pick:
            e = info[tg.nodes[k].id][0]["expected_leaps"]
            cap = 200 if e == "inf" else max(100, int(20 * e))
            caps.setdefault(min(int(mc_max_leaps), cap), []).append(k)
        results = {}
        for cap, ks in caps.items():
            for k, mc in zip(ks, monte_carlo_runs([specs[k] for k in ks], [starts[k] for k in ks], mc_runs, cap, seed,
                                                  tg.strict_entry)):
                results[k] = mc
        for n, mc in ((tg.nodes[k], results[k]) for k in pick):
            d, _c, _s = info[n.id]
            val = d["expected_leaps"]
            half = 0.0 if not isinstance(val, float) else (d["interval95"][1] - val)
            d["monte_carlo"] = {**mc.to_dict(), "agreement": markov.agreement(
                float("inf") if val == "inf" else val, half, mc)}
    _edge_probabilities(tg, info, noise, settle)
    added = _metastable_edges(tg, info, dwell, settle)
    for n in tg.nodes:
        n.result["metastability"] = info[n.id][0]
    stats = {"noise": noise.to_dict(), "samples_per_cell": int(samples), "seed": int(seed),
             "chain_maps": int(sum(c.samples.sum() for c in chains)), "chain_seconds": round(t_chain, 3),
             "seconds": round(time.perf_counter() - t0, 3), "dwell": int(dwell), "settle": int(settle),
             "metastable_nodes": [n.id for n in tg.nodes if info[n.id][0]["kind"] == "metastable"],
             "metastable_edges": added, "monte_carlo_runs": int(mc_runs)}
    tg.stats["metastability"] = stats
    tg.metastable_chains = {n.id: info[n.id][1] for n in tg.nodes}
    return stats


def _edge_probabilities(tg, info, noise, settle):
    nodes = {n.id: n for n in tg.nodes}
    for u, v, e in tg.G.edges(data=True):
        if e.get("metastable"):
            continue
        L = max(int(e.get("leaps") or 1), 1) + int(settle)
        if noise.zero and e.get("by_simulation"):
            p = 0.0          # the true map converges on this switch (the simulation check)
        else:
            p = 1.0 - float(markov.propagate(info[v][1], _start_cell(tg, nodes[u]), L).sum())
        e["failure_probability"] = float(np.clip(p, 0.0, 1.0))
        e["schedule_leaps"] = L


def _metastable_edges(tg, info, dwell, settle):
    added = []
    meta = [n for n in tg.nodes if info[n.id][0]["kind"] == "metastable"]
    for m in meta:
        chain_m, qsd = info[m.id][1], info[m.id][2]
        for n in tg.nodes:
            if n.attractor is None or n.id == m.id:
                continue
            kind = "controlled" if n.terrain == m.terrain else "passive" if n.controller == m.controller else None
            if kind is None:
                continue
            surv_in = float(markov.propagate(chain_m, _start_cell(tg, n), dwell).sum())
            if surv_in > 0 and not tg.G.has_edge(n.id, m.id):
                tg.G.add_edge(n.id, m.id, kind=kind, metastable=True, leaps=int(dwell), schedule_leaps=int(dwell),
                              failure_probability=float(np.clip(1.0 - surv_in, 0.0, 1.0)), margin=None, by_cells=False, by_simulation=None)
                added.append(f"{n.id} -> {m.id}")
            L = (n.leaps_to_converge() or 1) + int(settle)
            surv_out = float(markov.propagate(info[n.id][1], qsd, L).sum())
            if surv_out > 0 and not tg.G.has_edge(m.id, n.id):
                tg.G.add_edge(m.id, n.id, kind=kind, metastable=True, leaps=int(L), schedule_leaps=int(L),
                              failure_probability=float(np.clip(1.0 - surv_out, 0.0, 1.0)), margin=None, by_cells=False, by_simulation=None)
                added.append(f"{m.id} -> {n.id}")
    return added


def cycle_metastability(chart: Chart, grid: Grid, cycle, noise: Noise, start_point, samples=20, seed=0, mc_runs=0,
                        mc_max_leaps=2000, strict_entry=True):
    """Expected leaps before failure of a control cycle's runs from a section point (an unstable
    periodic gait's, say): the chain over (cell, leap of the cycle) from the point's cell at leap 0
    of the cycle, and (mc_runs > 0) Monte Carlo of the true map from the same cell."""
    t0 = time.perf_counter()
    spec = ChainSpec(chart, grid, [np.asarray(c, float) for c in cycle], noise, (int(seed), 0))
    chain = sampled_chains([spec], samples, strict_entry)[0]
    cell = int(grid.index(chart.into(chart.project(np.atleast_2d(start_point)), grid))[0])
    if cell < 0:
        raise ModelError("the start point lies outside the grid's region")
    out = {"noise": noise.to_dict(), "grid": grid.to_dict(), "samples_per_cell": int(samples),
           "period_of_controls": spec.period, "start_cell": cell, **chain_summary(chain, cell)}
    out["chain_seconds"] = round(time.perf_counter() - t0, 3)
    if mc_runs:
        mc = monte_carlo_runs([spec], [cell], mc_runs, mc_max_leaps, seed, strict_entry)[0]
        val = out["expected_leaps"]
        half = 0.0 if not isinstance(val, float) else out["interval95"][1] - val
        out["monte_carlo"] = {**mc.to_dict(), "agreement": markov.agreement(
            float("inf") if val == "inf" else val, half, mc)}
    out["seconds"] = round(time.perf_counter() - t0, 3)
    return out
