"""Two-parameter continuation of bifurcations (planner.analysis.bifurcation) against independent sources.

* the doubling curve of x -> r x (1 - x) + mu, known in closed form: x = (1 + r) / 2r,
  mu = x - r x (1 - x); its crossing of r = 3.2 located against the formula;
* the DSAC's doubling curve in (omega, A) at I1 = 1e-3: a point of the curve against a
  one-parameter continuation in omega at that A (a different computation: a located sign
  change of the test function along an orbit branch).
"""
from __future__ import annotations

import numpy as np

from conftest import model


def _shifted_logistic(mu):
    from climb.planner.analysis.problems import MapProblem
    return MapProblem(lambda x, r: r * x * (1 - x) + mu, lambda x, r: np.array([[r * (1 - 2 * x[0])]]),
                      lambda x, r: x * (1 - x))


def test_doubling_curve_of_the_shifted_logistic_map():
    from climb.planner.analysis.bifurcation import continue_curve, crossing
    from climb.planner.analysis.continuation import continue_branch
    _b, bifs = continue_branch(_shifted_logistic(0.0), np.array([0.6]), 2.5, 2.5, 3.3, switch=False)
    (pd,) = [b for b in bifs if b.type == "period_doubling"]
    holder = {}

    def at(mu):
        holder["pb"] = _shifted_logistic(mu)
        return holder["pb"]
    curve, cont = continue_curve(_shifted_logistic(0.0), pd, "mu", -0.05, 0.05, mu0=0.0, at=at, ds_max=0.01)
    assert len(curve.points) > 5
    for q in curve.points:
        r = q.z[-1]
        x = (1 + r) / (2 * r)
        assert abs(q.value - (x - r * x * (1 - x))) < 1e-8
        assert abs(q.z[0] - x) < 1e-7
    r = 3.02
    x = (1 + r) / (2 * r)
    mu, lam = crossing(curve, cont, r)
    assert abs(lam - r) < 1e-9 and abs(mu - (x - r * x * (1 - x))) < 1e-8


def test_dsac_doubling_curve_in_omega_and_amplitude_matches_one_parameter_location():
    from climb.planner.analysis.bifurcation import continue_curve
    from climb.planner.analysis.continuation import continue_branch
    from climb.planner.analysis.problems import model_problem
    m = model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 25.5})
    pb, z0, lam0 = model_problem(m, "release", p, "omega", guesses=[[0.4339, -4.71, 3.50]])
    _b, bifs = continue_branch(pb, z0, lam0, 25.5, 26.5, switch=False)
    (pd,) = [b for b in bifs if b.type == "period_doubling"]
    curve, _cont = continue_curve(pb, pd, "A", 0.8, 0.81, ds_max=0.2, max_points=4)
    q = max(curve.points, key=lambda q: q.value)
    assert q.value > 0.8 + 1e-3
    # the same point by one-parameter continuation at that amplitude
    pa = m.with_params({"A": q.value}, base=p)
    pb2, z2, l2 = model_problem(m, "release", m.with_params({"omega": q.z[-1] - 0.3}, base=pa), "omega",
                                guesses=[q.orbit.points[0]])
    _b2, bifs2 = continue_branch(pb2, z2, l2, q.z[-1] - 0.3, q.z[-1] + 0.3, switch=False)
    (pd2,) = [b for b in bifs2 if b.type == "period_doubling"]
    assert abs(pd2.value - q.z[-1]) < 1e-6


def test_cli_two_parameter_continuation_json():
    import json
    import subprocess
    import sys

    from conftest import ROOT
    r = subprocess.run([sys.executable, "-m", "climb.cli", "continue", "dsac", "--param", "omega", "--range", "25.8:26.2",
                        "--set", "I1=1e-3", "--set", "omega=25.8", "--param2", "A", "--range2", "0.8:0.806",
                        "--at", "26.05", "--json"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    (c,) = d["curves"]
    assert c["type"] == "period_doubling" and c["parameters"] == ["omega", "A"]
    pts = sorted(c["points"], key=lambda q: q["A"])
    assert pts[0]["A"] <= 0.8 + 1e-9 and pts[-1]["A"] >= 0.806 - 1e-3
    # the crossing at omega = 26.05 lies between the curve's points that bracket it
    (x,) = c["crossings"]
    lo = max((q for q in pts if q["omega"] <= 26.05), key=lambda q: q["omega"])
    hi = min((q for q in pts if q["omega"] >= 26.05), key=lambda q: q["omega"])
    assert min(lo["A"], hi["A"]) - 1e-12 <= x["A"] <= max(lo["A"], hi["A"]) + 1e-12
    # every curve point is a doubling: a multiplier at -1
    for q in pts:
        mu = [complex(a, b) for a, b in q["multipliers"]]
        assert min(abs(m + 1) for m in mu) < 1e-6
