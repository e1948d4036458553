"""Coulomb friction at the ParkourBot's foot (issue 16; modelgen.massless_slip): the massless leg's
slip modes checked against a numpy solve of the cone-edge law (linear in the foot's speed), the
contact laws along a slipping stance, Newton's law by finite differences of an integrated slip,
three integrations against each other, and mu = inf against the model derived without friction."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from climb.planner.sim.accuracy import reference_map
from climb.planner.sim.model import load_model
from climb.planner.sim.poincare import Section, poincare_map
from climb.planner.sim.shooting import find_fixed_point

SPEC = Path(__file__).resolve().parent.parent / "modelgen" / "specs" / "parkourbot.toml"


@pytest.fixture(scope="module")
def pb():
    return load_model("parkourbot")


def _leg_force(pr, x, v_f):
    """The leg's force on the body (= the wall's on the foot), the foot sliding at v_f along +y."""
    d = x[0:2] - x[4:6]
    zeta = np.hypot(*d)
    e_r = d / zeta
    e_psi = np.array([-e_r[1], e_r[0]])
    w = x[2:4] - np.array([0.0, v_f])            # the body's velocity relative to the foot
    axial = pr["k"] * (pr["l0"] - zeta) - pr["c_zeta"] * (w @ e_r)
    across = -pr["c_t"] * (w @ e_psi) - pr["c_psi"] * (w @ e_psi) / zeta ** 2
    return axial * e_r + across * e_psi


def _cone_edge_speed(pr, x, side, mu):
    """v_f solving lambda_t + s mu lambda_n = 0 (lambda = -F, n = +x, t = +y): linear in v_f."""
    def edge(v):
        lam = -_leg_force(pr, x, v)
        return lam[1] + side * mu * lam[0]
    a0, a1 = edge(0.0), edge(1.0) - edge(0.0)
    return np.linalg.solve([[a1]], [-a0])[0]


def _named(m, p):
    return {n: float(p[m.param_index(n)]) for n in ("m", "g", "k", "l0", "c_zeta", "c_t", "c_psi")}


@pytest.mark.parametrize("sets", [{}, {"c_t": 0.0, "c_zeta": 1.0, "c_psi": 1.0}])
@pytest.mark.parametrize("mu", [0.6, 0.9])
def test_the_foot_speed_and_the_body_acceleration_match_a_numpy_solve_of_the_cone_edge(pb, sets, mu):
    p = pb.with_params({"mu_wall": mu, **sets})
    pr = _named(pb, p)
    rng = np.random.default_rng(5)
    for side, name in ((1, "pos"), (-1, "neg")):
        rhs, force = pb.f(f"stance_slip_{name}_rhs"), pb.f(f"stance_slip_{name}_contact_force")
        for _ in range(20):
            zeta, psi = pr["l0"] * rng.uniform(0.6, 1.0), rng.uniform(-0.7, 0.7)
            foot = np.array([-0.27, rng.uniform(-0.5, 0.5)])
            x = np.concatenate([foot + zeta * np.array([np.cos(psi), np.sin(psi)]), rng.uniform(-0.6, 0.6, 2), foot])
            v = _cone_edge_speed(pr, x, side, mu)
            xd = np.array(rhs(x, p)).ravel()
            assert xd[4] == 0.0 and xd[5] == pytest.approx(v, rel=1e-10, abs=1e-12)
            F = _leg_force(pr, x, v)
            # Newton's law for the body: m a = F + m g
            assert np.allclose(xd[2:4], F / pr["m"] + np.array([0.0, -pr["g"]]), rtol=1e-10, atol=1e-10)
            assert np.allclose(xd[0:2], x[2:4], rtol=0, atol=0)
            lam, lam_nt = (np.array(o).ravel() for o in force(x, p))
            assert np.allclose(lam, -F, rtol=1e-10, atol=1e-10)
            assert lam_nt[1] == pytest.approx(-side * mu * lam_nt[0], rel=1e-10, abs=1e-10)


def _gait(pb, mu=0.8, reading=1):
    p = pb.with_params({"mu_wall": mu, "liftoff_reading": reading})
    return p, find_fixed_point(pb, "touchdown", p)


def test_a_slipping_stance_obeys_coulombs_law_and_newtons(pb):
    """The Fig 5.6a gait at mu = 0.6 (its loaded stance needs 0.636): the foot slides; along that
    slip, re-integrated by DOP853 from its start and sampled, lambda_t = -s mu lambda_n, the wall
    pushes, s v_f > 0; the body's acceleration by second differences of its positions is
    (F + m g) / m and the foot's height changes by the integral of v_f."""
    mu = 0.6
    p, orb = _gait(pb, mu)
    pr = _named(pb, p)
    r = poincare_map(pb, Section(pb, "touchdown"), orb.points[0], p, leaps=1, record=True)
    assert r.ok
    evs = r.trajectory.events
    slips = [(e, evs[i + 1]) for i, e in enumerate(evs) if e.guard.endswith("_begins")]
    assert slips, [e.guard for e in evs]
    checked = 0
    for begin, end in slips:
        side = 1 if "_pos_" in begin.guard else -1
        ph = begin.next_phase
        rhs, force = pb.f(f"{ph}_rhs"), pb.f(f"{ph}_contact_force")
        T = end.t - begin.t
        assert T > 0
        sol = solve_ivp(lambda _t, z: np.array(rhs(z, p)).ravel(), (0, T), begin.x_plus, method="DOP853",
                        rtol=1e-12, atol=1e-14, dense_output=True)
        ts = np.linspace(0.05 * T, 0.95 * T, 40)
        h = 1e-3 * T
        for t in ts:
            x = sol.sol(t)
            lam_nt = np.array(force(x, p)[1]).ravel()
            v = np.array(rhs(x, p)).ravel()[5]
            assert lam_nt[0] < 0 and lam_nt[1] == pytest.approx(-side * mu * lam_nt[0], rel=1e-9)
            assert side * v > 0
            assert v == pytest.approx(_cone_edge_speed(pr, x, side, mu), rel=1e-9)
            xm, xp = sol.sol(t - h), sol.sol(t + h)
            acc = (xp[0:2] - 2 * x[0:2] + xm[0:2]) / h ** 2
            F = -np.array(force(x, p)[0]).ravel()
            assert np.allclose(acc, F / pr["m"] + [0.0, -pr["g"]], rtol=1e-5, atol=1e-5 * np.abs(acc).max())
            checked += 1
        # the foot's height is the integral of v_f (its rate in the slip mode's equations)
        rise = quad(lambda t: np.array(rhs(sol.sol(t), p)).ravel()[5], ts[0], ts[-1], epsabs=1e-14, epsrel=1e-12)[0]
        assert sol.sol(ts[-1])[5] - sol.sol(ts[0])[5] == pytest.approx(rise, rel=1e-8, abs=1e-13)
        # the slip ends where the wall stops pushing: the whole force vanishes there
        assert end.guard.startswith("liftoff_unloaded_stance_slip") or end.guard.endswith("_sticks")
    assert checked >= 40


