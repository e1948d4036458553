"""Tests of modelgen.dtar / planner.dtar.simulation against the thesis (Chapter 4), hand
computations and analytic limits.  Default run: well under a minute on 2 cores.
Long runs: ``pytest --full``.
"""

import math
import os

import numpy as np
import pytest

from climb.modelgen import dtar as D
from climb.planner.dtar import maps as DM
from climb.planner.figures import dtar as DF
from climb.planner.dtar import simulation as S

# Table 4.1, straight-tube column, typed in again here (independent of DEFAULTS)
W, H, DW, MU, m, E, M, LE, OM, G = (0.013, 0.008, 0.0135, 0.5, 0.0005, 0.0013,
                                    0.0025, 0.005, 600.0, 9.81)


# ---------------------------------------------------------------- Eq 4.9 / 4.14
def test_defaults_are_table_4_1():
    for k, v in dict(w=W, h=H, d_wall=DW, mu=MU, m=m, e=E, M=M, l_e=LE,
                     omega=OM, g=G).items():
        assert D.DEFAULTS[k] == v, k
    assert set(D.DEFAULTS) == set(D.PARAMETERS)


def test_theta_m_hand_computation():
    # hand: diag = sqrt(13^2+8^2) mm = 15.2643 mm; asin(13.5/15.2643) =
    # 62.1888 deg; atan(13/8) = 58.3925 deg -> 3.7963 deg... (see below)
    diag = math.sqrt(13.0 ** 2 + 8.0 ** 2)
    assert diag == pytest.approx(15.26434, abs=1e-5)
    th_deg = math.degrees(math.asin(13.5 / diag)) - math.degrees(math.atan(13.0 / 8.0))
    assert D.theta_m() == pytest.approx(math.radians(th_deg), rel=1e-12)
    assert math.degrees(D.theta_m()) == pytest.approx(3.787, abs=1e-3)
    # geometric meaning: horizontal extent of the tilted body equals the tube width
    t = D.theta_m()
    assert W * math.cos(t) + H * math.sin(t) == pytest.approx(DW, rel=1e-12)


def test_eq_4_14_climb_rate():
    """Eq. 4.14 prints V = 0.1673 m/s.  Eq. 4.13 with Table 4.1 gives 0.16732 m/s:
    agreement to 0.01 % (tolerance 0.05 %, i.e. the printed 4 digits).  No
    discrepancy with the formula; a hand estimate of ~0.166 comes from rounding
    omega/pi to 190 1/s (0.1665) or theta_m to 0.0656 rad."""
    V = D.climb_rate()
    assert V == pytest.approx(D.PRINTED_V_EQ_4_14, rel=5e-4)
    assert V == pytest.approx(0.167322, abs=2e-6)
    # the "~0.166" readings
    t = D.theta_m()
    assert 190.0 * (W * math.sin(t) + H * (1 - math.cos(t))) == pytest.approx(0.1665, abs=1e-4)
    # measured 0.14 m/s: "just over 15 %" error claimed in Sec. 4.4.1
    err = (V - D.MEASURED_V_SEC_4_4_1) / V
    assert 0.15 < err < 0.17


# ------------------------------------------------------------- Eq 4.5 - 4.7
def test_rotation_omega_min_eq_4_7():
    # CoM at body centre: L sin(alpha) = w/2 (horizontal offset of the CoM from the
    # upper contact).  Eq 4.7: sqrt(M g (w/2) / (m e l_e)) = sqrt(49050) rad/s
    expected = math.sqrt(M * G * (W / 2) / (m * E * LE))
    assert expected == pytest.approx(221.4723, abs=1e-3)
    assert D.rotation_omega_min() == pytest.approx(expected, rel=1e-12)


def test_rotation_threshold_sign_of_theta_ddot():
    om = D.rotation_omega_min()
    lo = D.rotation_theta_ddot({"omega": om * 0.999}, theta=0.0)
    hi = D.rotation_theta_ddot({"omega": om * 1.001}, theta=0.0)
    assert lo < 0 < hi
    # independent: numerically find the omega where Eq 4.5 at theta=0 changes sign
    from scipy.optimize import brentq
    root = brentq(lambda w_: D.rotation_theta_ddot({"omega": w_}), 1.0, 2000.0,
                  xtol=1e-10)
    assert root == pytest.approx(om, rel=1e-9)
    # stricter version at theta_m is larger (sin increases for theta+alpha < pi/2)
    assert D.rotation_omega_min(theta=D.theta_m()) > om


