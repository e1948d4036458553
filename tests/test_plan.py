"""Plans on transition graphs: searches, waypoints, terrain sequences, height-aware switching and
verification by simulation; the CLI's one-line errors.

Independent sources: Dijkstra, A* and brute force over all simple paths must agree; hand-derived
switch heights for a sequence whose first segment is too short to converge in; a deliberately
wrong attractor that the closed-loop simulation must catch."""
from __future__ import annotations

import copy
import json
import subprocess
import sys

import networkx as nx
import pytest

from climb.planner.planning.graph import build_graph, load_graph
from climb.planner.sim.model import ModelError
from climb.planner.planning.plan import plan, plan_path, plan_sequence, parse_node, weight_function
from climb.planner.planning.terrain import load_terrain, parse_terrain

PY = sys.executable
PK = {"zeta0_hat": 0.85}


@pytest.fixture(scope="module")
def graph_file(parkourbot, tmp_path_factory):
    tg = build_graph(parkourbot, "touchdown", ("psi0", [0.35, 0.5]), ("d", [0.5167, 0.6833]), PK,
                     grid_shape=(8, 8), maps=3, erosion=1, check="simulation", workers=1, progress=False)
    f = tmp_path_factory.mktemp("graph") / "pk.json"
    tg.write(f)
    return f


@pytest.fixture
def tg(graph_file):
    return load_graph(graph_file)


