"""Hybrid simulation (planner.sim.hybrid) against independent sources.

* a second hybrid simulator written here on scipy's solve_ivp (DOP853, rtol 1e-12,
  atol 1e-13) with terminal, directed events on the emitted guard functions and the
  same resets: only the vector fields, guards and resets are shared with planner;
  the integrator and the event locator are scipy's;
* casadi's cvodes (Simulator(method="cvodes"));
* closed forms: ballistic flights (ParkourBot touch-down time, SLIP apex time y_dot/g,
  SLIP touch-down time from the apex);
* named outcomes (never_reached_wall, fell_back_to_takeoff_wall, zero_length_stance,
  left_friction_cone) cross-checked with the scipy simulator, and the CLI error paths.
"""
from __future__ import annotations

import json
import math
import sys
from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import model, run_cli_cases

PY = sys.executable
RTOL, ATOL = 1e-12, 1e-13

# Known gaits (brief + thesis): DSAC stable period-1 orbit with I1 = 1e-3, omega = 10 on
# section release; ParkourBot stable period-1 orbit at the Table 5.1 / Fig 5.6a defaults.
DSAC_SET = {"I1": 1e-3, "omega": 10}
DSAC_GUESS = [0.4708, -2.4174, 3.4994]
PK_GUESS = [-0.4555, -0.1347]


# ======================================================================================
# independent hybrid simulator (scipy)
# ======================================================================================
def _vec(v):
    return np.asarray(v.full() if hasattr(v, "full") else v, dtype=float).ravel()


class RefEvent:
    __slots__ = ("t", "guard", "phase", "next_phase", "x_minus", "x_plus", "work", "p")

    def __init__(self, t, guard, phase, next_phase, x_minus, x_plus, work, p):
        self.t, self.guard, self.phase, self.next_phase = t, guard, phase, next_phase
        self.x_minus, self.x_plus, self.work, self.p = x_minus, x_plus, work, p