# ------------------------------------------------------------------ jamming LP
def test_jammed_pose_geometry():
    pose = D.jammed_pose()
    t = D.theta_m()
    # contacts on the walls x=0 and x=d_wall
    assert pose["c1"][0] == 0.0
    assert pose["c2"][0] == pytest.approx(DW, rel=1e-12)
    assert pose["c2"][1] == pytest.approx(H * math.cos(t) - W * math.sin(t), rel=1e-12)
    # CoM at the body centre: midway between the diagonal contacts
    assert np.allclose(pose["G"], 0.5 * pose["c2"], atol=1e-15)


def test_lp_clearly_jammed_and_clearly_slipping():
    # huge friction: the two contacts wedge -> balanced even without eccentric force
    assert D.jamming_feasible({"mu": 50.0}, F=0.0)
    assert D.jamming_feasible({"mu": 50.0})
    # no friction: nothing can carry the weight (contact normals horizontal)
    assert not D.jamming_feasible({"mu": 0.0})
    assert not D.jamming_feasible({"mu": 0.0}, F=100.0)
    assert D.jamming_omega_min({"mu": 0.0}) == math.inf
    # tiny friction (mu = 0.01): never jams, for any F -- the eccentric force has
    # its own downward component F sin(theta_m) = 0.066 F which exceeds the
    # friction it can mobilise (~mu (N1+N2) ~ 2.5 mu F)
    assert D.jamming_force_range({"mu": 0.01}) == (math.inf, math.inf)
    assert not D.jamming_feasible({"mu": 0.01}, F=1e3)
    # at Table 4.1 the eccentric force (0.234 N) jams, a force below F_lo does not
    F_lo, F_hi = D.jamming_force_range()
    assert F_hi == math.inf
    assert D.jamming_feasible(F=1.01 * F_lo)
    assert not D.jamming_feasible(F=0.99 * F_lo)
    assert D.jamming_feasible()            # F = m omega^2 e = 0.234 N


def test_lp_hand_checked_statics():
    """Hand statics for the Table 4.1 jam, F along the body width axis at E:
    critical vertex p = ((dy + mu d)/(2 mu), (dy + mu d)/2); taking moments of
    the applied wrench about p gives F_min = M g (p_x - G_x) / ((E_y-p_y) u_x -
    (E_x-p_x) u_y).  Evaluated by hand: 1.380 M g = 0.03385 N -> 228.2 rad/s."""
    t = math.asin(DW / math.hypot(W, H)) - math.atan(W / H)
    c, s = math.cos(t), math.sin(t)
    dy = H * c - W * s
    px = (dy + MU * DW) / (2 * MU)
    py = MU * px
    Gx = DW / 2
    Ex, Ey = W / 2 * c + (H + LE) * s, -W / 2 * s + (H + LE) * c
    ux, uy = c, -s
    F_min = M * G * (px - Gx) / ((Ey - py) * ux - (Ex - px) * uy)
    assert F_min / (M * G) == pytest.approx(1.380, abs=1e-3)
    F_lo, _ = D.jamming_force_range()
    assert F_lo == pytest.approx(F_min, rel=1e-6)
    assert D.jamming_omega_min() == pytest.approx(math.sqrt(F_min / (m * E)), rel=1e-6)
    assert D.jamming_omega_min() == pytest.approx(228.19, abs=0.01)


@pytest.mark.parametrize("mu", [0.1, 0.3, 0.5])
def test_lp_matches_hand_statics_with_both_contacts_slipping(mu):
    """At the jamming threshold both contacts are at the upper edge of their cones
    (f_i = mu N_i, impending downward slip).  Three equilibrium equations
    (horizontal, vertical, moment about c1) in N1, N2, F solved by hand-written
    3x3 algebra must give the LP's F_lo."""
    t = math.asin(DW / math.hypot(W, H)) - math.atan(W / H)
    c, s = math.cos(t), math.sin(t)
    c2x, c2y = DW, H * c - W * s
    Gx = DW / 2
    Ex, Ey = W / 2 * c + (H + LE) * s, -W / 2 * s + (H + LE) * c
    ux, uy = c, -s
    Mg = M * G
    A = np.array([[1.0, -1.0, ux],                      # N1 - N2 + F ux = 0
                  [mu, mu, uy],                         # mu(N1+N2) + F uy = Mg
                  [0.0, mu * c2x + c2y, Ex * uy - Ey * ux]])  # moments about c1
    N1, N2, F = np.linalg.solve(A, [0.0, Mg, Mg * Gx])
    assert N1 > 0 and N2 > 0
    assert D.jamming_force_range({"mu": mu})[0] == pytest.approx(F, rel=1e-6)