def _seq(tmp_path, text, name="seq.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


TWO = """parameter = "d"
[[segment]]
from = 0.0
to = {h1}
value = 0.5167
[[segment]]
from = {h1}
to = {h2}
value = 0.6833
"""


@pytest.mark.parametrize("text, want", [
    ("parameter = 'd'\n[[segment]]\nfrom = 0\nto = 1\nvalue = 0.5\n[[segment]]\nfrom = 0.5\nto = 2\nvalue = 0.6\n",
     "overlap"),
    ("parameter = 'd'\n[[segment]]\nfrom = 1\nto = 2\nvalue = 0.5\n[[segment]]\nfrom = 0\nto = 1\nvalue = 0.6\n",
     "not in order"),
    ("parameter = 'd'\n[[segment]]\nfrom = 0\nto = 1\nvalue = 0.5\n[[segment]]\nfrom = 1.5\nto = 2\nvalue = 0.6\n",
     "gap"),
    ("parameter = 'd'\n[[segment]]\nfrom = 1\nto = 0.5\nvalue = 0.5\n", "must be above"),
    ("parameter = 'd'\n[[segment]]\nfrom = 0\nto = 1\nvalue = \"__import__('os').getcwd()\"\n", "is not a number"),
    ("parameter = 'd'\n[[segment]]\nfrom = 0\nto = 1\nvalue = 0.5\nheight = 3\n", "unknown key"),
    ("[[segment]]\nfrom = 0\nto = 1\nvalue = 0.5\n", "'parameter'"),
    ("parameter = 'd'\n[[segment]\n", "not valid TOML"),
])
def test_bad_terrain_files_are_one_clear_line(tmp_path, text, want):
    with pytest.raises(ModelError, match=want) as exc:
        load_terrain(_seq(tmp_path, text))
    assert "\n" not in str(exc.value)


def test_a_terrain_file_is_read_as_data(tmp_path):
    seq = load_terrain(_seq(tmp_path, TWO.format(h1=1.2, h2=2.0)))
    assert seq.parameter == "d" and seq.coordinate == "y"
    assert [(s.start, s.end, s.value) for s in seq.segments] == [(0.0, 1.2, 0.5167), (1.2, 2.0, 0.6833)]
    assert seq.segment_at(1.19) == 0 and seq.segment_at(1.2) == 1
    assert parse_terrain({"parameter": "psi0", "segment": [{"from": 0, "to": 1, "value": "30deg"}]}).segments[0].value \
        == pytest.approx(0.5235987755982988)


@pytest.mark.parametrize("cost", ["switches", "leaps", "time", "risk"])
def test_dijkstra_astar_and_brute_force_agree(tg, cost):
    w = weight_function(tg, cost)
    a, b = parse_node(tg, "psi0=0.35,d=0.5167"), parse_node(tg, "psi0=0.5,d=0.6833")
    p1, c1 = plan_path(tg, a, b, cost=cost, method="dijkstra")
    p2, c2 = plan_path(tg, a, b, cost=cost, method="astar")
    brute = min(sum(w(u, v, tg.G.edges[u, v]) for u, v in zip(p, p[1:]))
                for p in nx.all_simple_paths(tg.G, a.id, b.id))
    assert c1 == pytest.approx(brute) and c2 == pytest.approx(brute)
    assert p1[0] == a.id and p1[-1] == b.id and p2[-1] == b.id


def test_waypoints_are_visited_in_order(tg):
    a, v, b = (parse_node(tg, t) for t in ("psi0=0.35,d=0.5167", "psi0=0.35,d=0.6833", "psi0=0.5,d=0.5167"))
    pl = plan(tg, a, b, via=[v])
    assert pl.found and pl.verified
    assert pl.path.index(v.id) > 0 and pl.path[-1] == b.id
    assert pl.simulation["outcome"] == "completed"


def test_height_aware_plan_waits_for_the_next_segment_when_the_first_is_too_short(tg, tmp_path):
    a, b = parse_node(tg, "psi0=0.35,d=0.5167"), parse_node(tg, "psi0=0.5,d=0.6833")
    roomy = plan_sequence(tg, load_terrain(_seq(tmp_path, TWO.format(h1=1.2, h2=2.0), "a.toml")), a, b)
    assert roomy.found and roomy.verified
    assert roomy.switches[0]["kind"] == "controlled" and roomy.switches[0]["at_height"] == 0.0
    assert roomy.switches[1]["kind"] == "passive" and roomy.switches[1]["at_height"] == pytest.approx(1.2)
    # 1 cm of the first terrain cannot hold the convergence of any new gait (climb ~ 0.1 m a leap)
    e = tg.G.edges[a.id, "psi0=0.5,d=0.5167"]
    need = e["leaps"] * tg.node("psi0=0.5,d=0.5167").attractor["advance_per_leap"]["y"]
    assert need > 0.01
    short = plan_sequence(tg, load_terrain(_seq(tmp_path, TWO.format(h1=0.01, h2=2.0), "b.toml")), a, b)
    assert short.found and short.verified
    kinds = [s["kind"] for s in short.switches]
    assert kinds == ["passive", "controlled"]
    p = tg.G.edges[a.id, "psi0=0.35,d=0.6833"]
    a2 = tg.node("psi0=0.35,d=0.6833").attractor
    assert a2["advance_per_leap"]["y"] == pytest.approx(a2["climb_per_leap"], rel=1e-9)   # two measurements
    want = 0.01 + p["leaps"] * a2["advance_per_leap"]["y"]
    assert short.switches[1]["at_height"] == pytest.approx(want)
    assert short.simulation["height_gained"] >= 2.0


def _descend(node):
    a = node.result["attractors"][0]
    a["climb_per_leap"] = a["advance_per_leap"]["y"] = -0.02


def test_descending_gaits_are_refused_in_a_climb(tg, tmp_path):
    a, b = parse_node(tg, "psi0=0.35,d=0.5167"), parse_node(tg, "psi0=0.5,d=0.6833")
    _descend(tg.node("psi0=0.5,d=0.5167"))
    # the route that avoids the descending gait switches terrain at 1.2 m and then the controller:
    # the second segment must hold that convergence (more than 0.8 m on the drag-reading default)
    seq = load_terrain(_seq(tmp_path, TWO.format(h1=1.2, h2=4.0)))
    pl = plan_sequence(tg, seq, a, b)
    assert pl.found and "psi0=0.5,d=0.5167" not in pl.path
    _descend(tg.node("psi0=0.5,d=0.6833"))
    pl = plan_sequence(tg, seq, a, b)
    assert not pl.found and "refused descending gaits" in pl.reason and "psi0=0.5,d=0.6833" in pl.reason


def test_a_plan_that_fails_in_simulation_is_marked_and_searched_again(tg):
    a, b = parse_node(tg, "psi0=0.35,d=0.5167"), parse_node(tg, "psi0=0.5,d=0.6833")
    first, _ = plan_path(tg, a, b)
    # a wrong attractor for the first hop's target: the closed loop cannot converge to it
    bad = tg.node(first[1])
    wrong = copy.deepcopy(bad.result["attractors"][0])
    wrong["chart_points"] = [[c + 5 * w for c, w in zip(wrong["chart_points"][0], tg.grid.cell)]]
    bad.result["attractors"][0] = wrong
    pl = plan(tg, a, b)
    assert pl.attempts and pl.attempts[0]["failed_edge"] == f"{first[0]} -> {first[1]}"
    assert pl.attempts[0]["outcome"] == "did_not_converge"
    assert tg.G.edges[first[0], first[1]]["failed_in_simulation"]
    assert pl.found and pl.verified and pl.path[1] != first[1]


def climb(*args):
    r = subprocess.run([PY, "-m", "climb.cli", *args], capture_output=True, text=True, timeout=600)
    return r.returncode, r.stdout, r.stderr


def test_plan_cli_errors_and_no_plan(graph_file, tmp_path):
    g = str(graph_file)
    rc, out, err = climb("plan", "parkourbot", "--graph", g, "--from", "psi=0.35,d=0.5167", "--to", "psi0=0.5,d=0.6833")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "unknown name 'psi'" in err
    rc, out, err = climb("plan", "parkourbot", "--graph", g, "--from", "psi0=0.2,d=0.5167", "--to", "psi0=0.5,d=0.6833")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "is not in the graph" in err and "0.35, 0.5" in err
    f = _seq(tmp_path, "parameter = 'd'\n[[segment]]\nfrom = 0\nto = 1\nvalue = 0.5167\n"
                       "[[segment]]\nfrom = 0.5\nto = 2\nvalue = 0.6833\n")
    rc, out, err = climb("plan", "parkourbot", "--graph", g, "--from", "psi0=0.35,d=0.5167", "--terrain-sequence", str(f))
    assert rc == 2 and "overlap" in err and len(err.strip().splitlines()) == 1
    # no plan: a graph without passive edges out of the first terrain
    d = json.loads(graph_file.read_text())
    d["edges"] = [e for e in d["edges"] if not (e["kind"] == "passive" and e["from"].endswith("d=0.5167"))]
    cut = tmp_path / "cut.json"
    cut.write_text(json.dumps(d))
    rc, out, err = climb("plan", "parkourbot", "--graph", str(cut), "--from", "psi0=0.35,d=0.5167",
                         "--to", "psi0=0.5,d=0.6833", "--json")
    assert rc == 3 and len(err.strip().splitlines()) == 1
    res = json.loads(out)
    assert res["found"] is False and res["reason"].startswith("no path from psi0=0.35,d=0.5167 to psi0=0.5,d=0.6833")
    rc, out, err = climb("plan", "parkourbot", "--graph", g, "--from", "psi0=0.35,d=0.5167", "--to",
                         "psi0=0.5,d=0.6833", "--json", "--plot", str(tmp_path / "run.png"))
    assert rc == 0, err
    res = json.loads(out)
    assert res["found"] and res["verified"] and res["n_switches"] == len(res["switches"]) >= 2
    assert (tmp_path / "run.png").stat().st_size > 20000 and (tmp_path / "parkourbot_graph.png").exists()


def test_graph_cli_json_and_one_line_errors(tmp_path):
    rc, out, err = climb("graph", "slip_hopper", "--controller", "alpha=68deg", "--terrain", "dy=0")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "unknown controller parameter 'alpha'" in err
    rc, out, err = climb("graph", "slip_hopper", "--controller", "alpha0=68deg", "--terrain", "dy=0",
                         "--region", "1.5:1.6", "--grid", "6", "--maps", "2", "--cache", str(tmp_path / "c"))
    assert rc == 2 and "does not contain the attractor" in err and len(err.strip().splitlines()) == 1
    rc, out, err = climb("graph", "slip_hopper", "--controller", "alpha0=68deg,68.2857deg", "--terrain", "dy=0",
                         "--region", "0.93:1.0", "--grid", "12", "--maps", "3", "--workers", "1", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["section"] == {"name": "apex", "chart": ["y"]} and d["grid"]["shape"] == [12]
    assert [n["gait"]["period"] for n in d["nodes"]] == [1, 1]
    # Fig 6.4a: both angles are on the stable branch (slopes +0.16 .. +0.45 with E = 1668.4 J)
    assert all(0 < n["gait"]["max_abs_multiplier"] < 1 for n in d["nodes"])
    kinds = {(e["from"], e["to"]): e["kind"] for e in d["edges"]}
    assert set(kinds.values()) <= {"controlled"}


def test_sec_6_1_step_down_with_a_real_drop(slip, tmp_path):
    """Sec 6.1 with a physical 2 cm drop at E = 1700 J (docs/planning.md, the energy window
    1677.9-1718.0 J): the 69.1429 deg gait has no passive edge onto the lower ground (it fails,
    Fig 6.5), the 67.4286 deg gait has one, and the verified plan switches before the step (Fig 6.6)."""
    tg = build_graph(slip, "apex", ("alpha0", ["67.4286deg", "69.1429deg"]), ("dy", [0.0, -0.02]), {"E": 1700},
                     grid_shape=(24,), region=([0.88], [1.06]), maps=3, check="simulation", workers=1, progress=False,
                     iterations=40, sim_leaps=30)
    steep, shallow = "alpha0=1.20677", "alpha0=1.17685"
    assert not tg.G.has_edge(f"{steep},dy=0", f"{steep},dy=-0.02")
    assert tg.G.has_edge(f"{shallow},dy=0", f"{shallow},dy=-0.02")
    seq = load_terrain(_seq(tmp_path, 'parameter = "dy"\ncoordinate = "x"\n[[segment]]\nfrom = 0\nto = 20\nvalue = 0\n'
                                      '[[segment]]\nfrom = 20\nto = 40\nvalue = -0.02\n'))
    pl = plan_sequence(tg, seq, parse_node(tg, "alpha0=69.1429deg,dy=0"))
    assert pl.found and pl.verified and pl.simulation["height_gained"] >= 20.0
    assert [s["kind"] for s in pl.switches] == ["controlled", "passive"]
    assert pl.path == [f"{steep},dy=0", f"{shallow},dy=0", f"{shallow},dy=-0.02"]


@pytest.mark.parametrize("E, fails", [(1668.4, False), (1700.0, True)])
def test_sec_6_1_energy_window_by_direct_simulation(slip, E, fails):
    # below E = 1677.9 J the 69.1429 deg gait survives a real 2 cm drop; inside the window it fails
    # on the first leap over the lower ground (the apex falls below touch-down height)
    from climb.planner.sim.poincare import Section, poincare_map
    from climb.planner.sim.shooting import find_fixed_point
    p = slip.with_params({"alpha0": "69.1429deg", "E": E})
    orb = find_fixed_point(slip, "apex", p, guesses=[[0.945]], warmup=0)
    assert -1 < orb.multipliers[0].real < 0          # Fig 6.4a: stable on level ground
    r = poincare_map(slip, Section(slip, "apex"), orb.points[0], p, leaps=20, changes=[(1, {"dy": -0.02})])
    assert r.ok is (not fails)
    if fails:
        assert r.outcome == "never_touched_down"
