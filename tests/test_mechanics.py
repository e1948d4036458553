"""Mechanics of the derived models, checked against independent sources: the thesis's
printed equations (App B, Eq 3.5, 3.21, 4.5), conservation laws, a second derivation
(sympy.physics.mechanics.LagrangesMethod), finite differences and scipy integrations.

Thesis sign (Eq 2.5): M qdd + h = -A^T lambda, the wall force on the robot is -lambda.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from conftest import (angular_momentum, body_kinematics, cross2, dsac_masses, dsac_p, ev, evm,
                      integrate, model, motor, params, random_state, rng, spec)

PI = math.pi


PHASES = [("dsac", "flight"), ("dsac", "stance"), ("parkourbot", "flight"), ("parkourbot", "stance"),
          ("slip_hopper", "flight"), ("slip_hopper", "stance"), ("dtar", "rotation")]


@pytest.mark.parametrize("name,phase", PHASES)
def test_mass_matrix_symmetric_positive_definite(name, phase):
    m = model(name)
    p = m.default_params()
    r = rng(1)
    for _ in range(50):
        x = random_state(m, phase, r)
        M = evm(m.functions[f"{phase}_mass_matrix"], x, p)
        assert np.allclose(M, M.T, rtol=0, atol=1e-14 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name,phase", PHASES)
def test_mass_matrix_is_kinetic_energy_of_body_kinematics(name, phase):
    """qd^T M qd = sum m |J qd|^2 + I (Jw qd)^2 with J qd = v(qd) - v(0) from <phase>_kinematics."""
    m = model(name)
    p = m.default_params()
    n = m.desc["phases"][phase]["n_coordinates"]
    s = spec(name)  # masses and inertias as the spec writes them
    env = dict(zip(m.param_names, p))
    mass = [float(sp.sympify(b.mass).subs({sp.Symbol(k, real=True): v for k, v in env.items()})) for b in s.bodies]
    inert = [float(sp.sympify(b.inertia).subs({sp.Symbol(k, real=True): v for k, v in env.items()})) for b in s.bodies]
    r = rng(2)
    for _ in range(20):
        x = random_state(m, phase, r)
        x0 = x.copy()
        x0[n:2 * n] = 0.0
        k1, k0 = body_kinematics(m, phase, x, p), body_kinematics(m, phase, x0, p)
        two_T = sum(mm * np.dot(a["v"] - b["v"], a["v"] - b["v"]) + ii * (a["omega"] - b["omega"]) ** 2
                    for a, b, mm, ii in zip(k1, k0, mass, inert))
        qd = x[n:2 * n]
        M = evm(m.functions[f"{phase}_mass_matrix"], x, p)
        assert qd @ M @ qd == pytest.approx(two_T, rel=1e-11)


def centre_of_mass(kin, masses):
    r = sum(mm * b["r"] for b, mm in zip(kin, masses)) / masses.sum()
    v = sum(mm * b["v"] for b, mm in zip(kin, masses)) / masses.sum()
    return r, v


def h_about_com(kin, masses, inertias):
    rG, vG = centre_of_mass(kin, masses)
    return sum(cross2(b["r"] - rG, mm * (b["v"] - vG)) + ii * b["omega"] for b, mm, ii in zip(kin, masses, inertias))


FLIGHT0 = np.array([-0.045, 0.0, 0.35, 0.3, 0.4, -1.5, 0.7])


@pytest.mark.parametrize("A", [0.0, 0.8])
def test_dsac_flight_energy_and_momenta(dsac, A):
    """Flight: linear momentum changes by gravity alone, H about the CoM is constant (the motor
    torque is internal, so also with the motor moving); with the motor held (A = 0) the energy
    is conserved to 1e-9 of the kinetic energy."""
    p = dsac_p(dsac, A=A, I2=2e-5)
    masses, inertias = dsac_masses(dsac, p)
    g = p[dsac.param_index("g")]
    ts = np.linspace(0, 0.6, 7)
    sol = integrate(dsac, "flight_rhs", FLIGHT0, p, ts[-1], t_eval=ts)
    E = [ev(dsac.functions["flight_energy"], sol.y[:, i], p)[0] for i in range(len(ts))]
    kin = [body_kinematics(dsac, "flight", sol.y[:, i], p) for i in range(len(ts))]
    H = [h_about_com(k, masses, inertias) for k in kin]
    V = [centre_of_mass(k, masses)[1] for k in kin]
    T0 = 0.5 * sum(mm * b["v"] @ b["v"] + ii * b["omega"] ** 2 for b, mm, ii in zip(kin[0], masses, inertias))
    for i, t in enumerate(ts):
        assert H[i] == pytest.approx(H[0], rel=1e-9, abs=1e-12)
        assert V[i][0] == pytest.approx(V[0][0], rel=1e-9, abs=1e-12)
        assert V[i][1] == pytest.approx(V[0][1] - g * t, rel=1e-9, abs=1e-12)
        if A == 0.0:
            assert abs(E[i] - E[0]) < 1e-9 * T0
    assert abs(H[0]) > 1e-4  # the test is not about a zero momentum


@pytest.mark.parametrize("name,phase,kw", [
    ("parkourbot", "flight", {}),
    ("parkourbot", "stance", {"c_zeta": 0.0, "c_psi": 0.0, "c_t": 0.0}),
    ("slip_hopper", "flight", {}),
    ("slip_hopper", "stance", {}),
])
def test_conservative_phases_conserve_energy(name, phase, kw):
    m = model(name)
    p = params(m, **kw)
    st = m.desc["phases"][phase]["state"]
    P = dict(zip(m.param_names, p))
    if phase == "flight":
        x0 = np.array([0.0, 0.5, 1.0, 2.0])
    else:  # compressed leg, swinging
        x0 = np.array([0.9 * P["l0"], 1.0, -0.2, 0.5, -0.2, 0.1])
        assert st[:4] == ["zeta", "psi", "zeta_dot", "psi_dot"]
    ts = np.linspace(0, 0.3 if name == "parkourbot" else 0.1, 6)
    sol = integrate(m, f"{phase}_rhs", x0, p, ts[-1], t_eval=ts)
    E = [ev(m.functions[f"{phase}_energy"], sol.y[:, i], p)[0] for i in range(len(ts))]
    scale = P["m"] * P["g"] * P["l0"]
    assert max(abs(e - E[0]) for e in E) < 1e-9 * scale
    # the flow really moved
    assert np.abs(sol.y[:, -1] - x0).max() > 1e-2


def test_parkourbot_stance_energy_decreases_at_damper_rate(parkourbot):
    """dE/dt = -(c_zeta zeta_dot^2 + c_psi psi_dot^2): the dampers' Rayleigh dissipation, 2D."""
    m = parkourbot
    p = params(m, c_zeta=1.3, c_psi=0.02, c_t=0.0)   # the torque-damper reading
    P = dict(zip(m.param_names, p))
    x0 = np.array([0.8 * P["l0"], 0.6, 0.3, -0.8, -0.27, 0.0])
    ts = np.linspace(0, 0.15, 6)
    diss = lambda x: np.array([-(P["c_zeta"] * x[2] ** 2 + P["c_psi"] * x[3] ** 2)])
    sol = integrate(m, "stance_rhs", x0, p, ts[-1], t_eval=ts, extra=diss)
    E = np.array([ev(m.functions["stance_energy"], sol.y[:6, i], p)[0] for i in range(len(ts))])
    W = sol.y[6]
    assert W[-1] < -1e-3 * abs(E[0])  # a real loss
    assert np.allclose(E - E[0], W, rtol=0, atol=1e-9 * abs(E[0]))


