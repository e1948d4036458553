"""Restitution at the DSAC's walls (issue 16 item 1; docs/friction.md "Bounces at the DSAC's walls").

With e_wall > 0 the tip bounces off the far wall, comes back to it (the guard's `after_bounce`
impact: plastic, sliding or another bounce) and sticks once an approach is slower than v_bounce.

Independent sources: scipy's DOP853 map with its own event location (planner.sim.accuracy); the
compiled engine with ten times smaller steps; central finite differences of the map against the
exact monodromy (saltation through every bounce); Darboux-Keller's impulse process integrated by
solve_ivp (tests/test_restitution.process) at every impact of the orbit; the plastic limit e -> 0.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from conftest import model
from test_restitution import process

GAIT = {"I1": 1e-3, "omega": 10.0}
# the release sections' starts: (theta, theta_dot, tau) with the no-slip pin, (theta, theta_dot,
# y_dot, tau) at mu_wall = 0.8
GUESS = {"release": [0.4708, -2.4174, 3.4994], "release_sliding": [0.47, -2.4, 0.0, 3.5]}


@lru_cache(maxsize=None)
def _orbit(e, mu=math.inf):
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point
    m = model("dsac")
    p = m.with_params(dict(GAIT, e_wall=e, mu_wall=mu))
    sname = "release" if mu == math.inf else "release_sliding"
    return m, p, Section(m, sname), find_fixed_point(m, sname, p, guesses=[GUESS[sname]])


def test_the_bounce_gait_is_the_same_by_three_integrations_and_with_smaller_steps():
    from climb.planner.sim.accuracy import reference_map
    from climb.planner.sim.contact_modes import is_bounce
    from climb.planner.sim.engine import step_sizes
    from climb.planner.sim.poincare import poincare_map
    from climb.planner.sim.shooting import find_fixed_point
    m, p, sec, o = _orbit(0.1)
    s = np.asarray(o.points[0]) + np.array([2e-3, -1e-2, 1e-3])
    a = poincare_map(m, sec, s, p, leaps=3, engine="compiled", record=True)
    b = poincare_map(m, sec, s, p, leaps=3, engine="casadi")
    c, outcome, names = reference_map(m, sec, s, p, leaps=3)
    assert a.ok and b.ok and outcome == "completed"
    events = [e.guard for e in a.trajectory.events]
    assert events == names
    # every leap bounces off the far wall and returns to it (both bounced phases are visited)
    assert sum(is_bounce(m, g) for g in events) >= 6
    assert {"flight_bounced", "flight_rebounced"} <= {e.phase for e in a.trajectory.events}
    assert any(g.startswith("return_impact") and not is_bounce(m, g) for g in events)
    assert np.allclose(a.s, b.s, rtol=0, atol=1e-9)
    assert np.allclose(a.s, c, rtol=0, atol=1e-7)
    with step_sizes(first_step=1 / 120, max_step=1 / 120):
        fine = find_fixed_point(m, "release", p, guesses=[GUESS["release"]])
    assert np.max(np.abs(np.asarray(fine.points[0]) - np.asarray(o.points[0]))) < 1e-7
    assert np.max(np.abs(np.sort_complex(np.asarray(fine.multipliers)) -
                         np.sort_complex(np.asarray(o.multipliers)))) < 1e-7


def test_the_bounce_gaits_monodromy_is_the_maps_finite_difference():
    """The saltation matrices of every bounce and return in the exact monodromy: central
    differences of the compiled map (h = 1e-6 of each coordinate's scale) agree to 1e-5."""
    from climb.planner.sim.poincare import monodromy, poincare_map
    m, p, sec, o = _orbit(0.1)
    s0 = np.asarray(o.points[0], float)
    r = poincare_map(m, sec, s0, p, record=True)
    M = np.asarray(monodromy(m, sec, r.trajectory, s0, p), float)
    scale = np.array([1.0, 10.0, 1.0])
    J = np.zeros((3, 3))
    for k in range(3):
        h = 1e-6 * scale[k]
        dp, dm = s0.copy(), s0.copy()
        dp[k] += h
        dm[k] -= h
        rp, rm = poincare_map(m, sec, dp, p), poincare_map(m, sec, dm, p)
        assert rp.ok and rm.ok
        J[:, k] = (np.asarray(rp.s) - np.asarray(rm.s)) / (2 * h)
    assert np.max(np.abs(J - M) / (1.0 + np.abs(M))) < 1e-5
    assert o.stable and 0.8 < o.max_abs_multiplier < 0.9


def _impact_process(m, x, p, mu, e, far):
    """x+ of an impact by the integrated impulse process (tip (x, y) is a coordinate: A = [I 0]).
    far: the far wall (n = (-1, 0), then the mirror flip); else the take-off wall (n = (1, 0))."""
    M = np.asarray(m.f("flight_mass_matrix")(x, p), float)
    Minv_At = np.linalg.solve(M, np.eye(3)[:, :2])
    G2 = Minv_At[:2, :]
    n = np.array([-1.0, 0.0]) if far else np.array([1.0, 0.0])
    t = np.array([-n[1], n[0]])
    G = np.array([[n @ G2 @ n, n @ G2 @ t], [t @ G2 @ n, t @ G2 @ t]])
    v0 = np.array([n @ x[3:5], t @ x[3:5]])
    (pn, pt), _modes = process(G, v0, mu, e)
    qd = x[3:6] + Minv_At @ (n * pn + t * pt)
    y = np.r_[x[:3], qd, x[6]]
    if far:
        y = np.array([-y[0], y[1], -y[2], -y[3], y[4], -y[5], y[6] + math.pi])
    return y, v0, M


@pytest.mark.parametrize("e", [0.05, 0.1])
def test_every_impact_of_the_bounce_gait_is_the_integrated_impulse_process(e):
    """Each impact of the orbit (the far wall's, each return): its reset equals Darboux-Keller's
    process with Poisson's e integrated by solve_ivp (to 1e-8), it never adds kinetic energy, it
    bounced exactly when its approach was faster than v_bounce, and the orbit's mode sequence
    names one bounce for each such impact."""
    from climb.planner.sim.contact_modes import is_bounce
    from climb.planner.sim.poincare import poincare_map
    from climb.planner.sim.shooting import orbit_to_dict
    m, p, sec, o = _orbit(e, 0.8)
    v_bounce = float(p[m.param_index("v_bounce")])
    r = poincare_map(m, sec, np.asarray(o.points[0]), p, record=True, engine="casadi")
    checked = fast = 0
    for ev in r.trajectory.events:
        fam = m.family(ev.guard)
        if fam not in ("impact", "return_impact"):
            continue
        x = np.asarray(ev.x_minus, float).ravel()[:7]
        far = m.desc["resets"][ev.guard]["flip"] is not None      # the far wall's impact flips the frame
        v_n = -x[3] if far else x[3]                                 # the tip's normal velocity (< 0: approach)
        y, v0, M = _impact_process(m, x, p, 0.8, e if -v_n > v_bounce else 0.0, far)
        got = np.asarray(ev.x_plus, float).ravel()[:7]
        got[6] += 2 * math.pi * round((y[6] - got[6]) / (2 * math.pi))       # the motor phase mod 2 pi
        assert np.max(np.abs(got - y)) <= 1e-8 * max(1.0, np.max(np.abs(y))), ev.guard
        # the generated reset's velocities (unflipped) against the approach's: no energy gained
        qd = got[3:6] * (np.array([-1.0, 1.0, -1.0]) if far else 1.0)
        assert 0.5 * qd @ M @ qd <= 0.5 * x[3:6] @ M @ x[3:6] + 1e-12
        assert is_bounce(m, ev.guard) == (-v_n > v_bounce)
        fast += -v_n > v_bounce
        checked += 1
    assert checked >= 3 and fast >= 2
    assert orbit_to_dict(m, o)["contact_modes"].count("bounce") == fast


def test_the_bounce_gait_tends_to_the_plastic_gait_as_e_wall_goes_to_zero():
    """e_wall = 0 is the thesis's plastic impact; the gait moves continuously with e_wall (its
    distance from the plastic gait shrinks with e, and e = 1e-6, a bounce of under a micrometre a
    second, is the plastic gait to 1e-10)."""
    base = np.asarray(_orbit(0.0, 0.8)[3].points[0])
    dist = [np.max(np.abs(np.asarray(_orbit(e, 0.8)[3].points[0]) - base)) for e in (0.1, 0.05, 0.01, 1e-6)]
    assert dist[0] > dist[1] > dist[2] > dist[3] and dist[3] < 1e-10


def test_continuation_from_the_plastic_end_of_e_walls_range_finds_the_bounce_border():
    """`climb continue --param e_wall --range 0:0.3` starts on the edge of e_wall's range [0, 1]
    (the parameter derivative is one-sided there) and finds the border collision at e_wall = 0
    itself: the first impact approaches at about 0.5 m/s > v_bounce, so at any e_wall > 0 it bounces
    and the event sequence changes."""
    import json
    import subprocess
    import sys
    m, p, sec, o = _orbit(0.0)
    from climb.planner.sim.poincare import poincare_map
    r = poincare_map(m, sec, np.asarray(o.points[0]), p, record=True)
    [imp] = [e for e in r.trajectory.events if m.family(e.guard) == "impact"]
    assert np.asarray(imp.x_minus, float).ravel()[3] > 0.1 > 0.01 == float(p[m.param_index("v_bounce")])
    out = subprocess.run([sys.executable, "-m", "climb.cli", "continue", "dsac", "--param", "e_wall", "--range", "0:0.3",
                          "--set", "I1=1e-3", "--set", "omega=10", "--json"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0 and "Warning" not in out.stderr, out.stderr
    [bc] = json.loads(out.stdout)["bifurcations"]
    assert bc["type"] == "border_collision" and bc["value"] == 0.0
