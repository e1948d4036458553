"""Orbit diagrams, Lyapunov exponents and Welch spectra (planner.analysis.sweep, planner.analysis.lyapunov,
planner.analysis.spectra) against independent sources.

* Lyapunov spectra of analytic maps: the logistic map at r = 4 (ln 2), the Henon map
  (sum of the exponents = ln b exactly, largest 0.419 from the literature);
* the DSAC's largest exponent at a stable period-1 orbit = ln max|mu| of the shooting
  multipliers (a fixed point's exponents are the logs of its multipliers' moduli): the sweep's
  exact exponents against `climb fixed-point --json`, Benettin's estimate converging to them as
  the orbit lengthens, and Benettin where no period is detected (Richardson's extrapolation of
  two orbit lengths against the exact value: its error is c / n on a fixed point);
* the orbit diagram at omega = 10 (one period-1 attractor: the shooting fixed point, its
  climb per leap from orbit_at) and at omega = 23.05 (the period-1 gait and the period-2
  "limping" gait coexist: two attractors from two initial conditions);
* Welch spectra: a sampled sum of sines (peaks where they are), the DSAC period-1 gait (no
  power at half the leap frequency) against the period-2 gait (power there);
* the JSON and errors of `climb sweep`.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, model
from test_hybrid import DSAC_GUESS

PY = sys.executable
# a point of the stable period-2 ("limping") DSAC gait at I1 = 1e-3, omega = 23.05 (it exists from the
# fold at 23.0327 to the border collision at 23.0704 where a release sends the tip into the wall), from the
# period-2 branch that `climb continue` follows out of the doubling (a guess for shooting)
LIMP_GUESS = [0.0061, -5.3170, 3.1486]


def test_lyapunov_logistic_map_at_r4_is_ln2():
    from climb.planner.analysis.lyapunov import lyapunov_spectrum

    def step(x):
        return 4 * x * (1 - x), np.array([[4 * (1 - 2 * x[0])]])
    exps, _ = lyapunov_spectrum(step, np.array([0.1234]), 20000, discard=100)
    assert abs(exps[0] - np.log(2)) < 0.01


def test_lyapunov_henon_sum_is_ln_b_and_largest_matches_literature():
    from climb.planner.analysis.lyapunov import lyapunov_spectrum
    a, b = 1.4, 0.3

    def step(x):
        return np.array([1 - a * x[0] ** 2 + x[1], b * x[0]]), np.array([[-2 * a * x[0], 1.0], [b, 0.0]])
    exps, _ = lyapunov_spectrum(step, np.array([0.1, 0.1]), 20000, discard=100)
    assert abs(exps.sum() - np.log(b)) < 1e-9           # |det J| = b at every point
    assert abs(exps[0] - 0.419) < 0.01                   # Sprott (2003): 0.41922


def _dsac(omega):
    m = model("dsac")
    return m, m.with_params({"I1": 1e-3, "omega": omega})


def test_dsac_largest_exponent_at_a_stable_orbit_is_log_of_multiplier_modulus():
    from climb.planner.analysis.lyapunov import largest_exponent
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point
    m, p = _dsac(10)
    o = find_fixed_point(m, "release", p, guesses=[DSAC_GUESS])
    lam = largest_exponent(m, Section(m, "release"), o.points[0], p, iterations=150)
    # a complex pair: the frame rotates, the mean converges like 1/n
    assert abs(lam - np.log(o.max_abs_multiplier)) < 0.02


def test_dsac_lyapunov_spectrum_compiled_monodromy_matches_casadi_monodromy():
    # the compiled engine's monodromy (sensitivities integrated in C, saltation at every
    # event) against planner.sim.poincare.monodromy (CasADi AD of the fixed-step flow): the same
    # exponents along the same 60 leaps from a point off the orbit (the transient included)
    from climb.planner.sim.batch import compiled_engine
    from climb.planner.analysis.lyapunov import lyapunov_spectrum, section_step
    from climb.planner.sim.poincare import Section
    m, p = _dsac(18)
    if compiled_engine(m) is None:
        pytest.skip("no compiled engine here (no C compiler)")
    sec = Section(m, "release")
    s0 = np.array(DSAC_GUESS) + [0.01, 0.05, 0.0]
    ec, xc = lyapunov_spectrum(section_step(m, sec, p, engine="auto"), s0, 60)
    ea, xa = lyapunov_spectrum(section_step(m, sec, p, engine="casadi"), s0, 60)
    assert np.max(np.abs(sec.diff(xc, xa))) < 1e-7
    assert np.all(np.isfinite(ec[:2])) and np.max(np.abs(ec[:2] - ea[:2])) < 1e-6
    assert ec[2] == ea[2] == -np.inf           # the section's images lie on a 2-D surface


def test_orbit_diagram_period_one_at_omega_10():
    from climb.planner.sim.shooting import find_fixed_point
    from climb.planner.analysis.sweep import orbit_diagram
    m, p = _dsac(10)
    o = find_fixed_point(m, "release", p, guesses=[DSAC_GUESS])
    ics = np.array([o.points[0] + [0.02, 0.1, 0.0], o.points[0] + [-0.01, -0.2, 0.05]])
    pts, engine = orbit_diagram(m, "release", p, "omega", [10.0], ics=ics, leaps=160, discard=130,
                                lyapunov_leaps=0)
    (q,) = pts
    assert engine in ("casadi", "compiled")
    assert len(q.attractors) == 1 and q.attractors[0].count == 2 and q.attractors[0].period == 1
    a = q.attractors[0]
    assert np.max(np.abs(a.points[-1] - o.points[0])) < 1e-6
    assert abs(a.climb_per_leap - o.climb_per_leap) < 1e-7


def test_orbit_diagram_finds_the_coexisting_limping_gait_at_omega_23_3():
    from climb.planner.sim.shooting import find_fixed_point
    from climb.planner.analysis.sweep import orbit_diagram
    m, p = _dsac(23.05)
    p1 = find_fixed_point(m, "release", p, guesses=[[0.434, -4.41, 3.5008]])
    p2 = find_fixed_point(m, "release", p, period=2, guesses=[LIMP_GUESS])
    assert p1.stable and p2.stable
    ics = np.array([p1.points[0] + [1e-3, 0, 0], p2.points[0] + [1e-3, 0, 0]])
    pts, _ = orbit_diagram(m, "release", p, "omega", [23.05], ics=ics, leaps=260, discard=230,
                           lyapunov_leaps=0, tol=1e-5)
    periods = sorted(a.period for a in pts[0].attractors)
    assert periods == [1, 2]
    two = [a for a in pts[0].attractors if a.period == 2][0]
    assert abs(two.climb_per_leap - p2.climb_per_leap) < 1e-6
    # "is limping better?": the period-2 gait climbs more per leap than the period-1 gait here
    assert p2.climb_per_leap > p1.climb_per_leap


def test_welch_peaks_of_a_sum_of_sines():
    from climb.planner.analysis.spectra import welch_psd
    fs = 200.0
    t = np.arange(4096) / fs
    f, P = welch_psd(np.sin(2 * np.pi * 7 * t) + 0.1 * np.sin(2 * np.pi * 31 * t), fs)
    assert abs(f[np.argmax(P)] - 7) < fs / 1024 * 2
    second = f[np.argmax(np.where(np.abs(f - 7) > 3, P, 0))]
    assert abs(second - 31) < fs / 1024 * 2


def test_welch_period_two_gait_has_power_at_half_the_leap_frequency():
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point
    from climb.planner.analysis.spectra import orbit_spectrum, peak_power
    m, p = _dsac(23.05)
    sec = Section(m, "release")
    p1 = find_fixed_point(m, "release", p, guesses=[[0.434, -4.41, 3.5008]])
    p2 = find_fixed_point(m, "release", p, period=2, guesses=[LIMP_GUESS])
    s1 = orbit_spectrum(m, sec, p1.points[0], p, leaps=32)
    s2 = orbit_spectrum(m, sec, p2.points[0], p, leaps=32)
    # relative to the fundamental (the leap frequency)
    r1 = peak_power(s1, 0.5) / peak_power(s1, 1.0)
    r2 = peak_power(s2, 0.5) / peak_power(s2, 1.0)
    assert r1 < 1e-3 and r2 > 1e-2


def _climb(*args):
    return subprocess.run([PY, "-m", "climb.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_cli_sweep_json(tmp_path):
    png = tmp_path / "sweep.png"
    r = _climb("sweep", "dsac", "--param", "omega", "--range", "10:10.5:0.5", "--set", "I1=1e-3",
               "--ics", "2", "--guess", ",".join(map(str, DSAC_GUESS)), "--leaps", "150", "--discard", "120",
               "--lyapunov-leaps", "20", "--json", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["model"] == "dsac" and d["parameter"] == "omega"
    assert [q["value"] for q in d["points"]] == [10.0, 10.5]
    for q in d["points"]:
        a = q["attractors"][0]
        assert a["period"] == 1 and a["count"] >= 1 and a["lyapunov"] < 0
        assert set(a) == {"period", "points", "climb_per_leap", "lyapunov", "count", "lyapunov_method",
                          "lyapunov_exponents", "lyapunov_exponents_per_second", "leap_time"}
        assert a["lyapunov_method"] == "exact monodromy of the period-1 orbit"
        # the symmetric period-1 gait is locked to the drive: one leap is half its period, pi / omega
        assert abs(a["leap_time"] - np.pi / q["value"]) < 1e-9
        assert abs(a["lyapunov_exponents_per_second"][0] - a["lyapunov"] / a["leap_time"]) < 1e-12
    assert "per leap" in d["lyapunov_units"]
    assert png.stat().st_size > 10000


@pytest.mark.parametrize("argv,needle", [
    (["sweep", "dsac", "--param", "omega", "--range", "10:11"], "--range expects A:B:STEP"),
    (["sweep", "dsac", "--param", "omega", "--range", "10:11:0.5", "--leaps", "10", "--discard", "10"],
     "must be less than"),
    (["sweep", "dsac", "--param", "bogus", "--range", "10:11:0.5"], "unknown parameter 'bogus'"),
])
def test_cli_sweep_bad_input(argv, needle):
    r = _climb(*argv)
    assert r.returncode != 0 and needle in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_period_detection_is_not_fooled_by_a_slow_flip_convergence():
    """x -> -0.995 x converges to its fixed point while x[i+2] = x[i] to 1e-6 long before
    x[i+1] = x[i]: that is period 1. A genuine 2-cycle (x -> -x about 0.3) stays period 2, and
    a 2-cycle approached slowly (separation tending to 0.2, not 0) stays period 2 too."""
    from types import SimpleNamespace

    from climb.planner.analysis.sweep import detect_period
    sec = SimpleNamespace(angle_index=None, diff=lambda a, b: np.asarray(a, float) - np.asarray(b, float))
    n = 100
    slow = np.array([[5e-5 * (-0.995) ** i] for i in range(n)])
    assert np.max(np.abs(slow[2:] - slow[:-2])) < 1e-6 < np.max(np.abs(slow[1:] - slow[:-1]))
    assert detect_period(sec, slow, np.ones(1)) == 1
    cycle = np.array([[0.3 * (-1) ** i] for i in range(n)])
    assert detect_period(sec, cycle, np.ones(1)) == 2
    approach = np.array([[0.5 + (-1) ** i * (0.1 + 1e-7 * 0.9 ** i)] for i in range(n)])
    assert detect_period(sec, approach, np.ones(1)) == 2


def test_periodic_exponents_of_a_linear_map_are_log_eigenvalues():
    """A linear map x -> A x + b has one fixed point; its exact exponents are log|eig(A)|, and
    Newton from a point far away lands on the fixed point in one step."""
    from climb.planner.analysis.lyapunov import periodic_exponents
    A = np.array([[0.5, 0.3], [-0.2, 0.4]])
    b = np.array([1.0, -2.0])
    exps, mu, s = periodic_exponents(lambda x: (A @ x + b, A), np.array([5.0, 5.0]), 1)
    assert np.allclose(s, np.linalg.solve(np.eye(2) - A, b), atol=1e-12)
    assert np.allclose(exps, np.sort(np.log(np.abs(np.linalg.eigvals(A))))[::-1], atol=1e-14)


def test_sweep_exponents_at_omega_10_are_the_logs_of_climb_fixed_point_multipliers():
    """Issue 16 item 8, through both commands: on the detected period-1 attractor at omega = 10
    every exponent `climb sweep` reports is log|mu_i| of the multipliers `climb fixed-point`
    reports there (to 1e-4 asked; the same shooting gives them to rounding), per second over the
    orbit's duration; the zero multiplier (the section's images lie on a surface) is -inf (null)."""
    r = _climb("sweep", "dsac", "--param", "omega", "--range", "10:10.5:0.5", "--set", "I1=1e-3", "--ics", "1",
               "--guess", ",".join(map(str, DSAC_GUESS)), "--leaps", "260", "--discard", "200",
               "--lyapunov-leaps", "20", "--json")
    assert r.returncode == 0, r.stderr
    a = json.loads(r.stdout)["points"][0]["attractors"][0]
    f = _climb("fixed-point", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--json")
    assert f.returncode == 0, f.stderr
    o = json.loads(f.stdout)
    assert a["period"] == 1 and a["lyapunov_method"] == "exact monodromy of the period-1 orbit"
    assert abs(a["lyapunov"] - np.log(o["max_abs_multiplier"])) < 1e-6
    assert abs(np.log(o["max_abs_multiplier"]) - np.log(0.8421)) < 1e-4 and abs(a["lyapunov"] + 0.1607) > 0.01
    moduli = np.sort(np.abs([complex(re, im) for re, im in o["multipliers"]]))[::-1]
    for lam, lam_s, mod in zip(a["lyapunov_exponents"], a["lyapunov_exponents_per_second"], moduli):
        if mod < 1e-12:
            assert lam is None and lam_s is None
        else:
            assert abs(lam - np.log(mod)) < 1e-6
            assert abs(lam_s - np.log(mod) / o["period_duration"]) < 1e-5
    assert a["lyapunov_exponents"][2] is None        # exactly one zero multiplier
    assert abs(a["leap_time"] - o["period_duration"]) < 1e-9


def test_sweep_exponents_of_the_period_two_attractor_are_log_multipliers_over_two():
    """The limping period-2 attractor at omega = 23.05: log|mu_i| / 2 per leap from the period-2
    orbit shooting finds, per second over the two leaps' duration."""
    from climb.planner.analysis.sweep import orbit_diagram
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point, generic_quantities
    m, p23 = _dsac(23.05)
    o2 = find_fixed_point(m, "release", p23, period=2, guesses=[LIMP_GUESS])
    pts2, _eng = orbit_diagram(m, Section(m, "release"), p23, "omega", [23.05], ics=np.array([o2.points[0]]),
                               leaps=80, discard=40, lyapunov_leaps=20)
    a2 = pts2[0].attractors[0]
    assert a2.period == 2 and a2.exponents.method == "exact monodromy of the period-2 orbit"
    assert abs(a2.lyapunov - np.log(o2.max_abs_multiplier) / 2) < 1e-6
    mu = np.abs(o2.multipliers)
    T = generic_quantities(o2)["period_duration"]
    assert np.allclose(a2.exponents.per_leap[:2], np.log(mu[:2]) / 2, atol=1e-6, rtol=0)
    assert np.allclose(a2.exponents.per_second[:2], np.log(mu[:2]) / T, atol=1e-5, rtol=0)
    assert a2.exponents.per_leap[2] == -np.inf and mu[2] < 1e-12