class RefSim:
    """Hybrid simulator on scipy.integrate.solve_ivp with terminal, directed events.

    Follows model.json: guards of the current phase are events with their crossing
    direction; outcome guards and phase timeouts end the run; pure section guards
    (identity into the same phase) are only armed when they are the stop guard; the
    stop guard is not armed on the first segment (the start lies on it); a guard with
    at_entry ends the run when it already points past zero on entry; clocks wrap.
    Motor work is a quadrature state (sum of <phase>_motor power).
    """

    def __init__(self, m, rtol=RTOL, atol=ATOL):
        self.m, self.desc, self.rtol, self.atol = m, m.desc, rtol, atol

    def segment(self, phase, x, p, t0, guards):
        m = self.m
        rhs = m.functions[f"{phase}_rhs"]
        power = m.functions.get(f"{phase}_motor")
        n = len(x)

        def f(_t, z):
            xd = _vec(rhs(z[:n], p))
            if power is None:
                return xd
            return np.r_[xd, np.sum(_vec(power(z[:n], p)[1]))]

        evs = []
        for g in guards:
            gf = m.functions[f"guard_{g}"]

            def e(_t, z, gf=gf):
                return float(gf(z[:n], p))
            # a guard with enabling conditions fires only at a crossing where they all hold
            # (model.json enabled_when): its crossings are recorded and the first enabled one kept
            e.terminal = m.functions.get(f"guard_{g}_enabled") is None
            e.direction = self.desc["guards"][g]["direction"]
            evs.append(e)
        T = float(m.functions[f"{phase}_max_duration"](p))
        z0 = np.r_[x, 0.0] if power is not None else np.array(x, float)
        sol = solve_ivp(f, (t0, t0 + T), z0, method="DOP853", rtol=self.rtol, atol=self.atol,
                        events=evs or None, dense_output=True)
        assert sol.status >= 0, sol.message
        hit = None
        for g, te, ye in zip(guards, sol.t_events or [], sol.y_events or []):
            en = m.functions.get(f"guard_{g}_enabled")
            ok = [k for k in range(len(te)) if en is None or np.all(_vec(en(ye[k][:n], p)) > 0)]
            if ok and (hit is None or te[ok[0]] < hit[1]):
                hit = (g, te[ok[0]], ye[ok[0]])
        if hit is None:
            return None, sol.t[-1], sol.y[:, -1], sol
        if sol.t[-1] > hit[1]:
            # the hit was a recorded (non-terminal) crossing: the dense output must end there
            sol = solve_ivp(f, (t0, hit[1]), z0, method="DOP853", rtol=self.rtol, atol=self.atol,
                            dense_output=True)
        return hit[0], hit[1], hit[2], sol

    def simulate(self, x0, phase, params, stop_guard=None, stops=1, max_events=400):
        """(events, outcome, [(phase, p, sol)])."""
        m, G = self.m, self.desc["guards"]
        sched = params if callable(params) else (lambda i, _p=np.asarray(params, float): _p)
        p = np.asarray(sched(0), float)
        x = np.array(x0, float)
        t, count = 0.0, 0
        events, sols = [], []
        skip = {stop_guard}
        clock = self.desc.get("clock")
        for _ in range(max_events):
            # a guard whose enabling condition fails for these parameters whatever the state (a
            # touch under the reading touch_check = 0, a slip at mu = inf) never fires
            guards = [g for g, gd in G.items() if gd["phase"] == phase and g not in skip
                      and not (gd["next"] == gd["phase"] and g != stop_guard) and not m.never_enabled(g, p)]
            skip = set()
            for g in guards:
                ae = G[g].get("at_entry")
                if ae and G[g]["direction"] * float(m.functions[f"guard_{g}"](x, p)) >= 0:
                    events.append(RefEvent(t, g, phase, None, x, None, 0.0, p))
                    return events, ae, sols
            name, t, z, sol = self.segment(phase, x, p, t, guards)
            sols.append((phase, p, sol))
            n = len(x)
            xm, w = z[:n], (float(z[n]) if len(z) > n else 0.0)
            if name is None:
                events.append(RefEvent(t, None, phase, None, xm, None, w, p))
                return events, self.desc["phases"][phase]["timeout_outcome"], sols
            gd = G[name]
            if gd["outcome"] is not None:
                events.append(RefEvent(t, name, phase, None, xm, None, w, p))
                return events, gd["outcome"], sols
            xp = _vec(m.functions[f"reset_{name}"](xm, p))
            nxt = gd["next"]
            ci = self.desc["phases"][nxt]["clock_index"]
            if ci is not None and clock:
                xp[ci] = np.mod(xp[ci], clock["period"])
            events.append(RefEvent(t, name, phase, nxt, xm, xp, w, p))
            x, phase = xp, nxt
            if name == stop_guard:
                count += 1
                if count >= stops:
                    return events, "completed", sols
                p = np.asarray(sched(count), float)
        return events, "too_many_events", sols


# ======================================================================================
# gaits (fixed points are found by planner; the comparisons below are what is tested)
# ======================================================================================
@lru_cache(maxsize=None)
def gait(name):
    """(model, params, Section, s*, x0) of the stable period-1 gait of dsac / parkourbot."""
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point
    if name == "dsac":
        m = model("dsac")
        p = m.with_params(DSAC_SET)
        o = find_fixed_point(m, "release", p, guesses=[DSAC_GUESS])
        sec = Section(m, "release")
    else:
        m = model("parkourbot")
        p = m.default_params()
        o = find_fixed_point(m, "touchdown", p, guesses=[PK_GUESS])
        sec = Section(m, "touchdown")
    s = np.array(o.points[0], float)
    return m, p, sec, s, _vec(sec.to_state(s, p))


@lru_cache(maxsize=None)
def runs(name, leaps=20):
    """(planner trajectory, (ref events, ref outcome)) over `leaps` leaps of a gait."""
    from climb.planner.sim.hybrid import Simulator
    m, p, sec, s, x0 = gait(name)
    tr = Simulator(m).simulate(x0, sec.phase, p, stop_guard=sec.guard, stops=leaps, record=True)
    ev, out, _ = RefSim(m).simulate(x0, sec.phase, p, sec.guard, leaps)
    return tr, (ev, out)


