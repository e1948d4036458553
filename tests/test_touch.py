"""Other points touching the walls (issue 16 item 3; modelgen.touches, planner.sim.touches).

The DSAC's spec lists the hinge and the body's centre of mass against both walls. Checked here:
the reported smallest gaps against the recorded states through the thesis's kinematics (Eq B.1,
by hand) and against an independent dense re-integration of each recorded phase (scipy DOP853);
the hinge's penetration at mu_wall = 0.8 against the Moreau-Jean time-stepper's first-order
sequence; the default reading leaves every event of a run exactly as without the touch guards;
the strict reading ends the run where the body's gap reaches zero, in the CasADi simulator and
in the compiled engine alike; bad specs and settings are one-line errors.
"""
from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from climb.modelgen.spec import SPEC_DIR, SpecError
from climb.modelgen.spec_reader import read_spec
from climb.planner.sim.engine import load_engine
from climb.planner.sim.hybrid import Simulator
from climb.planner.sim.model import load_model
from climb.planner.sim.poincare import Section
from climb.planner.sim.simulate import simulate_leaps

from conftest import run_cli_cases

GAIT = {"I1": 1e-3, "omega": 10.0}      # the thesis's gait of docs/timestepping.md
P_TABLE = {"l1": 0.075, "b2": 0.06, "d_wall": 0.045, "A": 0.8}   # Table 3.1


@pytest.fixture(scope="module")
def dsac():
    return load_model("dsac")


def hand_gaps(states, p):
    """Per state row (x, y, theta, ..., tau last): the hinge's and the body's gaps to the walls
    x = -d_wall (take-off) and x = +d_wall (far), from Eq B.1 written out here."""
    l1, b2, d, A = (p[k] for k in ("l1", "b2", "d_wall", "A"))
    x, th, tau = states[:, 0], states[:, 2], states[:, 6]
    hinge = x + l1 * np.sin(th)                       # B.1: the joint at the leg's far end
    body = hinge - b2 * np.sin(th + A * np.sin(tau))   # body CoM at b2 from the hinge, phi = A sin(tau)
    return {("hinge", "takeoff_wall"): hinge + d, ("hinge", "far_wall"): d - hinge,
            ("body", "takeoff_wall"): body + d, ("body", "far_wall"): d - body}


def test_table_parameters_are_the_models(dsac):
    # hand_gaps uses Table 3.1's numbers through the model's own defaults: check they are those
    p = dict(zip(dsac.param_names, dsac.default_params()))
    assert {k: p[k] for k in P_TABLE} == P_TABLE and p["touch_check"] == 0.0


def test_clearances_match_the_kinematics_and_a_dense_reintegration(dsac):
    p = dsac.with_params(GAIT)
    pd = dict(zip(dsac.param_names, p))
    report, tr, _sec = simulate_leaps(dsac, "release", p, 6)
    assert report["outcome"] == "completed"
    td = report["touches"]
    assert td["reading"] == "contacts_only" and td["check_parameter"] == "touch_check"
    reported = {(pr["point"], pr["surface"]): pr for pr in td["pairs"]}
    sample_min = {k: math.inf for k in reported}
    dense_min = {k: math.inf for k in reported}
    for seg in tr.segments:
        for k, g in hand_gaps(np.asarray(seg.x), pd).items():
            sample_min[k] = min(sample_min[k], float(np.min(g)))
        if seg.t[-1] <= seg.t[0]:
            continue
        # an independent integration of the recorded phase from its first state, sampled densely
        rhs = dsac.f(f"{seg.phase}_rhs")
        sol = solve_ivp(lambda t, x: np.asarray(rhs(x, p)).ravel(), (seg.t[0], seg.t[-1]), seg.x[0],
                        method="DOP853", rtol=1e-11, atol=1e-13, dense_output=True)
        tt = np.linspace(seg.t[0], seg.t[-1], 4001)
        for k, g in hand_gaps(sol.sol(tt).T, pd).items():
            dense_min[k] = min(dense_min[k], float(np.min(g)))
    for k, pr in reported.items():
        # never above what the samples show, and the dense curve's minimum to 50 nm (the grid's
        # own error is ~ |g''| (dt/2)^2 / 2 < 10 nm on 4001 points)
        assert pr["min_gap"] <= sample_min[k] + 1e-12, k
        assert pr["min_gap"] == pytest.approx(dense_min[k], abs=5e-8), k
        assert pr["touches"] == (pr["min_gap"] <= 0)
    # the thesis's gait (docs/timestepping.md): the hinge stays 13.7 mm inside the chute, the
    # body's centre of mass swings 11.7 mm past a wall line
    assert td["min_gap"]["hinge"] == pytest.approx(0.0137, abs=1e-4)
    assert td["min_gap"]["body"] == pytest.approx(-0.0117, abs=1e-4)
    # somewhere a dip lies between two samples: the interpolant finds less than the samples
    assert any(reported[k]["min_gap"] < sample_min[k] - 1e-9 for k in reported)