@pytest.mark.parametrize("over", [{}, {"mu": 0.3}, {"mu": 0.45}, {"l_e": 0.002},
                                  {"d_wall": 0.0132}, {"h": 0.01, "d_wall": 0.0138},
                                  {"w": 0.0128, "h": 0.0154, "d_wall": 0.016}])
def test_lp_matches_vertex_closed_form(over):
    assert D.jamming_omega_min(over) == pytest.approx(D.jamming_omega_min_vertex(over),
                                                      rel=1e-6)


def test_printed_eq_4_10_disagrees_with_lp():
    """Audit of Eq. 4.8-4.10 (docs/dtar.md): with the printed p, b the slope ratio
    is negative (-0.666), so the literal radicand is negative (not real).  Read
    with |ratio|: 219.40 rad/s; with cot(ratio) -> 1/|ratio| (cot of the angle
    whose tangent is the ratio): 238.30 rad/s; the LP (= corrected closed form):
    228.19 rad/s.  The printed form is 3.9 % low, the cot-fixed 4.4 % high."""
    t = D.jamming_printed_terms()
    assert t["ratio"] == pytest.approx(-0.6659, abs=1e-4)
    assert t["F_rhs"] < 0          # literal Eq 4.8 right-hand side negative
    printed = D.jamming_omega_min_printed()
    fixed = D.jamming_omega_min_printed_fixed_cot()
    lp = D.jamming_omega_min()
    assert printed == pytest.approx(219.40, abs=0.01)
    assert fixed == pytest.approx(238.30, abs=0.01)
    assert (lp - printed) / lp == pytest.approx(0.0385, abs=1e-3)
    assert (fixed - lp) / lp == pytest.approx(0.0443, abs=1e-3)
    # corrected closed form (docs/dtar.md) reproduces the LP
    assert D.jamming_omega_min_corrected() == pytest.approx(lp, rel=1e-9)
    for over in ({"mu": 0.3}, {"d_wall": 0.0132}, {"l_e": 0.003}):
        assert D.jamming_omega_min_corrected(over) == pytest.approx(
            D.jamming_omega_min(over), rel=1e-6)
    # the printed b_x is the CoM abscissa, but b_y is not the height of the CoM,
    # of E, nor of the intersection of the gravity and F lines of action
    pose = D.jammed_pose()
    assert t["b_x"] == pytest.approx(pose["G"][0], rel=1e-12)
    assert abs(t["b_y"] - pose["E"][1]) > 5e-4
    # the printed p is the vertex of our (+) region
    verts = D._plus_region_vertices(D.resolve_params(), pose)
    assert np.allclose([t["p_x"], t["p_y"]], verts["p"], rtol=1e-12)


# ----------------------------------------------------------- analyse / validity
def test_analyse_table_values():
    a = D.analyse()
    assert set(a) == {"theta_m", "omega_min_rotation", "omega_min_jamming",
                      "climb_rate", "gait_holds", "limiting_condition", "reason"}
    assert a["gait_holds"] is True and a["reason"] is None
    assert a["limiting_condition"] == "jamming"      # 228.2 > 221.5 rad/s
    assert a["climb_rate"] == pytest.approx(0.16732, abs=1e-5)
    # Sec 4.4.1: both minima are below the 600 rad/s used in the experiment
    assert max(a["omega_min_rotation"], a["omega_min_jamming"]) < 600
    low = D.analyse({"omega": 225.0})
    assert low["gait_holds"] is False and low["climb_rate"] is None
    assert "jamming" in low["reason"]