def test_the_slip_gait_is_the_same_by_three_integrations(pb):
    """compiled engine, CasADi flows and scipy DOP853 (its own event location) on three maps."""
    p, orb = _gait(pb, 0.8)
    sec = Section(pb, "touchdown")
    s = orb.points[0] + np.array([2e-3, -3e-3])
    a = poincare_map(pb, sec, s, p, leaps=3, engine="compiled")
    b = poincare_map(pb, sec, s, p, leaps=3, engine="casadi")
    c, outcome, names = reference_map(pb, sec, s, p, leaps=3)
    assert a.ok and b.ok and outcome == "completed"
    assert any("slip" in e.guard for e in a.trajectory.events)
    assert np.allclose(a.s, b.s, rtol=0, atol=1e-9)
    assert np.allclose(a.s, c, rtol=0, atol=1e-7)
    assert [e.guard for e in a.trajectory.events] == names


def test_without_a_damper_no_slip_is_consistent(pb):
    """c_zeta = c_t = c_psi = 0: the foot force is along the leg, |lambda_t / lambda_n| = |tan psi|
    = tan 30 deg > 0.5 at touch-down, and nothing the foot's speed changes can bring it to the cone:
    the run ends with no_consistent_contact_mode."""
    p = pb.with_params({"mu_wall": 0.5, "c_zeta": 0.0, "c_t": 0.0, "c_psi": 0.0})
    r = poincare_map(pb, Section(pb, "touchdown"), np.array([-0.44, -0.15]), p, leaps=2)
    assert not r.ok and r.outcome == "no_consistent_contact_mode"
    pr = _named(pb, p)
    x = np.array([0.0, 0.2, 0.1, -0.1, -0.2, 0.0])
    assert np.allclose(_leg_force(pr, x, 1.0), _leg_force(pr, x, 0.0), rtol=0, atol=0)


