"""Moreau-Jean time-stepping of the DSAC (planner.sim.timestepping), the second method beside the
event-driven simulator, checked against independent sources:

* the exact one-contact solver against a brute-force enumeration of the Stewart-Trinkle LCP
  (friction directions +-t, a slack for the sliding speed: a different formulation);
* every contact step of a recorded run against the momentum balance evaluated here from the
  emitted mass matrix and bias, with the tip Jacobian by central finite differences, and against
  the Signorini and Coulomb conditions read off the post-step states;
* the mirror flip read off the impact reset against the mirror symmetry of the flight vector field;
* mu_wall = inf against the event-driven simulation (`climb simulate dsac --set I1=1e-3 --set
  omega=10 --leaps 30`) over 30 leaps: first-order convergence as h halves;
* finite mu_wall (0.8, 3): self-consistent (cone at every step, slip happens) and convergent.
"""
from __future__ import annotations

import itertools
import math
from functools import lru_cache

import numpy as np
import pytest

from climb.planner.sim.model import ModelError, load_model
from climb.planner.sim.simulate import simulate_leaps
from climb.planner.sim.timestepping import _geometry, simulate_timestepping, solve_contact

SETTINGS = {"I1": 1e-3, "omega": 10.0}
LEAPS = 30
D_WALL, OMEGA = 0.045, 10.0


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@lru_cache(maxsize=None)
def event_driven():
    """The event-driven run `climb simulate` makes: its start, release section points (theta,
    theta_dot, tau), release times and the tip height at each release."""
    m = load_model("dsac")
    p = m.with_params(SETTINGS)
    report, tr, _sec = simulate_leaps(m, "release", p, LEAPS)
    assert report["outcome"] == "completed" and report["accuracy"]["within_tolerance"]
    releases = [e for e in tr.events if e.guard == "release"]
    y = np.array([float(e.x_plus[1]) for e in releases])
    return (np.array(report["start"]), np.array(report["section_points"]),
            np.array([e.t for e in releases]), np.diff(np.r_[0.0, y]))


@lru_cache(maxsize=None)
def timestepped(h, mu=math.inf, record=False):
    start = event_driven()[0]
    return simulate_timestepping("dsac", dict(SETTINGS, mu_wall=mu), h=h, leaps=LEAPS, start=start, record=record)


def combined(run_a, climb_b, states_b):
    """Per leap: |d climb| / d_wall + |d theta| + |d theta_dot| / omega + |d tau| (release states
    in the event-driven frame, section order theta, theta_dot, tau)."""
    sa = run_a.release_states
    return (np.abs(run_a.climb_per_leap - climb_b) / D_WALL + np.abs(sa[:, 2] - states_b[:, 0])
            + np.abs(sa[:, 5] - states_b[:, 1]) / OMEGA + np.abs(_wrap(sa[:, 6] - states_b[:, 2])))


def rms(v):
    return float(np.sqrt(np.mean(np.square(v))))


# -- the contact solver ------------------------------------------------------------------------------
def stewart_trinkle_solutions(u, W, mu):
    """All solutions (P_n, P_t) of the Stewart-Trinkle LCP of one planar contact, by trying every
    one of its 16 complementarity patterns: unknowns z = (P_n, P_t+, P_t-, beta) >= 0 with
    w = (u_n, beta + u_t, beta - u_t, mu P_n - P_t+ - P_t-) >= 0 and z . w = 0."""
    A = np.array([[W[0][0], W[0][1], -W[0][1], 0.0],
                  [W[1][0], W[1][1], -W[1][1], 1.0],
                  [-W[1][0], -W[1][1], W[1][1], 1.0],
                  [mu, -1.0, -1.0, 0.0]])
    b = np.array([u[0], u[1], -u[1], 0.0])
    found = []
    for pattern in itertools.product((0, 1), repeat=4):      # 1: z_i free (w_i = 0), 0: z_i = 0
        idx = [i for i in range(4) if pattern[i]]
        z = np.zeros(4)
        if idx:
            sub = A[np.ix_(idx, idx)]
            if abs(np.linalg.det(sub)) < 1e-14:
                continue
            z[idx] = np.linalg.solve(sub, -b[idx])
        w = A @ z + b
        if z.min() >= -1e-10 and w.min() >= -1e-10:
            found.append((z[0], z[1] - z[2]))
    return found


