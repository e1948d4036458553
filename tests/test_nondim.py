"""Nondimensionalisation (App A, Eq 3.10/B.22, Sec 5.2): groups against the thesis tables,
the Buckingham count, unit-scaling invariance, setting groups, and dimensional versus
nondimensional flows.

Where a table prints a value that contradicts its own formula, the formula's value is
asserted and the printed number is asserted to be what a named variant gives.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from conftest import MODELS, ev, evm, integrate, model, params, rng

from climb.modelgen.spec import load_spec, spec_path
from climb.modelgen.units import parse_unit


def printed(value, text):
    """value agrees with a table entry printed as `text` to one unit of its last digit
    (the thesis both rounds and truncates)."""
    dec = len(text.split(".")[1]) if "." in text else 0
    return abs(value - float(text)) <= 10.0 ** (-dec) * 1.0000001


def groups_of(mdl, /, **dims):
    p = params(mdl, **dims)
    return dict(zip(mdl.group_names, mdl.groups(p)))


# -- Table 3.1 ---------------------------------------------------------------------------
TABLE_3_1 = dict(m1=0.3, m2=0.7, l1=0.075, b1=0.075, b2=0.06, I1=1e-5, I2=0.0, d_wall=0.045,
                 g=0.9807, omega=15.0, A=0.8)


def test_table_3_1_groups(dsac):
    G = groups_of(dsac, **TABLE_3_1)
    assert G["mu"] == pytest.approx(7 / 3, rel=1e-15)          # printed 2 1/3
    assert G["beta"] == pytest.approx(1.0, rel=1e-15)
    assert G["gamma"] == pytest.approx(0.8, rel=1e-15)
    assert G["delta"] == pytest.approx(5 / 3, rel=1e-15)       # printed 1 2/3
    assert G["rho1"] == pytest.approx(1e-5 / (0.045 ** 2 * 1.0), rel=1e-15) and printed(G["rho1"], "0.0049")
    assert G["rho2"] == 0.0
    assert G["A"] == 0.8


def test_table_3_1_Omega_printed_is_inverse_square_root_of_its_formula(dsac):
    """Table 3.1 prints Omega = g/(omega^2 d_wall) = 3.2131, but the formula gives 0.0969;
    3.2131 is omega sqrt(d_wall/g) = Omega^(-1/2)."""
    G = groups_of(dsac, **TABLE_3_1)
    assert G["Omega"] == pytest.approx(0.9807 / (15.0 ** 2 * 0.045), rel=1e-14)
    assert printed(G["Omega"], "0.0969")
    assert not printed(G["Omega"], "3.2131")
    assert printed(15.0 * math.sqrt(0.045 / 0.9807), "3.2131")
    assert printed(G["Omega"] ** -0.5, "3.2131")


# -- Table 3.2 ---------------------------------------------------------------------------
TABLE_3_2 = {
    "period1": (dict(m1=0.09, m2=0.3, l1=0.121, b1=0.115, b2=0.1, I1=2.5e-3, I2=1e-8, d_wall=0.08,
                     g=0.9807, omega=17.3, A=0.28),
                dict(beta="0.95", gamma="0.869", delta="1.51", rho1="1.002", A="0.28"), "4.94"),
    "period2": (dict(m1=0.09, m2=0.3, l1=0.135, b1=0.13, b2=0.1, I1=2.5e-3, I2=1e-8, d_wall=0.08,
                     g=0.9807, omega=16.5, A=0.27),
                dict(beta="0.963", gamma="0.769", delta="1.687", rho1="1.002", A="0.27"), "4.712"),
}


@pytest.mark.parametrize("column", sorted(TABLE_3_2))
def test_table_3_2_groups(dsac, column):
    dims, table, _ = TABLE_3_2[column]
    G = groups_of(dsac, **dims)
    assert G["mu"] == pytest.approx(0.3 / 0.09, rel=1e-15) and printed(G["mu"] - 3, "0.333")  # 3 1/3
    for k, text in table.items():
        assert printed(G[k], text), (k, G[k], text)
    # rho1 = I1/(d_wall^2 (m1+m2)) = 2.5e-3/(0.0064 * 0.39) = 1.0016: the printed 1.002 holds
    assert G["rho1"] == pytest.approx(2.5e-3 / (0.08 ** 2 * 0.39), rel=1e-14)
    assert G["rho2"] == pytest.approx(1e-8 / (0.08 ** 2 * 0.39), rel=1e-14) and abs(G["rho2"] - 4e-6) < 1e-7


@pytest.mark.parametrize("column", sorted(TABLE_3_2))
def test_table_3_2_Omega_printed_is_inverse_square_root_of_its_formula(dsac, column):
    """Table 3.2 prints Omega 4.94 / 4.712 for g/(omega^2 d_wall), which is 0.0410 / 0.0450;
    the printed values are omega sqrt(d_wall/g), as in Table 3.1."""
    dims, _, text = TABLE_3_2[column]
    G = groups_of(dsac, **dims)
    assert G["Omega"] == pytest.approx(dims["g"] / (dims["omega"] ** 2 * dims["d_wall"]), rel=1e-14)
    assert G["Omega"] < 0.05 and not printed(G["Omega"], text)
    assert printed(dims["omega"] * math.sqrt(dims["d_wall"] / dims["g"]), text)
    assert printed(G["Omega"] ** -0.5, text)


# -- Table 5.1 ---------------------------------------------------------------------------
TABLE_5_1 = dict(m=1.54, l0=0.223, d=0.54, k=525.0, g=0.98, c_zeta=1.0, c_psi=1.0)


def test_table_5_1_alpha(parkourbot):
    G = groups_of(parkourbot, **TABLE_5_1)
    assert G["alpha"] == pytest.approx(525.0 * 0.223 / (1.54 * 0.98), rel=1e-14)
    assert printed(G["alpha"], "77.57")


def test_table_5_1_d_hat_printed_formula_d_over_zeta0_but_value_is_d_over_l0(parkourbot):
    """Table 5.1 prints d_hat = d/zeta0 = 2.42; 2.42 is d/l0 (ours); with the touch-down
    length zeta0 = 0.93 l0 (Fig 5.6) d/zeta0 would be 2.60."""
    G = groups_of(parkourbot, **TABLE_5_1)
    assert G["d_hat"] == pytest.approx(0.54 / 0.223, rel=1e-14)
    assert printed(G["d_hat"], "2.42")
    zeta0 = G["zeta0_hat"] * 0.223
    assert not printed(0.54 / zeta0, "2.42")


def test_table_5_1_c_zeta_hat_printed_is_not_dimensionless(parkourbot):
    """Printed c_zeta_hat = c_zeta/sqrt(g/l0) = 0.4770 has units of kg; our dimensionless group
    c_zeta/(m sqrt(g/l0)) = 0.3098 is the printed value divided by m."""
    G = groups_of(parkourbot, **TABLE_5_1)
    assert G["c_zeta_hat"] == pytest.approx(1.0 / (1.54 * math.sqrt(0.98 / 0.223)), rel=1e-14)
    assert printed(G["c_zeta_hat"], "0.3098")
    assert printed(1.0 / math.sqrt(0.98 / 0.223), "0.4770")
    assert printed(G["c_zeta_hat"] * 1.54, "0.4770")


def test_table_5_1_c_psi_hat_printed_is_not_dimensionless(parkourbot):
    """Printed c_psi_hat = c_psi/(g/l0) = 0.2276 (units kg m^2 s^-1 * s^2/... not 1); ours is
    c_psi/(m l0^2 sqrt(g/l0)) = 6.229."""
    G = groups_of(parkourbot, **TABLE_5_1)
    assert G["c_psi_hat"] == pytest.approx(1.0 / (1.54 * 0.223 ** 2 * math.sqrt(0.98 / 0.223)), rel=1e-14)
    assert printed(G["c_psi_hat"], "6.229")
    assert printed(1.0 / (0.98 / 0.223), "0.2276")
    assert not printed(G["c_psi_hat"], "0.2276")


def test_parkourbot_groups_named_as_thesis(parkourbot):
    assert {"alpha", "d_hat", "c_zeta_hat", "c_psi_hat"} <= set(parkourbot.group_names)


# -- Buckingham pi, dimensionlessness, independence ---------------------------------------
def dimension_matrix(name):
    s = load_spec(spec_path(name))
    return np.array([[float(e) for e in parse_unit(p.unit)] for p in s.parameters]).T  # 3 x n


@pytest.mark.parametrize("name", MODELS)
def test_buckingham_count(name):
    m = model(name)
    D = dimension_matrix(name)
    n = D.shape[1]
    count = n - np.linalg.matrix_rank(D)
    assert len(m.group_names) == count
    assert m.desc["buckingham"] == {"parameters": n, "rank": n - count, "groups": count}
    if name == "dsac":
        # "reduces the number of parameters ... from eleven to eight"; the friction coefficient, the
        # restitution coefficient and the two reading switches (Painleve, touches) are dimensionless,
        # each its own group, and the bounce threshold (m/s) adds one group (v_bounce / (omega d_wall))
        extra = [q for q in m.param_names if q in ("mu_wall", "painleve", "touch_check", "e_wall", "v_bounce")]
        assert len(extra) == 5 and (n - len(extra), count - len(extra)) == (11, 8)


@pytest.mark.parametrize("name", MODELS)
def test_groups_are_dimensionless_and_independent(name):
    """Changing the units (kg -> a kg, m -> b m, s -> c s) rescales every parameter by
    a^M b^L c^T and leaves every group unchanged; d log(groups) / d log(params) has full rank."""
    m = model(name)
    D = dimension_matrix(name)
    r = rng(20)
    p = finite_defaults(m)
    p = np.where(p == 0, 0.01, p) * r.uniform(0.5, 2.0, len(m.param_names))  # no zero groups (rho2, dy_hat)
    g0 = m.groups(p)
    for _ in range(5):
        a, b, c = r.uniform(0.1, 10, 3)
        q = p * a ** D[0] * b ** D[1] * c ** D[2]
        assert np.allclose(m.groups(q), g0, rtol=1e-12, atol=0)
    J = np.zeros((len(g0), len(p)))
    for j in range(len(p)):
        e = np.ones(len(p))
        e[j] = 1 + 1e-6
        J[:, j] = (np.log(np.abs(m.groups(p * e))) - np.log(np.abs(m.groups(p / e)))) / (2 * math.log(1 + 1e-6))
    assert np.linalg.matrix_rank(J, tol=1e-6) == len(g0)


def finite_defaults(m):
    """The defaults with a friction coefficient's inf (the no-slip pin) at a finite 0.8."""
    p = m.default_params()
    return np.where(np.isinf(p), 0.8, p)


