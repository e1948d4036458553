"""Cell mapping (Sec 3.2.6) and its true-map check.

Independent sources: hand-built pointer graphs (the groups are known by construction), the
geometry of erosion and distance transforms, finite differences of the true map against the
exact multipliers, and the thesis's Fig 6.4a (70 deg has an unstable fixed point)."""
from __future__ import annotations

import numpy as np
import pytest

from climb.planner.sim.batch import batch_map
from climb.planner.planning.cellmap import (CellMap, Chart, Grid, basins, cell_map, check_groups, erode, margin_at,
                                   parse_grid, unravel)
from climb.planner.sim.model import ModelError
from climb.planner.sim.shooting import find_fixed_point


def test_unravel_finds_the_cycles_of_a_hand_built_pointer_graph():
    # 0 -> 1 -> 2 -> 1 (a 2-cycle), 3 -> 3 (a fixed cell), 4 -> sink, 5 -> 0 -> ...
    n = 6
    pointer = np.array([1, 2, 1, 3, n, 0])
    groups, group_of, steps = unravel(pointer)
    assert [g.tolist() for g in groups] == [[1, 2], [3]]
    assert group_of.tolist() == [0, 0, 0, 1, -1, 0]
    assert steps.tolist() == [1, 0, 0, 0, 0, 2]


def test_grid_indexes_its_own_centres_and_nothing_outside():
    g = Grid([0.0, -1.0], [1.0, 1.0], (4, 5))
    c = g.centres()
    assert g.index(c).tolist() == list(range(20))
    assert g.index([[1.0001, 0.0], [0.5, -1.01], [np.nan, 0.0]]).tolist() == [-1, -1, -1]
    assert parse_grid("30", 2) == (30, 30) and parse_grid("40", 1) == (40,)
    with pytest.raises(ModelError):
        parse_grid("3x3x3", 2)
    with pytest.raises(ModelError):
        Grid([0.0], [0.0], (10,))


def test_erosion_and_margin_are_geometric():
    mask = np.ones((5, 5), bool)
    e1 = erode(mask, 1)
    # a disk of radius 1 removes the border ring (outside the grid is outside the basin)
    assert e1.sum() == 9 and e1[1:4, 1:4].all()
    assert erode(mask, 2).sum() == 1
    # the centre of a 5x5 basin is 3 cells from the first cell outside it
    assert margin_at(mask, 12) == pytest.approx(3.0)
    assert margin_at(mask, 0) == pytest.approx(1.0)
    assert margin_at(e1, 0) == 0.0


def test_slip_basin_attractor_matches_a_finite_difference_of_the_true_map(slip):
    p = slip.with_params({"alpha0": "68.2857deg"})
    chart = Chart(slip, "apex")
    grid = Grid([0.935], [1.0], (26,))
    b = basins(chart, p, grid, maps=4)
    assert len(b.attractors) == 1
    a = b.attractors[0]
    y = a.points[0][0]
    # independent: the apex map's slope by central differences of batch maps
    h = 1e-5
    img = batch_map(slip, "apex", [[y - h], [y + h], [y]], p).images[:, 0]
    slope = (img[1] - img[0]) / (2 * h)
    assert img[2] == pytest.approx(y, abs=1e-9)
    assert a.multipliers[0].real == pytest.approx(slope, abs=1e-5)
    assert a.period == 1 and abs(slope) < 1
    # the attractor's cell is in its basin
    assert b.label[grid.index([[y]])[0]] == 0


def test_a_pointer_cycle_at_an_unstable_fixed_point_is_reported_spurious(slip):
    # Fig 6.4a: at 70 deg the low-apex fixed point is unstable (slope -2.8). A grid with that
    # point at a cell centre makes the raw cell map show a fixed cell there.
    p = slip.with_params({"alpha0": "70deg"})
    orb = find_fixed_point(slip, "apex", p, guesses=[[0.945]])
    ys = orb.points[0][0]
    assert orb.multipliers[0].real < -1
    cell = 0.002
    grid = Grid([ys - 10.5 * cell], [ys + 10.5 * cell], (21,))
    chart = Chart(slip, "apex")
    cm = cell_map(chart, p, grid, maps=1)
    centre = grid.index([[ys]])[0]
    assert any(centre in g for g in cm.groups)
    b = basins(chart, p, grid, maps=1)
    assert b.attractors == [] and len(b.spurious) >= 1
    assert np.all(b.label == -1)


def test_groups_sharing_one_true_attractor_are_merged(parkourbot):
    p = parkourbot.with_params({"zeta0_hat": 0.85, "psi0": 0.35, "d": 0.5167})
    chart = Chart(parkourbot, "touchdown")
    lo, hi = chart.default_region(p)
    grid = Grid(lo, hi, (6, 6))
    n = grid.size
    ref = find_fixed_point(parkourbot, "touchdown", p)
    # two artificial groups in different cells whose centres both iterate (the true map, 60 times)
    # to the gait: the gait's own cell and the farthest such cell
    S = grid.centres()
    for _ in range(60):
        S = batch_map(parkourbot, "touchdown", S, p).images
    home = int(grid.index(chart.project(ref.points[:1]))[0])
    conv = np.nonzero(np.all(np.abs(S - ref.points[0]) < 1e-6, axis=1))[0]
    ij = np.array(np.unravel_index(np.arange(n), grid.shape)).T
    other = int(conv[np.argmax(np.abs(ij[conv] - ij[home]).max(axis=1))])
    assert home in conv and other != home
    groups = [np.array([home]), np.array([other])]
    group_of = np.full(n, -1)
    group_of[home], group_of[other] = 0, 1
    cm = CellMap(grid, 1, np.full(n, n), {}, groups, group_of, np.zeros(n, int), "casadi", 0)
    atts, spurious, _notes = check_groups(chart, p, cm)
    assert len(atts) == 1 and sorted(atts[0].groups) == [0, 1] and spurious == []
    assert np.allclose(atts[0].points[0], ref.points[0], atol=1e-8)


