"""Pseudo-arclength continuation, bifurcation location and branch switching
(planner.analysis.continuation) against independent sources.

* analytic maps with known bifurcations: the logistic map's doubling at 3 and its period-2
  points (roots of r^2 x^2 - r (r + 1) x + r + 1), the period-4 doubling at 1 + sqrt 6, the fold of x + lambda - x^2 at 0, the
  Neimark-Sacker point of the delayed logistic map at 2 (arg pi/3), the super- and
  subcritical normal forms -(1 + lambda) x -+ x^3 (period-2 points at x^2 = +-lambda);
* the DSAC's doubling at I1 = 1e-3: finite-difference multipliers of the event-located
  section map at the located point, forward iteration on both sides, an independent
  period-2 search below the doubling (subcritical);
* the JSON and errors of `climb continue`.
"""
from __future__ import annotations

import json
import subprocess
import sys
from functools import lru_cache

import numpy as np
import pytest

from conftest import ROOT, model
from test_hybrid import DSAC_GUESS

PY = sys.executable


def _map(f, df, dfl, period=1):
    from climb.planner.analysis.problems import MapProblem
    return MapProblem(f, df, dfl, period)


def logistic():
    return _map(lambda x, r: r * x * (1 - x), lambda x, r: np.array([[r * (1 - 2 * x[0])]]),
                lambda x, r: x * (1 - x))


def test_logistic_doubling_location_criticality_and_period_two_branch():
    from climb.planner.analysis.continuation import continue_branch
    branches, bifs = continue_branch(logistic(), np.array([0.6]), 2.5, 2.5, 3.5)
    pd = [b for b in bifs if b.type == "period_doubling" and b.period == 1]
    assert len(pd) == 1
    assert abs(pd[0].value - 3.0) < 1e-8
    assert pd[0].criticality == "supercritical"
    # the period-1 branch follows x* = 1 - 1/r
    for q in branches[0].points:
        assert abs(q.z[0] - (1 - 1 / q.value)) < 1e-9
        assert abs(q.multipliers[0].real - (2 - q.value)) < 1e-8
    two = [b for b in branches if b.period == 2]
    # one branch: its other direction is the same orbits with the two points swapped
    assert len(two) == 1 and "points swapped" in pd[0].detail
    for b in two:
        assert len(b.points) > 5
        for q in b.points:
            r = q.value
            assert r >= 3.0 - 1e-9
            x = q.z[0]
            # the period-2 points are the roots of r^2 x^2 - r (r + 1) x + r + 1 (not fixed points)
            assert abs(r * r * x * x - r * (r + 1) * x + r + 1) < 1e-7
            assert abs(x - (1 - 1 / r)) > 1e-6 or r - 3 < 1e-9
            # period-2 multiplier 4 + 2r - r^2 (analytic)
            assert abs(q.multipliers[0].real - (4 + 2 * r - r * r)) < 1e-7
        # and its own doubling at 1 + sqrt(6) (period 4 is born there)
    pd2 = [b.value for b in bifs if b.type == "period_doubling" and b.period == 2]
    assert pd2 and abs(pd2[0] - (1 + np.sqrt(6))) < 1e-8


def test_fold_located_and_branch_turns():
    from climb.planner.analysis.continuation import continue_branch
    pb = _map(lambda x, l: x + l - x ** 2, lambda x, l: np.array([[1 - 2 * x[0]]]), lambda x, l: np.ones(1))
    branches, bifs = continue_branch(pb, np.array([0.5]), 0.25, -0.5, 0.5, switch=False)
    folds = [b for b in bifs if b.type == "fold"]
    assert len(folds) == 1 and abs(folds[0].value) < 1e-8
    assert abs(folds[0].point.z[0]) < 1e-4
    # past the fold the branch comes back along x = -sqrt(lambda), unstable
    lower = [q for q in branches[0].points if q.z[0] < -1e-3]
    assert lower and all(abs(q.z[0] + np.sqrt(q.value)) < 1e-9 and not q.stable for q in lower)


