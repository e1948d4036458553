"""No event is missed inside a step (issue 16 item 4): a guard that crosses zero and comes back
within one integration step is found from its values and rates at the step's ends (the cubic
Hermite interpolant's extremum), then located on the flow.

Independent sources: exact polynomials (the Hermite interpolant of a cubic is the cubic itself),
the closed-form extremum of a parabola, and the event-located simulation against the same
simulation with ten times smaller steps.
"""
from __future__ import annotations

import pytest

from climb.planner.sim.hybrid import graze_suspect, hermite_extrema


def test_hermite_extrema_of_a_cubic_are_exact():
    # c(s) = 1 - 3 s^2 + s^3 on [0, 3]: c'(s) = -6 s + 3 s^2 = 0 at s = 2, c(2) = -3
    c = lambda s: 1 - 3 * s ** 2 + s ** 3
    dc = lambda s: -6 * s + 3 * s ** 2
    # on [1, 3] the slopes have opposite signs: c'(1) = -3 < 0, c'(3) = 9 > 0
    [(s, v)] = hermite_extrema(2.0, c(1.0), c(3.0), dc(1.0), dc(3.0))
    assert s == pytest.approx(1.0, abs=1e-14) and v == pytest.approx(-3.0, abs=1e-14)


@pytest.mark.parametrize("direction", [1, -1, 0])
def test_a_crossing_that_lasts_1e_6_of_a_step_is_suspected(direction):
    """g(t) = side * (delta - (t - t0)^2 k): on the pre-crossing side at both ends of the step,
    across zero for a time 2 sqrt(delta / k) = 1e-6 h in the middle."""
    h, t0 = 1.0, 0.37
    width = 1e-6 * h
    k = 1.0
    delta = k * (width / 2) ** 2
    side = -1.0 if direction >= 0 else 1.0       # the sign before the crossing
    g = lambda t: -side * (delta - k * (t - t0) ** 2)
    dg = lambda t: side * 2 * k * (t - t0)
    assert side * g(0.0) > 0 and side * g(h) > 0 and side * g(t0) < 0     # the ends see nothing
    s = graze_suspect(direction, h, g(0.0), g(h), dg(0.0), dg(h))
    assert s == pytest.approx(t0, abs=1e-12)


def test_a_guard_that_turns_back_short_of_zero_is_not_suspected():
    h, t0 = 1.0, 0.5
    g = lambda t: -(0.5 + (t - t0) ** 2)        # a maximum at -0.5: far from zero
    dg = lambda t: -2 * (t - t0)
    assert graze_suspect(1, h, g(0.0), g(h), dg(0.0), dg(h)) is None
    # moving away from zero at the start: no turn towards zero inside the step
    assert graze_suspect(1, h, -1.0, -2.0, -1.0, -1.0) is None


def test_a_guard_starting_on_zero_that_dips_across_and_back_is_suspected():
    """A phase that begins on a guard's surface at rest relative to it (the DSAC's tip at
    release: on the take-off wall, x_dot = 0) with an acceleration into it: g(t) = t^2 - t^3 on
    [0, 1.2] is positive on (0, 1) and back below zero at the step's end."""
    g = lambda t: t ** 2 - t ** 3
    dg = lambda t: 2 * t - 3 * t ** 2
    h = 1.2
    assert g(h) < 0 and dg(0.0) == 0.0
    s = graze_suspect(1, h, 0.0, g(h), dg(0.0), dg(h))
    assert s == pytest.approx(2.0 / 3.0, abs=1e-12)
    # accelerating away from the surface instead: nothing to suspect
    assert graze_suspect(1, h, 0.0, -g(h) - 1, 0.0, -1.0) is None


