"""The ParkourBot's foot on its wall (issue 16 Why 3, item 6): the three lift-off readings.

The leg force is recomputed by hand from the recorded stance states (Eq 5.1's polar
coordinates: axial force k (l0 - zeta) - c_zeta zeta_dot along the leg, across-leg force
-c_t zeta psi_dot - c_psi psi_dot / zeta), independently of the generated contact force."""
import json

import numpy as np
import pytest

from climb.cli import main as cli_main
from planner.sim.model import load_model
from planner.sim.poincare import Section, poincare_map
from planner.sim.shooting import find_fixed_point

START = [-0.5040489589908781, -0.13651800350324794]   # the section search box's first start


@pytest.fixture(scope="module")
def pkb():
    return load_model("parkourbot")


def one_stance(m, reading, sets=None):
    p = m.with_params({"liftoff_reading": reading, **(sets or {})})
    res = poincare_map(m, Section(m, "touchdown"), np.array(START), p, leaps=1, record=True, engine="casadi")
    assert res.ok
    seg, ev = res.trajectory.segments[0], res.trajectory.events[0]
    assert seg.phase == "stance"
    return p, seg, ev


def by_hand(m, p, x):
    """(axial, across) leg force on the body and the wall force (normal, tangential) it implies."""
    P = dict(zip(m.param_names, p))
    z, ps, zd, pd = x[:4]
    axial = P["k"] * (P["l0"] - z) - P["c_zeta"] * zd
    across = -P["c_t"] * z * pd - P["c_psi"] * pd / z
    # lambda = -(axial e_r + across e_psi), e_r = (cos, sin), e_psi = (-sin, cos)
    lam_n = -axial * np.cos(ps) + across * np.sin(ps)
    lam_t = -axial * np.sin(ps) - across * np.cos(ps)
    return axial, across, lam_n, lam_t


def test_generated_wall_force_is_the_leg_force_by_hand(pkb):
    p, seg, _ev = one_stance(pkb, 0)
    f = pkb.functions["stance_contact_force"]
    for x in seg.x[::5]:
        _a, _c, ln, lt = by_hand(pkb, p, x)
        assert np.allclose(np.array(f(x, p)[1]).ravel(), [ln, lt], rtol=1e-12, atol=1e-12)


def test_rest_length_reading_is_the_default_and_the_leg_pulls_before_it(pkb):
    p, seg, ev = one_stance(pkb, 0)
    assert ev.guard == "liftoff"
    P = dict(zip(pkb.param_names, p))
    assert ev.x_minus[0] == pytest.approx(P["l0"], rel=1e-10)          # zeta = l0 at lift-off
    axial = np.array([by_hand(pkb, p, x)[0] for x in seg.x])
    lam_n = np.array([by_hand(pkb, p, x)[2] for x in seg.x])
    # the numbers: the wall force turns pulling (lambda_n > 0) about 3 ms before lift-off
    t_pull = seg.t[np.argmax(lam_n > 0)]
    assert ev.t == pytest.approx(0.14722, abs=1e-5)
    assert 2.5e-3 < ev.t - t_pull < 3.5e-3
    assert axial[-1] < 0 and lam_n[-1] > 0
    # reading 0 is the default
    assert pkb.default_params()[pkb.param_index("liftoff_reading")] == 0


def test_normal_force_reading_lifts_off_where_the_hand_computed_normal_force_vanishes(pkb):
    p, seg, ev = one_stance(pkb, 1)
    assert ev.guard == "liftoff_unloaded"
    axial, across, ln, lt = by_hand(pkb, p, ev.x_minus)
    peak = max(-by_hand(pkb, p, x)[2] for x in seg.x)
    assert abs(ln) < 1e-9 * peak
    # the wall pushed (lambda_n < 0) at every recorded state before the event
    assert all(by_hand(pkb, p, x)[2] < 0 for x in seg.x[:-1])
    # there the leg is already in tension: the across-leg drag holds the foot on the wall
    assert axial < 0 and ln == pytest.approx(0, abs=1e-9) and abs(lt) > 1e-3
    # lambda_n = 0 with lambda_t = -across / cos(psi): no finite friction reaches lift-off
    assert lt == pytest.approx(-across / np.cos(ev.x_minus[1]), rel=1e-6)
    # the body's state is continuous at lift-off (massless leg: a coordinate change)
    xf = np.array(pkb.functions["reset_liftoff"](ev.x_minus, p)).ravel()
    assert np.allclose(xf, np.array(pkb.functions["stance_base"](ev.x_minus, p)).ravel(), rtol=1e-14)