def test_contact_solver_matches_the_stewart_trinkle_lcp_by_brute_force():
    rng = np.random.default_rng(16)
    cases = {}
    for _ in range(400):
        L = rng.normal(size=(2, 2))
        W = L @ L.T + 0.05 * np.eye(2)
        u = rng.normal(size=2)
        mu = float(rng.choice([0.2, 0.8, 3.0]))
        if mu * abs(W[0, 1]) >= W[0, 0]:        # beyond the Painleve bound several solutions may exist
            continue
        pn, pt, mode, nsol = solve_contact(u, W, mu)
        ref = stewart_trinkle_solutions(u, W, mu)
        assert ref, "the LCP always has a solution for W > 0"
        distinct = {(round(a, 8), round(b, 8)) for a, b in ref}
        assert len(distinct) == 1 and nsol == 1
        assert pn == pytest.approx(ref[0][0], abs=1e-9) and pt == pytest.approx(ref[0][1], abs=1e-9)
        cases[mode] = cases.get(mode, 0) + 1
    assert set(cases) == {"free", "stick", "slip+", "slip-"} and min(cases.values()) >= 20, cases


def test_no_slip_pin_admits_stick_and_flight_where_the_tip_moves_away_but_sticking_needs_a_push():
    # mu = inf: the tip moving away (u_n > 0) while sticking it needs a push (the coupling W_nt):
    # both stick and free are solutions; the readings pick one each, and say so
    W = np.array([[1.0, 0.6], [0.6, 1.0]])
    u = np.array([0.1, 1.0])
    pn_keep, pt_keep, mode_keep, n_keep = solve_contact(u, W, math.inf, "keep_contact")
    pn_leave, pt_leave, mode_leave, n_leave = solve_contact(u, W, math.inf, "leave")
    P = -np.linalg.solve(W, u)
    assert P[0] > 0 and mode_keep == "stick" and (pn_keep, pt_keep) == pytest.approx(tuple(P), rel=1e-12)
    assert mode_leave == "free" and (pn_leave, pt_leave) == (0.0, 0.0)
    assert n_keep == n_leave == 2


# -- geometry taken from the emitted functions --------------------------------------------------------
def test_mirror_flip_from_the_impact_reset_is_a_symmetry_of_the_flight_dynamics():
    m = load_model("dsac")
    p = m.with_params(SETTINGS)
    geo = _geometry(m)
    rhs = m.f("flight_rhs")
    rng = np.random.default_rng(3)
    F = geo.flip_matrix
    for _ in range(5):
        x = rng.normal(size=7) * [0.03, 0.1, 0.8, 0.5, 0.5, 5.0, 3.0]
        xf = geo.to_event_frame(x, 1 - geo.stance_wall)
        lhs = np.asarray(rhs(F @ x + geo.flip_offset, p)).ravel()
        assert lhs == pytest.approx(F @ np.asarray(rhs(x, p)).ravel(), rel=1e-10, abs=1e-10)
        assert xf[6] == pytest.approx((x[6] + math.pi) % (2 * math.pi), abs=1e-12)
    assert np.diag(F)[:3] == pytest.approx([-1.0, 1.0, -1.0])


# -- mu_wall = inf against the event-driven simulation -----------------------------------------------
STEPS = [5e-4 / 2 ** i for i in range(6)]       # 5e-4 ... 1.5625e-5 s (omega h = 5e-3 ... 1.6e-4)


def test_no_slip_time_stepping_converges_to_the_event_driven_gait_at_first_order():
    _start, sections, t_release, climb = event_driven()
    errors, per_quantity = [], []
    for h in STEPS:
        run = timestepped(h)
        assert run.outcome == "completed" and len(run.releases) == LEAPS and run.slip_steps == 0
        st = run.release_states
        errors.append(rms(combined(run, climb, sections)))
        per_quantity.append([rms(run.climb_per_leap - climb), rms(st[:, 2] - sections[:, 0]),
                             rms(st[:, 5] - sections[:, 1]), rms(_wrap(st[:, 6] - sections[:, 2])),
                             rms(run.release_times - t_release), rms(st[:, 4])])
    errors, per_quantity = np.array(errors), np.array(per_quantity)
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 1.5) & (ratios < 2.6)), ratios            # halving h halves the difference
    slopes = np.polyfit(np.log(STEPS), np.log(per_quantity), 1)[0]
    assert np.all((slopes > 0.85) & (slopes < 1.2)), slopes
    # at the finest step: climb per leap to 0.2 % of its ~10 mm, release angle to 2e-4 rad
    finest = timestepped(STEPS[-1])
    assert np.max(np.abs(finest.climb_per_leap - climb)) < 2e-5
    assert np.max(np.abs(finest.release_states[:, 2] - sections[:, 0])) < 2.5e-4
    assert np.max(np.abs(finest.release_states[:, 5] - sections[:, 1])) < 1.2e-3
    assert np.max(np.abs(finest.release_times - t_release)) < 1.5e-5
    assert np.max(np.abs(finest.release_states[:, 3:5])) < 4e-5       # the pin leaves the tip at rest