def test_a_ceiling_touched_for_1e_6_of_a_step_is_caught_by_both_simulators(tmp_path):
    """tests/specs/ceiling.toml: a ball thrown up to eps above a ceiling, the gap H - y dipping
    below zero for w = 2 sqrt(2 eps / g) = 1e-6 of the step T / 12; the crossing at
    t = (v0 - sqrt(2 g eps)) / g (the parabola's first root), in the Python simulator and the
    compiled engine. A throw eps short of the ceiling touches nothing."""
    import numpy as np
    from climb.modelgen.emit import write_spec
    from climb.planner.sim.engine import load_engine
    from climb.planner.sim.hybrid import Simulator
    from climb.planner.sim.model import load_model
    from conftest import ROOT
    import io
    write_spec(ROOT / "tests" / "specs" / "ceiling.toml", tmp_path, log=io.StringIO())
    m = load_model(tmp_path / "ceiling")
    g, T, H = 9.81, 12.0, 1.0
    p = m.with_params({"g": g, "T": T, "H": H})
    h = T / 12
    eps = g * (1e-6 * h) ** 2 / 8
    v0 = np.sqrt(2 * g * (H + eps))
    t_cross = (v0 - np.sqrt(2 * g * eps)) / g
    t_apex = v0 / g
    assert 0 < t_apex < h          # the first step holds the dip; both its ends are far below
    eng = load_engine(m)
    assert eng is not None
    x0 = np.array([0.0, 0.0, 0.0, v0])
    outcome, _phase, t, _x, _J = eng.simulate("flight", x0, p, max_events=1)
    assert outcome == "touched_ceiling" and t == pytest.approx(t_cross, abs=1e-9)
    tr = Simulator(m).simulate(x0, "flight", p, max_events=1)
    assert tr.outcome == "touched_ceiling" and tr.t_end == pytest.approx(t_cross, abs=1e-9)
    short = np.array([0.0, 0.0, 0.0, np.sqrt(2 * g * (H - eps))])
    assert eng.simulate("flight", short, p, max_events=1)[0] == "no_touch"
    assert Simulator(m).simulate(short, "flight", p, max_events=1).outcome == "no_touch"


def test_a_slip_that_stops_inside_the_first_step_is_caught_by_every_integration():
    """The DSAC at mu_wall = 0.8 from a release of the basin's grid (theta = 0.525, theta_dot = -2.55,
    y_dot = 0.1875): the impact sticks, the stick turns to slip- at once, and the slip stops 8 ms
    later, inside the first step of the slip mode: its v_t guard starts on zero (it must leave
    before it fires) and is back across at the first step's end. Before the far-side check the
    default steps passed it and the slip ran on to a release while sliding down (1.08 rad/s apart
    in theta_dot after one map). The compiled engine and the CasADi simulator with their default
    steps, the engine with its steps divided by 10, and scipy's error-controlled solve_ivp with
    event location (an independent integrator) agree on the events and the image."""
    import numpy as np

    from climb.planner.planning.chart import Chart
    from climb.planner.sim.accuracy import reference_map
    from climb.planner.sim.engine import step_sizes
    from climb.planner.sim.model import load_model
    from climb.planner.sim.poincare import Section, poincare_map
    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10.0, "mu_wall": 0.8})
    sec = Section(m, "release_sliding")
    s = Chart(m, "release_sliding").lift(np.array([[0.525, -2.55, 0.1875]]), p)[0]
    runs = {"compiled": poincare_map(m, sec, s, p, record=True),
            "casadi": poincare_map(m, sec, s, p, record=True, engine="casadi")}
    with step_sizes(first_step=1 / 120, max_step=1 / 120):
        runs["compiled, steps / 10"] = poincare_map(m, sec, s, p, record=True)
    want = ["impact", "stance_slip_neg_begins", "stance_slip_neg_sticks", "stance_slip_pos_begins",
            "release_stance_slip_pos"]
    for name, r in runs.items():
        assert r.ok and [e.guard for e in r.trajectory.events] == want, (name, r.trajectory.events)
    sticks = [e.t - runs["compiled"].trajectory.events[1].t for e in runs["compiled"].trajectory.events
              if e.guard == "stance_slip_neg_sticks"][0]
    assert 0.005 < sticks < 0.012
    image, outcome, events = reference_map(m, sec, s, p)
    assert outcome == "completed" and events == want
    for name, r in runs.items():
        assert np.max(np.abs(sec.diff(r.s, image))) < 1e-7, name


