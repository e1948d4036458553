"""Coulomb friction at the DSAC's tip (issue 16): derived stick / slip modes chosen by the contact
laws at every event. Checked against the contact laws themselves along the orbit, the mu -> inf
limit (the thesis's no-slip pin), a second integrator (scipy DOP853 with its own event location)
and the two simulators (compiled C engine and CasADi) against each other."""
import numpy as np
import pytest

from climb.planner.sim.accuracy import reference_map
from climb.planner.sim.model import load_model
from climb.planner.sim.poincare import Section, poincare_map
from climb.planner.sim.shooting import find_fixed_point


@pytest.fixture(scope="module")
def dsac():
    return load_model("dsac")


def _params(m, mu, omega=10.0):
    return m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": mu})


def _gait(m, mu, omega=10.0):
    p = _params(m, mu, omega)
    sec = Section(m, "release_sliding")
    # the attractor from a start near the no-slip gait, then Newton on it
    s = np.array([0.47, -2.4, 0.0, 3.5])
    r = poincare_map(m, sec, s, p, leaps=200)
    assert r.ok, r.message
    orb = find_fixed_point(m, "release_sliding", p, guesses=[r.s])
    assert orb is not None
    return sec, p, orb


def test_the_slipping_gait_at_mu_08_obeys_the_contact_laws_along_its_orbit(dsac):
    sec, p, orb = _gait(dsac, 0.8)
    mu = 0.8
    r = poincare_map(dsac, sec, orb.points[0], p, leaps=1, record=True, engine="casadi")
    assert r.ok and np.allclose(r.s, orb.points[0], atol=1e-9)
    phases = [seg.phase for seg in r.trajectory.segments]
    assert any("slip" in ph for ph in phases), phases        # the stance slides at mu = 0.8
    for seg in r.trajectory.segments:
        if seg.phase == "flight":
            continue
        f = dsac.f(f"{seg.phase}_contact_force")
        lam = np.array([np.array(f(x, p)[1]).ravel() for x in seg.x[:-1]])   # end event excluded
        ln, lt = lam[:, 0], lam[:, 1]
        assert np.all(ln <= 1e-9), "the wall pulls"
        if "slip" in seg.phase:
            s = 1 if seg.phase.endswith("pos") else -1
            # on the cone's edge, against the sliding
            assert np.allclose(lt, -s * mu * ln, rtol=1e-9, atol=1e-12)
            v = np.array([x[4] for x in seg.x[1:-1]])          # y_dot: the tip's velocity along the wall
            assert np.all(s * v > 0)
        else:
            assert np.all(np.abs(lt) <= mu * np.abs(ln) * (1 + 1e-9) + 1e-12)
    # after the release the tip's acceleration points away from the take-off wall
    rel = [e for e in r.trajectory.events if e.guard in sec.members][0]
    xdd = np.array(dsac.f("flight_rhs")(rel.x_plus, p)).ravel()
    assert xdd[3] >= -1e-9 and rel.x_plus[3] == pytest.approx(0.0, abs=1e-15)


def test_the_friction_gait_is_the_same_by_three_integrations(dsac):
    """compiled engine, CasADi flows and scipy DOP853 (its own event location) on one map."""
    sec, p, orb = _gait(dsac, 0.8)
    s = orb.points[0] + np.array([1e-3, -1e-2, 1e-3, 1e-3])
    a = poincare_map(dsac, sec, s, p, leaps=3, engine="compiled")
    b = poincare_map(dsac, sec, s, p, leaps=3, engine="casadi")
    c, outcome, names = reference_map(dsac, sec, s, p, leaps=3)
    assert a.ok and b.ok and outcome == "completed"
    assert np.allclose(a.s, b.s, rtol=0, atol=1e-9)
    assert np.allclose(a.s, c, rtol=0, atol=1e-7)
    assert [e.guard for e in a.trajectory.events] == names