def test_wide_tubes_flagged_not_silently_wrong():
    # d_wall >= sqrt(w^2+h^2): theta_m undefined
    a = D.analyse({"d_wall": 0.0160})
    assert a["theta_m"] is None and a["climb_rate"] is None
    assert not a["gait_holds"] and "undefined" in a["reason"]
    # Fig 4.7(a): Sec 4.4.2 says Eq 4.13 fails in the two wide tubes (18, 20 mm)
    body = {"w": 0.0128, "h": 0.0154}
    for d, ok in ((0.014, True), (0.016, True), (0.018, False), (0.020, False)):
        a = D.analyse(dict(body, d_wall=d))
        assert (a["climb_rate"] is not None) == ok, d
        if not ok:
            assert "wedged" in a["reason"] and a["theta_m"] > 0.4
    # no clearance
    a = D.analyse({"d_wall": 0.0129})
    assert a["climb_rate"] is None and "clearance" in a["reason"]


@pytest.mark.parametrize("bad, name", [({"M": -0.001}, "M"), ({"mu": float("nan")}, "mu"),
                                       ({"colour": 1.0}, "colour"), ({"w": "abc"}, "w"),
                                       ({"omega": float("inf")}, "omega"),
                                       ({"e": 0.0}, "e")])
def test_bad_input(bad, name):
    with pytest.raises(ValueError, match=name) as exc:
        D.analyse(bad)
    assert "\n" not in str(exc.value)


def test_parameter_map_small(tmp_path):
    res = DM.parameter_map(None, "d_wall", "h", (0.0131, 0.0150), (0.004, 0.016), n=7)
    assert res["omega_min"].shape == (7, 7)
    # spot check one grid point against analyse
    a = D.analyse({"d_wall": res["x"][2], "h": res["y"][3]})
    if a["limiting_condition"] is not None:
        assert res["omega_min"][3, 2] == pytest.approx(
            max(a["omega_min_rotation"], a["omega_min_jamming"]))
    assert res["valid"].any() and (~res["valid"]).any()
    out = DF.plot_map(res, str(tmp_path / "m.png"))
    assert os.path.getsize(out) > 10000


# ------------------------------------------------------------------ simulation
@pytest.fixture(scope="module")
def sims():
    return S.simulate_placements(None, t_end=0.15, dt=4e-5, t_transient=0.05)


def test_sim_fig_4_5_directions(sims):
    """Fig. 4.5: below the bottom O-ring -> descends; between -> no climb;
    above the top O-ring -> climbs."""
    assert sims["below"]["climb_rate"] < -0.05
    assert sims["between"]["climb_rate"] < 0.0
    assert sims["above"]["climb_rate"] > 0.03
    for r in sims.values():
        assert r["max_penetration"] < 1e-6
        # tilt never exceeds the jammed angle theta_m (rigid walls)
        assert r["max_abs_angle"] <= D.theta_m() + 1e-6


def test_sim_between_is_unstable():
    """Fig. 4.5 middle: 'unstable motion'.  With the eccentric mass at the centre
    the upright, purely translating motion is an equilibrium of the symmetric
    problem (tilt stays exactly 0), but a 1e-4 rad initial tilt grows by more
    than two orders of magnitude within 0.05 s."""
    sym = S.simulate(None, placement="between", t_end=0.05, dt=4e-5)
    assert np.max(np.abs(sym["angle"])) < 1e-9
    pert = S.simulate(None, placement="between", t_end=0.05, dt=4e-5, angle0=1e-4)
    assert np.max(np.abs(pert["angle"][pert["t"] > 0.03])) > 1e-2


def test_sim_deterministic_and_free_fall():
    a = S.simulate(None, placement="above", t_end=0.02, dt=4e-5)
    b = S.simulate(None, placement="above", t_end=0.02, dt=4e-5)
    assert np.array_equal(a["y"], b["y"])
    # motor off, body centred, no contact: free fall y = -g t^2 / 2
    r = S.simulate({"omega": 0.0}, placement="above", t_end=0.01, dt=1e-5)
    assert r["y"][-1] == pytest.approx(-0.5 * G * 0.01 ** 2, rel=2e-3)


def test_sim_rates_against_fig_4_5_and_eq_4_13(full):
    """Fig 4.5 directions over a longer run (--full: 0.5 s at dt = 1e-5), and the simulated
    climb is slower than Eq 4.13's estimate (0.1673 m/s), which assumes the ideal Fig 4.2 gait."""
    t_end, dt = (0.5, 1e-5) if full else (0.2, 2e-5)
    res = S.simulate_placements(None, t_end=t_end, dt=dt)
    assert res["above"]["climb_rate"] > 0.02
    assert res["below"]["climb_rate"] < -0.05
    assert res["above"]["climb_rate"] < D.analyse({})["climb_rate"]
