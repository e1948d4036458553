"""Orbit diagrams, Lyapunov exponents and Welch spectra (planner.analysis.sweep, planner.analysis.lyapunov,
planner.analysis.spectra) against independent sources.

* Lyapunov spectra of analytic maps: the logistic map at r = 4 (ln 2), the Henon map
  (sum of the exponents = ln b exactly, largest 0.419 from the literature);
* the DSAC's largest exponent at a stable period-1 orbit = ln max|mu| of the shooting
  multipliers (a fixed point's exponents are the logs of its multipliers' moduli);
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
        assert set(a) == {"period", "points", "climb_per_leap", "lyapunov", "count"}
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


def test_sweep_exponent_on_a_periodic_attractor_is_log_of_the_fixed_point_multiplier():
    """Issue 16 item 8: on a detected period-1 attractor the sweep reports log|mu|max from the
    exact monodromy, equal to what find_fixed_point's multipliers give (to 1e-4), not Benettin's
    finite-orbit estimate; the same for the limping period-2 attractor (log|mu|max / 2)."""
    from climb.planner.analysis.sweep import orbit_diagram
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point
    m, p10 = _dsac(10)
    o = find_fixed_point(m, "release", p10, guesses=[DSAC_GUESS])
    pts, _eng = orbit_diagram(m, Section(m, "release"), p10, "omega", [10.0], ics=np.array([DSAC_GUESS]),
                              leaps=260, discard=200, lyapunov_leaps=20)
    a = pts[0].attractors[0]
    assert a.period == 1
    assert abs(a.lyapunov - np.log(o.max_abs_multiplier)) < 1e-4
    limp = LIMP_GUESS
    _m, p23 = _dsac(23.05)
    o2 = find_fixed_point(m, "release", p23, period=2, guesses=[limp])
    pts2, _eng = orbit_diagram(m, Section(m, "release"), p23, "omega", [23.05], ics=np.array([o2.points[0]]),
                               leaps=80, discard=40, lyapunov_leaps=20)
    a2 = pts2[0].attractors[0]
    assert a2.period == 2
    assert abs(a2.lyapunov - np.log(o2.max_abs_multiplier) / 2) < 1e-4