# -- setting groups ------------------------------------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_setting_a_group_changes_only_its_parameter_and_round_trips(name):
    m = model(name)
    p0 = finite_defaults(m)
    p0 = np.where(p0 == 0, 0.01 * np.abs(p0).max(), p0)  # I2 = 0 would keep rho2 = 0 whatever m2 does
    for j, pd in enumerate(m.desc["parameters"]):
        hi = (pd.get("range") or {}).get("high")
        if hi is not None and p0[j] * 1.37 > hi:     # a reading switch (0, 1, 2): inside its range
            p0[j] = 0.5 * hi / 1.37
    g0 = m.groups(p0)
    solves = {g["name"]: g["solves"] for g in m.desc["groups"]}
    uses = {g["name"]: {str(v) for v in sp.sympify(g["expr"], locals={n: sp.Symbol(n) for n in m.param_names}).free_symbols}
            for g in m.desc["groups"]}
    for i, gname in enumerate(m.group_names):
        target = g0[i] * 1.37
        p = m.with_params({gname: target}, base=p0)
        # the solved parameter changes, and so do the solved parameters of the groups that
        # involve a changed parameter (rho1 = I1/(d^2 (m1+m2)) is kept, so setting mu moves I1)
        must = {solves[gname]}
        while True:
            more = {solves[h] for h in m.group_names if h != gname and uses[h] & must} - must
            if not more:
                break
            must |= more
        changed = {n for n, a, b in zip(m.param_names, p0, p) if abs(a - b) > 1e-15 * abs(a)}
        assert changed == must, (gname, changed, must)
        if not any(uses[h] & {solves[gname]} for h in m.group_names if h != gname):
            assert changed == {solves[gname]}  # e.g. Omega moves g only, A moves A only
        # everything else at most rounding (groups_to_params recomputes every solved parameter)
        for n, a, b in zip(m.param_names, p0, p):
            if n not in must:
                assert b == pytest.approx(a, rel=4e-16, abs=0), (gname, n)
            if n not in solves.values():
                assert a == b  # base parameters are kept exactly
        g = m.groups(p)
        assert g[i] == pytest.approx(target, rel=1e-12)
        others = [j for j in range(len(g)) if j != i]
        assert np.allclose(g[others], g0[others], rtol=1e-12, atol=1e-300)
        back = ev(m.functions["groups_to_params"], g, p0)
        assert np.allclose(back, p, rtol=1e-12, atol=0)
    # groups -> params -> groups with every group changed at once
    gnew = g0 * rng(21).uniform(0.7, 1.3, len(g0)) + (g0 == 0) * 0.01
    pn = ev(m.functions["groups_to_params"], gnew, p0)
    assert np.allclose(m.groups(pn), gnew, rtol=1e-12, atol=0)