def test_large_friction_meets_painleves_paradox_at_the_cone(dsac):
    """mu = 10 at omega = 10: near the release the sticking force reaches the cone where the slip
    mode's normal compliance n^T A M^-1 A^T (n - s mu t) is negative (computed here by numpy from
    the mass matrix): the rigid Coulomb model has no unique continuation and the run says so; at
    mu = 3 the same compliance is positive and the gait slides into its release."""
    sec = Section(dsac, "release_sliding")
    s0 = np.array([0.47, -2.4, 0.0, 3.5])
    A = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])     # the tip (x, y) in the coordinates (x, y, theta)
    n, t = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    for mu, painleve in ((10.0, True), (3.0, False)):
        p = _params(dsac, mu)
        r = poincare_map(dsac, sec, s0, p, leaps=3, engine="casadi")
        begins = [e for e in r.trajectory.events if e.guard.endswith(("_begins", "_painleve"))]
        assert begins, [e.guard for e in r.trajectory.events]
        e = begins[0]
        side = 1.0 if "_pos_" in e.guard else -1.0
        M = np.array(dsac.f("stance_mass_matrix")(e.x_minus, p))
        W = n @ A @ np.linalg.solve(M, A.T) @ (n - side * mu * t)
        assert (W <= 0) == painleve
        assert (r.outcome == "painleve_paradox") == painleve and (r.ok != painleve)


def test_infinite_friction_disables_every_slip_mode(dsac):
    """mu = inf (the default): no derived mode is ever entered and the map equals the spec's."""
    p = _params(dsac, np.inf)
    sec = Section(dsac, "release")
    r = poincare_map(dsac, sec, np.array([0.47, -2.42, 3.50]), p, leaps=20)
    assert r.ok and all("slip" not in e.guard and "slip" not in (e.next_phase or "") for e in r.trajectory.events)


def test_simulate_names_each_stances_modes_and_the_friction_it_used(tmp_path):
    """`climb simulate` with a finite mu_wall picks the release_sliding section itself, names each
    stance's modes, and the largest |lambda_t / lambda_n| it reports is the cone's (slip at mu)."""
    import json
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-m", "climb.cli", "simulate", "dsac", "--set", "I1=1e-3", "--set", "omega=10",
                        "--set", "mu_wall=0.8", "--leaps", "30", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["section"] == "release_sliding" and d["leaps_completed"] == 30 and len(d["stances"]) == 30
    for st in d["stances"][5:]:
        assert st["modes"][-1] == "slip+" and "slip-" in st["modes"]
        assert st["max_abs_lambda_t_over_lambda_n"] == pytest.approx(0.8, rel=1e-9)


def test_a_section_that_fixes_the_sliding_velocity_refuses_a_sliding_release(dsac):
    p = _params(dsac, 0.8)
    from climb.planner.sim.model import ModelError
    from climb.planner.sim.simulate import simulate_leaps
    with pytest.raises(ModelError, match="section release fixes y_dot .* use --section release_sliding"):
        simulate_leaps(dsac, "release", p, 5, start=[0.47, -2.4, 3.5])