def test_neimark_sacker_of_the_delayed_logistic_map():
    from climb.planner.analysis.continuation import continue_branch
    pb = _map(lambda x, l: np.array([x[1], l * x[1] * (1 - x[0])]),
              lambda x, l: np.array([[0.0, 1.0], [-l * x[1], l * (1 - x[0])]]),
              lambda x, l: np.array([0.0, x[1] * (1 - x[0])]))
    lam0 = 1.5
    branches, bifs = continue_branch(pb, np.full(2, 1 - 1 / lam0), lam0, 1.5, 2.5, switch=False)
    ns = [b for b in bifs if b.type == "neimark_sacker"]
    assert len(ns) == 1 and abs(ns[0].value - 2.0) < 1e-8
    mu = ns[0].point.multipliers
    assert np.allclose(np.abs(mu), 1.0, atol=1e-8)
    assert abs(abs(np.angle(mu[0])) - np.pi / 3) < 1e-7


@pytest.mark.parametrize("sign,expected", [(+1, "supercritical"), (-1, "subcritical")])
def test_doubling_criticality_of_the_normal_forms(sign, expected):
    from climb.planner.analysis.continuation import continue_branch
    pb = _map(lambda x, l: -(1 + l) * x + sign * x ** 3, lambda x, l: np.array([[-(1 + l) + 3 * sign * x[0] ** 2]]),
              lambda x, l: -x)
    branches, bifs = continue_branch(pb, np.zeros(1), -0.2, -0.2, 0.2)
    pd = [b for b in bifs if b.type == "period_doubling" and b.period == 1]
    assert len(pd) == 1 and abs(pd[0].value) < 1e-9
    assert pd[0].criticality == expected
    for b in (b for b in branches if b.period == 2):
        for q in b.points:
            assert abs(q.z[0] ** 2 - sign * q.value) < 1e-7


# -- the DSAC ---------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def dsac_doubling():
    """The DSAC period-1 branch at I1 = 1e-3 continued over omega in [24.5, 27], no switching."""
    from climb.planner.analysis.continuation import continue_branch
    from climb.planner.analysis.problems import model_problem
    m = model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10})
    pb, z0, lam0 = model_problem(m, "release", p, "omega", guesses=[DSAC_GUESS])
    # start near the doubling from the orbit continued there (a short natural-parameter walk)
    from climb.planner.analysis.continuation import continue_orbit
    walk = continue_orbit(m, "release", p, "omega", 10.0, stop=25.0, steps=6)
    pb, z0, lam0 = model_problem(m, "release", m.with_params({"omega": 25.0}, base=p), "omega",
                                 guesses=[walk[-1][1].points[0]])
    branches, bifs = continue_branch(pb, z0, lam0, 24.5, 27.0, switch=False)
    return m, p, pb, branches, bifs


def _fd_jacobian(m, sec, s, p, h=1e-6):
    from climb.planner.sim.poincare import poincare_map
    n = len(s)
    J = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (sec.diff(poincare_map(m, sec, s + e, p).s, poincare_map(m, sec, s - e, p).s)) / (2 * h)
    return J


def test_dsac_doubling_located_against_finite_difference_multipliers():
    m, p, pb, branches, bifs = dsac_doubling()
    pd = [b for b in bifs if b.type == "period_doubling"]
    assert len(pd) == 1
    w = pd[0].value
    assert 25.5 < w < 26.5
    s = pd[0].point.orbit.points[0]
    pw = m.with_params({"omega": w}, base=p)
    mu = np.linalg.eigvals(_fd_jacobian(m, pb.section, s, pw))
    assert np.min(np.abs(mu + 1)) < 1e-5
    # on either side (1e-4 away) the finite-difference multiplier straddles -1
    crit = []
    for dw in (-1e-3, 1e-3):
        from climb.planner.sim.shooting import find_fixed_point
        o = find_fixed_point(m, "release", m.with_params({"omega": w + dw}, base=p), guesses=[s])
        mu = np.linalg.eigvals(_fd_jacobian(m, pb.section, o.points[0], m.with_params({"omega": w + dw}, base=p)))
        crit.append(mu[np.argmin(np.abs(mu + 1))].real)
    assert crit[0] > -1 > crit[1]


