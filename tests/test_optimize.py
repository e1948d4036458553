"""Optimal design and control (issue 17): the multiple-shooting NLP, its stability conditions,
derivatives, verification and command line, each against an independent method."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy import optimize as sopt

from conftest import run_cli_cases

MAIN = dict(vary=["A=0.3:1.2", "omega=8:30"], constraints=["max_abs_multiplier<=0.9"], settings={"I1": 1e-3})


@pytest.fixture(scope="module")
def main_problem():
    """The issue's DSAC problem solved once: (problem, optimizer, result)."""
    from climb.planner.optimize.solve import Optimizer, Problem, optimize
    pb = Problem("dsac", "climb_rate", 1, **MAIN)
    opt = Optimizer(pb)
    return pb, opt, optimize(None, None, problem=pb, optimizer=opt)


# -- stability conditions -------------------------------------------------------------------------
def test_schur_cohn_conditions_agree_with_numpy_eigenvalues():
    """Random matrices of size 1..5 and radii: all conditions > 0 exactly when numpy's
    eigenvalues lie inside the radius; the characteristic polynomial is numpy's; CasADi
    evaluates the same numbers."""
    from climb.planner.optimize.stability import (characteristic_polynomial, spectral_radius_below,
                                                  spectral_radius_conditions)
    rng = np.random.default_rng(1)
    agree = inside = 0
    for _ in range(4000):
        n = int(rng.integers(1, 6))
        M = rng.normal(size=(n, n)) * rng.uniform(0.1, 1.0)
        rho = rng.uniform(0.3, 1.5)
        r = np.max(np.abs(np.linalg.eigvals(M)))
        if abs(r - rho) < 1e-6:
            continue
        assert np.allclose(characteristic_polynomial(M), np.poly(M), atol=1e-12)
        ok = spectral_radius_below(M, rho)
        agree += ok == (r < rho)
        inside += ok
    assert agree >= 3990 and 1000 < inside < 3000
    X = ca.SX.sym("X", 3, 3)
    F = ca.Function("c", [X], [ca.vertcat(*spectral_radius_conditions(X, 0.9))])
    M = rng.normal(size=(3, 3))
    assert np.allclose(np.asarray(F(M)).ravel(), spectral_radius_conditions(M, 0.9), rtol=1e-12)


def test_jury_conditions_refuse_the_degenerate_point_the_bare_recursion_admits():
    """z (z + 0.6)(z + 1/0.6): every Schur-Cohn level is >= 0 (the second vanishes and the third
    with it), the root -1/0.6 lies outside; Jury's (-1)^n p(-1) is negative there."""
    from climb.planner.optimize.stability import jury_conditions, schur_cohn_conditions
    c = np.poly([0.0, -0.6, -1 / 0.6])
    assert min(schur_cohn_conditions(list(c))) >= -1e-12
    assert min(jury_conditions(list(c))) < -0.1


# -- the NLP against shooting ----------------------------------------------------------------------
def test_design_is_with_params():
    """Parameters and groups varied together give Model.with_params's parameter vector."""
    from climb.planner.optimize.transcription import Design
    from climb.planner.sim.model import load_model
    m = load_model("dsac")
    base = m.with_params({"I1": 1e-3})
    d = Design(m, base, ["A", "gamma", "omega"])
    for th in ([0.7, 0.9, 12.0], [1.1, 0.6, 27.0]):
        want = m.with_params(dict(zip(["A", "gamma", "omega"], th)), base=base)
        assert np.allclose(d.params(th), want, rtol=1e-14, atol=1e-15)
        assert np.allclose(d.values(want), th, rtol=1e-14)


def test_nlp_gait_is_the_shooting_gait(main_problem):
    """At the NLP's optimum parameters, find_fixed_point (the planner's own flows and events,
    started from the default guesses, not the NLP's point) finds the same gait: section point,
    multipliers and climb per leap to tight tolerance."""
    from climb.planner.sim.shooting import find_fixed_point
    pb, opt, res = main_problem
    rec = max((r for r in opt.solves if r["res"]["success"]), key=lambda r: r["objective"])
    theta, s, T, rest = rec["nlp"].unpack(rec["res"]["z"])
    p = pb.design.params(theta)
    orbit = find_fixed_point(pb.model, "release", p)
    assert np.max(np.abs(orbit.points[0] - s)) < 1e-8
    mu_nlp = np.sort_complex(np.linalg.eigvals(np.asarray(rest[0])))
    mu = np.sort_complex(orbit.multipliers)
    assert np.max(np.abs(mu_nlp - mu)) < 1e-7
    climb_nlp = float(rest[1 + list(rec["nlp"].expr).index("climb_per_leap")])
    assert abs(climb_nlp - orbit.climb_per_leap) < 1e-9 * abs(orbit.climb_per_leap)
    assert np.allclose(T, [d for _ph, d in orbit.durations], rtol=1e-8)