def slip_params():
    """SLIP (Sec 6.1) with g = 9.8 m/s^2 and the apex energy of y = 1 m, x_dot = 4.7 m/s.

    The text of Sec 6.1 prints g = 0.98 m/s^2 (the spec default); with it the apex map
    at alpha0 = 68 deg has no stable fixed point (see test_poincare), while Fig 6.3
    shows one; with Geyer's g = 9.8 it has one near y = 0.95 m.
    """
    m = model("slip_hopper")
    g = 9.8
    return m, m.with_params({"g": g, "E": 80.0 * g * 1.0 + 0.5 * 80.0 * 4.7 ** 2})


# ======================================================================================
# 1. planner vs scipy over 20 leaps; cvodes on a few
# ======================================================================================
@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_twenty_leaps_match_scipy_reference(name):
    m, p, sec, s, x0 = gait(name)
    tr, (ev, out) = runs(name)
    assert tr.outcome == "completed" and out == "completed"
    assert [e.guard for e in tr.events] == [e.guard for e in ev]
    n_sec = sum(e.guard == sec.guard for e in ev)
    assert n_sec == 20
    dt = max(abs(a.t - b.t) for a, b in zip(ev, tr.events))
    s_ref = [_vec(sec.from_state(e.x_plus, p)) for e in ev if e.guard == sec.guard]
    s_pl = [_vec(sec.from_state(e.x_plus, p)) for e in tr.events if e.guard == sec.guard]
    ds = max(np.max(np.abs(sec.diff(a, b))) for a, b in zip(s_ref, s_pl))
    dx = max(np.max(np.abs(a.x_plus - b.x_plus)) for a, b in zip(ev, tr.events))
    print(f"{name}: 20 leaps, max |dt| {dt:.3e} s, max |ds| {ds:.3e}, max |dx+| {dx:.3e}")
    assert ds < 1e-8, f"{name}: section states differ from scipy by {ds:.3e}"
    assert dt < 1e-8, f"{name}: event times differ from scipy by {dt:.3e} s after 20 leaps"


@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_cvodes_matches_scipy_and_rk(name):
    from climb.planner.sim.hybrid import Simulator
    m, p, sec, s, x0 = gait(name)
    tr_c = Simulator(m, "cvodes").simulate(x0, sec.phase, p, stop_guard=sec.guard, stops=3, record=False)
    tr, (ev, _out) = runs(name)
    assert tr_c.outcome == "completed"
    assert [e.guard for e in tr_c.events] == [e.guard for e in ev[:len(tr_c.events)]]
    dref = max(abs(a.t - b.t) for a, b in zip(ev, tr_c.events))
    drk = max(abs(a.t - b.t) for a, b in zip(tr.events, tr_c.events))
    dx = max(np.max(np.abs(a.x_plus - b.x_plus)) for a, b in zip(ev, tr_c.events))
    print(f"{name}: cvodes vs scipy |dt| {dref:.2e}, |dx| {dx:.2e}; cvodes vs rk |dt| {drk:.2e}")
    assert dref < 1e-9 and dx < 1e-8
    assert drk < 1e-8


# ======================================================================================
# 2. event accuracy
# ======================================================================================
@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_each_phase_duration_matches_scipy_to_1e10_of_phase(name):
    """Phase by phase from the same start state: duration to 1e-10 of the phase length."""
    m, p, sec, s, x0 = gait(name)
    tr, _ = runs(name)
    ref = RefSim(m)
    G = m.desc["guards"]
    worst = 0.0
    t_prev, x, phase = 0.0, x0, sec.phase
    for k, e in enumerate(tr.events[:4]):
        guards = [g for g, gd in G.items() if gd["phase"] == phase
                  and not (gd["next"] == gd["phase"] and g != sec.guard) and not (k == 0 and g == sec.guard)
                  and not m.never_enabled(g, p)]
        name_r, t_r, _z, _ = ref.segment(phase, x, p, 0.0, guards)
        assert name_r == e.guard
        dur = e.t - t_prev
        worst = max(worst, abs(t_r - dur) / dur)
        print(f"{name} {phase} -> {e.guard}: duration {dur:.12f}, scipy {t_r:.12f}, rel {abs(t_r - dur) / dur:.2e}")
        t_prev, x, phase = e.t, e.x_plus, e.next_phase
    assert worst < 1e-10, (f"{name}: planner phase durations are off by {worst:.2e} of the phase "
                           "(fixed step = time scale / 12 too coarse for this model)")