# -- every step of a recorded run: momentum, Signorini, Coulomb ---------------------------------------
def tip_jacobian(m, x, p, eps=1e-6):
    """d tip / d q by central differences of the drawn tip (flight_drawing's first point)."""
    J = np.zeros((2, 3))
    for i in range(3):
        xp, xm = x.copy(), x.copy()
        xp[i] += eps
        xm[i] -= eps
        J[:, i] = (np.asarray(m.f("flight_drawing")(xp, p)).ravel()[:2]
                   - np.asarray(m.f("flight_drawing")(xm, p)).ravel()[:2]) / (2 * eps)
    return J


@pytest.mark.parametrize("mu", [math.inf, 3.0, 0.8])
def test_every_contact_step_balances_momentum_and_satisfies_signorini_and_coulomb(mu):
    h = 2.5e-4
    run = timestepped(h, mu, record=True)
    assert run.outcome == "completed"
    m = load_model("dsac")
    p = m.with_params(SETTINGS)
    T = run.trajectory
    walls = np.asarray(m.f("drawing_geometry")(p)).ravel()[:2]
    contact = np.flatnonzero(T["P_n"] > 0)
    assert len(contact) == run.contact_steps > 1000
    # all contact steps for the conditions; every 7th (and the ones next to releases) for momentum
    sample = set(contact[::7]) | {i for i in contact if T["P_n"][i + 1:i + 2].size and T["P_n"][i + 1] == 0}
    worst = {"momentum": 0.0, "u_n": 0.0, "stick_u_t": 0.0, "cone": -math.inf, "slip_dir": 0.0, "gap": -math.inf}
    for i in contact:
        xk, xn = T["state"][i - 1], T["state"][i]
        pn, pt = T["P_n"][i], T["P_t"][i]
        wall = T["wall"][i]
        normal = 1.0 if walls[wall] < 0 else -1.0
        xm = xk.copy()
        xm[:3] = xk[:3] + h / 2 * xk[3:6]
        xm[6] = xk[6] + h / 2 * OMEGA
        tip_m = np.asarray(m.f("flight_drawing")(xm, p)).ravel()[:2]
        worst["gap"] = max(worst["gap"], normal * (tip_m[0] - walls[wall]))
        u_n, u_t = normal * xn[3], xn[4]          # the tip is the point (x, y) (test below)
        worst["u_n"] = max(worst["u_n"], abs(u_n))
        worst["cone"] = max(worst["cone"], abs(pt) - (mu * pn if math.isfinite(mu) else math.inf))
        if T["mode"][i] == "stick":
            worst["stick_u_t"] = max(worst["stick_u_t"], abs(u_t))
        else:
            assert T["mode"][i] in ("slip+", "slip-") and abs(pt) == pytest.approx(mu * pn, rel=1e-9)
            worst["slip_dir"] = max(worst["slip_dir"], pt * u_t)          # friction opposes sliding
        if i in sample:
            J = tip_jacobian(m, xm, p)
            assert J == pytest.approx(np.eye(2, 3), abs=1e-8)
            M = np.asarray(m.f("flight_mass_matrix")(xm, p))
            xb = np.r_[xm[:3], xk[3:6], xm[6]]
            b = np.asarray(m.f("flight_bias")(xb, p)).ravel()
            residual = M @ (xn[3:6] - xk[3:6]) + h * b - J.T @ np.array([normal * pn, pt])
            worst["momentum"] = max(worst["momentum"], np.max(np.abs(residual)) / max(pn, h * np.abs(b).max()))
    assert worst["gap"] <= 0.0                      # contact only where the midpoint gap is closed
    assert worst["u_n"] < 1e-12 and worst["stick_u_t"] < 1e-12 and worst["slip_dir"] <= 1e-15
    assert worst["momentum"] < 1e-6, worst
    if math.isfinite(mu):
        assert worst["cone"] <= 1e-12 * np.max(T["P_n"]) and run.max_cone_excess <= 1e-12 * np.max(T["P_n"])
    else:
        assert worst["cone"] == -math.inf
    # outside contact steps the impulse is zero
    assert np.all(T["P_t"][T["P_n"] == 0] == 0.0)


