"""Basins, graphs and plans with friction (issue 16 item 5): the DSAC's friction section
release_sliding (theta, theta_dot, y_dot, tau) charted in 3-D, tau solved from the slip modes'
release guard.

Independent sources: shooting (the fixed point's tau where the simulation located the release),
direct simulation of sampled starts over 200 leaps (brute force against the cell mapping), the
engine with its initial and largest steps divided by 10, and a re-simulation of a whole planned
climb with the CasADi integrator (not the compiled engine that verified it)."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage

from climb.planner.planning.cellmap import Chart, Grid, basins
from climb.planner.sim.batch import batch_map
from climb.planner.sim.model import load_model
from climb.planner.sim.poincare import Section, poincare_map
from climb.planner.sim.shooting import find_fixed_point

PY = sys.executable
GAIT = {"I1": 1e-3, "omega": 10.0, "mu_wall": 0.8}
REGION = ([0.3, -4.5, -0.05], [0.8, -1.5, 0.2])        # theta, theta_dot, y_dot around the gaits
SMALL = {"first_step": 1 / 120, "max_step": 1 / 120}   # the default steps divided by 10


@pytest.fixture(scope="module")
def dsac():
    return load_model("dsac")


@pytest.fixture(scope="module")
def gait(dsac):
    p = dsac.with_params(GAIT)
    return p, find_fixed_point(dsac, "release_sliding", p)


@pytest.fixture(scope="module")
def basin(dsac, gait):
    p, _orb = gait
    chart = Chart(dsac, "release_sliding")
    grid = Grid(*REGION, (10, 10, 10))
    return chart, grid, basins(chart, p, grid, maps=10)


def test_the_friction_section_is_charted_in_3d_with_tau_from_the_release_guard_in_force(dsac, gait):
    p, orb = gait
    chart = Chart(dsac, "release_sliding")
    assert chart.keep == ["theta", "theta_dot", "y_dot"] and chart.solve == "tau" and chart.ndim == 3
    # the gait releases while sliding up (y_dot > 0): tau solved from (theta, theta_dot, y_dot) is
    # where the simulation located the release (shooting, 1e-11)
    s = np.asarray(orb.points[0])
    assert s[2] > 0.05
    lifted = chart.lift(chart.project(s[None, :]), p)[0]
    assert abs(lifted[3] - s[3]) < 1e-9
    # the slip release guards vanish there; the sticking lambda_n (the no-slip pin's guard) does not
    x = np.array(chart.section.to_state(lifted, p)).ravel()
    assert abs(float(dsac.f("guard_release_stance_slip_pos")(x, p))) < 1e-9
    assert abs(float(dsac.f("guard_release")(x, p))) > 0.1
    # with mu_wall = inf the chart solves tau from the sticking guard: the thesis's gait on the
    # section release (y_dot = 0 there) lifts back to its own tau
    p_pin = dsac.with_params({"I1": 1e-3, "omega": 10.0})
    pin = np.asarray(find_fixed_point(dsac, "release", p_pin).points[0])
    assert not chart.slides(p_pin) and chart.slides(p)
    back = chart.lift(np.array([[pin[0], pin[1], 0.0]]), p_pin)[0]
    assert abs(back[3] - pin[2]) < 1e-9


def test_the_basin_of_the_mu_0_8_gait_agrees_with_direct_simulation(dsac, gait, basin):
    p, orb = gait
    chart, grid, b = basin
    assert len(b.attractors) == 1 and not b.spurious
    a = b.attractors[0]
    assert a.period == 1 and np.max(np.abs(a.points[0] - orb.points[0])) < 1e-8
    # the attractor is a fixed point of the CasADi integrator's map too (not the compiled engine's)
    r = poincare_map(dsac, Section(dsac, "release_sliding"), a.points[0], p, engine="casadi")
    assert r.ok and np.max(np.abs(r.s - a.points[0])) < 1e-7
    assert a.max_abs_multiplier == pytest.approx(0.9153, abs=1e-4)     # docs/friction.md's table
    label = b.label.reshape(grid.shape)
    inside = label == 0
    assert 0.25 * grid.size < inside.sum() < 0.75 * grid.size
    # brute force: cells whose 26 neighbours (within the grid) share their label, a seeded sample
    # of 40 in the basin and 40 outside; 200 true maps from a random point of each cell
    nb = np.ones((3, 3, 3))
    lo = ndimage.minimum_filter(inside.astype(int), footprint=nb, mode="nearest")
    hi = ndimage.maximum_filter(inside.astype(int), footprint=nb, mode="nearest")
    rng = np.random.default_rng(7)
    cells_in = rng.choice(np.flatnonzero(inside & (lo == 1)), 40, replace=False)
    cells_out = rng.choice(np.flatnonzero(~inside & (hi == 0)), 40, replace=False)
    cells = np.concatenate([cells_in, cells_out])
    ijk = np.stack(np.unravel_index(cells, grid.shape), axis=1)
    C = grid.lo + (ijk + rng.random((len(cells), 3))) * grid.cell
    S = chart.lift(C, p)
    assert np.all(np.isfinite(S))
    # the cell map's sink takes every failure and every image that leaves the grid's region, so the
    # truth for a cell outside the basin is: the true run from its point fails, or leaves the region,
    # within the 200 maps (transients of starts outside the region wander as far as theta_dot = 11)
    P = np.repeat(p[None, :], len(S), 0)
    x, alive, left = S.copy(), np.ones(len(S), bool), np.zeros(len(S), bool)
    for _k in range(200):
        idx = np.flatnonzero(alive)
        res = batch_map(dsac, "release_sliding", x[idx], P[idx], leaps=1)
        done = np.array([o == "completed" for o in res.outcomes])
        alive[idx[~done]] = False
        x[idx[done]] = res.images[done]
        c = chart.project(x[idx[done]])
        left[idx[done]] |= np.any((c < grid.lo) | (c > grid.hi), axis=1)
    dist = np.full(len(S), np.inf)
    dist[alive] = np.max(np.abs(chart.section.diff(x[alive], a.points[0])), axis=1)
    converged = dist < 1e-5
    assert np.all(converged[:40]), dist[:40]
    sunk = ~alive | left
    assert np.all(sunk[40:]), (dist[40:], alive[40:], left[40:])


def test_the_friction_basin_does_not_move_with_the_step_size(dsac, gait, basin):
    from climb.planner.sim.engine import step_sizes
    p, orb = gait
    chart, grid, ref = basin
    # first the gait's own leap (the basin needs it): the flight leaves the wall with a_n = 0
    with step_sizes(**SMALL):
        one = batch_map(dsac, "release_sliding", np.asarray(orb.points[0])[None, :], p, leaps=1)
    assert one.outcomes[0] == "completed", f"the gait's leap with the steps / 10: {one.outcomes[0]}"
    with step_sizes(**SMALL):
        fine = basins(chart, p, grid, maps=10)
    assert np.array_equal(ref.cellmap.pointer, fine.cellmap.pointer)
    assert np.array_equal(ref.label, fine.label)
    assert np.max(np.abs(ref.attractors[0].points - fine.attractors[0].points)) < 1e-7
    # the maps themselves, from the cells' centres, to 1e-7
    S = chart.lift(grid.centres(), p)
    P = np.repeat(p[None, :], len(S), axis=0)
    r_ref = batch_map(dsac, "release_sliding", S, P, leaps=3)
    with step_sizes(**SMALL):
        r_fine = batch_map(dsac, "release_sliding", S, P, leaps=3)
    assert list(r_ref.outcomes) == list(r_fine.outcomes)
    ok = r_ref.ok
    assert ok.sum() >= len(S) // 3
    assert np.max(np.abs(r_ref.images[ok] - r_fine.images[ok])) < 1e-7


def climb(*args):
    r = subprocess.run([PY, "-m", "climb.cli", *args], capture_output=True, text=True, timeout=600)
    return r.returncode, r.stdout, r.stderr


GRAPH = ["graph", "dsac", "--controller", "omega=10,12.5", "--terrain", "mu_wall=0.8,1.5", "--set", "I1=1e-3"]


def test_graph_and_plan_over_a_wall_whose_friction_changes(dsac, tmp_path):
    g = tmp_path / "friction.json"
    rc, out, err = climb(*GRAPH, "--grid", "8", "--region", "0.3:0.8,-4.5:-1.5,-0.05:0.2", "--maps", "10",
                         "--check", "simulation", "--out", str(g), "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["section"]["name"] == "release_sliding" and d["section"]["chart"] == ["theta", "theta_dot", "y_dot"]
    assert d["grid"]["shape"] == [8, 8, 8]
    gaits = {n["id"]: n["gait"] for n in d["nodes"]}
    assert all(gaits.values())
    # docs/friction.md's table (benchmarks/friction_table.py, from one start): omega = 10
    assert gaits["omega=10,mu_wall=0.8"]["climb_per_leap"] == pytest.approx(0.011114, abs=2e-6)
    assert gaits["omega=10,mu_wall=1.5"]["climb_per_leap"] == pytest.approx(0.005647, abs=2e-6)
    rc, out, err = climb("plan", "dsac", "--graph", str(g), "--from", "omega=10,mu_wall=1.5", "--to",
                         "omega=12.5,mu_wall=1.5", "--terrain-sequence", "planner/terrains/dsac_friction.toml", "--json")
    assert rc == 0, err
    pl = json.loads(out)
    assert pl["found"] and pl["verified"] and pl["simulation"]["outcome"] == "completed"
    assert pl["simulation"]["height_gained"] >= 1.8
    # into the slippery stretch and out of it at its ends (0.6 and 1.2 m): passive switches
    passive = [s for s in pl["switches"] if s["kind"] == "passive"]
    assert [round(s["at_height"], 9) for s in passive] == [0.6, 1.2]
    # the whole climb again, leap by leap with the CasADi integrator (the verification ran the
    # compiled engine): the same section points and heights, and every leap ran with the wall
    # friction of the segment its start lies in
    rec = pl["replay"]
    section = Section(dsac, rec["section"])
    nodes = {k: np.asarray(v, float) for k, v in rec["nodes"].items()}
    segs = rec["terrain"]["segments"]
    s, h = np.asarray(rec["start"]["point"], float), rec["start"]["height"]
    mu = dsac.param_index("mu_wall")
    seen = set()
    for leap in rec["leaps"]:
        p = nodes[leap["node"]]
        seg = [sg for sg in segs if sg["from"] <= h < sg["to"]][0]
        assert p[mu] == seg["value"]
        seen.add(seg["value"])
        r = poincare_map(dsac, section, s, p, engine="casadi", record=True)
        assert r.ok, r.outcome
        last = r.trajectory.events[-1]
        x0 = np.array(section.to_state(s, p)).ravel()
        h += (np.array(dsac.f(f"{last.next_phase}_base")(last.x_plus, p)).ravel()[1]
              - np.array(dsac.f(f"{section.phase}_base")(x0, p)).ravel()[1])
        s = r.s
        assert np.max(np.abs(section.diff(s, leap["point"]))) < 1e-6 and abs(h - leap["height"]) < 1e-6
    assert seen == {0.8, 1.5} and h >= 1.8


def test_friction_graph_options_are_one_clear_line():
    rc, out, err = climb(*GRAPH, "--chart", "theta,theta_dot")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "solves at most one" in err and "y_dot" in err
    rc, out, err = climb(*GRAPH, "--grid", "8x8")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "the chart has 3" in err
    rc, out, err = climb(*GRAPH, "--region", "0:1,-12:0")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "needs 3 ranges" in err
    rc, out, err = climb(*GRAPH[:6], "mu_wall=0.8,nan")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "mu_wall" in err