@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_guard_vanishes_at_located_events(name):
    """|g(x-)| / (|dg/dt| * time scale) < 1e-12 at every located event."""
    m, p, sec, s, x0 = gait(name)
    tr, _ = runs(name)
    ts = float(_vec(m.functions["scales"](p))[1])
    worst = 0.0
    for e in tr.events:
        g = float(m.functions[f"guard_{e.guard}"](e.x_minus, p))
        dg = _vec(m.functions[f"guard_{e.guard}_jac"](e.x_minus, p))
        f = _vec(m.functions[f"{e.phase}_rhs"](e.x_minus, p))
        rate = abs(dg @ f)
        assert rate > 0
        worst = max(worst, abs(g) / (rate * ts))
    assert worst < 1e-12, worst


def test_parkourbot_touchdown_time_closed_form():
    """Flight is ballistic: x(t) = x_lo + xd t; touch-down where x = d/2 - l0 zeta0 cos psi0."""
    m, p, sec, s, x0 = gait("parkourbot")
    tr, _ = runs("parkourbot")
    P = dict(zip(m.param_names, p))
    x_td = P["d"] / 2 - P["l0"] * P["zeta0_hat"] * math.cos(P["psi0"])
    n = 0
    for lo, td in zip(tr.events, tr.events[1:]):
        if lo.guard != "liftoff":
            continue
        assert td.guard == "touchdown"
        x, y, xd, yd = lo.x_plus
        T = (x_td - x) / xd
        D = td.t - lo.t
        assert abs(D - T) < 1e-10 * D, (D, T)
        # and the parabola gives the touch-down height and vertical speed
        assert abs(td.x_minus[1] - (y + yd * T - 0.5 * P["g"] * T * T)) < 1e-10 * P["l0"]
        assert abs(td.x_minus[3] - (yd - P["g"] * T)) < 1e-10 * math.sqrt(P["g"] * P["l0"])
        n += 1
    assert n == 20


def test_slip_apex_and_touchdown_times_closed_form():
    """SLIP: apex at t = y_dot/g after lift-off; touch-down at sqrt(2 (y_a - y_td)/g) after the apex."""
    from climb.planner.sim.hybrid import Simulator
    from climb.planner.sim.poincare import Section
    m, p = slip_params()
    P = dict(zip(m.param_names, p))
    sec = Section(m, "apex")
    x0 = _vec(sec.to_state([0.96], p))
    tr = Simulator(m).simulate(x0, "flight", p, stop_guard="apex", stops=4)
    assert tr.outcome == "completed"
    y_td = P["dy"] + P["l0"] * math.sin(P["alpha0"])
    seen = {"apex": 0, "touchdown": 0}
    for a, b in zip(tr.events, tr.events[1:]):
        if a.guard == "liftoff" and b.guard == "apex":
            T = a.x_plus[3] / P["g"]
            D = b.t - a.t
            assert abs(D - T) < 1e-10 * D, (D, T)
            seen["apex"] += 1
    apex_states = [x0] + [e.x_plus for e in tr.events if e.guard == "apex"]
    t_apex = [0.0] + [e.t for e in tr.events if e.guard == "apex"]
    tds = [e for e in tr.events if e.guard == "touchdown"]
    for xa, ta, e in zip(apex_states, t_apex, tds):
        T = math.sqrt(2 * (xa[1] - y_td) / P["g"])
        D = e.t - ta
        assert abs(D - T) < 1e-10 * D, (D, T)
        seen["touchdown"] += 1
    assert seen == {"apex": 4, "touchdown": 4}


@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_random_section_states_match_scipy(name, full):
    """Section states around the gait (+-20 %): same events, times and outcome as scipy over
    3 leaps (4 states; 40 with --full)."""
    from climb.planner.sim.hybrid import Simulator
    m, p, sec, s, x0 = gait(name)
    r = np.random.default_rng(11)
    n = 40 if full else 4
    sim = Simulator(m)
    for _ in range(n):
        sk = s * (1 + 0.2 * r.uniform(-1, 1, len(s)))
        xk = _vec(sec.to_state(sk, p))
        tr = sim.simulate(xk, sec.phase, p, stop_guard=sec.guard, stops=3, record=False)
        ev, out, _ = RefSim(m).simulate(xk, sec.phase, p, sec.guard, 3)
        assert tr.outcome == out, (sk, tr.outcome, out)
        assert [e.guard for e in tr.events] == [e.guard for e in ev], sk
        dt = max(abs(a.t - b.t) for a, b in zip(ev, tr.events))
        assert dt < 1e-8 * max(1.0, ev[-1].t), (sk, dt)