def _rt(eng, header):
    """rt_init and rt_advance of an engine through ctypes, with its rt_state type."""
    import ctypes as C

    from test_firmware import rt_state_type
    RtState = rt_state_type(eng, header)
    name = eng.model.name
    rt_init, rt_advance = getattr(eng.lib, f"{name}_rt_init"), getattr(eng.lib, f"{name}_rt_advance")
    rt_init.argtypes = [C.POINTER(RtState), C.c_int, C.POINTER(C.c_double), C.POINTER(C.c_double)]
    rt_advance.argtypes = [C.POINTER(RtState), C.c_void_p, C.c_double, C.c_int, C.c_int, C.c_void_p]
    opt, ws = eng.options(), eng.workspace()

    def run(phase, x0, p, dt, substeps, max_events=0):
        st = RtState()
        assert rt_init(C.byref(st), eng.phases.index(phase), (C.c_double * len(x0))(*x0),
                       (C.c_double * len(p))(*p)) == 0
        rc = rt_advance(C.byref(st), ws, dt, substeps, max_events, C.byref(opt))
        return st, eng.outcomes[rc], eng.counters(ws)
    return run


def test_the_real_time_stepper_catches_the_ceiling_touched_for_1e_6_of_a_step(tmp_path):
    """The exported real-time stepper (rt_advance through ctypes) on tests/specs/ceiling.toml: one
    grid step of T / 12 holds the dip of 1e-6 of a step, both its ends far below the ceiling; the
    stepper stops with touched_ceiling at the parabola's first root t = (v0 - sqrt(2 g eps)) / g,
    on the ceiling, with exactly 1 + 12 + 3 right-hand sides (the step and its dense output: the
    rates inside the step come from the dense output). Over two steps a period the same. A throw
    eps short of the ceiling completes the period with no event, its graze checked on the same
    dense output and found short of zero."""
    import io

    import numpy as np
    from climb.modelgen.emit import write_spec
    from climb.planner.sim.engine import load_engine
    from climb.planner.sim.model import load_model
    from conftest import ROOT
    write_spec(ROOT / "tests" / "specs" / "ceiling.toml", tmp_path, log=io.StringIO())
    m = load_model(tmp_path / "ceiling")
    g, T, H = 9.81, 12.0, 1.0
    p = m.with_params({"g": g, "T": T, "H": H})
    h = T / 12
    eps = g * (1e-6 * h) ** 2 / 8
    v0 = np.sqrt(2 * g * (H + eps))
    t_cross = (v0 - np.sqrt(2 * g * eps)) / g
    eng = load_engine(m)
    assert eng is not None
    run = _rt(eng, tmp_path / "ceiling" / "ceiling_engine.h")
    for dt, substeps in ((h, 1), (2 * h, 2)):
        st, outcome, c = run("flight", [0.0, 0.0, 0.0, v0], p, dt, substeps)
        assert outcome == "touched_ceiling" and st.n_events == 1, (outcome, dt)
        assert st.t == pytest.approx(t_cross, abs=1e-9) and st.x[1] == pytest.approx(H, abs=1e-9)
        assert st.x[3] == pytest.approx(np.sqrt(2 * g * eps), abs=1e-9)
        assert (c["steps"], st.n_dense, st.n_probes) == (1, 1, 0) and c["rhs"] == 1 + 12 + 3
    v_short = np.sqrt(2 * g * (H - eps))
    st, outcome, c = run("flight", [0.0, 0.0, 0.0, v_short], p, h, 1)
    assert outcome == "completed" and st.n_events == 0 and st.t == pytest.approx(h, abs=1e-15)
    assert st.x[1] == pytest.approx(v_short * h - g * h * h / 2, abs=1e-12)
    assert (c["steps"], st.n_dense, st.n_probes) == (1, 1, 0) and c["rhs"] == 1 + 12 + 3


