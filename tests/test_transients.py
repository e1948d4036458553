"""Transients of the graph's switches (Sec 7.1.5: the climb during convergence) and the in-flight
switch convention (a leg length or angle changed in flight).

Independent sources: the CasADi engine's event-located runs leap by leap (the height each leap
gains, from the recorded touch-down states) against the compiled engine's map_rows inside the graph's
switch simulations; poincare_map's per-leap controls against the in-flight start; hand-derived
switch heights of a height-aware plan."""
from __future__ import annotations

import numpy as np
import pytest

from climb.planner.planning.graph import build_graph, start_params
from climb.planner.planning.plan import parse_node, plan_sequence
from climb.planner.planning.terrain import parse_terrain
from climb.planner.sim.poincare import Section, poincare_map

PK = {"zeta0_hat": 0.85}


def _graph(parkourbot, **kw):
    return build_graph(parkourbot, "touchdown", ("psi0", [0.35, 0.5]), ("d", [0.5167, 0.6833]), PK,
                       grid_shape=(8, 8), maps=3, erosion=1, check="simulation", workers=1, progress=False, **kw)


@pytest.fixture(scope="module")
def tg(parkourbot):
    return _graph(parkourbot)


def _heights(model, s0, p_start, p, leaps):
    """Heights after each leap of an event-located (CasADi) run: the first leap embedded with p_start."""
    sec = Section(model, "touchdown")
    s, h, out = np.asarray(s0, float), 0.0, [0.0]
    for k in range(leaps):
        ctl = None if k or np.array_equal(p_start, p) else [dict(zip(model.param_names, p)),
                                                              dict(zip(model.param_names, p_start))]
        r = poincare_map(model, sec, s, p, leaps=1, controls=ctl, engine="casadi")
        p0 = p_start if (k == 0 and ctl) else p
        y0 = np.array(model.f("stance_base")(sec.to_state(s, p0), p0)).ravel()[1]
        y1 = np.array(model.f("stance_base")(r.trajectory.events[-1].x_plus, p)).ravel()[1]
        h += y1 - y0
        out.append(h)
        s = r.s
    return np.array(out)


def test_every_simulated_edge_carries_its_transient_and_it_matches_an_event_located_run(tg, parkourbot):
    edges = list(tg.G.edges(data=True))
    assert edges
    for u, v, e in edges:
        assert e["transient_low"] <= min(0.0, e["transient_rise"]) <= e["transient_high"]
    for u, v, e in edges[:4]:
        src, dst = tg.node(u), tg.node(v)
        h = _heights(parkourbot, src.attractor["points"][0], start_params(tg, src, dst), dst.params, e["leaps"])
        assert e["transient_rise"] == pytest.approx(h[-1], abs=1e-6)
        assert e["transient_low"] == pytest.approx(h.min(), abs=1e-6)
        assert e["transient_high"] == pytest.approx(h.max(), abs=1e-6)
        # the gait climbs: the transient is the target's climb rate over its leaps, give or take
        rate = dst.attractor["climb_per_leap"]
        assert abs(h[-1] - e["leaps"] * rate) < 0.5 * max(e["leaps"], 1) * rate + 0.2


def test_a_leg_changed_in_flight_starts_from_the_old_embedding(parkourbot):
    fl = _graph(parkourbot, switch="flight")
    assert fl.switch == "flight" and fl.to_dict()["switch"] == "flight"
    controlled = [(u, v, e) for u, v, e in fl.G.edges(data=True) if e["kind"] == "controlled"]
    assert controlled
    u, v, e = controlled[0]
    src, dst = fl.node(u), fl.node(v)
    p0 = start_params(fl, src, dst)
    assert p0[parkourbot.param_names.index("psi0")] == src.controller          # the old leg ...
    assert p0[parkourbot.param_names.index("d")] == dst.terrain                # ... in the same terrain
    h = _heights(parkourbot, src.attractor["points"][0], p0, dst.params, e["leaps"])
    assert e["transient_rise"] == pytest.approx(h[-1], abs=1e-6)
    # passive edges are the same under both conventions
    section = _graph(parkourbot)
    for a, b, f in fl.G.edges(data=True):
        if f["kind"] == "passive" and section.G.has_edge(a, b):
            assert section.G.edges[a, b]["transient_rise"] == pytest.approx(f["transient_rise"], abs=1e-12)


TWO = parse_terrain({"parameter": "d", "segment": [{"from": 0.0, "to": 0.01, "value": 0.5167},
                                                   {"from": 0.01, "to": 2.0, "value": 0.6833}]})


def test_height_aware_plans_use_the_simulated_transient(tg):
    a, b = parse_node(tg, "psi0=0.35,d=0.5167"), parse_node(tg, "psi0=0.5,d=0.6833")
    sim = plan_sequence(tg, TWO, a, b, transients="simulated")
    assert sim.found and sim.verified and [s["kind"] for s in sim.switches] == ["passive", "controlled"]
    p = tg.G.edges[a.id, "psi0=0.35,d=0.6833"]
    # the controlled switch waits until the passive switch's transient has converged
    assert sim.switches[1]["at_height"] == pytest.approx(0.01 + p["transient_rise"], abs=1e-12)
    rate = plan_sequence(tg, TWO, a, b, transients="rate")
    want = 0.01 + p["leaps"] * tg.node("psi0=0.35,d=0.6833").attractor["advance_per_leap"]["y"]
    assert rate.switches[1]["at_height"] == pytest.approx(want)


def test_a_descending_transient_below_a_wall_change_is_rejected(parkourbot):
    tg = _graph(parkourbot)
    a, b = parse_node(tg, "psi0=0.35,d=0.5167"), parse_node(tg, "psi0=0.5,d=0.6833")
    e = tg.G.edges["psi0=0.35,d=0.6833", b.id]
    e["transient_low"] = -5.0               # as if the new gait first fell 5 m: below the change at 0.01 m
    res = plan_sequence(tg, TWO, a, b, transients="simulated")
    if res.found:                            # re-planned: not through that switch after the wall change
        assert ("psi0=0.35,d=0.6833", b.id) not in list(zip(res.path, res.path[1:]))
    else:
        assert "descending transients rejected" in res.reason and "below the wall change" in res.reason
    assert plan_sequence(tg, TWO, a, b, transients="rate").found
    with pytest.raises(Exception, match="unknown transient model"):
        plan_sequence(tg, TWO, a, b, transients="guess")