def test_parkourbot_leg_force_and_newton(parkourbot):
    """Massless leg: the wall force on the robot (-lambda) is the leg force on the body,
    spring - axial damper along the leg and -c_psi psi_dot / zeta across it; and the body
    obeys m a = -lambda - m g j (a from the polar flow, mapped by stance_base)."""
    m = parkourbot
    p = params(m, c_zeta=1.1, c_psi=0.05, c_t=0.0)   # the torque-damper reading
    P = dict(zip(m.param_names, p))
    r = rng(3)
    X = ca.SX.sym("x", 6)
    base = m.functions["stance_base"](X, p)
    acc = ca.Function("acc", [X], [ca.jtimes(base[2:4], X, m.functions["stance_rhs"](X, p))])
    for _ in range(10):
        x = random_state(m, "stance", r)
        zeta, psi, zd, psid = x[:4]
        er, ep = np.array([math.cos(psi), math.sin(psi)]), np.array([-math.sin(psi), math.cos(psi)])
        F = (P["k"] * (P["l0"] - zeta) - P["c_zeta"] * zd) * er - P["c_psi"] * psid / zeta * ep
        lam, lam_nt = ev(m.functions["stance_contact_force"], x, p)
        assert np.allclose(-lam, F, rtol=1e-12, atol=1e-12 * np.abs(F).max())
        assert np.allclose(lam_nt, lam, rtol=1e-14, atol=0)  # normal (1, 0): n = x, t = y
        a = ev(acc, x)
        assert np.allclose(P["m"] * a, -lam - np.array([0, P["m"] * P["g"]]), rtol=1e-10,
                           atol=1e-10 * np.abs(F).max())