def test_main_optimum_is_verified_and_binds_stability(main_problem):
    """The optimum: stability binds (one multiplier at -0.9: the period-doubling side), the
    box does not; verified by shooting, 50 simulated leaps and the independent re-integration."""
    _pb, _opt, res = main_problem
    g = res["gait"]
    assert res["objective"]["value"] == pytest.approx(g["climb_rate"])
    assert 0.08 < g["climb_rate"] < 0.1
    assert 0.9 - 1e-5 < g["max_abs_multiplier"] <= 0.9 + 1e-9
    active = {a["quantity"]: a for a in res["active_constraints"]}
    assert "max_abs_multiplier" in active and active["max_abs_multiplier"]["objective_per_unit"] > 0
    assert not any(a["kind"] == "box" for a in res["active_constraints"])
    v = res["verification"]
    assert v["simulation"] == {"leaps": 50, "outcome": "completed", "max_distance_to_orbit": v["simulation"]["max_distance_to_orbit"]}
    assert v["simulation"]["max_distance_to_orbit"] < 1e-8
    assert g["accuracy"]["verified"] and g["accuracy"]["error_over_tolerance"] <= 1


def test_stability_boundary_by_root_finding(main_problem):
    """A second method for the same optimum along omega at the optimum's A: the climb rate grows
    with omega, so the best stable gait is where max|multiplier| reaches 0.9, found by brentq on
    the exact multipliers of find_fixed_point; the NLP's rate is that rate."""
    from climb.planner.sim.shooting import find_fixed_point
    pb, _opt, res = main_problem
    A = res["optimum"]["A"]
    m = pb.model

    def orbit(w):
        return find_fixed_point(m, "release", m.with_params({"A": A, "omega": w}, base=pb.base))
    w = sopt.brentq(lambda w: orbit(w).max_abs_multiplier - 0.9, 23.0, 26.5, xtol=1e-10)
    o = orbit(w)
    rate = o.climb_per_leap / (o.flight_time + o.stance_time)
    assert w == pytest.approx(res["optimum"]["omega"], rel=1e-5)
    assert res["objective"]["value"] == pytest.approx(rate, rel=1e-5)


def test_multiplier_is_the_objectives_gain_per_unit(main_problem):
    """The reported gain d(climb rate)/d(bound) against a central difference of re-solved optima."""
    pb, opt, res = main_problem
    rec = max((r for r in opt.solves if r["res"]["success"]), key=lambda r: r["objective"])
    gain = next(a for a in res["active_constraints"] if a["quantity"] == "max_abs_multiplier")["objective_per_unit"]
    h = 2e-3
    vals = []
    for b in (0.9 - h, 0.9 + h):
        r = rec["nlp"].solve([b], rec["res"]["z"], rec["res"]["lam_g"], rec["res"]["lam_x"])
        assert r["success"]
        vals.append(rec["nlp"].objective_value(r))
    assert gain == pytest.approx((vals[1] - vals[0]) / (2 * h), rel=2e-2)


def test_nlp_derivatives_against_finite_differences():
    """CasADi's exact Jacobian of the constraints (continuity, guards, periodicity and the
    Schur-Cohn rows of the monodromy) and the objective's gradient against central differences."""
    from climb.planner.optimize.solve import Optimizer, Problem
    from climb.planner.optimize.starts import find_starts
    pb = Problem("dsac", "climb_rate", 1, vary=["A=0.6:1.0", "omega=15:22"], constraints=["max_abs_multiplier<=0.9"],
                 settings={"I1": 1e-3})
    starts, _n = find_starts(pb.model, pb.section, pb.design, pb.lo, pb.hi, 1, pb.theta0, samples=0)
    nlp = Optimizer(pb).nlp(starts[0][0])
    z0 = nlp.start_vector(starts[0][0])
    G = ca.Function("G", [nlp.w, nlp.P], [nlp.g, nlp.f])
    J = ca.Function("J", [nlp.w, nlp.P], [ca.jacobian(nlp.g, nlp.w), ca.gradient(nlp.f, nlp.w)])
    Jg, gf = (np.asarray(v) for v in J(z0, [0.9]))
    rng = np.random.default_rng(0)
    for _ in range(4):
        d = rng.normal(size=len(z0))
        h = 1e-6
        gp, fp = (np.asarray(v).ravel() for v in G(z0 + h * d, [0.9]))
        gm, fm = (np.asarray(v).ravel() for v in G(z0 - h * d, [0.9]))
        fd = (gp - gm) / (2 * h)
        assert np.allclose(Jg @ d, fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))
        assert float(gf.ravel() @ d) == pytest.approx(float(fp[0] - fm[0]) / (2 * h), rel=1e-5)


