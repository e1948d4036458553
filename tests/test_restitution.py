"""Frictional impacts by Routh's rule with Poisson's restitution (issue 16 item 1; modelgen.impact_law).

Independent sources: a numerical integration of Darboux-Keller's impulse process (scipy's
solve_ivp of dv/dP_n with the slip's sign switch as an event) for random Delassus matrices and
approach velocities, and for DSAC flight states where the slip stops during the impact (the
generated reset against the process in generalized coordinates); the energy balance of the
impulse (it never adds kinetic energy); a ball bouncing on a floor (tests/specs/ball.toml): apex
heights e^(2n) h and the impact times of the geometric series whose limit is the Zeno time
sqrt(2h/g)(1+e)/(1-e).
"""
from __future__ import annotations

import io
import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from climb.modelgen import impact_law as law

SYMS = sp.symbols("a b c vn vt im e s", real=True)
LAWS = {br: (sp.lambdify(SYMS, law.conditions(br, *SYMS), "numpy"), sp.lambdify(SYMS, law.impulse(br, *SYMS), "numpy"))
        for br in law.BRANCHES}


def process(G, v0, mu, e):
    """(P_n, P_t), the modes passed: the impulse process integrated numerically, independent
    variable P_n, state (v_n, v_t, P_t); the slip's stop and the end of compression are events."""
    a, b, c = G[0, 0], G[0, 1], G[1, 1]
    vn, vt, pn, pt = v0[0], v0[1], 0.0, 0.0
    s, mode, p_c, modes = np.sign(vt), "slide", None, ["slide"]
    while True:
        r = -s * mu if mode == "slide" else -b / c

        def vt_zero(_P, y):
            return y[1]
        vt_zero.terminal, vt_zero.direction = True, -s

        def vn_zero(_P, y):
            return y[0]
        vn_zero.terminal, vn_zero.direction = True, 1

        def end(P, _y):
            return P - (1 + e) * p_c if p_c is not None else -1.0
        end.terminal = True
        # (an event function already at zero where a segment starts would fire there again)
        events = [vn_zero if p_c is None else end, end] + ([vt_zero] if mode == "slide" and s != 0 else [])
        sol = solve_ivp(lambda _P, _y: [a + b * r, b + c * r, r], (pn, pn + 1e4), [vn, vt, pt], events=events,
                        rtol=1e-12, atol=1e-14)
        i = min((k for k, te in enumerate(sol.t_events) if len(te)), key=lambda k: sol.t_events[k][0])
        pn, (vn, vt, pt) = sol.t_events[i][0], sol.y_events[i][0]
        if i == 0 and p_c is None:
            p_c = pn
            if e == 0:
                return (pn, pt), modes
        elif i in (0, 1):
            return (pn, pt), modes
        else:
            vt = 0.0
            if abs(b / c) <= mu:
                mode = "stick"
            else:
                s = -s
            modes.append("stick" if mode == "stick" else "reverse")


def closed_form(G, v0, mu, e):
    """The one branch whose conditions hold, and its impulse."""
    hits = []
    for br in law.BRANCHES:
        cond, imp = LAWS[br]
        args = (G[0, 0], G[0, 1], G[1, 1], v0[0], v0[1], 1 / mu, e, np.sign(v0[1]))
        if np.all(np.asarray(cond(*args), float) > 0):
            hits.append((br, np.asarray(imp(*args), float)))
    assert len(hits) == 1, hits
    return hits[0]


def test_routh_closed_form_matches_the_integrated_impulse_process_and_never_adds_energy():
    rng = np.random.default_rng(16)
    seen = set()
    for _ in range(400):
        R = rng.normal(size=(2, 2))
        G = R @ R.T + 0.05 * np.eye(2)
        v0 = np.array([-abs(rng.normal()), rng.normal()])
        mu, e = rng.uniform(0.05, 2.0), (0.0 if rng.random() < 0.4 else rng.uniform(0, 1))
        branch, P = closed_form(G, v0, mu, e)
        ref, modes = process(G, v0, mu, e)
        seen.add((branch, tuple(modes)))
        assert np.max(np.abs(P - ref)) <= 1e-9 * max(1.0, abs(ref[0]))
        # kinetic energy change of the impulse: P . v- + P^T G P / 2 (Poisson's law: never > 0)
        assert P @ v0 + 0.5 * P @ G @ P <= 1e-12
        vn_plus = (v0 + G @ P)[0]
        assert vn_plus == pytest.approx(0.0, abs=1e-12) if e == 0 else vn_plus >= -1e-12
    branches = {b for b, _ in seen}
    assert branches == set(law.BRANCHES)      # every outcome met, each against the integration
    assert {m for _, m in seen} >= {("slide",), ("slide", "stick"), ("slide", "reverse")}