def test_axial_reading_lifts_off_where_the_hand_computed_axial_force_vanishes(pkb):
    p, seg, ev = one_stance(pkb, 2)
    assert ev.guard == "liftoff_leg_unloaded"
    axial, across, ln, lt = by_hand(pkb, p, ev.x_minus)
    assert abs(axial) < 1e-9 * max(by_hand(pkb, p, x)[0] for x in seg.x)
    assert all(by_hand(pkb, p, x)[0] > 0 for x in seg.x[:-1])
    # the foot force is then the across-leg force alone: |lambda_t / lambda_n| = cot(psi)
    assert abs(lt / ln) == pytest.approx(1 / abs(np.tan(ev.x_minus[1])), rel=1e-6)
    # it ends the stance before the normal-force reading does (the leg pulls first), after rest length
    t1, t0 = one_stance(pkb, 1)[2].t, one_stance(pkb, 0)[2].t
    assert ev.t < t1 < t0


def test_with_the_foot_force_along_the_leg_readings_1_and_2_agree(pkb):
    # c_t = c_psi = 0: no across-leg force, the normal force vanishes with the axial force
    sets = {"c_t": 0.0, "c_psi": 0.0}
    e1, e2 = one_stance(pkb, 1, sets)[2], one_stance(pkb, 2, sets)[2]
    assert e1.t == pytest.approx(e2.t, abs=1e-10)
    assert np.allclose(e1.x_minus, e2.x_minus, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("period,controls,thesis", [
    (1, None, 0.9007),
    (2, [{"zeta0_hat": 0.87, "psi0": np.pi / 6}, {"zeta0_hat": 0.90, "psi0": np.pi / 6}], 0.8652)])
def test_under_the_normal_force_reading_the_wall_never_pulls_on_a_fig56_gait(pkb, period, controls, thesis):
    p = pkb.with_params({"liftoff_reading": 1})
    o = find_fixed_point(pkb, "touchdown", p, period=period, controls=controls)
    res = poincare_map(pkb, Section(pkb, "touchdown"), o.points[0], p, leaps=period, controls=controls,
                       record=True, engine="casadi")
    stances = [(s, e) for s, e in zip(res.trajectory.segments, res.trajectory.events) if s.phase == "stance"]
    assert len(stances) == period
    for seg, ev in stances:
        ln = np.array([by_hand(pkb, ev.p, x)[2] for x in seg.x])
        assert np.all(ln <= 1e-9 * np.max(-ln))
        assert ev.guard == "liftoff_unloaded"
    # and under the thesis's reading the same gait's wall pulls at every lift-off
    p0 = pkb.with_params({"liftoff_reading": 0})
    o0 = find_fixed_point(pkb, "touchdown", p0, period=period, controls=controls)
    # Fig 5.6's printed max |multiplier| under the default (the gallery's 0.3 %), and the
    # consistent reading moves it by less than 0.5 %
    assert o0.max_abs_multiplier == pytest.approx(thesis, rel=3e-3)
    assert o.max_abs_multiplier == pytest.approx(o0.max_abs_multiplier, rel=5e-3)
    assert o.max_abs_multiplier != o0.max_abs_multiplier
    r0 = poincare_map(pkb, Section(pkb, "touchdown"), o0.points[0], p0, leaps=period, controls=controls,
                      record=True, engine="casadi")
    for seg, ev in zip(r0.trajectory.segments, r0.trajectory.events):
        if seg.phase == "stance":
            assert by_hand(pkb, ev.p, ev.x_minus)[2] > 0.1


def test_simulate_reports_the_loaded_friction_ratio_and_the_cone_check_fails_before_liftoff(pkb, capsys):
    # the loaded stance (lambda_n >= 10 % of its peak) needs |tan psi|-like friction; by hand here
    assert cli_main(["simulate", "parkourbot", "--leaps", "2", "--set", "liftoff_reading=1", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["leaps_completed"] == 2 and [e["guard"] for e in rep["events"]].count("liftoff_unloaded") == 2
    p = pkb.with_params({"liftoff_reading": 1})
    seg = rep["trajectory"][0]
    rows = np.array([by_hand(pkb, p, np.array(x))[2:] for x in seg["x"]])
    ln, lt = -rows[:, 0], np.abs(rows[:, 1])
    loaded = ln >= 0.1 * ln.max()
    assert rep["stances"][0]["max_abs_lambda_t_over_lambda_n"] == pytest.approx(np.max(lt[loaded] / ln[loaded]),
                                                                               rel=1e-9)
    # with any finite mu the run leaves the cone just before the normal force vanishes
    rc = cli_main(["simulate", "parkourbot", "--leaps", "1", "--set", "liftoff_reading=1", "--friction", "2",
                   "--json"])
    out = capsys.readouterr()
    assert rc != 0 and "friction cone" in (out.out + out.err)