# -- finite friction: self-consistent and convergent ---------------------------------------------------
@pytest.mark.parametrize("mu", [3.0, 0.8])
def test_finite_friction_slips_holds_the_cone_and_converges_as_h_halves(mu):
    steps = [5e-4 / 2 ** i for i in range(5)]      # 5e-4 ... 3.125e-5 s
    runs = [timestepped(h, mu) for h in steps]
    for run in runs:
        assert run.outcome == "completed" and len(run.releases) == LEAPS
        assert run.ambiguous_steps == 0 and run.max_ratio <= mu * (1 + 1e-12)
        assert run.slip_steps > 0 and all(r.slip_steps > 0 for r in run.releases[-5:])
        assert run.max_cone_excess <= 0.0
    # the slip time per run converges too (2.56 s of 9.4 s at mu = 0.8, 0.11 s at mu = 3)
    slip_time = np.array([r.slip_steps * r.h for r in runs])
    assert np.all(np.abs(np.diff(slip_time)) <= 0.05 * slip_time[-1])
    # successive differences of climb and release states shrink at first order
    diffs = np.array([rms(combined(a, b.climb_per_leap, b.release_states[:, [2, 5, 6]]))
                      for a, b in zip(runs, runs[1:])])
    slope = np.polyfit(np.log(steps[:-1]), np.log(diffs), 1)[0]
    assert 0.75 < slope < 1.35, (diffs, slope)
    # at h = 6.25e-5 and 3.125e-5 s the climb per leap differs by 11-31 um on average over the leaps
    # (at most 37 um at mu = 3, 110 um at mu = 0.8) against climbs of 0.4-60 mm per leap
    d_climb = np.abs(runs[-2].climb_per_leap - runs[-1].climb_per_leap)
    assert np.mean(d_climb) < 1e-3 * D_WALL and np.max(d_climb) < 3e-3 * D_WALL


def test_slip_changes_the_gait_against_the_pin():
    # the same start climbs differently once the tip may slip: a real effect, not a rounding one
    h = 6.25e-5
    pin, slip = timestepped(h).climb_per_leap[-10:], timestepped(h, 0.8).climb_per_leap[-10:]
    assert np.mean(pin) < -5e-3 < 5e-3 < np.mean(slip)


# -- parts other than the tip against the walls --------------------------------------------------------
def test_gaps_of_the_other_drawn_points_match_the_event_driven_trajectory():
    # the event-driven run's output points (every Runge-Kutta step, no flip needed: the walls are
    # mirror images) against the time-stepper's per-step minimum at mu = inf
    m = load_model("dsac")
    p = m.with_params(SETTINGS)
    _report, tr, _sec = simulate_leaps(m, "release", p, LEAPS)
    names = m.desc["drawing"]["points"]
    reference = {n: math.inf for n in names if n != "tip"}
    for seg in tr.segments:
        for x in seg.x:
            pts = np.asarray(m.f("flight_drawing")(x, p)).ravel()
            for i, n in enumerate(names):
                if n != "tip":
                    reference[n] = min(reference[n], D_WALL - abs(pts[2 * i]))
    gaps = timestepped(STEPS[-3]).point_gaps
    assert set(gaps) == set(reference)
    for n in reference:
        assert gaps[n] == pytest.approx(reference[n], abs=3e-4), n
    # the thesis's gait swings the body's centre of mass 11.7 mm past a wall line, the hinge stays
    # 13.7 mm inside; with mu = 0.8 the slipping gait drives the hinge 4.4 mm into a wall
    assert gaps["body"] < -0.01 and gaps["hinge"] > 0.01
    slipping = [timestepped(h, 0.8).point_gaps["hinge"] for h in STEPS[2:5]]
    assert max(slipping) < -0.004 and np.ptp(slipping) < 2e-4


