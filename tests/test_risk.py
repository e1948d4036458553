"""Plans with risk (routes through metastable nodes within a failure budget) and robust plans
(success over a parameter uncertainty set).

Independent sources: brute force over all simple paths for the budgeted search and the robust
search; the cell chain's prediction of a whole plan against Monte Carlo of the true map through
the same schedule; Clopper-Pearson's interval against the Beta quantiles; a Dask LocalCluster
against local runs; a zero-width uncertainty set against the nominal simulation."""
from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from scipy.stats import beta

from climb.planner.planning.graph import build_graph
from climb.planner.planning.metastable import graph_metastability, parse_noise
from climb.planner.planning.plan import NoPlan, plan
from climb.planner.planning.risk import (binomial, monte_carlo_plan, plan_risk, predicted_failure, risk_of,
                                         verified_risk_plan)
from climb.planner.planning.robust import parse_uncertain, plan_robust, plan_success, robust_edges
from climb.planner.sim.model import ModelError

PK = {"zeta0_hat": 0.85}
META, STABLE = "psi0=0.35,d=0.85", "psi0=0.5,d=0.85"


@pytest.fixture(scope="module")
def fine(parkourbot):
    # the metastable node and a stable one on a grid finer than the noise (see test_metastable)
    tg = build_graph(parkourbot, "touchdown", ("psi0", [0.35, 0.5]), ("d", [0.85]), PK, grid_shape=(60, 60),
                     region=([-1.2, -0.8], [-0.2, 0.5]), maps=10, check="simulation", workers=1, progress=False)
    graph_metastability(tg, parse_noise(["state=0.02"], parkourbot, tg.chart), samples=20, seed=0, dwell=30)
    return tg


def test_a_risk_budget_lets_a_plan_dwell_in_a_metastable_node(fine):
    s, m = fine.node(STABLE), fine.node(META)
    assert m.result["metastability"]["kind"] == "metastable"
    with pytest.raises(NoPlan):                  # without a budget a metastable node is not a node
        plan_risk(fine, s, s, via=[m])
    pl = verified_risk_plan(fine, s, s, via=[m], risk_budget=0.5, runs=1000, seed=3)
    assert pl.found and pl.path == [STABLE, META, STABLE]
    assert pl.switches[0]["metastable"] and pl.switches[0]["leaps"] == 30
    sim = pl.simulation
    mc = sim["monte_carlo"]
    assert mc["runs"] == 1000 and 0 < mc["rate"] < 1
    # the chain's prediction of the whole schedule and Monte Carlo of the true map agree to 0.1
    # (the chain is the more pessimistic: 20 sampled maps a cell lose a little more during the dwell)
    lo, hi = mc["clopper_pearson95"]
    assert lo - 0.1 <= 1 - sim["predicted_failure"] <= hi, sim
    assert pl.verified == (mc["rate"] >= 0.5 or mc["clopper_pearson95"][0] >= 0.5)
    tight = verified_risk_plan(fine, s, s, via=[m], risk_budget=1e-4, runs=0)
    assert not tight.found and "within a failure probability of 0.0001" in tight.reason


def test_the_budgeted_search_is_the_cheapest_path_within_the_budget(fine):
    G = fine.G
    s, m = fine.node(STABLE), fine.node(META)
    for budget in (0.2, 0.5, 0.9):
        best = None
        for path in nx.all_simple_paths(G, s.id, m.id):
            r = sum(risk_of(G.edges[a, b]["failure_probability"]) for a, b in zip(path, path[1:]))
            if r <= -math.log1p(-budget) and (best is None or len(path) < len(best)):
                best = path
        if best is None:
            with pytest.raises(NoPlan):
                plan_risk(fine, s, s, via=[m], risk_budget=budget)
        else:
            path, c, _r = plan_risk(fine, s, s, via=[m], risk_budget=budget)
            assert path[:len(best)] == best and c >= len(best) - 1


def test_clopper_pearson_is_the_beta_quantile_interval():
    b = binomial(997, 1000)
    assert b["clopper_pearson95"][0] == pytest.approx(beta.ppf(0.025, 997, 4), rel=1e-9)
    assert b["clopper_pearson95"][1] == pytest.approx(beta.ppf(0.975, 998, 3), rel=1e-9)
    assert b["wilson95"][0] < 0.997 < b["wilson95"][1]


# -- robust plans ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pk(parkourbot):
    return build_graph(parkourbot, "touchdown", ("psi0", [0.35, 0.5]), ("d", [0.5167, 0.6833]), PK,
                       grid_shape=(12, 12), maps=5, erosion=1, check="simulation", workers=1, progress=False)


UNC = ["k=525±5%", "c_zeta=1.54+-20%", "m=1.54±3%"]