# -- command line ------------------------------------------------------------------------------------
def test_cli_bad_input_is_one_line_with_the_valid_names():
    base = ["optimize", "dsac", "--vary", "A=0.3:1.2"]
    cases = {
        "objective": base + ["--maximize", "speed"],
        "parameter": ["optimize", "dsac", "--maximize", "climb_rate", "--vary", "Q=0:1"],
        "range": ["optimize", "dsac", "--maximize", "climb_rate", "--vary", "A=1.2:0.3"],
        "range_text": ["optimize", "dsac", "--maximize", "climb_rate", "--vary", "A=0.3-1.2"],
        "constraint": base + ["--maximize", "climb_rate", "--constraint", "max_abs_multiplier<0.9"],
        "quantity": base + ["--maximize", "climb_rate", "--constraint", "wobble<=1"],
        "sense": base + ["--maximize", "max_abs_multiplier"],
        "motor": base + ["--maximize", "climb_rate", "--motor", "fourier:2"],
        "admissible": ["optimize", "dsac", "--maximize", "climb_rate", "--vary", "A=0.3:4"],
    }
    out = run_cli_cases(cases)
    for key, (rc, stdout, stderr) in out.items():
        assert rc == 2, (key, rc, stderr)
        assert stdout == "" and len(stderr.strip().splitlines()) == 1, (key, stderr)
    assert "valid: climb_rate, climb_per_leap" in out["objective"][2]
    assert "valid: m1, m2, l1" in out["parameter"][2] and "gamma" in out["parameter"][2]
    assert "LO must be below HI" in out["range"][2] and "expects LO:HI" in out["range_text"][2]
    assert "QUANTITY<=VALUE" in out["constraint"][2] and "valid: climb_rate" in out["quantity"][2]
    assert "only be minimised" in out["sense"][2] and "dsac_fourier" in out["motor"][2]
    assert "admissible range" in out["admissible"][2]


def test_cli_infeasible_box_exits_3_with_a_reason():
    """A climb rate no DSAC gait in the box reaches: exit 3, the reason, and --json's error object."""
    import json
    out = run_cli_cases({"x": ["optimize", "dsac", "--maximize", "climb_rate", "--vary", "omega=14:16",
                               "--constraint", "climb_rate>=1", "--set", "I1=1e-3", "--starts", "1", "--json"]})
    rc, stdout, stderr = out["x"]
    assert rc == 3, stderr
    assert "no gait of dsac in the box (omega in [14, 16]) satisfies climb_rate >= 1" in stderr
    assert json.loads(stdout)["error"].startswith("no gait of dsac")


# -- the Fourier motor model and the sampled quantities ---------------------------------------------
def test_dsac_fourier_is_dsac_without_harmonics_and_its_motor_is_the_series():
    """dsac_fourier with a3 = b3 = a5 = b5 = 0 has dsac's orbit (two derivations, one answer); with
    harmonics, motor_voltage equals max |tau/tau_stall + phi_dot/omega_noload| with phi_dot from
    the kinematics (body minus leg angular velocity), not from the Fourier formula."""
    from climb.planner.optimize.quantities import orbit_quantities
    from climb.planner.sim.model import load_model
    from climb.planner.sim.shooting import find_fixed_point
    set_ = {"I1": 1e-3, "A": 0.9, "omega": 24.0}
    a, b = (find_fixed_point(m, "release", m.with_params(set_)) for m in (load_model("dsac"), load_model("dsac_fourier")))
    assert np.max(np.abs(a.points[0] - b.points[0])) < 1e-12
    assert np.max(np.abs(np.sort_complex(a.multipliers) - np.sort_complex(b.multipliers))) < 1e-10
    m = load_model("dsac_fourier")
    p = m.with_params(dict(set_, A=0.85, a3=-0.03, b3=0.02, a5=0.01))
    o = find_fixed_point(m, "release", p)
    q = orbit_quantities(m, o)
    worst = 0.0
    ts, w0 = p[m.param_index("tau_stall")], p[m.param_index("omega_noload")]
    for seg in o.trajectory.segments:
        for x in seg.x:
            kin = np.asarray(m.f(f"{seg.phase}_kinematics")(x, p)).ravel()
            tq = float(m.f(f"{seg.phase}_motor")(x, p)[0])
            worst = max(worst, abs(tq / ts + (kin[11] - kin[5]) / w0))
    assert q["motor_voltage"] == pytest.approx(worst, rel=1e-12)
    # the take-off clearance: the bodies' centres of mass against the wall x = -d_wall
    d = p[m.param_index("d_wall")]
    flight = [x for seg in o.trajectory.segments if seg.phase == "flight" for x in seg.x]
    kin = np.array([np.asarray(m.f("flight_kinematics")(x, p)).ravel() for x in flight])
    assert q["takeoff_clearance"] == pytest.approx(min(kin[:, 0].min(), kin[:, 6].min()) + d, rel=1e-12)