def test_with_params_thesis_names_and_degrees(dsac, parkourbot):
    p = dsac.with_params({"Omega": 3.2})
    assert p[dsac.param_index("g")] == pytest.approx(3.2 * 15.0 ** 2 * 0.045, rel=1e-14)
    q = parkourbot.with_params({"psi0": "30deg", "alpha": 50})
    assert q[parkourbot.param_index("psi0")] == pytest.approx(math.pi / 6, rel=1e-15)
    P = dict(zip(parkourbot.param_names, q))
    assert P["k"] == pytest.approx(50 * P["m"] * P["g"] / P["l0"], rel=1e-14)


def test_scales_are_the_thesis_choices(dsac, parkourbot, slip, dtar):
    """DSAC: d_wall and 1/omega (B.2), mass m1 + m2 (B.18 divides by M11); ParkourBot and
    SLIP: l0 and sqrt(l0/g) (Sec 5.2)."""
    P = dict(zip(dsac.param_names, dsac.default_params()))
    assert np.allclose(ev(dsac.functions["scales"], dsac.default_params()),
                       [P["d_wall"], 1 / P["omega"], P["m1"] + P["m2"]], rtol=1e-15)
    for m in (parkourbot, slip):
        P = dict(zip(m.param_names, m.default_params()))
        assert np.allclose(ev(m.functions["scales"], m.default_params()),
                           [P["l0"], math.sqrt(P["l0"] / P["g"]), P["m"]], rtol=1e-15)
    P = dict(zip(dtar.param_names, dtar.default_params()))
    assert np.allclose(ev(dtar.functions["scales"], dtar.default_params()), [P["h"], 1 / P["omega"], P["M"]], rtol=1e-15)


