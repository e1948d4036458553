"""Metastability: expected leaps before failure and escape rates of sampled-map chains.

Independent sources: maps whose escape is known in closed form (a linear map with uniform noise
wider than the safe interval survives each step with probability exactly 1/b; the tripling map
with the middle third as a hole keeps 2/3 of the uniform measure per step, escape rate ln 3/2;
adding U(0, 1) steps until the sum passes 1 takes e steps on average; the gambler's ruin),
Monte Carlo of the true map against the chain, a bootstrap of the chain against its delta-method
interval, and the ParkourBot's metastable node against direct simulation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from climb.planner.planning import markov
from climb.planner.planning.cellmap import Grid
from climb.planner.planning.graph import build_graph
from climb.planner.planning.metastable import graph_metastability, parse_noise
from climb.planner.sim.model import ModelError


def chain_of_map(f, grid, samples, rng, stratified=False):
    """The sampled-map chain of x -> f(x, rng) on a 1-D grid (images outside it fail)."""
    cells = np.repeat(np.arange(grid.size), samples)
    u = ((np.tile(np.arange(samples), grid.size) + 0.5) / samples if stratified
         else rng.random(len(cells)))
    x = grid.lo[0] + (cells + u) * grid.cell[0]
    return markov.chain_from_samples(cells, grid.index(f(x, rng)[:, None]), grid.size)


def linear_uniform(x, rng):
    # x' = x/2 + U(-1.5, 1.5): from any |x| <= 1 the image is inside [-1, 1] with probability 1/1.5
    return 0.5 * x + rng.uniform(-1.5, 1.5, np.shape(x))


def test_linear_map_with_uniform_noise_has_its_exact_escape_rate_and_expected_leaps():
    rng = np.random.default_rng(1)
    grid = Grid([-1.0], [1.0], (40,))
    ch = chain_of_map(linear_uniform, grid, 500, rng)
    start = int(grid.index([[0.0]])[0])
    esc = markov.escape(ch, start)
    assert esc.eigenvalue == pytest.approx(2 / 3, abs=0.01)
    assert esc.rate == pytest.approx(math.log(1.5), abs=0.02)
    m, half = markov.expected_leaps_interval(ch, start)
    assert abs(m - 3.0) <= half and half < 0.2          # 1 / (1 - 2/3) leaps, counting the failing one
    # direct Monte Carlo of the true map agrees with the chain
    mc = markov.monte_carlo(lambda X, r, k: np.where(np.abs(Y := linear_uniform(X, r)) <= 1, Y, np.nan),
                            np.zeros((4000, 1)), 200, np.random.default_rng(2))
    assert abs(mc.mean() - 3.0) <= mc.interval() and not mc.censored.any()
    assert markov.agreement(m, half, mc)["consistent"]


def test_tripling_map_with_a_hole_escapes_at_ln_three_halves():
    # x -> 3x mod 1, the middle third [1/3, 2/3) is the hole: Ulam's chain on 3^3 cells is exact
    grid = Grid([0.0], [1.0], (27,))
    hole = lambda x, r: np.where((np.mod(3 * x, 1) >= 1 / 3) & (np.mod(3 * x, 1) < 2 / 3), np.nan, np.mod(3 * x, 1))
    ch = chain_of_map(hole, grid, 9, None, stratified=True)
    live = [i for i in range(27) if not 9 <= i < 18]
    esc = markov.escape(ch, live[0])
    assert esc.eigenvalue == pytest.approx(2 / 3, abs=1e-12)
    assert esc.rate == pytest.approx(math.log(1.5), abs=1e-12)
    # the quasi-stationary distribution is uniform on the cells outside the hole, it keeps (2/3)^k
    # after k leaps, and from it the expected leaps are 1 / (1 - 2/3)
    assert np.allclose(esc.qsd[live], 1 / 18, atol=1e-10) and np.allclose(esc.qsd[9:18], 0)
    for k in (1, 2, 5):
        assert markov.propagate(ch, esc.qsd, k).sum() == pytest.approx((2 / 3) ** k, abs=1e-12)
    m = markov.expected_leaps(ch)
    assert esc.qsd @ m == pytest.approx(3.0, abs=1e-10) and esc.leaps_from_qsd == pytest.approx(3.0, abs=1e-10)
    m0, _half = markov.expected_leaps_interval(ch, esc.qsd, m)
    assert m0 == pytest.approx(3.0, abs=1e-10)


def test_uniform_steps_until_the_sum_passes_one_take_e_leaps():
    # x' = x + U(0, 1), failure when x' > 1: from x the expected count of steps is e^(1 - x)
    rng = np.random.default_rng(3)
    grid = Grid([0.0], [1.0], (200,))
    ch = chain_of_map(lambda x, r: x + r.random(np.shape(x)), grid, 1000, rng)
    m = markov.expected_leaps(ch)
    centres = grid.centres()[:, 0]
    assert np.sqrt(np.mean((m - np.exp(1 - centres)) ** 2)) < 0.03
    m0, half = markov.expected_leaps_interval(ch, 0)
    exact0 = math.e * (1 - math.exp(-grid.cell[0])) / grid.cell[0]      # e^(1 - x) averaged over cell 0
    assert abs(m0 - exact0) <= half + 0.01 and half < 0.05
    mc = markov.monte_carlo(lambda X, r, k: np.where((Y := X + r.random(X.shape)) <= 1, Y, np.nan),
                            np.random.default_rng(4).random((20000, 1)) / 200, 50, np.random.default_rng(5))
    assert abs(mc.mean() - m0) <= mc.interval() + half


def test_the_delta_method_interval_matches_a_bootstrap_of_the_samples():
    rng = np.random.default_rng(6)
    grid = Grid([-1.0], [1.0], (20,))
    K = 40
    ch = chain_of_map(lambda x, r: 0.9 * x + r.normal(0, 0.3, np.shape(x)), grid, K, rng)
    start = 10
    m0, half = markov.expected_leaps_interval(ch, start)
    n = ch.n
    probs = ch.counts.toarray() / K
    boot = []
    for _ in range(300):                 # resample every row's K sampled maps
        counts = np.array([rng.multinomial(K, row) for row in probs])
        src = np.repeat(np.arange(n), K)
        tgt = np.concatenate([np.repeat(np.arange(n + 1), c) for c in counts])
        boot.append(markov.expected_leaps(markov.chain_from_samples(src, tgt, n))[start])
    sd_boot = np.std(boot)
    assert half / markov.Z95 == pytest.approx(sd_boot, rel=0.25)
    assert abs(np.mean(boot) - m0) < 0.5 * sd_boot


def test_expected_leaps_are_infinite_where_failure_is_not_certain():
    grid = Grid([-1.0], [1.0], (10,))
    ch = chain_of_map(lambda x, r: 0.5 * x, grid, 5, None, stratified=True)   # contracts: never fails
    assert np.all(np.isinf(markov.expected_leaps(ch)))
    assert markov.escape(ch, 5).eigenvalue == pytest.approx(1.0)
    # state 0 fails or moves to the absorbing state 1 (never fails) with probability 1/2: infinite;
    # state 2 can only fail: one leap
    ch = markov.chain_from_samples([0, 0, 1, 2], [1, -1, 1, -1], 3)
    m = markov.expected_leaps(ch)
    assert np.isinf(m[0]) and np.isinf(m[1]) and m[2] == 1.0


def test_failure_before_the_target_is_the_gamblers_ruin():
    N = 10                 # a fair walk on 1..N-1: 0 is failure, N the target (state index N - 1 here)
    src, tgt = [], []
    for i in range(1, N):
        for step in (-1, 1):
            src.append(i - 1)
            tgt.append(-1 if i + step == 0 else i + step - 1)
    ch = markov.chain_from_samples(src, tgt, N)        # state N - 1 (i = N) is never left: a target
    for i in range(1, N):
        assert markov.failure_before(ch, [N - 1], i - 1) == pytest.approx(1 - i / N, abs=1e-12)


# -- the robot -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pk_two(parkourbot):
    # (0.35, 0.85): no stable gait (the true map does not settle), a metastable node;
    # (0.5, 0.85): a stable gait
    return build_graph(parkourbot, "touchdown", ("psi0", [0.35, 0.5]), ("d", [0.85]), {"zeta0_hat": 0.85},
                       grid_shape=(30, 30), maps=10, check="simulation", workers=1, progress=False)


def test_a_metastable_parkourbot_node_lasts_as_long_as_monte_carlo_says(parkourbot):
    # a grid fine enough that its cells (17 x 22 mm/s) are smaller than the noise (20 mm/s): Ulam's
    # chain adds the spread of a point within its cell to the noise (on the default 30 x 30 box its
    # expected leaps come out about 20 % short of Monte Carlo)
    tg = build_graph(parkourbot, "touchdown", ("psi0", [0.35]), ("d", [0.85]), {"zeta0_hat": 0.85},
                     grid_shape=(60, 60), region=([-1.2, -0.8], [-0.2, 0.5]), maps=10, workers=1, progress=False)
    noise = parse_noise(["state=0.02"], parkourbot, tg.chart)
    graph_metastability(tg, noise, samples=20, seed=0, mc_runs=1000, mc_max_leaps=1500)
    meta = tg.node("psi0=0.35,d=0.85").result["metastability"]
    assert tg.node("psi0=0.35,d=0.85").attractor is None and meta["kind"] == "metastable"
    mc = meta["monte_carlo"]
    assert mc["censored"] == 0 and 20 < mc["mean_leaps"] < 200
    assert meta["monte_carlo"]["agreement"]["consistent"], meta
    assert 0.8 < meta["expected_leaps"] / mc["mean_leaps"] < 1.1
    assert meta["leaps_from_qsd"] == pytest.approx(1 / (1 - meta["escape_eigenvalue"]), rel=1e-9)


def test_metastable_nodes_gain_edges_with_failure_probabilities(pk_two, parkourbot):
    graph_metastability(pk_two, parse_noise(["state=0.01"], parkourbot, pk_two.chart), samples=20, seed=0)
    assert pk_two.stats["metastability"]["metastable_nodes"] == ["psi0=0.35,d=0.85"]
    meta_edges = {(u, v): e for u, v, e in pk_two.G.edges(data=True) if e.get("metastable")}
    assert set(meta_edges) == {("psi0=0.5,d=0.85", "psi0=0.35,d=0.85"), ("psi0=0.35,d=0.85", "psi0=0.5,d=0.85")}
    for e in meta_edges.values():
        assert 0 <= e["failure_probability"] < 1 and e["kind"] == "controlled"
    # the dwell edge: one minus the chain's survival over its leaps, which Monte Carlo of the
    # same start and schedule reproduces (the switched state's cell, 3 leaps in the metastable node)
    from climb.planner.planning.metastable import ChainSpec, monte_carlo_runs
    src, dst = pk_two.node("psi0=0.5,d=0.85"), pk_two.node("psi0=0.35,d=0.85")
    e = meta_edges[(src.id, dst.id)]
    spec = ChainSpec(pk_two.chart, pk_two.grid, [dst.params], parse_noise(["state=0.01"], parkourbot, pk_two.chart),
                     (9, 9))
    cell = int(pk_two.grid.index(pk_two.chart.into(np.asarray(src.attractor["chart_points"])[:1], pk_two.grid))[0])
    mc = monte_carlo_runs([spec], [cell], runs=2000, max_leaps=e["leaps"])[0]
    fails = float(np.mean(~mc.censored))
    half = 1.96 * np.sqrt(max(fails * (1 - fails), 1e-4) / 2000)
    assert abs(fails - e["failure_probability"]) < half + 0.05


def test_a_stable_node_without_noise_lasts_forever(pk_two, parkourbot):
    graph_metastability(pk_two, parse_noise([], parkourbot, pk_two.chart), samples=4, seed=0)
    stable = pk_two.node("psi0=0.5,d=0.85").result["metastability"]
    assert stable["expected_leaps"] == "inf" and stable["kind"] == "stable"
    for _u, _v, e in pk_two.G.edges(data=True):
        if e.get("by_simulation"):
            assert e["failure_probability"] == 0.0


@pytest.mark.parametrize("items, message", [
    (["state"], "expects state=SIGMA"),
    (["state=-1"], "finite number >= 0"),
    (["state=abc"], "not a standard deviation"),
    (["state=0.1,0.2,0.3"], "takes 1 or 2 values"),
    (["wall=0.1"], "not a parameter of parkourbot"),
    (["d=0.1", "d=0.2"], "given twice"),
    (["d=nan"], "finite number >= 0"),
])
def test_bad_noise_specifications_are_one_line_errors(pk_two, parkourbot, items, message):
    with pytest.raises(ModelError, match=message) as exc:
        parse_noise(items, parkourbot, pk_two.chart)
    assert "\n" not in str(exc.value)
