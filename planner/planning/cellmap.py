"""Basins of attraction by modified simple cell mapping (thesis Sec 3.2.6, Hsu 1987), checked
against the true map.

A grid over a region of a 1-D, 2-D or 3-D chart of a Poincare section; each cell's centre is mapped
`maps` times (one batch_map call for the whole grid) and points to the cell of its image. One
sink cell takes every failure (named outcome) and every image that leaves the grid. Periodic
groups of the pointer graph are its attracting components (networkx); the basin of a group is
every cell whose pointer chain ends in it.

A pointer cycle is only a candidate: the raw cell mapping can show a cycle where the true map
has no attractor (a slow drift, a saddle, a cell too coarse). Every group is checked against
the true map: iterate from its centre, detect the period q, Newton on P^q (shooting, exact
multipliers, planner.sim.shooting.find_fixed_point). Groups without a stable orbit are spurious and
go to the sink; groups that converge to one true attractor are merged into it.

Charts (planner.planning.chart). A section of dimension 1-3 is its own chart. A section whose points
lie on its guard's surface (the DSAC release section: lambda_n = 0 in (theta, theta_dot, tau); the
friction section release_sliding: lambda_n = 0 in (theta, theta_dot, y_dot, tau)) is charted by the
coordinates other than the clock; the clock is solved from the guard = 0, taking the root that
crosses the way the guard fires, nearest a reference value (`ref`). The chosen chart (kept
coordinates, solved coordinate, reference, guards) is part of every result.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy import ndimage

from ..sim.batch import BatchResult, batch_map
from ..sim.model import ModelError
from ..sim.poincare import NoOrbit
from ..sim.shooting import find_fixed_point
from .chart import Chart


# -- grids ------------------------------------------------------------------------------------
@dataclass
class Grid:
    lo: np.ndarray
    hi: np.ndarray
    shape: tuple

    def __post_init__(self):
        self.lo = np.asarray(self.lo, float).ravel()
        self.hi = np.asarray(self.hi, float).ravel()
        self.shape = tuple(int(n) for n in self.shape)
        if not (len(self.lo) == len(self.hi) == len(self.shape)) or len(self.shape) not in (1, 2, 3):
            raise ModelError(f"a grid needs 1 to 3 dimensions with matching region bounds, got "
                             f"{len(self.shape)} cells counts for {len(self.lo)} bounds")
        if not (np.all(np.isfinite(self.lo)) and np.all(np.isfinite(self.hi)) and np.all(self.hi > self.lo)):
            raise ModelError(f"region bounds must be finite with lo < hi, got {self.lo.tolist()} .. {self.hi.tolist()}")
        if min(self.shape) < 2:
            raise ModelError(f"a grid needs at least 2 cells per dimension, got {self.shape}")

    @property
    def ndim(self):
        return len(self.shape)

    @property
    def size(self):
        return int(np.prod(self.shape))

    @property
    def cell(self):
        return (self.hi - self.lo) / np.array(self.shape)

    def centres(self):
        axes = [self.lo[i] + (np.arange(n) + 0.5) * self.cell[i] for i, n in enumerate(self.shape)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)

    def index(self, pts):
        """Flat cell index of each point (rows), -1 outside the grid or not finite."""
        pts = np.atleast_2d(np.asarray(pts, float))
        ijk = np.floor((pts - self.lo) / self.cell).astype(float)
        ok = np.all(np.isfinite(pts), axis=1) & np.all((ijk >= 0) & (ijk < np.array(self.shape)), axis=1)
        out = np.full(len(pts), -1, dtype=int)
        if np.any(ok):
            out[ok] = np.ravel_multi_index(tuple(ijk[ok].astype(int).T), self.shape)
        return out

    def to_dict(self):
        return {"lo": self.lo.tolist(), "hi": self.hi.tolist(), "shape": list(self.shape)}


def parse_grid(text: str, ndim: int):
    """'30x30' -> (30, 30); '40' -> (40,) for a 1-D chart, (40, 40) for 2-D, (40, 40, 40) for 3-D."""
    try:
        shape = tuple(int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise ModelError(f"--grid expects cell counts like 30x30, got '{text}'") from None
    if len(shape) == 1 and ndim in (2, 3):
        shape = shape * ndim
    if len(shape) != ndim:
        raise ModelError(f"--grid '{text}' has {len(shape)} dimensions, the chart has {ndim}")
    if min(shape) < 2 or max(shape) > 2000:
        raise ModelError(f"--grid cell counts must be between 2 and 2000, got '{text}'")
    return shape


# -- cell mapping -------------------------------------------------------------------------------
@dataclass
class CellMap:
    grid: Grid
    maps: int
    pointer: np.ndarray          # (ncells,), value ncells = the sink
    sink_outcomes: dict          # outcome name -> number of cells mapped to the sink by it
    groups: list                 # list of arrays of cells (periodic groups, the sink excluded)
    group_of: np.ndarray         # (ncells,), index of the group the chain ends in, -1: the sink
    steps: np.ndarray            # (ncells,), pointer steps to reach the group
    engine: str
    n_maps: int                  # section maps computed


def balanced_batch_map(model, section, S, P, leaps=1, strict_entry=True, progress=None):
    """batch_map with the rows in a fixed shuffled order (and back): the engine splits a batch into
    contiguous blocks, one a thread, and neighbouring cells cost alike (a block of cells that fail at
    once next to one of long maps), so shuffling keeps every thread busy to the end."""
    S = np.atleast_2d(np.asarray(S, float))
    n = len(S)
    P = np.broadcast_to(np.atleast_2d(np.asarray(P, float)), (n, len(model.param_names)))
    order = np.random.default_rng(0).permutation(n)
    res = batch_map(model, section, S[order], P[order], leaps=leaps, strict_entry=strict_entry, progress=progress)
    images = np.empty_like(res.images)
    images[order] = res.images
    outcomes = [None] * n
    for i, o in zip(order, res.outcomes):
        outcomes[i] = o
    return BatchResult(images, outcomes, res.engine)


def cell_map(chart: Chart, p, grid: Grid, maps: int = 10, strict_entry=True, progress=None) -> CellMap:
    """Pointers of every cell after `maps` section maps, and the groups of the pointer graph."""
    return cell_maps([(chart, p, grid)], maps, strict_entry, progress)[0]


def cell_maps(items, maps: int = 10, strict_entry=True, progress=None) -> list:
    """cell_map of several (chart, p, grid) of one model and section: every cell of every item in
    one batch_map call (each row with its item's parameters)."""
    if not items:
        return []
    model, section = items[0][0].model, items[0][0].section
    # pipelined: the engine maps one chunk of nodes (its threads, outside the GIL) while this
    # thread lifts the next chunk's cells (CasADi); every row is mapped on its own, so the
    # chunking changes no result
    chunks = np.array_split(np.arange(len(items)), min(len(items), PIPELINE_CHUNKS))
    oks, rows, futures = [None] * len(items), [None] * len(items), []
    with ThreadPoolExecutor(1) as pool:
        for chunk in chunks:
            for i in chunk:
                chart, p, grid = items[i]
                S = chart.lift(grid.centres(), p)
                oks[i] = np.all(np.isfinite(S), axis=1)
                rows[i] = S[oks[i]]
            S = np.concatenate([rows[i] for i in chunk])
            P = np.concatenate([np.repeat(np.asarray(items[i][1], float)[None, :], len(rows[i]), 0) for i in chunk])
            futures.append(pool.submit(balanced_batch_map, model, section, S, P, maps, strict_entry, progress)
                           if len(S) else None)
        results = [None if f is None else f.result() for f in futures]
    out = []
    for chunk, res in zip(chunks, results):
        k = 0
        for i in chunk:
            out.append(_cell_map_of(items[i], oks[i], rows[i], res, k, maps))
            k += len(rows[i])
    return out


PIPELINE_CHUNKS = 4


def _cell_map_of(item, ok, r, res, k, maps):
    chart, p, grid = item
    n = grid.size
    pointer = np.full(n, n, dtype=int)
    outcomes = {}
    if not np.all(ok):
        outcomes["not_on_section"] = int(np.sum(~ok))
    engine = "none"
    if len(r):
        engine = res.engine
        img = grid.index(chart.into(chart.project(res.images[k:k + len(r)]), grid))
        for i, o, c in zip(np.nonzero(ok)[0], res.outcomes[k:k + len(r)], img):
            if o != "completed":
                outcomes[o] = outcomes.get(o, 0) + 1
            elif c < 0:
                outcomes["left_the_grid"] = outcomes.get("left_the_grid", 0) + 1
            else:
                pointer[i] = c
    groups, group_of, steps = unravel(pointer)
    return CellMap(grid, maps, pointer, outcomes, groups, group_of, steps, engine, int(np.sum(ok)) * maps)


def unravel(pointer):
    """Periodic groups of a pointer graph (value len(pointer) is the sink), the group each
    cell's chain ends in (-1 for the sink) and the number of steps to reach it."""
    n = len(pointer)
    G = nx.DiGraph()
    G.add_nodes_from(range(n + 1))
    G.add_edges_from((i, int(pointer[i])) for i in range(n))
    G.add_edge(n, n)
    groups = [np.array(sorted(c)) for c in nx.attracting_components(G) if n not in c]
    groups.sort(key=lambda c: int(c[0]))
    group_of = np.full(n, -1, dtype=int)
    steps = np.zeros(n, dtype=int)
    R = G.reverse(copy=False)
    for k, c in enumerate(groups):
        dist = nx.multi_source_dijkstra_path_length(R, set(int(v) for v in c))
        for v, d in dist.items():
            if v < n:
                group_of[v] = k
                steps[v] = int(d)
    return groups, group_of, steps


# -- the true-map check -------------------------------------------------------------------------
@dataclass
class Attractor:
    period: int
    points: np.ndarray           # (period, ns) section points
    chart_points: np.ndarray     # (period, ndim)
    multipliers: np.ndarray
    climb_per_leap: float
    leap_time: float             # mean duration of one leap [s]
    work_per_leap: float         # motor work per leap [J]
    groups: list = field(default_factory=list)   # indices of the cell-map groups merged into it
    advance: dict = field(default_factory=dict)  # base displacement per leap along x and y [m]

    @property
    def max_abs_multiplier(self):
        return float(np.max(np.abs(self.multipliers))) if len(self.multipliers) else 0.0


def detect_period(chart, orbit_pts, tol, max_period=8):
    """Smallest q with the last iterate within tol (per chart coordinate) of the one q before."""
    C = chart.project(orbit_pts)
    for q in range(1, max_period + 1):
        if len(C) > q and np.all(np.abs(chart.diff(C[-1], C[-1 - q])) <= tol):
            return q
    return None


def minimal_period(section, pts, rtol=1e-7):
    """The least d dividing len(pts) with the orbit's points repeating every d (to rtol)."""
    q = len(pts)
    scale = rtol * (1.0 + float(np.max(np.abs(pts))))
    for d in range(1, q):
        if q % d == 0 and all(np.max(np.abs(section.diff(pts[i], pts[(i + d) % q]))) <= scale for i in range(q)):
            return d
    return q


def group_paths(items, iterations=60, strict_entry=True):
    """True-map iterates from the first cell of every group of each (chart, p, cm): one batch_map
    call per iteration for all of them; a list of (groups, iterations+1, ns) arrays."""
    starts = [chart.lift(cm.grid.centres()[[int(g[0]) for g in cm.groups]], p) for chart, p, cm in items]
    sizes = [len(x) for x in starts]
    if not sum(sizes):
        return [np.zeros((0, iterations + 1, 0)) for _ in items]
    chart0 = items[0][0]
    S = np.concatenate(starts)
    P = np.concatenate([np.repeat(np.asarray(p, float)[None, :], n, 0) for (_c, p, _m), n in zip(items, sizes)])
    path = [S]
    for _ in range(iterations):
        S = batch_map(chart0.model, chart0.section, S, P, leaps=1, strict_entry=strict_entry).images
        path.append(S)
    path = np.stack(path, axis=1)
    cuts = np.cumsum([0] + sizes)
    return [path[cuts[i]:cuts[i + 1]] for i in range(len(items))]


def check_groups(chart: Chart, p, cm: CellMap, iterations=60, strict_entry=True, max_period=8, path=None):
    """True attractors behind the cell map's groups; (attractors, spurious group indices, notes).
    path: the iterates of group_paths, when they were computed with other nodes' in one batch."""
    model = chart.model
    grid = cm.grid
    if not cm.groups:
        return [], [], {}
    if path is None:
        path = group_paths([(chart, p, cm)], iterations, strict_entry)[0]
    tol = 1e-6 * np.maximum(np.abs(grid.hi - grid.lo), 1e-12)
    attractors, spurious, notes = [], [], {}
    for k in range(len(cm.groups)):
        tr = path[k]
        if not np.all(np.isfinite(tr[-1])):
            spurious.append(k)
            notes[k] = "the true map fails from this group"
            continue
        q = detect_period(chart, tr, np.maximum(tol * 1e3, 0.05 * grid.cell), max_period)
        if q is None:
            spurious.append(k)
            notes[k] = f"the true map does not settle to a period <= {max_period} in {iterations} iterations"
            continue
        # merge: an attractor already found with this point on its orbit
        ck = chart.into(chart.project(tr[-1:]), grid)[0]
        same = [a for a in attractors if a.period == q and
                np.min(np.max(np.abs(chart.diff(a.chart_points, ck)) / grid.cell, axis=1)) < 0.5]
        if same:
            same[0].groups.append(k)
            continue
        try:
            orb = find_fixed_point(model, chart.section.name, p, period=q, guesses=[tr[-1]], warmup=0,
                                   strict_entry=strict_entry)
            d = minimal_period(chart.section, np.array(orb.points))
            if d < orb.period:
                # a period-q search that converged onto an orbit of period d | q (e.g. a period-1 gait
                # whose multipliers turn by about pi a leap looks like period 2 after 60 leaps)
                orb = find_fixed_point(model, chart.section.name, p, period=d, guesses=[orb.points[0]], warmup=0,
                                       strict_entry=strict_entry)
        except NoOrbit as exc:
            spurious.append(k)
            notes[k] = f"no period-{q} orbit near the group: {exc}"
            continue
        if not orb.stable:
            spurious.append(k)
            notes[k] = f"the period-{orb.period} orbit is unstable (max |multiplier| {orb.max_abs_multiplier:.3f})"
            continue
        pts = np.array(orb.points)
        cp = chart.into(chart.project(pts), grid)
        if np.any(grid.index(cp) < 0):
            spurious.append(k)
            notes[k] = "outside_region: the true attractor lies outside the region"
            continue
        same = [a for a in attractors if a.period == orb.period and
                np.min(np.max(np.abs(chart.diff(a.chart_points, cp[0])) / grid.cell, axis=1)) < 1e-3]
        if same:
            same[0].groups.append(k)
            continue
        leap_time = (orb.flight_time + orb.stance_time)
        attractors.append(Attractor(orb.period, pts, cp, np.asarray(orb.multipliers), float(orb.climb_per_leap),
                                    float(leap_time), float(orb.work / orb.period), [k],
                                    advance_per_leap(chart, pts[0], p, orb.period, strict_entry)))
    return attractors, spurious, notes


# -- basins and erosion -------------------------------------------------------------------------
def disk(radius: int, ndim: int):
    r = int(radius)
    ax = np.arange(-r, r + 1)
    mesh = np.meshgrid(*([ax] * ndim), indexing="ij")
    return sum(m ** 2 for m in mesh) <= r * r


def erode(mask, radius):
    """Erode a basin mask by a radius in cells; outside the grid counts as outside the basin."""
    mask = np.asarray(mask, bool)
    if radius <= 0:
        return mask.copy()
    return ndimage.binary_erosion(mask, structure=disk(radius, mask.ndim), border_value=0)


def margin_at(mask, cell_index):
    """Distance in cells from a cell of the mask to the nearest cell outside it (the grid's
    border counts as outside); 0 when the cell is outside the mask."""
    mask = np.asarray(mask, bool)
    if cell_index < 0 or not mask.ravel()[cell_index]:
        return 0.0
    padded = np.pad(mask, 1, constant_values=False)
    dist = ndimage.distance_transform_edt(padded)[tuple(slice(1, -1) for _ in range(mask.ndim))]
    return float(dist.ravel()[cell_index])


@dataclass
class Basins:
    chart: Chart
    cellmap: CellMap
    attractors: list
    label: np.ndarray            # (ncells,) attractor index of each cell, -1: the sink
    spurious: list
    notes: dict

    def mask(self, k):
        return (self.label == k).reshape(self.cellmap.grid.shape)


def basins(chart: Chart, p, grid: Grid, maps=10, strict_entry=True, progress=None, iterations=60):
    """Cell mapping, the true-map check of every group, merged basins (see the module doc)."""
    return basins_many([(chart, p, grid)], maps, strict_entry, progress, iterations)[0]


def basins_many(items, maps=10, strict_entry=True, progress=None, iterations=60):
    """basins of several (chart, p, grid) of one model and section, the same results as one at a
    time: the cells of all of them in one batch_map call, the true-map iterates of all their
    groups in one call per iteration (so the compiled engine's threads stay busy)."""
    cms = cell_maps(items, maps, strict_entry, progress)
    checks = []
    for (chart, p, grid), cm in zip(items, cms):
        if not cm.groups and cm.sink_outcomes.get("left_the_grid"):
            # everything leaves the grid: is there an attractor outside the region? (probe from the centre)
            centre = int(grid.index(0.5 * (grid.lo + grid.hi)[None, :])[0])
            checks.append(CellMap(grid, maps, cm.pointer, {}, [np.array([centre])], cm.group_of, cm.steps,
                                  cm.engine, 0))
        else:
            checks.append(cm)
    paths = group_paths([(chart, p, c) for (chart, p, _g), c in zip(items, checks)], iterations, strict_entry)
    out = []
    for (chart, p, grid), cm, chk, path in zip(items, cms, checks, paths):
        atts, spurious, notes = check_groups(chart, p, chk, iterations=iterations, strict_entry=strict_entry,
                                             path=path)
        if chk is not cm:
            probe_notes = notes
            atts, spurious, notes = [], [], {}
            if any("outside_region" in v for v in probe_notes.values()):
                notes["probe"] = "outside_region: the true attractor lies outside the region"
        out.append(_label_basins(chart, cm, atts, spurious, notes))
    return out


def _label_basins(chart, cm, atts, spurious, notes):
    grid = cm.grid
    label = np.full(grid.size, -1, dtype=int)
    for a_idx, a in enumerate(atts):
        for k in a.groups:
            label[cm.group_of == k] = a_idx
    # largest basin first: the node's attractor
    sizes = [int(np.sum(label == i)) for i in range(len(atts))]
    order = sorted(range(len(atts)), key=lambda i: -sizes[i])
    remap = {old: new for new, old in enumerate(order)}
    label = np.array([remap.get(v, -1) for v in label], dtype=int)
    atts = [atts[i] for i in order]
    return Basins(chart, cm, atts, label, spurious, notes)


def base_coordinate(model, phase, x, p, name):
    base = np.array(model.f(f"{phase}_base")(x, p)).ravel()
    names = [c["name"] for c in model.desc["coordinates"]]
    return float(base[names.index(name)]) if name in names else 0.0


def advance_per_leap(chart: Chart, s, p, leaps=1, strict_entry=True):
    """Mean base displacement per leap along x and y over `leaps` maps from section point s
    (y is the climb; x the distance a runner covers, e.g. the SLIP hopper)."""
    from ..sim.poincare import poincare_map
    model = chart.model
    r = poincare_map(model, chart.section, s, p, leaps=leaps, strict_entry=strict_entry)
    if not r.ok:
        return {}
    x0 = np.array(chart.section.to_state(s, p)).ravel()
    last = r.trajectory.events[-1]
    return {c: (base_coordinate(model, last.next_phase, last.x_plus, last.p, c)
                - base_coordinate(model, chart.section.phase, x0, p, c)) / leaps for c in ("x", "y")}