def test_exact_exponents_without_shooting_agree_with_shooting(monkeypatch):
    """Where shooting finds no orbit the exact exponents come from Newton on the k-fold map with
    the compiled/CasADi monodromy (periodic_exponents): a second path to the same numbers."""
    import climb.planner.sim.shooting as shooting
    from climb.planner.analysis.lyapunov import attractor_exponents
    from climb.planner.sim.poincare import NoOrbit, Section
    m, p = _dsac(10)
    o = shooting.find_fixed_point(m, "release", p, guesses=[DSAC_GUESS])
    sec = Section(m, "release")
    via_shooting = attractor_exponents(m, sec, o.points[0], p, 1, 20)

    def no_orbit(*_a, **_k):
        raise NoOrbit("switched off by the test")
    monkeypatch.setattr(shooting, "find_fixed_point", no_orbit)
    via_newton = attractor_exponents(m, sec, o.points[0] + [1e-4, -1e-3, 0.0], p, 1, 20)
    assert "Newton on the 1-fold map: switched off by the test" in via_newton.method
    assert np.max(np.abs(via_newton.per_leap[:2] - via_shooting.per_leap[:2])) < 1e-8
    assert abs(via_newton.leap_time - via_shooting.leap_time) < 1e-9


def test_benettin_converges_to_the_exact_exponent_as_the_orbit_lengthens():
    """On the period-1 orbit at omega = 10, Benettin's estimate (the frame rotated by the complex
    pair, mean error c(n) / n) approaches the exact log|mu|max: error decreasing over 100, 400,
    1600 leaps, and 100 leaps' error is what made the sweep report -0.1607 before."""
    from climb.planner.analysis.lyapunov import lyapunov_spectrum, section_step
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point
    m, p = _dsac(10)
    o = find_fixed_point(m, "release", p, guesses=[DSAC_GUESS])
    exact = np.log(o.max_abs_multiplier)
    step = section_step(m, Section(m, "release"), p)
    err = [abs(lyapunov_spectrum(step, o.points[0], n)[0][0] - exact) for n in (100, 400, 1600)]
    assert err[0] > 0.01 and err[0] > err[1] > err[2] and err[2] < 5e-4