# ======================================================================================
# 5. outcomes, not crashes
# ======================================================================================
def _both(m, x0, phase, p, stop_guard, stops=1, friction=None):
    from climb.planner.sim.hybrid import Simulator
    tr = Simulator(m).simulate(x0, phase, p, stop_guard=stop_guard, stops=stops, record=False, friction=friction)
    ev, out, _ = RefSim(m).simulate(x0, phase, p, stop_guard, stops)
    return tr, ev, out


def test_never_reached_wall():
    """DSAC released in the middle of the gap with the motor off (A = 0), at rest: falls forever."""
    m = model("dsac")
    p = m.with_params({**DSAC_SET, "A": 0.0})
    x0 = np.array([0.0, 0.0, 0.47, 0.0, 0.0, 0.0, 3.5])
    tr, ev, out = _both(m, x0, "flight", p, "release")
    assert out == "never_reached_wall"
    assert tr.outcome == "never_reached_wall", tr.message
    assert "never reaches the other wall" in tr.message
    assert tr.t_end >= float(m.functions["flight_max_duration"](p)) - 1e-9


def test_fell_back_large_negative_theta_dot():
    """Section state with theta_dot 20 times the gait's: the tip swings back into the take-off wall."""
    m, p, sec, s, _x = gait("dsac")
    x0 = _vec(sec.to_state(s * [1, 20, 1], p))
    tr, ev, out = _both(m, x0, "flight", p, "release")
    assert out == "fell_back_to_takeoff_wall"
    assert tr.outcome == "fell_back_to_takeoff_wall", tr.message
    assert abs(tr.events[-1].t - ev[-1].t) < 1e-9
    assert abs(tr.events[-1].x_minus[0] + float(p[m.param_index("d_wall")])) < 1e-12


def test_fell_back_tiny_omega_matches_scipy():
    """Tiny omega (0.05 rad/s, motor off): the tip leaves the take-off wall and comes back
    at t = 1.42 s (scipy), inside planner's first fixed step (1/(12 omega) = 1.67 s)."""
    m = model("dsac")
    from climb.planner.sim.poincare import Section
    sec = Section(m, "release")
    p = m.with_params({"I1": 1e-3, "omega": 0.05, "A": 0.0})
    x0 = _vec(sec.to_state([0.47, -1.0, 3.5], p))
    tr, ev, out = _both(m, x0, "flight", p, "release")
    assert out == "fell_back_to_takeoff_wall" and 1.0 < ev[-1].t < 2.0
    assert tr.outcome == out, (f"planner: {tr.outcome} at t = {tr.t_end:.4g} s; "
                               f"scipy: {out} at t = {ev[-1].t:.6g} s")


def test_fell_back_when_starting_on_takeoff_wall_moving_into_it():
    """A flight that starts on the take-off wall (fall_back guard exactly 0) with the tip
    moving into it must end as fell_back_to_takeoff_wall, not pass through the wall."""
    m = model("dsac")
    p = m.with_params(DSAC_SET)
    d = float(p[m.param_index("d_wall")])
    x0 = np.array([-d, 0.0, 0.47, -0.05, 0.0, -2.4, 3.5])
    tr, ev, out = _both(m, x0, "flight", p, "release")
    assert out == "fell_back_to_takeoff_wall"
    assert tr.outcome == "fell_back_to_takeoff_wall", (
        f"planner gives {tr.outcome}: events {[(e.guard, round(e.t, 4)) for e in tr.events]}")


def test_zero_length_stance():
    """Section state with theta_dot reversed and 20 times the gait's: the normal force pulls at impact."""
    m, p, sec, s, _x = gait("dsac")
    x0 = _vec(sec.to_state(s * [1, -20, 1], p))
    tr, ev, out = _both(m, x0, "flight", p, "release")
    assert out == "zero_length_stance"
    assert tr.outcome == "zero_length_stance", tr.message
    imp = tr.events[-2]
    assert imp.guard == "impact" and abs(imp.t - ev[-2].t) < 1e-9
    # the normal force right after impact already pulls (release guard >= 0)
    assert float(m.functions["guard_release"](imp.x_plus, p)) >= 0
    assert "zero-length stance" in tr.message