# -- nondimensional equations against the thesis -------------------------------------------
def b19_b21(G, th, thd, phi, phid, phidd):
    """M* and h* of B.19-B.21 in the groups (h*1 with sin(theta+phi), h*2 with -sin(theta+phi)
    phi'', as the dimensional corrections in test_mechanics; the stray m2 of B.21 dropped)."""
    mu, be, ga, de, Om, r1, r2 = (G[k] for k in ("mu", "beta", "gamma", "delta", "Omega", "rho1", "rho2"))
    k1 = de * be / (1 + mu) + de * mu / (1 + mu)
    k2 = be * ga * mu * de / (1 + mu)
    c, s = math.cos, math.sin
    M13 = k1 * c(th) - k2 * c(th + phi)
    M23 = k1 * s(th) - k2 * s(th + phi)
    M33 = r1 + r2 + de ** 2 * be ** 2 / (1 + mu) + (ga ** 2 * mu * de ** 2 * be ** 2 / (1 + mu) + de ** 2 * mu / (1 + mu)) \
        - 2 * ga * mu * de ** 2 * be / (1 + mu) * c(phi)
    w = thd + phid
    h1 = -k1 * s(th) * thd ** 2 + k2 * s(th + phi) * w ** 2 - k2 * c(th + phi) * phidd
    h2 = Om + k1 * c(th) * thd ** 2 - k2 * c(th + phi) * w ** 2 - k2 * s(th + phi) * phidd
    h3 = (Om * k1 * s(th) - Om * k2 * s(th + phi) + r2 * phidd
          + ga * mu * de ** 2 * be / (1 + mu) * s(phi) * (2 * thd + phid) * phid
          + (ga ** 2 * mu * de ** 2 * be ** 2 / (1 + mu) - ga * mu * de ** 2 * be / (1 + mu) * c(phi)) * phidd)
    return np.array([[1, 0, M13], [0, 1, M23], [M13, M23, M33]]), np.array([h1, h2, h3])