def test_poisson_restitution_without_friction_is_newtons_for_a_point_mass():
    """G diagonal (a point mass): the slip does not couple to the normal, both laws give v_n+ = -e v_n-."""
    G = np.diag([2.0, 2.0])
    for e in (0.0, 0.3, 0.9):
        _b, P = closed_form(G, np.array([-1.5, 0.7]), 0.2, e)
        assert (np.array([-1.5, 0.7]) + G @ P)[0] == pytest.approx(1.5 * e, abs=1e-14)


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    from climb.modelgen.emit import write_spec
    from climb.planner.sim.model import load_model
    from conftest import ROOT
    out = tmp_path_factory.mktemp("ball")
    write_spec(ROOT / "tests" / "specs" / "ball.toml", out, log=io.StringIO())
    return load_model(out / "ball")


def test_ball_bounces_apex_heights_and_zeno_time(ball):
    from climb.planner.sim.hybrid import Simulator
    g, e, h, v_min = 9.81, 0.6, 1.0, 0.3
    p = ball.with_params({"g": g, "e": e, "mu": 0.5, "v_min": v_min})
    tr = Simulator(ball).simulate(np.array([0.0, h, 0.0, 0.0]), "flight", p, stop_guard="apex", stops=40)
    landings = [ev for ev in tr.events if ball.family(ev.guard) == "land"]
    apexes = [ev for ev in tr.events if ball.family(ev.guard) == "apex"]
    v0 = math.sqrt(2 * g * h)
    n_bounces = sum(1 for k in range(40) if e ** k * v0 > v_min)   # bounce while the approach speed > v_min
    assert len(landings) == n_bounces + 1 and landings[-1].next_phase == "rest"
    assert all("bounces" in ev.guard for ev in landings[:-1])
    t0 = math.sqrt(2 * h / g)
    zeno = t0 * (1 + e) / (1 - e)
    for k, ev in enumerate(landings):
        # t_k = t0 + 2 t0 (e + ... + e^k): the partial sums of the series whose limit is the Zeno time
        assert ev.t == pytest.approx(t0 + 2 * t0 * e * (1 - e ** k) / (1 - e), abs=1e-9)
        assert zeno - ev.t == pytest.approx(2 * t0 * e ** (k + 1) / (1 - e), abs=1e-9)
    assert len(apexes) == n_bounces
    for k, ev in enumerate(apexes, start=1):
        assert ev.x_minus[1] == pytest.approx(e ** (2 * k) * h, abs=1e-9)


def dsac_process(m, x, p, mu):
    """The DSAC's impact at the far wall integrated in generalized velocities (tip (x, y) is a
    coordinate: A = [I 0]; n = (-1, 0), t = (0, 1) before the mirror flip), then the flip."""
    M = np.asarray(m.f("flight_mass_matrix")(x, p), float)
    A = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    n, t = np.array([-1.0, 0]), np.array([0, 1.0])
    Minv_At = np.linalg.solve(M, A.T)
    G2 = A @ Minv_At
    G = np.array([[n @ G2 @ n, n @ G2 @ t], [t @ G2 @ n, t @ G2 @ t]])
    v0 = np.array([n @ x[3:5], t @ x[3:5]])
    (pn, pt), modes = process(G, v0, mu, 0.0)
    qd = x[3:6] + Minv_At @ (n * pn + t * pt)
    flipped = np.array([-x[0], x[1], -x[2], -qd[0], qd[1], -qd[2], x[6] + math.pi])
    return flipped, modes, G


def test_dsac_impacts_whose_slip_stops_stick_or_reverse_as_the_integrated_process():
    from climb.planner.sim.model import load_model
    m = load_model("dsac")
    rng = np.random.default_rng(3)
    found = {}
    for _ in range(400):
        x = np.array([0.045, 0.0, rng.uniform(-1, 1), rng.uniform(0.05, 1), rng.uniform(-0.3, 0.3),
                      rng.uniform(-5, 5), rng.uniform(0, 2 * math.pi)])
        p0 = m.with_params({"I1": 1e-3, "omega": 10.0})
        G = dsac_process(m, x, p0, 1.0)[2]
        ratio = abs(G[0, 1] / G[1, 1])
        for kind, mu in (("stick", 1.3 * ratio), ("reverse", 0.7 * ratio)):
            p = m.with_params({"I1": 1e-3, "omega": 10.0, "mu_wall": mu})
            ref, modes, _G = dsac_process(m, x, p, mu)
            if len(modes) < 2:
                continue            # the slip lasted: not the case tested here
            s = "pos" if x[4] > 0 else "neg"
            guard = "impact" if kind == "stick" else f"impact_slip_{s}_reverses"
            enabled = [g for g in m.desc["guards"] if m.family(g) == "impact" and m.desc["guards"][g]["phase"] == "flight"
                       and np.all(np.asarray(m.f(f"guard_{g}_enabled")(x, p), float).ravel() > 0)]
            assert enabled == [guard] and modes[-1] == kind
            got = np.asarray(m.f(f"reset_{guard}")(x, p), float).ravel()
            assert np.max(np.abs(got - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref)))
            found[kind] = found.get(kind, 0) + 1
    assert found.get("stick", 0) >= 5 and found.get("reverse", 0) >= 5
