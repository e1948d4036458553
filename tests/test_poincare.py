"""Poincare maps, fixed points and multipliers (planner.sim.poincare) against independent sources.

* exact monodromy vs central finite differences of the section map (DSAC release 3x3,
  ParkourBot touch-down 2x2, ParkourBot period-2 with alternating controls, SLIP apex 1-D);
* the monodromy as the Schur complement of the shooting Jacobian;
* fixed points: P(s*) = s* with planner's map and with the scipy event simulator of
  test_hybrid; period-2 searches; stability against the decay of perturbations;
* per-orbit quantities recomputed from the recorded trajectory (work by trapezoid on the
  emitted motor power, energy balance with the impact losses, climb per leap);
* the JSON of `climb fixed-point`.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from functools import lru_cache

import numpy as np
import pytest

from conftest import ROOT, model
from test_hybrid import DSAC_GUESS, DSAC_SET, PK_GUESS, RefSim, _vec, slip_params

PY = sys.executable
# Sec 6.1 as printed: g = 0.98 m/s^2 (the spec's default is 9.81, the reading that reproduces
# Fig 6.3-6.6); E for an apex at 1 m with x_dot = 4.7 m/s at that g
PRINTED_G = {"g": 0.98, "E": 0.5 * 80 * 4.7 ** 2 + 80 * 0.98 * 1.0}
DEG = math.pi / 180
# Fig 5.6b: period-2 gait with alternating leg lengths, psi0 = 30 deg on both legs
PK2_CONTROLS = [{"zeta0_hat": 0.87, "psi0": 30 * DEG}, {"zeta0_hat": 0.90, "psi0": 30 * DEG}]


@lru_cache(maxsize=None)
def orbit(name):
    """(model, params, section, controls, Orbit)."""
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point
    if name == "dsac":
        m = model("dsac")
        p = m.with_params(DSAC_SET)
        return m, p, Section(m, "release"), None, find_fixed_point(m, "release", p, guesses=[DSAC_GUESS])
    if name == "parkourbot":
        m = model("parkourbot")
        p = m.default_params()
        return m, p, Section(m, "touchdown"), None, find_fixed_point(m, "touchdown", p, guesses=[PK_GUESS])
    if name == "parkourbot2":
        m = model("parkourbot")
        p = m.default_params()
        o = find_fixed_point(m, "touchdown", p, period=2, controls=PK2_CONTROLS, guesses=[PK_GUESS])
        return m, p, Section(m, "touchdown"), PK2_CONTROLS, o
    if name == "slip":
        m, p = slip_params()
        return m, p, Section(m, "apex"), None, find_fixed_point(m, "apex", p, guesses=[[0.95]])
    if name == "slip_default":
        m = model("slip_hopper")
        p = m.with_params(PRINTED_G)
        # root by bracketing (independent of the shooting), quantities from orbit_at
        from climb.planner.sim.shooting import orbit_at
        sec = Section(m, "apex")
        return m, p, sec, None, orbit_at(m, sec, np.array([_slip_default_root()]), p)
    raise KeyError(name)


def P(name, s):
    from climb.planner.sim.poincare import poincare_map
    m, p, sec, controls, o = orbit(name)
    r = poincare_map(m, sec, np.asarray(s, float), p, leaps=o.period, controls=controls)
    assert r.ok, r.message
    return r.s


def fd_jacobian(name, h=1e-6):
    m, p, sec, controls, o = orbit(name)
    s = np.array(o.points[0], float)
    n = len(s)
    J = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        J[:, j] = sec.diff(P(name, s + e), P(name, s - e)) / (2 * h)
    return J


def _sorted_eigs(A):
    w = np.linalg.eigvals(A)
    return w[np.lexsort((np.imag(w), np.round(np.abs(w), 6)))]


# ======================================================================================
# 3. exact multipliers vs finite differences
# ======================================================================================
@pytest.mark.parametrize("name", ["dsac", "parkourbot", "parkourbot2", "slip", "slip_default"])
def test_monodromy_matches_central_differences(name):
    m, p, sec, controls, o = orbit(name)
    J = fd_jacobian(name)
    DP = np.asarray(o.monodromy)
    err = np.max(np.abs(DP - J))
    scale = max(1.0, np.max(np.abs(J)))
    mu_fd = _sorted_eigs(J)
    mu = _sorted_eigs(DP)
    print(f"{name}: period {o.period}, |DP - FD| {err:.2e}, multipliers {np.round(o.multipliers, 6)}, "
          f"FD {np.round(mu_fd, 6)}, max |mu| {o.max_abs_multiplier:.6f}")
    assert err < 1e-6 * scale
    assert np.max(np.abs(mu - mu_fd)) < 1e-6 * scale
    assert np.allclose(np.sort(np.abs(o.multipliers)), np.sort(np.abs(np.linalg.eigvals(DP))), atol=1e-12)


def test_dsac_one_multiplier_vanishes():
    """Release points lie on a 2-D surface (lambda_n = 0) of the 3-D section: rank(DP) = 2."""
    m, p, sec, controls, o = orbit("dsac")
    a = np.sort(np.abs(o.multipliers))
    assert a[0] < 1e-8 and a[1] > 1e-3
    assert abs(o.max_abs_multiplier - 0.842) < 5e-3          # brief: max |mu| ~ 0.842
    assert np.allclose(o.points[0], DSAC_GUESS, atol=2e-4)


def test_parkourbot_period2_alternating_controls():
    """Fig 5.6b reports max |mu| = 0.8652 for this gait; what we get is printed, not asserted."""
    m, p, sec, controls, o = orbit("parkourbot2")
    assert o.period == 2 and len(o.points) == 2
    print(f"ParkourBot period-2 (zeta0_hat 0.87/0.90, psi0 30 deg): points {np.round(o.points, 6).tolist()}, "
          f"multipliers {np.round(o.multipliers, 6)}, max |mu| {o.max_abs_multiplier:.4f} (thesis 0.8652)")
    # two distinct points (that they are the crossings of one 2-cycle is checked against
    # scipy in test_fixed_point_is_periodic_for_scipy_reference)
    s0, s1 = (np.array(q) for q in o.points)
    assert np.linalg.norm(s0 - s1) > 1e-4
    assert o.stable == (o.max_abs_multiplier < 1)


def test_slip_apex_slope_stable_at_68_deg():
    """Fig 6.3: the 1-D apex map at alpha0 = 68 deg has a stable fixed point (|slope| < 1)."""
    m, p, sec, controls, o = orbit("slip")
    assert abs(p[m.param_index("alpha0")] - 68 * DEG) < 1e-12
    slope = float(np.asarray(o.monodromy).ravel()[0])
    fd = float(fd_jacobian("slip").ravel()[0])
    print(f"SLIP (g = 9.8) apex fixed point y* = {o.points[0][0]:.6f} m, slope {slope:.6f}, FD {fd:.6f}")
    assert abs(slope - fd) < 1e-6
    assert abs(slope) < 1 and o.stable


def test_slip_thesis_defaults_have_no_stable_apex_orbit_near_1m():
    """With the printed g = 0.98 m/s^2 the map moves every apex in [0.94, 1.1] m up by > 0.5 m,
    so there is no fixed point there; the one found (y ~ 10.6 m) is unstable (recorded)."""
    from climb.planner.sim.poincare import poincare_map
    m, p, sec, controls, o = orbit("slip_default")
    for y in (0.94, 1.0, 1.1):
        r = poincare_map(m, sec, [y], p)
        assert r.ok and r.s[0] - y > 0.5
    slope = float(np.asarray(o.monodromy).ravel()[0])
    print(f"SLIP (defaults, g = 0.98) fixed point y* = {o.points[0][0]:.6f} m, slope {slope:.6f}")
    assert abs(slope) > 1 and not o.stable


@lru_cache(maxsize=None)
def _slip_default_root():
    """Fixed point of the 1-D SLIP apex map at the defaults by bracketing (scipy brentq on P(y) - y)."""
    from scipy.optimize import brentq
    from climb.planner.sim.poincare import Section, poincare_map
    m = model("slip_hopper")
    p = m.with_params(PRINTED_G)
    sec = Section(m, "apex")
    return brentq(lambda y: poincare_map(m, sec, [y], p).s[0] - y, 10.3, 10.8, xtol=1e-14)


def test_slip_default_fixed_point_from_nearby_guess():
    """Shooting from y = 10.6 (the root is 10.6288) must find it or say NoOrbit, never crash."""
    from climb.planner.sim.poincare import NoOrbit
    from climb.planner.sim.shooting import find_fixed_point
    m = model("slip_hopper")
    p = m.with_params(PRINTED_G)
    y_star = _slip_default_root()
    o = find_fixed_point(m, "apex", p, guesses=[[10.6]])
    assert abs(o.points[0][0] - y_star) < 1e-9
    with pytest.raises(Exception) as no_crash:       # default search: NoOrbit at worst
        o_def = find_fixed_point(m, "apex", p)
        assert abs(o_def.points[0][0] - y_star) < 1e-9
        raise StopIteration
    assert no_crash.type in (StopIteration, NoOrbit), no_crash.value


@pytest.mark.parametrize("name", ["dsac", "parkourbot", "parkourbot2", "slip"])
def test_monodromy_is_schur_complement_of_shooting_jacobian(name):
    """DP = I + J_ss - J_sT J_TT^{-1} J_Ts at the converged shooting point."""
    from climb.planner.sim.shooting import Shooting
    m, p, sec, controls, o = orbit(name)
    tr = o.trajectory
    seq, durs, leap, t_prev = [], [], 0, 0.0
    for e in tr.events:
        seq.append((e.phase, e.guard, leap))
        durs.append(e.t - t_prev)
        t_prev = e.t
        if e.guard == sec.guard:
            leap += 1
    sh = Shooting(m, sec, p, controls, seq, o.period)
    ns = len(sec.state_names)
    z = np.r_[np.array(o.points[0], float), durs]
    r, J = sh.residual(z)
    assert np.max(np.abs(r)) < 1e-10
    Jss, JsT, JTs, JTT = J[:ns, :ns], J[:ns, ns:], J[ns:, :ns], J[ns:, ns:]
    DP = np.eye(ns) + Jss - JsT @ np.linalg.solve(JTT, JTs)
    err = np.max(np.abs(DP - np.asarray(o.monodromy)))
    assert err < 1e-8 * max(1.0, np.max(np.abs(DP))), err


# ======================================================================================
# 4. fixed points
# ======================================================================================
@pytest.mark.parametrize("name", ["dsac", "parkourbot", "parkourbot2", "slip"])
def test_fixed_point_residual(name):
    m, p, sec, controls, o = orbit(name)
    s = np.array(o.points[0], float)
    gap = np.max(np.abs(sec.diff(P(name, s), s)))
    assert gap < 1e-10, gap


@pytest.mark.parametrize("name", ["dsac", "parkourbot", "parkourbot2"])
def test_fixed_point_is_periodic_for_scipy_reference(name):
    """The independent simulator of test_hybrid maps s* back onto itself (to its own accuracy)."""
    from climb.planner.sim.poincare import _schedule
    m, p, sec, controls, o = orbit(name)
    sched = _schedule(m, p, controls)
    p0 = sched(-1) if controls else sched(0)
    s = np.array(o.points[0], float)
    x0 = _vec(sec.to_state(s, p0))
    ev, out, _ = RefSim(m).simulate(x0, sec.phase, sched, sec.guard, o.period)
    assert out == "completed"
    pts = [_vec(sec.from_state(e.x_plus, e.p)) for e in ev if e.guard == sec.guard]
    assert len(pts) == o.period
    for k, q in enumerate(pts):
        want = o.points[(k + 1) % o.period]
        assert np.max(np.abs(sec.diff(q, want))) < 1e-8, (k, q, want)
    assert abs(ev[-1].t - sum(d for _ph, d in o.durations)) < 1e-8


@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_period2_search_on_period1_orbit(name):
    """Either the period-1 point twice (then multipliers = squares of period-1 ones, chain
    rule) or a genuine 2-cycle whose points differ and swap under the map."""
    from climb.planner.sim.shooting import find_fixed_point
    m, p, sec, controls, o1 = orbit(name)
    o2 = find_fixed_point(m, sec.name, p, period=2, guesses=[o1.points[0]])
    a, b = (np.array(q) for q in o2.points)
    if np.max(np.abs(sec.diff(a, b))) < 1e-7:
        assert np.max(np.abs(sec.diff(a, o1.points[0]))) < 1e-7
        sq = np.sort_complex(np.asarray(o1.multipliers) ** 2)
        assert np.allclose(np.sort_complex(np.asarray(o2.multipliers)), sq, atol=1e-7)
        assert abs(o2.climb_per_leap - o1.climb_per_leap) < 1e-9
    else:
        from climb.planner.sim.poincare import poincare_map
        ra = poincare_map(m, sec, a, p)
        rb = poincare_map(m, sec, b, p)
        assert np.max(np.abs(sec.diff(ra.s, b))) < 1e-9 and np.max(np.abs(sec.diff(rb.s, a))) < 1e-9


@pytest.mark.parametrize("name", ["dsac", "parkourbot", "parkourbot2", "slip", "slip_default"])
def test_stability_classification(name):
    """stable <=> max |mu| < 1, and a perturbation evolves as the multipliers say."""
    from climb.planner.sim.poincare import poincare_map
    m, p, sec, controls, o = orbit(name)
    amax = float(np.max(np.abs(np.linalg.eigvals(np.asarray(o.monodromy)))))
    assert abs(o.max_abs_multiplier - amax) < 1e-12
    assert o.stable == (amax < 1.0)
    s = np.array(o.points[0], float)
    n = len(s)
    d0 = 1e-5 * np.ones(n) / math.sqrt(n)
    if m.name == "dsac":
        d0 = 1e-5 * np.array([1.0, -1.0, 0.5])
    s1 = s + d0
    k = 6 if o.stable else 2
    for _ in range(k):
        r = poincare_map(m, sec, s1, p, leaps=o.period, controls=controls)
        assert r.ok
        s1 = r.s
    d = sec.diff(s1, s)
    # linear prediction with the exact monodromy
    dl = np.linalg.matrix_power(np.asarray(o.monodromy), k) @ d0
    assert np.linalg.norm(d - dl) < 1e-3 * np.linalg.norm(d0) + 1e-3 * np.linalg.norm(dl)
    if o.stable:
        assert np.linalg.norm(d) < np.linalg.norm(d0)
    else:
        assert np.linalg.norm(d) > np.linalg.norm(d0)


# ======================================================================================
# 6. per-orbit quantities
# ======================================================================================
def _trapezoid_work(m, tr):
    W = 0.0
    for seg in tr.segments:
        f = m.functions.get(f"{seg.phase}_motor")
        if f is None or len(seg.t) < 2:
            continue
        pw = np.array([np.sum(_vec(f(x, seg.p)[1])) for x in seg.x])
        W += float(np.sum(0.5 * (pw[1:] + pw[:-1]) * np.diff(seg.t)))
    return W


def test_dsac_motor_work_equals_integral_of_power():
    """Orbit.work vs the trapezoid of tau*phi_dot (emitted <phase>_motor power) along the orbit:
    on planner's recorded samples (step time scale / 12: trapezoid error ~ (h/ts)^2/12, so
    5e-3), and on 4000 points a phase of the same trajectory (scipy dense output) to 1e-4;
    scipy's own work quadrature to 1e-8."""
    from climb.planner.sim.poincare import poincare_map
    m, p, sec, controls, o = orbit("dsac")
    res = poincare_map(m, sec, o.points[0], p, leaps=1, record=True)
    W_rec = _trapezoid_work(m, res.trajectory)
    ev, out, sols = RefSim(m).simulate(_vec(sec.to_state(o.points[0], p)), sec.phase, p, sec.guard, 1)
    W_ref = sum(e.work for e in ev)
    W_dense, t_prev = 0.0, 0.0
    for (phase, pp, sol), e in zip(sols, ev):
        t = np.linspace(t_prev, e.t, 4000)
        X = sol.sol(t)
        f = m.functions[f"{phase}_motor"]
        pw = np.array([np.sum(_vec(f(X[:len(e.x_minus), i], pp)[1])) for i in range(len(t))])
        W_dense += float(np.sum(0.5 * (pw[1:] + pw[:-1]) * np.diff(t)))
        t_prev = e.t
    print(f"DSAC work per period: orbit {o.work:.10g}, trapezoid on record {W_rec:.10g}, "
          f"dense trapezoid {W_dense:.10g}, scipy quadrature {W_ref:.10g}")
    assert o.work > 0
    assert abs(o.work - W_ref) < 1e-8 * abs(W_ref)
    assert abs(o.work - W_dense) < 1e-4 * abs(o.work), (o.work, W_dense)
    assert abs(o.work - W_rec) < 5e-3 * abs(o.work), (o.work, W_rec)
    assert abs(sum(e.work for e in o.trajectory.events) - o.work) < 1e-15 + 1e-12 * o.work