def test_continuation_in_mu_finds_the_smallest_friction_of_a_stable_climb(dsac):
    """`climb continue dsac --param mu_wall`: the gait at omega = 10, followed across the changes of
    its contact modes, loses stability at a
    Neimark-Sacker bifurcation near mu = 0.6516; checked by direct shooting on either side (the
    largest multiplier modulus crosses 1 there, a complex pair)."""
    import json
    import subprocess
    import sys
    # from mu = 1.5 (the nearer end to the default inf) down, across the two changes of the contact
    # modes (the impact begins to slide at 1.2064, the slip reverses instead of sticking at 0.8290)
    r = subprocess.run([sys.executable, "-m", "climb.cli", "continue", "dsac", "--param", "mu_wall", "--range", "0.3:1.5",
                        "--set", "I1=1e-3", "--set", "omega=10", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    ns = [b for b in d["bifurcations"] if b["type"] == "neimark_sacker"]
    borders = sorted(b["value"] for b in d["bifurcations"] if b["type"] == "border_collision")
    assert len(ns) == 1 and len(borders) == 2 and all("contact modes change" in b["detail"]
                                                       for b in d["bifurcations"] if b["type"] == "border_collision")
    mu_ns = ns[0]["value"]
    pts = [q for b in d["branches"] for q in b["points"]]
    # every point of the three pieces is stable above the Neimark-Sacker value
    assert all(q["stable"] for q in pts if q["value"] > mu_ns + 1e-3)
    orbits = {}
    for mu in (mu_ns + 1e-3, mu_ns - 3e-4):
        near = min(pts, key=lambda q: abs(q["value"] - mu))
        orbits[mu] = find_fixed_point(dsac, "release_sliding", _params(dsac, mu),
                                      guesses=[np.array(near["section_point"])])
        assert orbits[mu] is not None
    above, below = orbits[mu_ns + 1e-3], orbits[mu_ns - 3e-4]
    assert above.max_abs_multiplier < 1 < below.max_abs_multiplier
    lead = max(above.multipliers, key=abs)
    assert abs(lead.imag) > 0.1
    # the summary `climb continue` prints: one stable range from the Neimark-Sacker value across
    # both mode changes, and the smallest friction of a stable climb where the climb per leap
    # changes sign, within a quarter of its bracket of the zero found by shooting (secant steps)
    (rng,) = [r for r in d["stable_ranges"] if r["period"] == 1]
    assert rng["from"] == mu_ns and rng["from_bound"] == "neimark_sacker" and rng["to"] >= 1.5
    (zero,) = rng["climb_changes_sign"]
    assert zero["climbs_towards"] == "increasing"
    a, b = zero["bracket"]

    def climb(mu):
        near = min(pts, key=lambda q: abs(q["value"] - mu))
        return find_fixed_point(dsac, "release_sliding", _params(dsac, mu),
                                guesses=[np.array(near["section_point"])]).climb_per_leap
    ca, cb = climb(a), climb(b)
    for _ in range(4):
        c = b - cb * (b - a) / (cb - ca)
        a, ca, b, cb = b, cb, c, climb(c)
    assert abs(cb) < 1e-6 and abs(zero["value"] - b) < 0.25 * (zero["bracket"][1] - zero["bracket"][0]), (zero, b)


@pytest.mark.parametrize("reading, stepper, event", [(1, "keep_contact", "stance_slip_pos_painleve_leaves"),
                                                     (2, "leave", "stance_painleve_flight_consistent")])
def test_painleves_readings_match_the_time_stepper_at_mu_10(dsac, reading, stepper, event):
    """mu = 10: where the sticking force reaches the cone the slip mode's compliance is negative.
    Reading 1 keeps contact until the cone and then leaves, reading 2 leaves as soon as flight is
    consistent; each is named in the events, and leap by leap its climb and release times converge
    at first order to the Moreau-Jean time-stepper's matching reading (an independent method).
    Both start from a state of the first flight: a start on the release section at the cone's edge
    is a contact state, where the stepper's keep-contact reading may stick a step longer (that
    start alone made a 4.9 mm difference in the first leap)."""
    from climb.planner.sim.simulate import simulate_leaps
    from climb.planner.sim.timestepping import simulate_timestepping
    p = dsac.with_params({"I1": 1e-3, "omega": 10, "mu_wall": 10, "painleve": reading})
    out, tr, sec = simulate_leaps(dsac, "release_sliding", p, 30)
    assert out["outcome"] == "completed" and any(e["guard"] == event for e in out["events"])
    flight = tr.segments[0]
    assert flight.phase == "flight"
    k = len(flight.t) // 2
    t0, x0 = flight.t[k], np.array(flight.x[k])
    releases = [e for e in tr.events if e.guard in sec.members]
    ev_climb = np.diff([e.x_plus[1] for e in releases])
    ev_times = np.array([e.t for e in releases]) - t0
    worst = []
    for h in (1.25e-4, 6.25e-5):
        run = simulate_timestepping("dsac", {"I1": 1e-3, "omega": 10, "mu_wall": 10}, h=h, leaps=30,
                                    reading=stepper, start=x0)
        assert run.outcome == "completed" and len(run.releases) == 30
        # the stepper's first release ends the stance after x0; the event-driven run's releases
        # after its start are the same stances
        climb_diff = np.abs(run.climb_per_leap[1:] - ev_climb[:29])
        time_diff = np.abs(np.array(run.release_times) - ev_times[:30])
        worst.append((climb_diff.max(), time_diff.max(), np.sqrt(np.mean(climb_diff ** 2)), time_diff.mean()))
    (c1, t1, rc1, mt1), (c2, t2, rc2, mt2) = worst
    # within the stepper's resolution at h = 6.25e-5 s: 0.1 mm a leap (climbs of 2-20 mm), 2 steps
    assert c2 < 1e-4 and t2 < 2 * 6.25e-5, worst
    # first order: halving h halves the rms climb and the mean release-time differences (the
    # largest ones depend on where each release falls inside its step)
    assert 1.4 < rc1 / rc2 < 3.0 and 1.4 < mt1 / mt2 < 3.0, worst
