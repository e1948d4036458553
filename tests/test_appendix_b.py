"""The DSAC's derived equations against Appendix B of the thesis and against sympy.physics.mechanics' own Lagrange's method (independent derivations)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from conftest import cross2, derived, dsac_p, ev, evm, motor, random_state, rng

PI = math.pi


# -- DSAC symbolic equations vs Appendix B ------------------------------------------------
def _num(expr, vals):
    return float(sp.sympify(expr).xreplace({s: vals[s.name] for s in sp.sympify(expr).free_symbols}))


def _dsac_random_values(r):
    v = {"m1": r.uniform(0.1, 1), "m2": r.uniform(0.1, 1), "l1": r.uniform(0.05, 0.2),
         "b1": r.uniform(0.02, 0.2), "b2": r.uniform(0.02, 0.2), "I1": r.uniform(0, 1e-3),
         "I2": r.uniform(0, 1e-3), "g": r.uniform(0.5, 10), "d_wall": 0.05, "A": 0.8, "omega": 15.0,
         "x": r.normal(), "y": r.normal(), "theta": r.uniform(-PI, PI), "phi": r.uniform(-PI, PI),
         "x_dot": r.normal(), "y_dot": r.normal(), "theta_dot": r.normal(), "phi_dot": r.normal(),
         "phi_ddot": r.normal(), "tau": r.uniform(0, 2 * PI)}
    return v


def appendix_b(v):
    """Thesis B.8/B.9 as printed, plus the entries corrected where the print is wrong."""
    c, s = math.cos, math.sin
    m1, m2, l1, b1, b2, I1, I2, g = (v[k] for k in ("m1", "m2", "l1", "b1", "b2", "I1", "I2", "g"))
    th, ph, thd, phd, phdd = v["theta"], v["phi"], v["theta_dot"], v["phi_dot"], v["phi_ddot"]
    out = {
        "M11": m1 + m2, "M22": m1 + m2,
        # printed 'M13 = M31 + (...)': the '+' is a typo for '='
        "M13": (b1 * m1 + l1 * m2) * c(th) - b2 * m2 * c(th + ph),
        "M23": (b1 * m1 + l1 * m2) * s(th) - b2 * m2 * s(th + ph),
        "M33": I1 + I2 + b1 ** 2 * m1 + (b2 ** 2 + l1 ** 2) * m2 - 2 * b2 * l1 * m2 * c(ph),
        "h3": (g * (b1 * m1 + l1 * m2) * s(th) - g * b2 * m2 * s(th + ph) + I2 * phdd
               + b2 * m2 * (l1 * s(ph) * (2 * thd + phd) * phd + (b2 - l1 * c(ph)) * phdd)),
        # printed h1 has sin(theta - phi); the derivative of M13 gives sin(theta + phi)
        "h1_printed": (-b1 * m1 * s(th) * thd ** 2 + m2 * (-l1 * s(th) * thd ** 2 + b2 * s(th - ph) * (thd + phd) ** 2
                                                          - b2 * c(th + ph) * phdd)),
        "h1": (-b1 * m1 * s(th) * thd ** 2 + m2 * (-l1 * s(th) * thd ** 2 + b2 * s(th + ph) * (thd + phd) ** 2
                                                  - b2 * c(th + ph) * phdd)),
        # printed h2 has +b2 sin(theta+phi) phi_ddot; d/dt of -b2 m2 sin(theta+phi) phi_dot gives minus
        "h2_printed": (g * (m1 + m2) + b1 * m1 * c(th) * thd ** 2
                       + m2 * (l1 * c(th) * thd ** 2 - b2 * c(th + ph) * (thd + phd) ** 2 + b2 * s(th + ph) * phdd)),
        "h2": (g * (m1 + m2) + b1 * m1 * c(th) * thd ** 2
               + m2 * (l1 * c(th) * thd ** 2 - b2 * c(th + ph) * (thd + phd) ** 2 - b2 * s(th + ph) * phdd)),
        # B.1 corrected: l1 (not b1) to the hinge and cos (not sin) in the y component
        "r2": (v["x"] + l1 * s(th) - b2 * s(th + ph), v["y"] - l1 * c(th) + b2 * c(th + ph)),
        "r2_printed": (v["x"] + b1 * s(th) - b2 * s(th + ph), v["y"] - b1 * s(th) + b2 * s(th + ph)),
        "r1": (v["x"] + b1 * s(th), v["y"] - b1 * c(th)),
        "V": g * (-(b1 * m1 + l1 * m2) * c(th) + b2 * m2 * c(th + ph) + (m1 + m2) * v["y"]),  # B.4
    }
    return out


@pytest.mark.parametrize("phase", ["flight", "stance"])
def test_dsac_equations_match_appendix_b(phase):
    ph = derived("dsac")[0][phase]
    r = rng(9)
    for _ in range(25):
        v = _dsac_random_values(r)
        b = appendix_b(v)
        M = [[_num(ph.M[i, j], v) for j in range(3)] for i in range(3)]
        h = [_num(ph.h[i], v) for i in range(3)]
        tol = dict(rel=1e-12, abs=1e-12)
        assert M[0][0] == pytest.approx(b["M11"], **tol) and M[1][1] == pytest.approx(b["M22"], **tol)
        assert M[0][1] == 0 and M[1][0] == 0
        assert M[0][2] == pytest.approx(b["M13"], **tol) and M[2][0] == pytest.approx(b["M13"], **tol)
        assert M[1][2] == pytest.approx(b["M23"], **tol) and M[2][1] == pytest.approx(b["M23"], **tol)
        assert M[2][2] == pytest.approx(b["M33"], **tol)
        assert h[2] == pytest.approx(b["h3"], **tol)  # also B.13, the stance row
        assert h[0] == pytest.approx(b["h1"], **tol)
        assert h[1] == pytest.approx(b["h2"], **tol)
        body = ph.bodies[1]["r"]
        assert _num(body[0], v) == pytest.approx(b["r2"][0], **tol)
        assert _num(body[1], v) == pytest.approx(b["r2"][1], **tol)
        assert _num(ph.bodies[0]["r"][0], v) == pytest.approx(b["r1"][0], **tol)
        assert _num(ph.bodies[0]["r"][1], v) == pytest.approx(b["r1"][1], **tol)
        assert _num(ph.V, v) == pytest.approx(b["V"], **tol)


def test_appendix_b_misprints_are_misprints():
    """The printed h1, h2 and r_m2 differ from the corrected forms used above (so the test
    above does not pass by accident of a degenerate point)."""
    r = rng(10)
    v = _dsac_random_values(r)
    b = appendix_b(v)
    assert abs(b["h1"] - b["h1_printed"]) > 1e-6
    assert abs(b["h2"] - b["h2_printed"]) > 1e-6
    assert abs(b["r2"][1] - b["r2_printed"][1]) > 1e-6


def test_dsac_emitted_mass_matrix_and_bias_match_appendix_b(dsac):
    """The same comparison on the emitted CasADi functions, with the prescribed motion
    phi = A sin(tau) substituted."""
    p = dsac_p(dsac, I2=3e-5)
    r = rng(11)
    for _ in range(20):
        x = random_state(dsac, "flight", r)
        phi, phid, phidd = motor(dsac, x, p)
        v = dict(zip(dsac.param_names, p))
        v.update(theta=x[2], phi=phi, theta_dot=x[5], phi_dot=phid, phi_ddot=phidd, x=x[0], y=x[1])
        b = appendix_b(v)
        M = evm(dsac.functions["flight_mass_matrix"], x, p)
        h = ev(dsac.functions["flight_bias"], x, p)
        expect_M = np.array([[b["M11"], 0, b["M13"]], [0, b["M22"], b["M23"]], [b["M13"], b["M23"], b["M33"]]])
        assert np.allclose(M, expect_M, rtol=1e-12, atol=1e-15)
        assert np.allclose(h, [b["h1"], b["h2"], b["h3"]], rtol=1e-11, atol=1e-13)


def test_dsac_flight_matches_sympy_lagranges_method():
    """A second derivation: sympy.physics.mechanics.LagrangesMethod on the Lagrangian B.3/B.4
    (with corrected B.1 kinematics), phi a prescribed dynamicsymbol, q = (x, y, theta)."""
    from sympy.physics.mechanics import LagrangesMethod, dynamicsymbols
    t = dynamicsymbols._t
    x, y, th, phi = dynamicsymbols("x y theta phi")
    m1, m2, l1, b1, b2, I1, I2, g = sp.symbols("m1 m2 l1 b1 b2 I1 I2 g", real=True)
    r1 = sp.Matrix([x + b1 * sp.sin(th), y - b1 * sp.cos(th)])
    r2 = sp.Matrix([x + l1 * sp.sin(th) - b2 * sp.sin(th + phi), y - l1 * sp.cos(th) + b2 * sp.cos(th + phi)])
    v1, v2 = r1.diff(t), r2.diff(t)
    T = (m1 * v1.dot(v1) + m2 * v2.dot(v2) + I1 * th.diff(t) ** 2 + I2 * (th.diff(t) + phi.diff(t)) ** 2) / 2
    V = g * (m1 * r1[1] + m2 * r2[1])
    lm = LagrangesMethod(T - V, [x, y, th])
    lm.form_lagranges_equations()
    M_lm, h_lm = lm.mass_matrix, -lm.forcing
    to_plain = {}
    for q, nm in ((x, "x"), (y, "y"), (th, "theta"), (phi, "phi")):
        to_plain[q.diff(t, 2)] = sp.Symbol(nm + "_ddot", real=True)
        to_plain[q.diff(t)] = sp.Symbol(nm + "_dot", real=True)
    plain = lambda e: e.subs(to_plain).subs({x: sp.Symbol("x", real=True), y: sp.Symbol("y", real=True),
                                            th: sp.Symbol("theta", real=True), phi: sp.Symbol("phi", real=True)})
    M_lm, h_lm = M_lm.applyfunc(plain), h_lm.applyfunc(plain)
    ph = derived("dsac")[0]["flight"]
    r = rng(12)
    for _ in range(10):
        v = _dsac_random_values(r)
        for i in range(3):
            assert _num(h_lm[i], v) == pytest.approx(_num(ph.h[i], v), rel=1e-11, abs=1e-12)
            for j in range(3):
                assert _num(M_lm[i, j], v) == pytest.approx(_num(ph.M[i, j], v), rel=1e-12, abs=1e-14)


def test_dsac_motor_torque_symbolic_is_prescribed_row():
    """PhaseModel.torque: with the flight accelerations of the same Lagrangian, the torque
    equals Eq 3.21 written by hand about the hinge (no contact terms in flight)."""
    ph = derived("dsac")[0]["flight"]
    r = rng(13)
    for _ in range(5):
        v = _dsac_random_values(r)
        M = np.array([[_num(ph.M[i, j], v) for j in range(3)] for i in range(3)])
        h = np.array([_num(ph.h[i], v) for i in range(3)])
        qdd = np.linalg.solve(M, -h)
        v.update(x_ddot=qdd[0], y_ddot=qdd[1], theta_ddot=qdd[2])
        tq = _num(ph.torque["phi"], v)
        c, s = math.cos, math.sin
        th, phi, thd, phd, phdd = v["theta"], v["phi"], v["theta_dot"], v["phi_dot"], v["phi_ddot"]
        w = thd + phd
        rG = np.array([-v["b2"] * s(th + phi), v["b2"] * c(th + phi)])  # hinge -> body CoM
        # a_G2 = a_tip + a_hinge/tip + a_G2/hinge
        a_h = np.array([qdd[0], qdd[1]]) + v["l1"] * np.array([c(th) * qdd[2] - s(th) * thd ** 2,
                                                                s(th) * qdd[2] + c(th) * thd ** 2])
        a_G = a_h + v["b2"] * np.array([-c(th + phi) * (qdd[2] + phdd) + s(th + phi) * w ** 2,
                                        -s(th + phi) * (qdd[2] + phdd) - c(th + phi) * w ** 2])
        tau = v["m2"] * cross2(rG, a_G) + v["I2"] * (qdd[2] + phdd) - cross2(rG, np.array([0, -v["m2"] * v["g"]]))
        assert tq == pytest.approx(tau, rel=1e-10, abs=1e-12)