def test_dsac_energy_balance_over_a_period():
    """E(end) - E(start) = motor work - impact losses; losses from E before/after each reset."""
    m, p, sec, controls, o = orbit("dsac")
    tr = o.trajectory
    x0 = _vec(sec.to_state(o.points[0], p))
    E0 = float(m.functions[f"{sec.phase}_energy"](x0, p))
    last = tr.events[-1]
    E1 = float(m.functions[f"{last.next_phase}_energy"](last.x_plus, p))
    loss = 0.0
    for e in tr.events:
        Em = float(m.functions[f"{e.phase}_energy"](e.x_minus, p))
        Ep = float(m.functions[f"{e.next_phase}_energy"](e.x_plus, p))
        if e.guard == "impact":
            assert Ep <= Em
        else:
            assert abs(Ep - Em) < 1e-12 * max(1.0, abs(Em))
        loss += Em - Ep
    W = sum(e.work for e in tr.events)
    print(f"DSAC period: dE {E1 - E0:.6e} J, work {W:.6e} J, impact loss {loss:.6e} J")
    assert loss > 0
    assert abs((E1 - E0) - (W - loss)) < 1e-9 * max(abs(W), abs(loss))
    assert abs(o.energy_change - (E1 - E0)) < 1e-12 + 1e-9 * abs(E1 - E0)
    # the section point repeats, so the energy change is the potential energy of the climb
    mass = float(p[m.param_index("m1")] + p[m.param_index("m2")])
    assert abs((E1 - E0) - mass * float(p[m.param_index("g")]) * o.climb_per_leap) < 1e-9