def test_left_friction_cone():
    """mu = 0.05: the gait's impact force (|lt|/|ln| = 0.75) is outside the cone at once; a wider
    cone is left later, where |lambda_t| = mu |lambda_n| (the normal force vanishes at release
    while the tangential one does not, so every finite cone is left before release)."""
    m, p, sec, s, x0 = gait("dsac")
    from climb.planner.sim.hybrid import Simulator
    tr = Simulator(m).simulate(x0, "flight", p, stop_guard="release", stops=2, record=False, friction=0.05)
    assert tr.outcome == "left_friction_cone", tr.message
    ev = tr.events[-1]
    lam = _vec(m.functions["stance_contact_force"](ev.x_minus, p)[1])
    assert abs(lam[1]) > 0.05 * max(-lam[0], 0.0)
    ref, _out, _ = RefSim(m).simulate(x0, "flight", p, "release", 1)
    assert abs(ev.t - ref[0].t) < 1e-9          # at the impact (scipy's impact time)
    t_prev = ev.t
    for mu in (1.0, 5.0):
        tr2 = Simulator(m).simulate(x0, "flight", p, stop_guard="release", stops=2, record=False, friction=mu)
        e2 = tr2.events[-1]
        assert tr2.outcome == "left_friction_cone" and t_prev < e2.t < ref[1].t
        lam = _vec(m.functions["stance_contact_force"](e2.x_minus, p)[1])
        assert abs(abs(lam[1]) + mu * lam[0]) < 1e-8 * abs(lam[1]), (mu, lam)
        t_prev = e2.t


# ======================================================================================
# CLI error paths
# ======================================================================================
CLI_CASES = {
    "fell_back": (["simulate", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--guess", "0.4708,-48,3.5",
                   "--leaps", "3"], "falls back into the take-off wall"),
    "zero_length": (["simulate", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--guess", "0.4708,48,3.5",
                     "--leaps", "3"], "zero-length stance"),
    "friction": (["simulate", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--guess", "0.4708,-2.4174,3.4994",
                  "--leaps", "3", "--friction", "0.05"], "friction cone"),
    "no_orbit_json": (["fixed-point", "dsac", "--set", "A=0", "--guess", "0.47,-2.4,3.5", "--json"],
                      "no period-1 orbit"),
    "singular_fp": (["fixed-point", "dsac", "--set", "m1=0", "--set", "m2=0"], "m1 = 0 is outside its admissible range (0, inf)"),
    "guess_len_sim": (["simulate", "dsac", "--guess", "1,2"], "needs 3"),
    "guess_len_fp": (["fixed-point", "dsac", "--guess", "1,2"], "needs 3"),
}




@pytest.fixture(scope="module")
def cli_results():
    """All CLI cases through climb.cli.main in one fresh interpreter (one import of casadi)."""
    return run_cli_cases({k: v[0] for k, v in CLI_CASES.items()})


@pytest.mark.parametrize("case", list(CLI_CASES))
def test_cli_error_is_one_line(cli_results, case):
    rc, so, se = cli_results[case]
    want = CLI_CASES[case][1]
    assert rc != 0
    assert "Traceback" not in se and "Traceback" not in so
    lines = [ln for ln in se.splitlines() if ln.strip()]
    assert len(lines) == 1, se
    assert lines[0].startswith("climb: error:"), lines[0]
    assert want in lines[0], lines[0]


def test_cli_simulate_outcome_exit_codes(cli_results):
    for case in ("fell_back", "zero_length", "friction"):
        assert cli_results[case][0] == 4, case
    for case in ("singular_fp", "guess_len_sim", "guess_len_fp"):
        assert cli_results[case][0] == 2, (case, cli_results[case][2])


def test_cli_fixed_point_json_no_orbit(cli_results):
    rc, so, se = cli_results["no_orbit_json"]
    assert rc == 3
    obj = json.loads(so)
    assert list(obj) == ["error"] and "no period-1 orbit" in obj["error"]
    assert obj["error"] in se