def test_slip_stance_newton_and_contact(slip):
    m = slip
    p = m.default_params()
    P = dict(zip(m.param_names, p))
    X = ca.SX.sym("x", 6)
    base = m.functions["stance_base"](X, p)
    acc = ca.Function("acc", [X], [ca.jtimes(base[2:4], X, m.functions["stance_rhs"](X, p))])
    r = rng(4)
    for _ in range(10):
        x = random_state(m, "stance", r)
        zeta, psi = x[:2]
        F = P["k"] * (P["l0"] - zeta) * np.array([-math.cos(psi), math.sin(psi)])  # foot -> body
        lam, lam_nt = ev(m.functions["stance_contact_force"], x, p)
        assert np.allclose(-lam, F, rtol=1e-12, atol=1e-9)
        assert lam_nt[0] == pytest.approx(lam[1], rel=1e-14)  # normal (0, 1)
        assert np.allclose(P["m"] * ev(acc, x), F - [0, P["m"] * P["g"]], rtol=1e-10, atol=1e-8)


# -- DSAC stance: multipliers and motor work ---------------------------------------------
STANCE0 = np.array([-0.045, 0.0, 0.3, 0.0, 0.0, 0.5, 1.0])
A_TIP = np.array([[1.0, 0, 0], [0, 1.0, 0]])  # Eq 3.3: P = (x, y)


def test_dsac_hanging_at_rest_wall_carries_the_weight(dsac):
    """theta = 0, motor held: an equilibrium; the wall force -lambda is the weight, upwards."""
    p = dsac_p(dsac, A=0.0)
    x = np.array([-0.045, 0.2, 0.0, 0, 0, 0, 0.3])
    lam, lam_nt = ev(dsac.functions["stance_contact_force"], x, p)
    W = (p[0] + p[1]) * p[dsac.param_index("g")]
    assert np.allclose(lam, [0.0, -W], atol=1e-14)
    assert np.allclose(ev(dsac.functions["stance_rhs"], x, p)[3:6], 0.0, atol=1e-14)
    assert ev(dsac.functions["guard_release"], x, p)[0] == pytest.approx(lam_nt[0], abs=1e-15)


def test_dsac_contact_force_is_eq_2_6(dsac):
    """lambda = (A M^-1 A^T)^-1 (Adot qd - A M^-1 h) with A = [I2 0], Adot = 0."""
    r = rng(5)
    p = dsac.default_params()
    for _ in range(20):
        x = random_state(dsac, "stance", r)
        x[3:5] = 0.0
        M = evm(dsac.functions["stance_mass_matrix"], x, p)
        h = ev(dsac.functions["stance_bias"], x, p)
        Mi = np.linalg.inv(M)
        lam26 = np.linalg.solve(A_TIP @ Mi @ A_TIP.T, -A_TIP @ Mi @ h)
        lam, lam_nt = ev(dsac.functions["stance_contact_force"], x, p)
        assert np.allclose(lam, lam26, rtol=1e-10, atol=1e-12 * np.abs(lam26).max())
        assert np.allclose(lam_nt, lam, rtol=0, atol=1e-15)  # normal (1, 0)
        assert ev(dsac.functions["guard_release"], x, p)[0] == pytest.approx(lam_nt[0], rel=1e-14, abs=1e-15)