@pytest.mark.parametrize("name", ["dsac", "parkourbot", "parkourbot2"])
def test_climb_per_leap_from_trajectory(name):
    """y of the recorded trajectory at consecutive section crossings (flight samples)."""
    m, p, sec, controls, o = orbit(name)
    tr = o.trajectory
    names = m.desc["phases"]["flight"]["state"]
    iy = names.index("y")
    ys = []
    if m.name == "dsac":
        # the section is at the start of a flight: first flight sample of each leap
        ys = [seg.x[0, iy] for seg in tr.segments if seg.phase == "flight"]
        last = tr.events[-1]
        ys.append(last.x_plus[iy])
    else:
        # touch-down ends the flight: last flight sample; the first point is the start state
        base = _vec(m.functions[f"{sec.phase}_base"](_vec(sec.to_state(o.points[0], o.params)), o.params))
        ys = [base[1]] + [seg.x[-1, iy] for seg in tr.segments if seg.phase == "flight"]
    climbs = np.diff(ys)
    assert len(climbs) == o.period
    assert np.allclose(climbs, o.leap_climbs, atol=1e-12), (climbs, o.leap_climbs)
    assert abs(o.climb_per_leap - float(np.mean(climbs))) < 1e-12
    print(f"{name}: climb per leap {o.climb_per_leap:.6g} m ({np.round(climbs, 6)})")