def test_fourier_profile_beats_the_sinusoid_from_its_optimum():
    """The Fourier family contains the sinusoid: started at the sinusoid's optimum (harmonics 0),
    the fourier:2 NLP cannot end below it; under the same DC motor both hold motor_voltage <= 1."""
    from climb.planner.optimize.solve import optimize
    kw = dict(vary=["A=0.6:1.1", "omega=18:28"], constraints=["max_abs_multiplier<=0.9"], settings={"I1": 1e-3},
              starts=0)
    sin = optimize("dsac_fourier", "climb_rate", 1, motor="sinusoid", **kw)
    four = optimize("dsac_fourier", "climb_rate", 1, motor="fourier:2",
                    **dict(kw, settings=dict(kw["settings"], **sin["optimum"])))
    for r in (sin, four):
        assert r["gait"]["motor_voltage"] <= 1 + 1e-3
        assert any(a["quantity"] == "motor_voltage" for a in r["active_constraints"])
    assert four["objective"]["value"] > sin["objective"]["value"] * (1 + 1e-3)
    assert set(four["optimum"]) == {"A", "omega", "a3", "b3"}


def test_parkourbot_box_bounds_bind_with_their_gains():
    """ParkourBot, d = 0.5167 m: the steepest leg angle and the most retracted leg of the box climb
    furthest (both box bounds bind); each reported gain against re-solves with the bound moved."""
    from climb.planner.optimize.solve import Optimizer, Problem, optimize
    pb = Problem("parkourbot", "climb_per_leap", 1, ["psi0=0.2:0.65", "zeta0_hat=0.8:0.95"],
                 ["max_abs_multiplier<=0.9"], settings={"d": 0.5167})
    opt = Optimizer(pb)
    res = optimize(None, None, problem=pb, optimizer=opt, starts=2)
    box = {a["quantity"]: a for a in res["active_constraints"] if a["kind"] == "box"}
    assert set(box) == {"psi0", "zeta0_hat"} and box["psi0"]["op"] == "<=" and box["zeta0_hat"]["op"] == ">="
    rec = max((r for r in opt.solves if r["res"]["success"]), key=lambda r: r["objective"])
    nlp = rec["nlp"]
    for i, name in enumerate(pb.names):
        h = 1e-3 * (pb.hi[i] - pb.lo[i])
        vals = []
        for sgn in (-1, 1):
            lb, ub = nlp.lbw.copy(), nlp.ubw.copy()
            (ub if box[name]["op"] == "<=" else lb)[i] += sgn * h / nlp.wscale[i]
            keep = nlp.lbw, nlp.ubw
            nlp.lbw, nlp.ubw = lb, ub
            r = nlp.solve(rec["bounds"], rec["res"]["z"], rec["res"]["lam_g"], rec["res"]["lam_x"])
            nlp.lbw, nlp.ubw = keep
            vals.append(nlp.objective_value(r))
        assert box[name]["objective_per_unit"] == pytest.approx((vals[1] - vals[0]) / (2 * h), rel=2e-2)


def test_pareto_front_trades_one_quantity_for_the_other():
    """ParkourBot at d = 0.5167 m (Sec 6.4): climb per leap against max |multiplier|; every point verified, the
    front monotone (more climb costs stability), the epsilon bound binding at the inner points."""
    from climb.planner.optimize.pareto import pareto_front
    d = pareto_front("parkourbot", "climb_per_leap", "max_abs_multiplier", points=4,
                     vary=["psi0=0.2:0.65", "zeta0_hat=0.8:0.95"], settings={"d": 0.5167}, starts=2)
    pts = sorted(d["points"], key=lambda q: q["max_abs_multiplier"])
    assert len(pts) == 4 and all(q["verified"] for q in pts)
    climb = [q["climb_per_leap"] for q in pts]
    assert all(b > a for a, b in zip(climb, climb[1:]))
    for q in d["points"]:
        if q["epsilon"] is not None:
            assert q["max_abs_multiplier"] == pytest.approx(q["epsilon"], rel=1e-4)