def test_edges_and_plans_get_success_probabilities_and_the_best_plan_is_found(pk, parkourbot):
    unc = parse_uncertain(UNC, parkourbot, exclude=("psi0", "d"))
    robust_edges(pk, unc, samples=60, seed=2)
    for _u, _v, e in pk.G.edges(data=True):
        assert 0 <= e["success_probability"] <= 1
        assert e["success_probability"] == pytest.approx(len(e["robust_successes"]) / 60)
    a, b = pk.node("psi0=0.35,d=0.5167"), pk.node("psi0=0.5,d=0.6833")
    pl = plan_robust(pk, a, b, samples=60, seed=2, unc=unc)
    assert pl.found
    # the best product of edge success probabilities over all simple paths (brute force)
    best = max(np.prod([pk.G.edges[x, y]["success_probability"] for x, y in zip(p, p[1:])])
               for p in nx.all_simple_paths(pk.G, a.id, b.id))
    assert pl.simulation["robust"]["edges_product"] == pytest.approx(best)
    r = pl.simulation["robust"]
    assert r["runs"] == 60 and r["clopper_pearson95"][0] <= r["rate"] <= r["clopper_pearson95"][1]


def test_a_zero_width_set_is_the_nominal_robot(pk, parkourbot):
    a, b = pk.node("psi0=0.35,d=0.5167"), pk.node("psi0=0.5,d=0.6833")
    nominal = plan(pk, a, b)
    assert nominal.verified
    res = plan_success(pk, nominal.path, parse_uncertain(["k=525±0%"], parkourbot), samples=5)
    assert res["rate"] == 1.0


def test_dask_and_local_give_the_same_success_probabilities(pk, parkourbot):
    distributed = pytest.importorskip("distributed")
    unc = parse_uncertain(UNC, parkourbot)
    robust_edges(pk, unc, samples=20, seed=4)
    local = {(u, v): e["robust_successes"] for u, v, e in pk.G.edges(data=True)}
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        robust_edges(pk, unc, samples=20, seed=4, scheduler=client)
    remote = {(u, v): e["robust_successes"] for u, v, e in pk.G.edges(data=True)}
    assert local == remote


@pytest.mark.parametrize("items, message", [
    (["k=525"], "expects NAME=VALUE±PCT%"),
    (["k=525±5"], "expects NAME=VALUE±PCT%"),
    (["spring=525±5%"], "not a parameter of parkourbot"),
    (["k=525±150%"], "percentage in \\[0, 100\\)"),
    (["k=abc±5%"], "not a number"),
    (["k=525±5%", "k=500+-1%"], "given twice"),
    (["psi0=0.5±5%"], "the graph's controller or terrain"),
])
def test_bad_uncertainty_specifications_are_one_line_errors(parkourbot, items, message):
    with pytest.raises(ModelError, match=message) as exc:
        parse_uncertain(items, parkourbot, exclude=("psi0", "d"))
    assert "\n" not in str(exc.value)


def test_a_height_aware_plans_success_over_a_set_is_its_closed_loop_per_robot(pk, parkourbot):
    from climb.planner.planning.beyond import sequence_success
    from climb.planner.planning.plan import plan_sequence, simulate_sequence
    from climb.planner.planning.robust import sample_set
    from climb.planner.planning.terrain import parse_terrain
    seq = parse_terrain({"parameter": "d", "segment": [{"from": 0.0, "to": 1.2, "value": 0.5167},
                                                       {"from": 1.2, "to": 4.0, "value": 0.6833}]})
    a = pk.node("psi0=0.35,d=0.5167")
    pl = plan_sequence(pk, seq, a)
    assert pl.found
    assert sequence_success(pk, seq, pl, ["k=525±0%"], samples=3)["rate"] == 1.0    # the nominal robot
    items = ["k=525±30%", "c_zeta=1.54±60%"]
    r = sequence_success(pk, seq, pl, items, samples=12, seed=5)
    values = sample_set(parse_uncertain(items, parkourbot), 12, 5)
    heights = [s["at_height"] for s in pl.switches]
    direct = sum(simulate_sequence(pk, seq, pl.path, heights, robot={"k": k, "c_zeta": c})[1] is None
                 for k, c in values)
    assert r["successes"] == direct and r["runs"] == 12


def test_without_noise_a_plan_of_confirmed_switches_survives_its_schedule(pk, parkourbot):
    zero = parse_noise([], parkourbot, pk.chart)
    graph_metastability(pk, zero, samples=4, seed=0)
    a, b = pk.node("psi0=0.35,d=0.5167"), pk.node("psi0=0.5,d=0.6833")
    path = plan(pk, a, b).path
    assert len(path) >= 3
    # every switch of it was confirmed by the true map: no failure, by the edges and by the runs
    assert all(pk.G.edges[u, v]["failure_probability"] == 0.0 for u, v in zip(path, path[1:]))
    assert monte_carlo_plan(pk, path, zero, runs=20)["rate"] == 1.0
    assert 0.0 <= predicted_failure(pk, path) < 0.05           # Ulam's cells leak a little even so