def test_flight_and_stance_times_from_events():
    for name in ("dsac", "parkourbot", "parkourbot2"):
        m, p, sec, controls, o = orbit(name)
        t_prev, fl, st = 0.0, 0.0, 0.0
        for e in o.trajectory.events:
            if e.phase == "flight":
                fl += e.t - t_prev
            else:
                st += e.t - t_prev
            t_prev = e.t
        assert abs(o.flight_time - fl / o.period) < 1e-12
        assert abs(o.stance_time - st / o.period) < 1e-12


# ======================================================================================
# 7. JSON of climb fixed-point
# ======================================================================================
KEYS = ["model", "period", "section", "state_names", "points", "multipliers", "max_abs_multiplier", "stable",
        "climb_per_leap", "flight_time", "stance_time", "work", "efficiency", "params"]


def test_cli_fixed_point_json():
    r = subprocess.run([PY, "-m", "climb.cli", "fixed-point", "dsac", "--set", "I1=1e-3", "--set", "omega=10",
                        "--json"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    dec = json.JSONDecoder()
    obj, end = dec.raw_decode(r.stdout.lstrip())
    assert r.stdout.lstrip()[end:].strip() == "", "stdout holds more than one JSON object"
    assert isinstance(obj, dict)
    for k in KEYS:
        assert k in obj, k
    assert obj["model"] == "dsac" and obj["period"] == 1 and obj["section"] == "release"
    assert obj["state_names"] == ["theta", "theta_dot", "tau"]
    assert len(obj["points"]) == 1 and len(obj["points"][0]) == 3
    assert np.allclose(obj["points"][0], DSAC_GUESS, atol=2e-4)
    mus = obj["multipliers"]
    assert len(mus) == 3 and all(len(z) == 2 for z in mus)
    amax = max(math.hypot(a, b) for a, b in mus)
    assert abs(obj["max_abs_multiplier"] - amax) < 1e-12
    assert obj["stable"] is True and abs(amax - 0.842) < 5e-3
    # complex multipliers come in conjugate pairs
    zs = [complex(a, b) for a, b in mus]
    assert np.allclose(np.sort_complex(np.array(zs)), np.sort_complex(np.conj(np.array(zs))))
    assert obj["params"]["I1"] == 1e-3 and obj["params"]["omega"] == 10.0
    assert obj["flight_time"] > 0 and obj["stance_time"] > 0 and obj["work"] > 0
    m, p, sec, controls, o = orbit("dsac")
    assert np.allclose(obj["points"][0], o.points[0], atol=1e-9)
    assert abs(obj["climb_per_leap"] - o.climb_per_leap) < 1e-10
    assert abs(obj["efficiency"] - o.energy_change / o.work) < 1e-9
