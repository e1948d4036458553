"""Step-size invariance of the compiled engine (issue 16 item 4): fixed points, multipliers, the
border collision that ends the limping period-2 branch, and a basin by cell mapping do not move
(to 1e-7) when the first step and the largest step of every phase are divided by 10 or more
(planner.sim.engine.step_sizes: by default the first step is 1/12 of the phase's time scale and
the steps are unbounded; here both become 1/120).

Independent sources: the same computation with ten times smaller steps, and for the border
collision the condition it must be, from the model's own equations: the tip's normal
acceleration right after a release, rhs(x+)[x_ddot], reaching zero (beyond it the tip is
released into the take-off wall, however briefly, and the orbit is fell_back_to_takeoff_wall).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from conftest import model
from test_hybrid import DSAC_GUESS
from test_sweep import LIMP_GUESS

SMALL = {"first_step": 1 / 120, "max_step": 1 / 120}


def _dsac(omega):
    m = model("dsac")
    return m, m.with_params({"I1": 1e-3, "omega": omega})


@pytest.mark.parametrize("omega, period, guess", [(10.0, 1, DSAC_GUESS), (23.05, 2, LIMP_GUESS)])
def test_fixed_points_and_multipliers_do_not_move_with_the_step_size(omega, period, guess):
    from climb.planner.sim.engine import load_engine, step_sizes
    from climb.planner.sim.shooting import find_fixed_point
    m, p = _dsac(omega)
    assert load_engine(m) is not None          # the compiled engine is what is tested
    ref = find_fixed_point(m, "release", p, period=period, guesses=[guess])
    with step_sizes(**SMALL):
        fine = find_fixed_point(m, "release", p, period=period, guesses=[guess])
    assert len(ref.points) == period == len(fine.points)
    for a, b in zip(ref.points, fine.points):
        assert np.max(np.abs(np.asarray(a) - np.asarray(b))) < 1e-7
    mu_ref = np.sort_complex(np.asarray(ref.multipliers))
    mu_fine = np.sort_complex(np.asarray(fine.multipliers))
    assert np.max(np.abs(mu_ref - mu_fine)) < 1e-7
    assert ref.stable and fine.stable


@lru_cache(maxsize=None)
def _border(first_step, max_step):
    """(border value, [(omega, least tip acceleration after a release)] of the last branch
    points) of the period-2 branch of `climb continue dsac --param omega --range 8:30 --set I1=1e-3`."""
    from climb.planner.analysis.bifurcation import continuation_diagram
    from climb.planner.sim.engine import load_engine, step_sizes
    m, p = _dsac(10.0)
    with step_sizes(first_step, max_step):
        d = continuation_diagram(m, "release", p, "omega", (8.0, 30.0), period=1, log=lambda *a, **k: None)
    [bc] = [b for b in d["bifurcations"] if b["type"] == "border_collision" and b["period"] == 2]
    [two] = [b for b in d["branches"] if b["period"] == 2]
    eng = load_engine(m)
    rhs = m.f("flight_rhs")
    state = m.desc["phases"]["flight"]["state"]
    k = state.index("x_dot")
    out = []
    for q in two["points"][-2:]:
        pq = m.with_params({"I1": 1e-3, "omega": q["value"]})
        s = np.asarray(q["section_point"], dtype=float).ravel()[:3]
        x0 = np.array(m.f("section_release_to_state")(s, pq)).ravel()
        oc, *_ = eng.simulate("flight", x0, pq, stop_guard="release", stops=2)
        assert oc == "completed"
        acc = [float(np.array(rhs(e["x_plus"], pq)).ravel()[k]) for e in eng.events()[0] if e["guard"] == "release"]
        out.append((q["value"], min([float(np.array(rhs(x0, pq)).ravel()[k])] + acc)))
    return bc["value"], bc["detail"], out


def test_the_limping_branch_ends_where_the_tip_is_released_into_the_wall_whatever_the_step():
    value, detail, last = _border(None, None)
    value_fine, _, last_fine = _border(SMALL["first_step"], SMALL["max_step"])
    assert "falls back into the take-off wall" in detail
    # the same border to 1e-7 (relative: continuation bisects the border to 1e-7 max(1, |omega|))
    assert abs(value - value_fine) <= 1e-7 * value
    # where the tip's acceleration away from the take-off wall after a release vanishes: the
    # last two branch points extrapolated linearly to zero
    for pts in (last, last_fine):
        (w0, a0), (w1, a1) = pts
        assert a0 > 0 and a1 >= 0                 # released away from the wall on the branch
        w_zero = w1 - a1 * (w1 - w0) / (a1 - a0)
        assert abs(value - w_zero) <= 1e-7 * value, (value, w_zero)
    assert value == pytest.approx(23.0704148, abs=3e-6)


def test_a_basin_by_cell_mapping_does_not_move_with_the_step_size():
    from climb.planner.planning.cellmap import Chart, Grid, basins
    from climb.planner.sim.batch import batch_map
    from climb.planner.sim.engine import step_sizes
    m, p = _dsac(10.0)
    chart = Chart(m, "release")            # (theta, theta_dot), tau on the release surface
    grid = Grid([0.40, -3.0], [0.54, -1.8], (6, 6))
    ref = basins(chart, p, grid, maps=3)
    with step_sizes(**SMALL):
        fine = basins(chart, p, grid, maps=3)
    assert np.array_equal(ref.cellmap.pointer, fine.cellmap.pointer)
    assert np.array_equal(ref.label, fine.label)
    assert len(ref.attractors) >= 1 and np.sum(ref.label >= 0) >= grid.size // 4
    # the maps themselves, from the cells' centres, to 1e-7
    S = chart.lift(grid.centres(), p)
    S = S[np.all(np.isfinite(S), axis=1)]
    P = np.repeat(np.asarray(p, dtype=float)[None, :], len(S), axis=0)
    r_ref = batch_map(m, "release", S, P, leaps=3)
    with step_sizes(**SMALL):
        r_fine = batch_map(m, "release", S, P, leaps=3)
    assert list(r_ref.outcomes) == list(r_fine.outcomes)
    ok = r_ref.ok
    assert ok.sum() >= len(S) // 4
    assert np.max(np.abs(r_ref.images[ok] - r_fine.images[ok])) < 1e-7