def test_dsac_multiplier_from_simulated_accelerations(dsac):
    """Simulate stance, take qdd by 4th-order finite differences of the dense velocity, and
    recover lambda from M qdd + h = -A^T lambda by least squares; compare with
    stance_contact_force.  The tip stays pinned and the theta row has no residual."""
    p = dsac.default_params()
    T = 0.25
    sol = integrate(dsac, "stance_rhs", STANCE0, p, T, rtol=1e-12, atol=1e-14)
    hstep = 1e-3
    for t in np.linspace(0.03, T - 0.03, 6):
        x = sol.sol(t)
        assert abs(x[0] + 0.045) < 1e-12 and abs(x[1]) < 1e-12 and np.abs(x[3:5]).max() < 1e-11
        v = lambda s: sol.sol(s)[3:6]
        qdd = (-v(t + 2 * hstep) + 8 * v(t + hstep) - 8 * v(t - hstep) + v(t - 2 * hstep)) / (12 * hstep)
        M = evm(dsac.functions["stance_mass_matrix"], x, p)
        h = ev(dsac.functions["stance_bias"], x, p)
        b = M @ qdd + h
        lam_ls, res, *_ = np.linalg.lstsq(-A_TIP.T, b, rcond=None)
        lam, _ = ev(dsac.functions["stance_contact_force"], x, p)
        scale = np.abs(lam).max()
        assert np.allclose(lam_ls, lam, rtol=0, atol=1e-6 * scale)  # FD of the dense output
        assert abs(b[2]) < 1e-6 * scale * 0.075  # the theta row is an equation of motion


@pytest.mark.parametrize("phase", ["stance", "flight"])
def test_dsac_motor_work_equals_energy_change(dsac, phase):
    """dE/dt = tau phi_dot: the pin does no work, so integrated motor power is the energy change."""
    p = dsac_p(dsac, I2=2e-5)
    x0 = STANCE0 if phase == "stance" else FLIGHT0
    power = lambda x: ev(dsac.functions[f"{phase}_motor"], x, p)[1]
    ts = np.linspace(0, 0.3, 7)
    sol = integrate(dsac, f"{phase}_rhs", x0, p, ts[-1], t_eval=ts, extra=power)
    E = np.array([ev(dsac.functions[f"{phase}_energy"], sol.y[:7, i], p)[0] for i in range(len(ts))])
    W = sol.y[7]
    assert np.abs(W).max() > 1e-4  # the motor does work
    assert np.allclose(E - E[0], W, rtol=0, atol=1e-9 * np.abs(W).max())


@pytest.mark.parametrize("phase", ["stance", "flight"])
def test_dsac_motor_torque_is_eq_3_21(dsac, phase):
    """tau = m2 r_G2/O x a_G2 + I2 theta2_ddot - r_G2/O x (-m2 g j) about the hinge O (Eq 3.21),
    with accelerations from the flow (jtimes of the body kinematics along the rhs)."""
    p = dsac_p(dsac, I2=2e-5)
    P = dict(zip(dsac.param_names, p))
    X = ca.SX.sym("x", 7)
    kin = dsac.functions[f"{phase}_kinematics"](X, p)
    dkin = ca.Function("dk", [X], [ca.jtimes(kin, X, dsac.functions[f"{phase}_rhs"](X, p))])
    r = rng(6)
    for _ in range(15):
        x = random_state(dsac, phase, r)
        if phase == "stance":
            x[0], x[3], x[4] = -P["d_wall"], 0.0, 0.0
        k = body_kinematics(dsac, phase, x, p)
        a2 = ev(dkin, x).reshape(-1, 6)[1]
        th = x[2]
        hinge = x[:2] + P["l1"] * np.array([math.sin(th), -math.cos(th)])
        rG = k[1]["r"] - hinge
        tau321 = (P["m2"] * cross2(rG, a2[2:4]) + P["I2"] * a2[5]
                  - cross2(rG, np.array([0.0, -P["m2"] * P["g"]])))
        tq, pw = ev(dsac.functions[f"{phase}_motor"], x, p)
        assert tq[0] == pytest.approx(tau321, rel=1e-9, abs=1e-12)
        assert pw[0] == pytest.approx(tq[0] * motor(dsac, x, p)[1], rel=1e-13, abs=1e-16)
        # the hinge is where the two links meet: leg COM at b1, body COM b2 from the hinge
        assert np.linalg.norm(rG) == pytest.approx(P["b2"], rel=1e-13)
        assert np.linalg.norm(k[0]["r"] - x[:2]) == pytest.approx(P["b1"], rel=1e-13)