def test_dsac_release_chart_lifts_onto_the_guard_surface(dsac):
    p = dsac.with_params({"I1": 1e-3, "omega": 8, "A": 1.02, "d_wall": 0.05})
    chart = Chart(dsac, "release")
    assert chart.keep == ["theta", "theta_dot"] and chart.solve == "tau"
    S = chart.lift([[0.45, -3.6], [0.3, -2.5]], p)
    g = dsac.f("guard_release")
    for s in S:
        x = np.array(chart.section.to_state(s, p)).ravel()
        assert abs(float(g(x, p))) < 1e-9
        assert abs(s[2] - np.pi) < np.pi
    # the vectorized lift of a whole grid against scipy's scalar brentq on the same bracket
    from scipy.optimize import brentq
    C = Grid([0.0, -12.0], [1.0, 0.0], (6, 6)).centres()
    S = chart.lift(C, p)
    assert np.sum(np.all(np.isfinite(S), axis=1)) >= 30

    def lam(c, tau):
        return float(g(np.array(chart.section.to_state([c[0], c[1], tau], p)).ravel(), p))

    compared = 0
    for c, s in zip(C, S):
        h = 2 * np.pi / 96
        if not np.isfinite(s[2]) or lam(c, s[2] - h) * lam(c, s[2] + h) >= 0:
            continue
        tau = brentq(lambda t: lam(c, t), s[2] - h, s[2] + h, xtol=1e-13)
        assert abs(chart.section.diff([0, 0, tau], [0, 0, s[2]])[2]) < 1e-11
        compared += 1
        assert lam(c, s[2] + 1e-6) > lam(c, s[2] - 1e-6)      # crossing upwards, the way release fires
    assert compared >= 20


def test_lifting_no_chart_points_or_only_rootless_ones_gives_nan_rows(dsac):
    """A node without groups lifts an empty point set (the batched group paths of a graph did
    that and crashed); points with no release root lift to NaN rows."""
    p = dsac.with_params({"I1": 1e-3, "omega": 8, "A": 1.02, "d_wall": 0.05})
    chart = Chart(dsac, "release")
    from climb.planner.planning.chart import _wrap_rows
    assert chart.lift(np.zeros((0, 2)), p).shape == (0, 3)
    nan_rows = np.full((2, 3), np.nan)
    assert np.all(np.isnan(_wrap_rows(chart.section, nan_rows)))
    mixed = np.array([[np.nan, 0, 0], [0.3, -2.5, 7.0]])
    out = _wrap_rows(chart.section, mixed)
    assert np.isnan(out[0, 0]) and abs(out[1, 2] - (7.0 - 2 * np.pi)) < 1e-15   # the clock wrapped


def test_a_shooting_iterate_with_a_nan_duration_is_a_failed_iterate_not_a_crash(slip):
    # seen during basins: a solver step (hybr/lm or Newton on a singular Jacobian) gave a NaN phase
    # duration, and PhaseFlow.flow_jac raised a bare ValueError (int(floor(NaN))) out of
    # find_fixed_point; now the iterate has a non-finite residual, the solver fails, and the
    # NoOrbit reason says why
    from climb.planner.sim.integrate import phase_flow
    from climb.planner.sim.poincare import Section, poincare_map
    from climb.planner.sim.shooting import Shooting, _sequence_of
    p = slip.with_params({"alpha0": "70deg"})
    orb = find_fixed_point(slip, "apex", p, guesses=[[0.945]])
    sec = Section(slip, "apex")
    r0 = poincare_map(slip, sec, orb.points[0], p, engine="casadi")
    seq, durs = _sequence_of(r0.trajectory, sec)
    sh = Shooting(slip, sec, p, None, seq, 1)
    z = np.r_[orb.points[0], durs]
    r, _J = sh.residual(z.copy())
    assert np.max(np.abs(r)) < 1e-8          # the orbit solves the shooting system (a second solver)
    for bad in (np.nan, np.inf):
        zb = z.copy()
        zb[1] = bad
        r, J = sh.residual(zb)
        assert not np.any(np.isfinite(r)) and not np.any(np.isfinite(J))
        assert sh.newton(zb, 1e-11, 5) is None
    assert sh.nonfinite >= 4
    fl = phase_flow(slip, seq[0][0])
    x0 = np.array(sec.to_state(orb.points[0], p)).ravel()
    xa = np.r_[x0, 0.0] if fl.has_work else x0
    with pytest.raises(ModelError, match="finite duration"):
        fl.flow_jac(xa, p, np.nan)
