"""Algorithm 1, its simulation check, the task runner (local, Dask) and the resumable cache.

Independent sources: the two edge methods against each other (eroded-basin membership vs
iterating the true map from the switched state), the thesis's Sec 6.4 note 1 (no gait at
d = 0.35 m for shallow legs), the same tasks on a Dask LocalCluster, and file-system state
after a crash."""
from __future__ import annotations

import json
import os

import networkx as nx
import numpy as np
import pytest

from climb.planner.planning.graph import build_graph, load_graph, node_task
from climb.planner.sim.model import ModelError
from climb.planner.sim.shooting import find_fixed_point
from climb.planner.planning.tasks import Cache, run_tasks

PK = {"zeta0_hat": 0.85}


@pytest.fixture(scope="module")
def pk_graph(parkourbot):
    return build_graph(parkourbot, "touchdown", ("psi0", [0.35, 0.5]), ("d", [0.5167, 0.6833]), PK,
                       grid_shape=(8, 8), maps=3, erosion=1, check="simulation", workers=1, progress=False)


def test_graph_json_has_the_documented_fields(pk_graph):
    d = pk_graph.to_dict()
    assert set(d) >= {"model", "controller", "terrain", "nodes", "edges", "section", "grid", "stats"}
    assert d["controller"] == "psi0" and d["terrain"] == "d" and len(d["nodes"]) == 4
    for n in d["nodes"]:
        assert set(n) >= {"id", "controller", "terrain", "gait", "reason", "basin_cells", "spurious_groups"}
        g = n["gait"]
        assert set(g) >= {"period", "section_point", "max_abs_multiplier", "climb_per_leap"}
        assert g["max_abs_multiplier"] < 1 and n["reason"] is None
    for e in d["edges"]:
        assert e["kind"] in ("controlled", "passive") and set(e) >= {"from", "to", "margin"}
    assert d["stats"]["maps"] > 0 and d["stats"]["seconds"] > 0
    json.dumps(d)


def test_every_cell_edge_is_confirmed_by_iterating_the_true_map(pk_graph):
    st = pk_graph.stats
    assert st["edges_by_cells"] > 0
    assert st["edges_cells_only"] == 0 and st["refuted_cell_edges"] == []
    assert st["sim_maps"] > 0 and st["passive_maps"] > 0
    for u, v, e in pk_graph.G.edges(data=True):
        assert e["by_simulation"] is True
        if e["by_cells"]:
            assert e["margin"] >= 1.0           # inside the basin eroded by one cell
        a, b = pk_graph.node(u), pk_graph.node(v)
        if e["kind"] == "controlled":
            assert a.terrain == b.terrain and a.controller != b.controller
        else:
            assert a.controller == b.controller and a.terrain != b.terrain


def test_graph_files_round_trip(pk_graph, tmp_path):
    f = tmp_path / "g.json"
    pk_graph.write(f)
    tg = load_graph(f)
    assert sorted(tg.G.edges) == sorted(pk_graph.G.edges)
    assert [n.attractor["points"] for n in tg.nodes] == [n.attractor["points"] for n in pk_graph.nodes]
    gm = tmp_path / "g.graphml"
    pk_graph.write(gm)
    H = nx.read_graphml(gm)
    assert sorted(H.edges) == sorted(pk_graph.G.edges)
    assert json.loads(H.nodes["psi0=0.5,d=0.6833"]["gait"])["period"] == 1


def test_sec_6_4_narrow_wall_needs_a_steep_leg(parkourbot):
    # Sec 6.4 note 1: at d = 0.35 m the basins of psi0 = 0.2 rad are empty, psi0 > 0.4 rad is needed
    tg = build_graph(parkourbot, "touchdown", ("psi0", [0.2, 0.5]), ("d", [0.35]), PK, grid_shape=(6, 6),
                     maps=2, workers=1, progress=False)
    shallow, steep = tg.find(0.2, 0.35), tg.find(0.5, 0.35)
    assert shallow.attractor is None and "never_reached_wall" in shallow.reason
    assert steep.attractor is not None and steep.attractor["climb_per_leap"] > 0


def test_bad_graph_input_is_one_line(parkourbot):
    with pytest.raises(ModelError, match="unknown controller parameter 'psi'.*valid: .*psi0"):
        build_graph(parkourbot, "touchdown", ("psi", [0.2]), ("d", [0.5]), workers=1, progress=False)
    # a region next to the gait (from shooting) that leaves it out: its cells leave the grid
    gait = find_fixed_point(parkourbot, "touchdown", parkourbot.with_params({**PK, "psi0": 0.35, "d": 0.5167}))
    x, y = gait.points[0]
    with pytest.raises(ModelError, match="does not contain the attractor"):
        build_graph(parkourbot, "touchdown", ("psi0", [0.35]), ("d", [0.5167]), PK, grid_shape=(4, 4),
                    region=([x - 0.2, y - 0.05], [x - 0.1, y + 0.05]), maps=1, workers=1, progress=False)