# the Moreau-Jean time-stepper (branch mj, planner/sim/timestepping.py at 6aec05e:
# simulate_timestepping("dsac", {I1: 1e-3, omega: 10, mu_wall: 0.8}, h, leaps=30, start=the
# climb simulate start at mu = inf)), its point_gaps["hinge"] [m] per step h [s]; an independent
# method (fixed-step contact impulses, no events) whose numbers are recorded here
TIMESTEPPED_HINGE = {1.25e-4: -0.004378227329797382, 6.25e-5: -0.004327688151565638,
                     3.125e-5: -0.004306723480585924, 1.5625e-5: -0.004294139550980326}


def test_hinge_penetration_at_mu_08_agrees_with_time_stepping_to_first_order(dsac):
    p_inf = dsac.with_params(GAIT)
    start, _tr, _sec = simulate_leaps(dsac, "release", p_inf, 1)
    th, thd, tau = start["start"]
    p = dsac.with_params(dict(GAIT, mu_wall=0.8))
    report, _tr, _sec = simulate_leaps(dsac, "release_sliding", p, 30, start=[th, thd, 0.0, tau])
    assert report["outcome"] == "completed"
    hinge = report["touches"]["min_gap"]["hinge"]
    assert -0.0045 < hinge < -0.004                 # 4.3 mm into a wall: not "only the tip touches"
    hs = sorted(TIMESTEPPED_HINGE, reverse=True)
    err = np.array([abs(TIMESTEPPED_HINGE[h] - hinge) for h in hs])
    # first order: the difference halves with the step (ratios 1.5-2.6) ...
    assert np.all((err[:-1] / err[1:] > 1.5) & (err[:-1] / err[1:] < 2.6)), err
    # ... and the Richardson extrapolation of the two finest steps lands on the event-driven value
    richardson = 2 * TIMESTEPPED_HINGE[hs[-1]] - TIMESTEPPED_HINGE[hs[-2]]
    assert abs(richardson - hinge) < 0.5 * err[-1] and abs(richardson - hinge) < 1e-5


def _without_touch_guards(model):
    m2 = copy.copy(model)
    m2.desc = copy.deepcopy(model.desc)
    m2.functions = dict(model.functions)     # a dict of its own: the phase flows are cached by it
    names = {g for pr in m2.desc["touches"]["pairs"] for g in pr["guards"].values()}
    m2.desc["guards"] = {g: gd for g, gd in m2.desc["guards"].items() if g not in names}
    return m2, names


def test_default_reading_changes_no_event(dsac):
    # the same 4 leaps with and without the touch guards (CasADi simulator): the same events at
    # the same instants with the same states, bit for bit; at mu = 0.8 (slip modes) too
    bare, names = _without_touch_guards(dsac)
    assert len(names) == 2 * 2 * len(dsac.desc["phases"])   # 2 points x 2 walls x every mode
    th, thd, tau = simulate_leaps(dsac, "release", dsac.with_params(GAIT), 1)[0]["start"]
    for mu, section, s0 in ((math.inf, "release", [th, thd, tau]), (0.8, "release_sliding", [th, thd, 0.0, tau])):
        p = dsac.with_params(dict(GAIT, mu_wall=mu))
        runs = []
        for m in (dsac, bare):
            sec = Section(m, section)
            x0 = np.array(sec.to_state(np.array(s0), p)).ravel()
            runs.append(Simulator(m).simulate(x0, sec.phase, p, stop_guard="release", stops=4, record=False))
        a, b = runs
        assert a.outcome == b.outcome == "completed"
        assert [(e.t, e.guard) for e in a.events] == [(e.t, e.guard) for e in b.events]
        assert all(np.array_equal(e.x_plus, f.x_plus) for e, f in zip(a.events, b.events))
        assert not any(e.guard in names for e in a.events)