# -- DSAC impact ---------------------------------------------------------------------------
def test_dsac_impact_is_plastic_momentum_preserving_and_mirrored(dsac):
    """reset_impact: the tip stops, H about the contact point is kept (Eq 3.5), then the
    mirror flip x -> -x, theta -> -theta, tau -> tau + pi (so phi -> -phi) mirrors the bodies."""
    p = dsac_p(dsac, I2=2e-5)
    masses, inertias = dsac_masses(dsac, p)
    d = p[dsac.param_index("d_wall")]
    r = rng(7)
    for _ in range(20):
        x = random_state(dsac, "flight", r)
        x[0] = d
        xp = ev(dsac.functions["reset_impact"], x, p)
        k_pre = body_kinematics(dsac, "flight", x, p)
        k_post = body_kinematics(dsac, "stance", xp, p)
        # configuration mirrored, clock shifted by half a motor period
        assert xp[0] == pytest.approx(-d, abs=1e-15) and xp[1] == x[1] and xp[2] == -x[2]
        assert xp[6] == pytest.approx(x[6] + PI, rel=1e-15)
        for a, b in zip(k_pre, k_post):
            assert np.allclose(b["r"], [-a["r"][0], a["r"][1]], rtol=1e-13, atol=1e-15)
            assert b["angle"] == pytest.approx(-a["angle"], abs=1e-13)
        # the tip stops: state and rigid-body velocity of the leg at its tip
        assert xp[3] == 0 and xp[4] == 0
        leg = k_post[0]
        tip_v = leg["v"] - leg["omega"] * np.array([-(leg["r"] - xp[:2])[1], (leg["r"] - xp[:2])[0]])
        assert np.allclose(tip_v, 0.0, atol=1e-13)
        # angular momentum about the contact point, mirrored (H -> -H under x -> -x)
        H_pre = angular_momentum(k_pre, masses, inertias, x[:2])
        H_post = angular_momentum(k_post, masses, inertias, xp[:2])
        assert H_post == pytest.approx(-H_pre, rel=1e-11, abs=1e-14)


def test_dsac_impact_map_is_b11_with_corrected_denominator(dsac):
    """B.11 with the denominator I1+I2+b1^2 m1+(l1^2+b2^2) m2-2 l1 b2 m2 cos(phi) (the thesis
    prints '... + l1 + b2^2 m2 - 2 l1 b2 m2 cos(theta^-)'); after the flip theta_dot -> -theta_dot+."""
    p = dsac.default_params()
    m1, m2, l1, b1, b2, I1, I2 = p[:7]
    d = p[dsac.param_index("d_wall")]
    r = rng(8)
    for _ in range(20):
        x = random_state(dsac, "flight", r)
        x[0] = d
        th, xd, yd, thd = x[2], x[3], x[4], x[5]
        phi = motor(dsac, x, p)[0]
        den = I1 + I2 + b1 ** 2 * m1 + (l1 ** 2 + b2 ** 2) * m2 - 2 * l1 * b2 * m2 * math.cos(phi)
        num = (((b1 * m1 + l1 * m2) * math.cos(th) - b2 * m2 * math.cos(th + phi)) * xd
               + ((b1 * m1 + l1 * m2) * math.sin(th) - b2 * m2 * math.sin(th + phi)) * yd
               + (I1 + I2 + b1 ** 2 * m1 + b2 ** 2 * m2 + l1 ** 2 * m2 - 2 * b2 * l1 * m2 * math.cos(phi)) * thd)
        xp = ev(dsac.functions["reset_impact"], x, p)
        expect = np.array([-x[0], x[1], -th, 0.0, 0.0, -num / den, x[6] + PI])
        assert np.allclose(xp, expect, rtol=1e-12, atol=1e-14)
        # the printed denominator is a different number: the correction matters
        printed = I1 + I2 + b1 ** 2 * m1 + l1 + b2 ** 2 * m2 - 2 * l1 * b2 * m2 * math.cos(th)
        assert abs(printed - den) > 1e-3 * den


def test_dsac_impact_jacobian_matches_finite_differences(dsac):
    p = dsac.default_params()
    x = FLIGHT0.copy()
    x[0] = 0.045
    J = evm(dsac.functions["reset_impact_jac"], x, p)
    f = dsac.functions["reset_impact"]
    for j in range(7):
        e = np.zeros(7)
        e[j] = 1e-6
        fd = (ev(f, x + e, p) - ev(f, x - e, p)) / 2e-6
        assert np.allclose(J[:, j], fd, rtol=1e-6, atol=1e-7)