def _slip_tasks(slip, n=2):
    p = slip.default_params()
    out = []
    for a in np.radians([68.2857, 68.7143][:n]):
        q = p.copy()
        q[slip.param_index("alpha0")] = a
        out.append({"model": "slip_hopper", "root": None, "params": q.tolist(), "section": "apex", "keep": None,
                    "ref": None, "grid": {"lo": [0.935], "hi": [1.0], "shape": [12]}, "maps": 2,
                    "strict_entry": True, "iterations": 40})
    return out


def test_dask_local_cluster_gives_the_local_results(slip):
    distributed = pytest.importorskip("distributed")
    tasks = _slip_tasks(slip)
    local = run_tasks(node_task, tasks, workers=1)
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        remote = run_tasks(node_task, tasks, scheduler=client)
    for a, b in zip(local, remote):
        assert a["label"] == b["label"] and a["attractors"] == b["attractors"]


def test_nodes_batched_together_get_the_results_of_one_at_a_time(dsac, monkeypatch):
    # basins_many maps all nodes' cells in a few shuffled, pipelined batch_map calls: each row is
    # mapped on its own, so every node's basins must equal those of a run with that node alone
    import climb.planner.planning.cellmap as cellmap
    from climb.planner.planning.cellmap import Chart
    from climb.planner.planning.graph import node_tasks
    chart = Chart(dsac, "release")
    tasks = []
    for a, d in ((1.02, 0.05), (1.8, 0.05), (1.28, 0.04)):
        p = dsac.with_params({"I1": 1e-3, "omega": 8, "A": a, "d_wall": d})
        tasks.append({"model": "dsac", "root": None, "params": [float(v) for v in p], "section": "release",
                      "keep": chart.keep, "ref": chart.ref,
                      "grid": {"lo": [0.0, -12.0], "hi": [1.0, 0.0], "shape": [8, 8]}, "maps": 3,
                      "strict_entry": False, "iterations": 30})
    monkeypatch.setattr(cellmap, "PIPELINE_CHUNKS", 2)
    together = node_tasks(tasks)
    alone = [node_task(t) for t in tasks]
    assert sum(len(r["attractors"]) for r in alone) >= 1 and any(r["sink_outcomes"] for r in alone)
    for a, b in zip(together, alone):
        for key in ("label", "steps", "attractors", "spurious", "notes", "sink_outcomes", "maps"):
            assert a[key] == b[key], key


class Crash(RuntimeError):
    pass


def test_the_cache_resumes_after_a_crash_and_loses_nothing(slip, tmp_path):
    tasks = _slip_tasks(slip)
    calls = []

    def crashing(task):
        if len(calls) == 1:
            raise Crash("killed")
        calls.append(task)
        return node_task(task)

    with pytest.raises(Crash):
        run_tasks(crashing, tasks, workers=1, cache=tmp_path)
    files = sorted(os.listdir(tmp_path))
    assert len(files) == 1 and files[0].endswith(".json") and not files[0].startswith(".tmp")
    again = []

    def counting(task):
        again.append(task)
        return node_task(task)

    res = run_tasks(counting, tasks, workers=1, cache=tmp_path)
    assert again == [tasks[1]]                  # only the unfinished task ran
    fresh = node_task(tasks[0])
    assert {k: v for k, v in res[0].items() if k != "seconds"} == \
        {k: v for k, v in fresh.items() if k != "seconds"}    # the cached result is the computed one
    assert len(os.listdir(tmp_path)) == 2


def test_a_write_that_fails_leaves_nothing_half_written(tmp_path, monkeypatch):
    cache = Cache(tmp_path)

    def broken(obj, fh):
        fh.write('{"task": ')
        raise OSError("disk full")

    monkeypatch.setattr(json, "dump", broken)
    with pytest.raises(OSError):
        cache.put({"a": 1}, {"r": 2})
    assert os.listdir(tmp_path) == []
    assert cache.get({"a": 1}) is None


def test_the_direct_passive_reading_tests_the_attractor_itself(pk_graph):
    from climb.planner.planning.graph import cell_edges
    direct = cell_edges(pk_graph, "direct")
    for u in pk_graph.nodes:
        for v in pk_graph.nodes:
            if u.controller != v.controller or u.terrain == v.terrain:
                continue
            cell = pk_graph.grid.index(u.attractor["chart_points"])[0]
            inside = cell >= 0 and v.basin().ravel()[cell]
            assert ((u.id, v.id) in direct) == bool(inside)
    with pytest.raises(ModelError, match="unknown passive reading"):
        cell_edges(pk_graph, "teleport")