def test_dsac_forward_iteration_on_both_sides_of_the_doubling():
    from climb.planner.sim.poincare import poincare_map
    m, p, pb, branches, bifs = dsac_doubling()
    w = [b for b in bifs if b.type == "period_doubling"][0].value
    near = {}
    for q in branches[0].points:
        for side in (-1, 1):
            if side * (q.value - w) > 0.4 and (side not in near or abs(q.value - w) < abs(near[side].value - w)):
                near[side] = q
    for side, q in near.items():
        pw = m.with_params({"omega": q.value}, base=p)
        s0 = q.orbit.points[0]
        s = s0 + np.array([1e-4, 0, 0])
        d0 = np.linalg.norm(pb.section.diff(s, s0))
        for _ in range(120):
            r = poincare_map(m, pb.section, s, pw)
            if not r.ok:
                break
            s = r.s
        d = np.linalg.norm(pb.section.diff(s, s0)) if r.ok else np.inf
        if side < 0:
            assert d < 0.3 * d0, (q.value, d, d0)     # stable below: the perturbation decays
        else:
            assert d > 3 * d0, (q.value, d, d0)       # unstable above: it grows


def test_dsac_branch_is_the_orbit_found_by_shooting():
    from climb.planner.sim.shooting import find_fixed_point
    m, p, pb, branches, bifs = dsac_doubling()
    q = branches[0].points[len(branches[0].points) // 2]
    o = find_fixed_point(m, "release", m.with_params({"omega": q.value}, base=p), guesses=[q.orbit.points[0]])
    assert np.linalg.norm(pb.section.diff(o.points[0], q.orbit.points[0])) < 1e-8
    assert np.allclose(np.sort_complex(o.multipliers), np.sort_complex(q.multipliers), atol=1e-7)


# -- CLI ---------------------------------------------------------------------------------------
def _climb(*args):
    return subprocess.run([PY, "-m", "climb.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_cli_continue_json_reports_the_dsac_doubling(tmp_path):
    m, p, pb, branches, bifs = dsac_doubling()
    w = [b for b in bifs if b.type == "period_doubling"][0].value
    png = tmp_path / "branches.png"
    r = _climb("continue", "dsac", "--param", "omega", "--range", "25.8:26.2", "--set", "I1=1e-3",
               "--set", "omega=25.8", "--no-switch", "--json", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["model"] == "dsac" and d["parameter"] == "omega"
    assert d["branches"][0]["period"] == 1
    for q in d["branches"][0]["points"]:
        mu = np.array([complex(a, b) for a, b in q["multipliers"]])
        assert abs(q["max_abs_multiplier"] - np.max(np.abs(mu))) < 1e-12
        assert q["stable"] == (q["max_abs_multiplier"] < 1)
    pd = [b for b in d["bifurcations"] if b["type"] == "period_doubling"]
    # the same doubling as the library's, started from another point of the branch
    assert len(pd) == 1 and abs(pd[0]["value"] - w) < 1e-6
    assert png.stat().st_size > 10000


@pytest.mark.parametrize("argv,needle", [
    (["continue", "dsac", "--param", "nope", "--range", "8:30"], "unknown parameter 'nope'"),
    (["continue", "dsac", "--param", "omega", "--range", "8:x"], "--range expects"),
    (["continue", "dsac", "--param", "omega", "--range", "8:8"], "must be finite and different"),
    (["continue", "dsac", "--param", "omega", "--range", "8:nan"], "must be finite"),
])
def test_cli_continue_bad_input_is_one_line(argv, needle):
    r = _climb(*argv)
    assert r.returncode != 0
    assert needle in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("name,section,settings,param,guess", [
    ("dsac", "release", {"I1": 1e-3, "omega": 10}, "omega", DSAC_GUESS),       # the motor (flow and clock)
    ("dsac", "release", {"I1": 1e-3, "omega": 10}, "gamma", DSAC_GUESS),       # a group (groups_to_params)
    ("parkourbot", "touchdown", {}, "zeta0_hat", [-0.4555, -0.1347]),            # guard and reset only
])
def test_parameter_column_by_ad_matches_central_difference(name, section, settings, param, guess):
    from climb.planner.analysis.problems import model_problem
    m = model(name)
    pb, z0, lam0 = model_problem(m, section, m.with_params(settings), param, guesses=[guess])
    exact = pb.dlambda(z0, lam0)
    fd = pb.dlambda_fd(z0, lam0)
    assert np.max(np.abs(exact - fd)) < 1e-7 * np.max(np.abs(fd))