# -- DTAR ----------------------------------------------------------------------------------
def test_dtar_rotation_is_eq_4_5(dtar):
    """theta_ddot = (F l_e - M g L sin(theta + alpha)) / (I + M L^2), F = m omega^2 e."""
    r = rng(14)
    for _ in range(20):
        p = dtar.default_params() * r.uniform(0.5, 2.0, len(dtar.param_names))
        P = dict(zip(dtar.param_names, p))
        x = np.array([r.uniform(-1, 1), r.normal() * 10])
        F = P["m"] * P["omega"] ** 2 * P["e"]
        thdd = (F * P["l_e"] - P["M"] * P["g"] * P["L"] * math.sin(x[0] + P["alpha"])) / (P["I_body"] + P["M"] * P["L"] ** 2)
        xd = ev(dtar.functions["rotation_rhs"], x, p)
        assert xd[0] == x[1]
        assert xd[1] == pytest.approx(thdd, rel=1e-12)


# -- guards --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["dsac", "parkourbot", "slip_hopper"])
def test_guard_jacobians_match_finite_differences(name):
    m = model(name)
    p = m.default_params()
    p[np.isinf(p)] = 0.8        # the slip modes' guards need a finite friction coefficient
    r = rng(15)
    for g, gd in m.desc["guards"].items():
        x = random_state(m, gd["phase"], r)
        if name == "dsac" and gd["phase"] == "stance":
            x[0], x[3], x[4] = -0.045, 0.0, 0.0
        J = ev(m.functions[f"guard_{g}_jac"], x, p)
        f = m.functions[f"guard_{g}"]
        for j in range(len(x)):
            e = np.zeros(len(x))
            e[j] = 1e-6 * max(1.0, abs(x[j]))
            fd = (ev(f, x + e, p)[0] - ev(f, x - e, p)[0]) / (2 * e[j])
            assert J[j] == pytest.approx(fd, rel=1e-5, abs=1e-6 * max(1.0, np.abs(J).max())), (g, j)


def test_dsac_guards_are_the_spec_conditions(dsac):
    p = dsac.default_params()
    x = FLIGHT0.copy()
    assert ev(dsac.functions["guard_impact"], x, p)[0] == pytest.approx(x[0] - 0.045, abs=1e-16)
    assert ev(dsac.functions["guard_fall_back"], x, p)[0] == pytest.approx(-0.045 - x[0], abs=1e-16)
    assert ev(dsac.functions["guard_motor_phase"], x, p)[0] == pytest.approx(math.sin(x[6]), rel=1e-15)
    assert np.array_equal(ev(dsac.functions["reset_release"], STANCE0, p), STANCE0)


# -- sections and massless-leg transitions ------------------------------------------------
@pytest.mark.parametrize("name", ["dsac", "parkourbot", "slip_hopper"])
def test_sections_round_trip_and_lie_on_their_guard(name):
    m = model(name)
    p = m.default_params()
    r = rng(16)
    for s, sd in m.desc["sections"].items():
        for _ in range(5):
            z = r.uniform(0.2, 1.0, len(sd["state"]))
            x = ev(m.functions[f"section_{s}_to_state"], z, p)
            assert np.allclose(ev(m.functions[f"section_{s}_from_state"], x, p), z, rtol=1e-14, atol=1e-15)
            g = m.desc["guards"][sd["guard"]]
            if g["phase"] == sd["phase"]:  # the section event is watched in the section's phase
                assert abs(ev(m.functions[f"guard_{sd['guard']}"], x, p)[0]) < 1e-12


def test_parkourbot_touchdown_mirrors_the_body_and_liftoff_is_continuous(parkourbot):
    """Massless leg: no impact; the body state is only mirrored (x -> -x, x_dot -> -x_dot)."""
    m = parkourbot
    p = m.default_params()
    P = dict(zip(m.param_names, p))
    r = rng(17)
    for _ in range(5):
        xf = np.array([P["d"] / 2 - P["zeta0_hat"] * P["l0"] * math.cos(P["psi0"]), r.normal(), r.normal(), r.normal()])
        assert abs(ev(m.functions["guard_touchdown"], xf, p)[0]) < 1e-15
        xs = ev(m.functions["reset_touchdown"], xf, p)
        assert xs[0] == pytest.approx(P["zeta0_hat"] * P["l0"]) and xs[1] == pytest.approx(P["psi0"])
        assert np.allclose(ev(m.functions["stance_base"], xs, p), [-xf[0], xf[1], -xf[2], xf[3]], rtol=1e-13, atol=1e-15)
        xs2 = np.array([P["l0"], r.uniform(0, 1.2), r.normal(), r.normal(), -P["d"] / 2, r.normal()])
        assert np.allclose(ev(m.functions["reset_liftoff"], xs2, p), ev(m.functions["stance_base"], xs2, p), rtol=1e-14)