def test_infinite_friction_reproduces_the_frictionless_model(pb, tmp_path):
    """mu_wall = inf (the default): the fixed point equals that of the spec derived without the
    foot's friction to 1e-12 and no slip mode is entered."""
    spec = tmp_path / "parkourbot.toml"
    text = SPEC.read_text()
    assert 'friction = "mu_wall"\n' in text
    spec.write_text(text.replace('friction = "mu_wall"\n', ""))
    out = subprocess.run([str(Path(sys.executable).parent / "climb"), "derive", str(spec), "--out", str(tmp_path / "gen")],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    plain = load_model("parkourbot", root=tmp_path / "gen")
    assert not any("slip" in ph for ph in plain.desc["phases"])
    p = pb.with_params({"mu_wall": np.inf})
    a = find_fixed_point(pb, "touchdown", p)
    b = find_fixed_point(plain, "touchdown", plain.with_params({}))
    assert np.allclose(a.points[0], b.points[0], rtol=0, atol=1e-12)
    assert a.max_abs_multiplier == pytest.approx(b.max_abs_multiplier, abs=1e-10)
    r = poincare_map(pb, Section(pb, "touchdown"), a.points[0], p, leaps=5, record=True)
    assert r.ok and not any("slip" in e.guard for e in r.trajectory.events)


def test_a_slip_that_stops_sticks_inside_the_cone(pb):
    """Gait 5.6c (period 4, per-leap touch-down controls) at mu = 0.8: one stance slides, sticks
    again and slides the other way. Where the slip stops v_f = 0 and the force is on the cone's
    edge; the stick that follows keeps |lambda_t| <= mu |lambda_n| with the wall pushing."""
    deg = np.pi / 180
    controls = [{"zeta0_hat": 0.90, "psi0": 30 * deg}, {"zeta0_hat": 0.95, "psi0": 35 * deg}]
    p0 = pb.with_params({"liftoff_reading": 1})
    start = find_fixed_point(pb, "touchdown", p0, period=4, controls=controls).points[0]
    mu = 0.8
    p = pb.with_params({"liftoff_reading": 1, "mu_wall": mu})
    orb = find_fixed_point(pb, "touchdown", p, period=4, controls=controls, guesses=[start])
    r = poincare_map(pb, Section(pb, "touchdown"), orb.points[0], p, leaps=4, controls=controls, record=True)
    assert r.ok
    segs, evs = r.trajectory.segments, r.trajectory.events
    stops = [i for i, e in enumerate(evs) if e.guard.endswith("_sticks")]
    assert stops, [e.guard for e in evs]
    for i in stops:
        e = evs[i]
        side = 1 if "_pos_" in e.guard else -1
        pk = e.p
        assert np.array(pb.f(f"{e.phase}_rhs")(e.x_minus, pk)).ravel()[5] == pytest.approx(0.0, abs=1e-9)
        lam = np.array(pb.f(f"{e.phase}_contact_force")(e.x_minus, pk)[1]).ravel()
        assert lam[1] == pytest.approx(-side * mu * lam[0], rel=1e-9)
        # the slip before slid along its side, the stick after stays inside the cone
        v = [np.array(pb.f(f"{e.phase}_rhs")(x, pk)).ravel()[5] for x in segs[i].x[1:-1]]
        assert v and all(side * vv > 0 for vv in v)
        stick = segs[i + 1]
        assert stick.phase == "stance" and len(stick.x) > 2
        f = pb.f("stance_contact_force")
        for x in stick.x[1:-1]:
            ln, lt = np.array(f(x, pk)[1]).ravel()
            assert ln < 0 and abs(lt) <= mu * abs(ln) * (1 + 1e-9)