def test_dsac_nondimensional_flight_and_stance_are_b18_b24(dsac):
    p = params(dsac, I2=2e-5)
    G = dict(zip(dsac.group_names, dsac.groups(p)))
    gv = dsac.groups(p)
    r = rng(22)
    for _ in range(10):
        xh = np.array([r.uniform(-1, 1), r.normal(), r.uniform(-1.2, 1.2), r.normal(), r.normal(), r.normal(),
                       r.uniform(0, 2 * math.pi)])
        tau, A = xh[6], G["A"]
        phi, phid, phidd = A * math.sin(tau), A * math.cos(tau), -A * math.sin(tau)
        M, h = b19_b21(G, xh[2], xh[5], phi, phid, phidd)
        out = ev(dsac.functions["flight_rhs_nd"], xh, gv)
        assert np.allclose(out[3:6], np.linalg.solve(M, -h), rtol=1e-11, atol=1e-12)
        assert out[6] == 1.0  # tau' = omega T* = 1
        # stance, B.24: the theta row with x'' = y'' = 0
        xs = xh.copy()
        xs[3:5] = 0.0
        out_s = ev(dsac.functions["stance_rhs_nd"], xs, gv)[0]
        assert out_s[5] == pytest.approx(-h[2] / M[2, 2], rel=1e-11, abs=1e-12)
        assert np.allclose(out_s[3:5], 0.0, atol=1e-12)


def test_parkourbot_nondimensional_stance_is_eq_5_3_corrected(parkourbot):
    """Eq 5.3 as derived from the Lagrangian 5.1 with dampers c_zeta (along the leg) and c_psi
    (at the pivot): psi'' = -(cos psi + 2 zeta' psi')/zeta - c_psi_hat psi'/zeta^2.
    The thesis prints '-(1/zeta)(cos psi - 2 zeta' psi') - c_psi_hat psi'': the sign of the
    Coriolis term and the 1/zeta^2 of the pivot damping are missing there."""
    m = parkourbot
    p = params(m, c_zeta=0.8, c_psi=0.03, c_t=0.0)   # the torque-damper reading
    G = dict(zip(m.group_names, m.groups(p)))
    gv = m.groups(p)
    r = rng(23)
    for _ in range(10):
        z, ps, zd, psd = r.uniform(0.4, 1.0), r.uniform(-1, 1), r.normal(), r.normal()
        xh = np.array([z, ps, zd, psd, -G["d_hat"] / 2, r.normal()])
        out = ev(m.functions["stance_rhs_nd"], xh, gv)[0]
        zdd = G["alpha"] - G["alpha"] * z + z * psd ** 2 - math.sin(ps) - G["c_zeta_hat"] * zd
        psdd = -(math.cos(ps) + 2 * zd * psd) / z - G["c_psi_hat"] * psd / z ** 2
        assert out[2] == pytest.approx(zdd, rel=1e-11, abs=1e-11)
        assert out[3] == pytest.approx(psdd, rel=1e-11, abs=1e-11)
        assert np.all(out[4:6] == 0)  # the foot is an anchor
        printed_psdd = -(math.cos(ps) - 2 * zd * psd) / z - G["c_psi_hat"] * psd
        assert abs(printed_psdd - psdd) > 1e-6