def test_strict_reading_ends_where_the_body_reaches_a_wall(dsac):
    p = dsac.with_params(dict(GAIT, touch_check=1))
    pd = dict(zip(dsac.param_names, p))
    report, tr, _sec = simulate_leaps(dsac, "release", p, 5)
    assert report["outcome"] == "body_touched_far_wall" and report["leaps_completed"] == 1
    last = tr.events[-1]
    assert last.guard == "body_touches_far_wall_in_flight"
    gaps = hand_gaps(last.x_minus[None, :], pd)
    assert abs(gaps[("body", "far_wall")][0]) < 1e-10          # on the wall line (Eq B.1 by hand)
    # approaching it: the gap falls (finite difference of the flight's own flow)
    rhs = dsac.f("flight_rhs")
    x_before = last.x_minus - 1e-6 * np.asarray(rhs(last.x_minus, p)).ravel()
    assert hand_gaps(x_before[None, :], pd)[("body", "far_wall")][0] > 0
    assert report["touches"]["reading"] == "any_touch_ends_run"
    # the compiled engine reads the same guards: the same outcome from the same start
    eng = load_engine(dsac)
    if eng is None:
        pytest.fail("no C compiler: the compiled engine is part of this check")
    _img, outcome, _j = eng.map("release", np.array(report["start"]), p, leaps=5)
    assert outcome == "body_touched_far_wall"
    # the default reading goes on from the same start
    _img, outcome0, _j = eng.map("release", np.array(report["start"]), dsac.with_params(GAIT), leaps=5)
    assert outcome0 == "completed"


def test_fixed_point_reports_the_gaps_over_its_orbit():
    res = run_cli_cases({
        "fp": ["fixed-point", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--json"],
        "sim": ["simulate", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--leaps", "2", "--json"],
        "strict": ["simulate", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--set", "touch_check=1",
                   "--leaps", "2"],
        "bad": ["simulate", "dsac", "--set", "touch_check=2"],
    })
    rc, out, _err = res["fp"]
    assert rc == 0
    fp = json.loads(out)
    td = fp["touches"]
    # the thesis's period-1 gait (unchanged: max |multiplier| 0.8421, docs/friction.md)
    assert fp["max_abs_multiplier"] == pytest.approx(0.8421, abs=1e-4)
    assert set(td["min_gap"]) == {"hinge", "body"} and len(td["pairs"]) == 4
    m = load_model("dsac")
    pd = dict(zip(m.param_names, m.with_params(GAIT)))
    # the period-1 gait: the body beyond a wall line at the impact, the hinge inside (benchmarks/touch_table.py)
    assert td["min_gap"]["body"] < 0 < td["min_gap"]["hinge"]
    assert fp["touches"]["reading"] == "contacts_only"
    rc, out, _err = res["sim"]
    sim = json.loads(out)
    for seg in sim["trajectory"]:
        g = hand_gaps(np.array(seg["x"]), pd)
        for pr in sim["touches"]["pairs"]:
            assert pr["min_gap"] <= float(np.min(g[(pr["point"], pr["surface"])])) + 1e-12
    rc, out, err = res["strict"]
    assert rc != 0 and "body touched far wall" in err and len(err.strip().splitlines()) == 1
    rc, _out, err = res["bad"]
    assert rc != 0 and "touch_check" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def _spec_with(tmp_path, old, new):
    text = (SPEC_DIR / "dsac.toml").read_text()
    assert old in text
    path = tmp_path / "dsac.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("old, new, message", [
    ('surfaces = ["takeoff_wall", "far_wall"]', 'surfaces = ["ceiling"]', "touches.surfaces[0]: unknown surface 'ceiling'"),
    ('points = { hinge = "hinge", body = "body" }', 'points = { elbow = "elbow" }',
     "touches.points.elbow: 'elbow' is neither a [drawing] point"),
    ('check = "touch_check"', 'check = "mu_wall"', "needs range \"[0, 1]\""),
    ('check = "touch_check"', 'check = "reading"', "touches.check: unknown parameter 'reading'"),
    ('check = "touch_check"', 'check = "touch_check"\nstrict = true', "touches.strict: unknown key"),
])
def test_bad_touches_tables_are_one_line_errors(tmp_path, old, new, message):
    with pytest.raises(SpecError) as exc:
        read_spec(_spec_with(tmp_path, old, new))
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_spec_gaps_are_the_signed_distances(tmp_path):
    # the derived guard of each pair in flight is the hand gap (Eq B.1) at random states
    m = load_model("dsac")
    p = m.with_params(GAIT)
    pd = dict(zip(m.param_names, p))
    r = np.random.default_rng(3)
    X = np.column_stack([r.uniform(-0.04, 0.04, 20), r.uniform(-1, 1, 20), r.uniform(-1.5, 1.5, 20),
                         r.normal(size=(20, 3)), r.uniform(0, 2 * np.pi, 20)])
    hand = hand_gaps(X, pd)
    for pr in m.desc["touches"]["pairs"]:
        for phase, g in pr["guards"].items():
            f = m.f(f"guard_{g}")
            vals = np.array([float(f(x, p)) for x in X])
            assert np.allclose(vals, hand[(pr["point"], pr["surface"])], atol=1e-15, rtol=0), (g, phase)