def test_sweep_uses_benettin_where_no_period_is_detected():
    """With max_period = 1 the limping period-2 gait is an attractor of no detected period: the
    sweep falls back to Benettin over --lyapunov-leaps. On a periodic orbit Benettin's mean is
    exact + c / n (the frame converges geometrically), so two orbit lengths are checked against a
    second method: Richardson's 2 B(2n) - B(n) against the exact log|mu_i| / 2 of shooting."""
    from climb.planner.analysis.sweep import orbit_diagram
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point, generic_quantities
    m, p = _dsac(23.05)
    o2 = find_fixed_point(m, "release", p, period=2, guesses=[LIMP_GUESS])
    sec = Section(m, "release")
    est = {}
    for n in (400, 800):
        pts, _e = orbit_diagram(m, sec, p, "omega", [23.05], ics=np.array([o2.points[0]]), leaps=60, discard=40,
                                max_period=1, lyapunov_leaps=n)
        (a,) = pts[0].attractors
        assert a.period is None and a.exponents.method == f"Benettin over {n} leaps"
        assert abs(a.exponents.leap_time - generic_quantities(o2)["period_duration"] / 2) < 1e-9
        assert np.allclose(a.exponents.per_second[:2], a.exponents.per_leap[:2] / a.exponents.leap_time)
        est[n] = a.exponents.per_leap[:2]
    exact = np.sort(np.log(np.abs(o2.multipliers[:2])) / 2)[::-1]
    assert np.max(np.abs(est[400] - exact)) > 1e-3          # an estimate, not the exact value
    assert np.max(np.abs(2 * est[800] - est[400] - exact)) < 1e-5