# -- dimensional vs nondimensional flows ----------------------------------------------------
FLOWS = [
    ("dsac", "flight", [-0.045, 0.01, 0.35, 0.3, 0.4, -1.5, 0.7], {"I2": 2e-5}, 0.4),
    ("dsac", "stance", [-0.045, 0.0, 0.3, 0.0, 0.0, 0.5, 1.0], {"I2": 2e-5}, 0.4),
    ("parkourbot", "stance", [0.2, 0.6, 0.3, -0.8, -0.27, 0.05], {"c_zeta": 1.3, "c_psi": 0.02}, 0.15),
    ("slip_hopper", "stance", [0.95, 1.2, -0.5, -0.6, 0.3, 0.0], {}, 0.05),
    ("dtar", "rotation", [0.1, -2.0], {}, 0.01),
]


@pytest.mark.parametrize("name,phase,x0,kw,t_end", FLOWS, ids=[f"{f[0]}-{f[1]}" for f in FLOWS])
def test_dimensional_and_nondimensional_flows_agree(name, phase, x0, kw, t_end):
    m = model(name)
    p = params(m, **kw)
    gv = m.groups(p)
    scale = ev(m.functions[f"{phase}_state_scale"], p)
    T = ev(m.functions["scales"], p)[1]
    x0 = np.array(x0, dtype=float)
    ts = np.linspace(0, t_end, 5)
    dim = integrate(m, f"{phase}_rhs", x0, p, t_end, t_eval=ts, rtol=1e-13, atol=1e-15)

    f_nd = m.functions[f"{phase}_rhs_nd"]
    n = len(x0)
    import casadi as ca
    X = ca.SX.sym("x", n)
    rhs_nd = ca.Function("r", [X], [f_nd(X, gv)[0] if f_nd.n_out() > 1 else f_nd(X, gv)])
    from scipy.integrate import solve_ivp
    nd = solve_ivp(lambda _t, z: ev(rhs_nd, z), (0, t_end / T), x0 / scale, method="DOP853",
                   t_eval=ts / T, rtol=1e-13, atol=1e-15)
    assert nd.success
    back = nd.y * scale[:, None]
    size = np.maximum(np.abs(dim.y).max(axis=1), 1e-300)
    assert np.allclose(back, dim.y, rtol=0, atol=0) or np.all(np.abs(back - dim.y) <= 1e-9 * size[:, None])
    assert np.abs(dim.y[:, -1] - x0).max() > 1e-3 * np.abs(x0).max()  # it moved


@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_nondimensional_contact_force_is_scaled_lambda(name):
    """lambda_hat = lambda / (m* L* / T*^2)."""
    m = model(name)
    p = m.default_params()
    gv = m.groups(p)
    L, T, Mm = ev(m.functions["scales"], p)
    scale = ev(m.functions["stance_state_scale"], p)
    xs = ([-0.045, 0.0, 0.3, 0.0, 0.0, 0.5, 1.0] if name == "dsac" else [0.2, 0.6, 0.3, -0.8, -0.27, 0.05])
    xs = np.array(xs)
    lam, _ = ev(m.functions["stance_contact_force"], xs, p)
    lam_hat = ev(m.functions["stance_rhs_nd"], xs / scale, gv)[1]
    assert np.allclose(lam_hat * Mm * L / T ** 2, lam, rtol=1e-11, atol=1e-13)