# -- input errors ------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, text", [
    ({"h": 0.0}, "time step h must be positive"),
    ({"h": 1e-4, "mu_wall": -1.0}, "mu_wall must be a number >= 0"),
    ({"h": 1e-4, "mu_wall": "lots"}, "mu_wall must be a number >= 0"),
    ({"h": 1e-4, "reading": "guess"}, "unknown contact reading"),
    ({"h": 1e-4, "leaps": 0}, "leaps must be a positive integer"),
])
def test_bad_input_is_one_line_model_error(kwargs, text):
    with pytest.raises(ModelError) as exc:
        simulate_timestepping("dsac", dict(SETTINGS), start=event_driven()[0], **kwargs)
    assert text in str(exc.value) and "\n" not in str(exc.value)


def test_a_model_without_two_walls_is_refused():
    with pytest.raises(ModelError, match="two drawn walls"):
        simulate_timestepping("slip_hopper", {}, h=1e-3, leaps=1, start=[0.0])


# -- finite mu_wall against the event-driven friction model (issue 16 item 7) -------------------------
FRICTION_STEPS = [2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5]


@lru_cache(maxsize=None)
def event_driven_friction(mu):
    """`climb simulate dsac --set mu_wall=MU` on the release_sliding section: start (physical state),
    section points (theta, theta_dot, y_dot, tau), climb per leap and each stance's modes."""
    m = load_model("dsac")
    p = m.with_params(dict(SETTINGS, mu_wall=mu))
    report, tr, sec = simulate_leaps(m, "release_sliding", p, LEAPS)
    assert report["outcome"] == "completed" and report["leaps_completed"] == LEAPS
    releases = [e for e in tr.events if e.guard in sec.members]
    y = np.array([float(e.x_plus[1]) for e in releases])
    x0 = np.asarray(m.f("section_release_sliding_to_state")(np.array(report["start"]), p)).ravel()
    return x0, np.array(report["section_points"]), np.diff(np.r_[0.0, y]), [s["modes"] for s in report["stances"]]


def stance_mode_sequence(release, h, shortest=2):
    """A time-stepped stance's case sequence without the runs of at most `shortest` steps (a slip
    reversal passes v_t = 0 within a step or two: one 'stick' step there is the discretization)."""
    out = []
    for mode, steps in release.modes:
        if steps > shortest and (not out or out[-1] != mode):
            out.append(mode)
    return out


@pytest.mark.parametrize("mu", [0.8, 1.5])
def test_finite_friction_time_stepping_agrees_with_the_event_driven_model_at_first_order(mu):
    x0, sections, climb, modes = event_driven_friction(mu)
    errs = []
    for h in FRICTION_STEPS:
        run = timestepped_from(tuple(x0), h, mu)
        assert run.outcome == "completed" and len(run.releases) == LEAPS and run.ambiguous_steps == 0
        st = run.release_states        # (x, y, theta, x_dot, y_dot, theta_dot, tau)
        errs.append([rms(run.climb_per_leap - climb), rms(st[:, 2] - sections[:, 0]),
                     rms(st[:, 5] - sections[:, 1]), rms(st[:, 4] - sections[:, 2]),
                     rms(_wrap(st[:, 6] - sections[:, 3]))])
        # the contact modes of every stance: slip-, stick, slip+ as the event-driven run names them
        assert [stance_mode_sequence(r, h) for r in run.releases] == modes
    errs = np.array(errs)
    ratios = errs[:-1] / errs[1:]
    # halving h halves every difference (first order), the climb's and the release angle's most cleanly
    assert np.all((ratios[:, :2] > 1.6) & (ratios[:, :2] < 2.6)), ratios
    assert np.all((ratios > 1.2) & (ratios < 3.0)), ratios
    # at h = 3.125e-5 s: climb per leap to 40 um rms (climbs of 5-60 mm), release angle to 1 mrad,
    # the tip's sliding speed at release to 3 mm/s
    assert errs[-1, 0] < 4e-5 and errs[-1, 1] < 1e-3 and errs[-1, 3] < 3e-3, errs[-1]


@lru_cache(maxsize=None)
def timestepped_from(x0, h, mu, reading="keep_contact"):
    return simulate_timestepping("dsac", dict(SETTINGS, mu_wall=mu), h=h, leaps=LEAPS, start=np.asarray(x0),
                                 reading=reading)