def test_the_real_time_stepper_probes_a_tip_at_rest_on_the_wall_as_its_flight_begins():
    """The DSAC's tip on the take-off wall at rest (fall_back's guard -d_wall - x exactly 0, x_dot
    = 0), released with theta_dot = -2.4 rad/s at the motor phases tau = 1.5 and 3.5: the sign of
    the model's own x_ddot at that state says whether the tip is pushed into the wall. Into it, rt_advance ends as
    fell_back_to_takeoff_wall at t = 0 with no step (1 + 4 right-hand sides: f and the probe), as
    the compiled map's simulate does; away from it the probe finds nothing and the period
    completes with the tip off the wall."""
    import numpy as np
    from climb.planner.sim.engine import load_engine
    from conftest import ROOT, model
    m = model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10.0})
    d = float(p[m.param_index("d_wall")])
    eng = load_engine(m)
    assert eng is not None
    run = _rt(eng, ROOT / "generated" / "dsac" / "dsac_engine.h")
    rhs = m.f("flight_rhs")
    seen = set()
    for tau in (1.5, 3.5):
        x0 = np.array([-d, 0.0, 0.47, 0.0, 0.0, -2.4, tau])
        x_ddot = float(np.array(rhs(x0, p)).ravel()[3])
        into_wall = x_ddot < 0
        seen.add(into_wall)
        st, outcome, c = run("flight", x0, p, 1e-3, 1, 2)
        engine_outcome = eng.simulate("flight", x0, p, max_events=1)[0]
        assert st.n_probes == 1
        if into_wall:
            assert outcome == engine_outcome == "fell_back_to_takeoff_wall", (outcome, engine_outcome)
            assert st.t == 0.0 and st.x[0] == -d and (c["steps"], c["rhs"], st.n_events) == (0, 1 + 4, 1)
        else:
            assert outcome == "completed" and st.t == pytest.approx(1e-3, abs=1e-15) and st.x[0] > -d
            assert c["rhs"] == 1 + 12 * c["steps"] + 3 * st.n_dense + 4 and st.n_events == 0
    assert seen == {True, False}


def test_the_real_time_stepper_catches_a_slip_that_stops_inside_its_first_step():
    """The slip of test_a_slip_that_stops_inside_the_first_step (DSAC, mu_wall = 0.8): rt_advance
    from the slip's first state (v_t = 0, its stop guard on its surface: it must leave before it
    fires) over one step of 9 to 40 ms. v_t dips to the near side and is back on the far side at
    the step's end, so the ends' signs see nothing; the far-side check stops the run (max_events =
    0) at stance_slip_neg_sticks where scipy's DOP853 solve of the same mode (rtol 1e-12) has the
    guard's root, t = 8.265 ms, to 1e-9 s, with 1 + 12 + 3 right-hand sides. A 5 ms step ends
    before the stop: completed."""
    import numpy as np
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    from climb.planner.planning.chart import Chart
    from climb.planner.sim.engine import load_engine
    from climb.planner.sim.poincare import Section, poincare_map
    from conftest import ROOT, model
    m = model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10.0, "mu_wall": 0.8})
    s = Chart(m, "release_sliding").lift(np.array([[0.525, -2.55, 0.1875]]), p)[0]
    events = poincare_map(m, Section(m, "release_sliding"), s, p, record=True).trajectory.events
    [begins] = [e for e in events if e.guard == "stance_slip_neg_begins"]
    x = np.asarray(begins.x_plus, float)
    f, guard = m.f("stance_slip_neg_rhs"), m.f("guard_stance_slip_neg_sticks")
    sol = solve_ivp(lambda t, y: np.array(f(y, p)).ravel(), (0, 0.04), x, method="DOP853", rtol=1e-12,
                    atol=1e-12, dense_output=True)
    g = lambda t: float(np.array(guard(sol.sol(t), p)).ravel()[0])
    assert g(0.0) == 0.0 and g(0.004) < 0 < g(0.009)          # starts on it, dips, is back by 9 ms
    t_stop = brentq(g, 0.004, 0.009, xtol=1e-15)
    eng = load_engine(m)
    assert eng is not None
    run = _rt(eng, ROOT / "generated" / "dsac" / "dsac_engine.h")
    for dt in (0.009, 0.01, 0.02, 0.04):
        st, outcome, c = run("stance_slip_neg", x, p, dt, 1, 0)
        assert outcome == "too_many_events" and eng.guards[st.last_guard] == "stance_slip_neg_sticks", (dt, outcome)
        assert abs(st.t - t_stop) < 1e-9, (dt, st.t, t_stop)
        assert (c["steps"], st.n_dense, c["rhs"]) == (1, 1, 1 + 12 + 3)
    st, outcome, _c = run("stance_slip_neg", x, p, 0.005, 1, 0)
    assert outcome == "completed" and st.n_events == 0
