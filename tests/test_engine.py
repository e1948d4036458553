"""The compiled hybrid engine (generated/<model>/<model>_engine.c via planner.sim.engine) against
independent sources:

* the scipy event-located simulator of test_hybrid (RefSim: solve_ivp DOP853 at rtol 1e-12 with
  terminal directed events) and the CasADi Simulator, over 20 leaps of the DSAC, ParkourBot
  and SLIP gaits: event sequence, event times, post-event states and section points to 1e-9;
* central finite differences of the compiled map for its monodromy (saltation matrices),
  and the CasADi monodromy (AD of the fixed-step flow) on the same orbit;
* named outcomes on section points across each model's search box, point by point against
  the CasADi Simulator; the friction cone; the thesis's lenient contact reading;
* the DTAR (no guards): its one flow against scipy over the phase timeout;
* -std=c99 -Wall -Wextra -Werror -pedantic for every model in double and float;
* the build cache (concurrent builds, atomic rename) and the no-compiler fallback.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from functools import lru_cache

import numpy as np
import pytest

from conftest import MODELS, ROOT, model
from test_hybrid import RefSim, _vec, gait, slip_params

PY = sys.executable
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-c"]


def engine(m):
    from climb.planner.sim.engine import load_engine
    eng = load_engine(m)
    assert eng is not None, "the compiled engine did not build (is a C compiler installed?)"
    return eng


@lru_cache(maxsize=None)
def gait3(name):
    """(model, params, Section, s*, x0) of the stable period-1 gaits of dsac, parkourbot, slip."""
    if name in ("dsac", "parkourbot"):
        return gait(name)
    from climb.planner.sim.poincare import Section
    from climb.planner.sim.shooting import find_fixed_point
    m, p = slip_params()
    o = find_fixed_point(m, "apex", p, guesses=[[0.95]])
    sec = Section(m, "apex")
    s = np.array(o.points[0], float)
    return m, p, sec, s, _vec(sec.to_state(s, p))


class _Shifted:
    def __init__(self, e, dt):
        self.guard, self.x_plus, self.t = e.guard, e.x_plus, e.t + dt


def ref_leaps(m, x0, sec, p, leaps):
    """The scipy reference over `leaps` leaps as one-leap runs chained at the section (RefSim arms
    the stop guard only after its first segment, which a section guard into the same phase, the
    SLIP apex, needs after every crossing)."""
    events, t, x = [], 0.0, x0
    for _ in range(leaps):
        ev, out, _ = RefSim(m).simulate(x, sec.phase, p, sec.guard, 1)
        events += [_Shifted(e, t) for e in ev]
        if out != "completed":
            return events, out
        t, x = events[-1].t, ev[-1].x_plus
    return events, "completed"


def c_events(m, x0, phase, p, stop_guard, stops, friction=None, strict_entry=True):
    eng = engine(m)
    outcome, *_ = eng.simulate(phase, x0, p, stop_guard=stop_guard, stops=stops, friction=friction,
                               strict_entry=strict_entry)
    return outcome, eng.events()[0]


@pytest.mark.parametrize("cc_flags", [[], ["-Dcasadi_real=float"]], ids=["double", "float"])
@pytest.mark.parametrize("name", MODELS)
def test_engine_compiles_strict_c99(name, cc_flags, tmp_path):
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "no C compiler"
    d = ROOT / "generated" / name
    for src in (f"{name}_engine.c", f"{name}_engine_functions.c"):
        r = subprocess.run([cc, *CFLAGS, *cc_flags, str(d / src), "-o", str(tmp_path / (src + ".o"))],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr[:2000]


@pytest.mark.parametrize("name", ["dsac", "parkourbot", "slip"])
def test_twenty_leaps_compiled_casadi_scipy_agree(name):
    from climb.planner.sim.hybrid import Simulator
    m, p, sec, s, x0 = gait3(name)
    outcome, ce = c_events(m, x0, sec.phase, p, sec.guard, 20)
    tr = Simulator(m).simulate(x0, sec.phase, p, stop_guard=sec.guard, stops=20, record=False)
    ref, rout = ref_leaps(m, x0, sec, p, 20)
    assert outcome == tr.outcome == rout == "completed"
    assert [e["guard"] for e in ce] == [e.guard for e in tr.events] == [e.guard for e in ref]
    assert sum(e["guard"] == sec.guard for e in ce) == 20
    for other, label in ((ref, "scipy"), (tr.events, "casadi")):
        dt = max(abs(a["t"] - b.t) for a, b in zip(ce, other))
        dx = max(np.max(np.abs(a["x_plus"] - b.x_plus)) for a, b in zip(ce, other))
        ds = max(np.max(np.abs(sec.diff(_vec(sec.from_state(a["x_plus"], p)), _vec(sec.from_state(b.x_plus, p)))))
                 for a, b in zip(ce, other) if a["guard"] == sec.guard)
        print(f"{name}: compiled vs {label} over 20 leaps: |dt| {dt:.2e} s, |dx+| {dx:.2e}, |ds| {ds:.2e}")
        assert dt < 1e-9 and dx < 1e-9 and ds < 1e-9, (label, dt, dx, ds)


@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_recorded_samples_lie_on_the_scipy_trajectory(name):
    """poincare_map(record=True) samples every accepted step and 3 dense-output points inside it;
    each sample agrees with scipy's dense output of the same phase (RefSim) to 1e-9."""
    from climb.planner.sim.poincare import poincare_map
    m, p, sec, s, x0 = gait(name)
    r = poincare_map(m, sec, s, p, leaps=2, record=True)
    _ev, out, sols = RefSim(m).simulate(x0, sec.phase, p, sec.guard, 2)
    assert r.ok and out == "completed"
    assert [g.phase for g in r.trajectory.segments] == [ph for ph, _p, _s in sols]
    worst, n = 0.0, 0
    for seg, (_ph, _pp, sol) in zip(r.trajectory.segments, sols):
        assert np.all(np.diff(seg.t) > 0) and len(seg.t) >= 5
        for t, x in zip(seg.t, seg.x):
            ref = sol.sol(min(max(t, sol.t[0]), sol.t[-1]))[:len(x)]
            worst = max(worst, float(np.max(np.abs(ref - x))))
            n += 1
    print(f"{name}: {n} samples, largest difference from scipy {worst:.2e}")
    assert worst < 1e-9


@pytest.mark.parametrize("name", ["dsac", "parkourbot", "slip"])
def test_events_lie_on_their_guards_to_1e12_of_the_phase(name):
    """At every located event g(x-) = 0 to within a time error |g| / |dg/dt| of 1e-12 of the phase."""
    m, p, sec, s, x0 = gait3(name)
    _out, ce = c_events(m, x0, sec.phase, p, sec.guard, 5)
    t_prev = 0.0
    for e in ce:
        g = float(m.functions[f"guard_{e['guard']}"](e["x_minus"], p))
        dg = _vec(m.functions[f"guard_{e['guard']}_jac"](e["x_minus"], p))
        f = _vec(m.functions[f"{e['phase']}_rhs"](e["x_minus"], p))
        dt_err = abs(g) / abs(dg @ f)
        assert dt_err <= 1e-12 * max(e["t"] - t_prev, 1e-3), (e["guard"], dt_err)
        t_prev = e["t"]


@pytest.mark.parametrize("name", ["dsac", "parkourbot", "slip"])
def test_monodromy_matches_finite_differences_and_casadi(name):
    from climb.planner.sim.poincare import monodromy, poincare_map
    m, p, sec, s, _x = gait3(name)
    eng = engine(m)
    s1, oc, M = eng.map(sec.name, s, p, monodromy=True)
    assert oc == "completed"
    ns = len(s)
    fd = np.zeros((ns, ns))
    for j in range(ns):
        h = 1e-6 * max(1.0, abs(s[j]))
        e = np.zeros(ns)
        e[j] = h
        sp, o1, _ = eng.map(sec.name, s + e, p)
        sm, o2, _ = eng.map(sec.name, s - e, p)
        assert o1 == o2 == "completed"
        fd[:, j] = sec.diff(sp, sm) / (2 * h)
    err = np.max(np.abs(M - fd)) / max(1.0, np.max(np.abs(M)))
    r = poincare_map(m, sec, s, p, engine="casadi")
    Mc = monodromy(m, sec, r.trajectory, s, p)
    err_c = np.max(np.abs(M - Mc)) / max(1.0, np.max(np.abs(M)))
    print(f"{name}: monodromy vs central differences {err:.2e}, vs CasADi AD {err_c:.2e}")
    assert err < 1e-6 and err_c < 1e-8
    # the multipliers: the same spectrum as the CasADi path
    mu, mu_c = np.sort_complex(np.linalg.eigvals(M)), np.sort_complex(np.linalg.eigvals(Mc))
    assert np.max(np.abs(mu - mu_c)) < 1e-7


@pytest.mark.parametrize("name", ["dsac", "parkourbot", "slip_hopper"])
def test_outcomes_across_the_search_box_match_casadi(name, full):
    """Point by point over a Sobol sample of the section's search box: the same named outcome
    (never reached, fell back, zero-length stance, collapse, ...) and the same image."""
    from scipy.stats import qmc

    from climb.planner.sim.batch import batch_map
    m = model(name)
    p = slip_params()[1] if name == "slip_hopper" else (m.with_params({"I1": 1e-3, "omega": 10})
                                                        if name == "dsac" else m.default_params())
    sname = m.desc["section_order"][0]
    lo, hi = (np.array(v).ravel() for v in m.functions[f"section_{sname}_search_box"](p))
    ns = len(lo)
    n = 64 if full else 32
    # a box twice as large as the search box, so that failures are sampled as well
    mid, half = (lo + hi) / 2, (hi - lo)
    pts = qmc.scale(qmc.Sobol(ns, scramble=True, seed=3).random(n), mid - half, mid + half) if ns > 1 \
        else (mid - half + 2 * half * (np.arange(n) + 0.5) / n)[:, None]
    rc = batch_map(m, sname, pts, p, engine="compiled")
    rp = batch_map(m, sname, pts, p, engine="casadi")
    assert rc.engine == "compiled" and rp.engine == "casadi"
    assert rc.outcomes == rp.outcomes
    ok = rc.ok
    print(f"{name}: outcomes {sorted(set(rc.outcomes))}")
    assert ok.any() and (~ok).any(), "the sample should contain completed and failed maps"
    assert np.max(np.abs(rc.images[ok] - rp.images[ok])) < 1e-8
    assert np.all(np.isnan(rc.images[~ok]))


@pytest.mark.parametrize("case, scale, outcome", [("fell_back", [1, 20, 1], "fell_back_to_takeoff_wall"),
                                                  ("zero_length", [1, -20, 1], "zero_length_stance")])
def test_dsac_named_outcomes_match_scipy(case, scale, outcome):
    m, p, sec, s, _x = gait("dsac")
    x0 = _vec(sec.to_state(s * scale, p))
    out, ce = c_events(m, x0, "flight", p, "release", 1)
    ref, rout, _ = RefSim(m).simulate(x0, "flight", p, "release", 1)
    assert out == rout == outcome
    assert abs(ce[-1]["t"] - ref[-1].t) < 1e-9


def test_dsac_never_reached_wall_and_start_on_takeoff_wall():
    m = model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10, "A": 0.0})
    out, ce = c_events(m, np.array([0.0, 0.0, 0.47, 0.0, 0.0, 0.0, 3.5]), "flight", p, "release", 1)
    assert out == "never_reached_wall"
    assert ce[-1]["t"] >= float(m.functions["flight_max_duration"](p)) - 1e-9
    p = m.with_params({"I1": 1e-3, "omega": 10})
    d = float(p[m.param_index("d_wall")])
    out, ce = c_events(m, np.array([-d, 0.0, 0.47, -0.05, 0.0, -2.4, 3.5]), "flight", p, "release", 1)
    assert out == "fell_back_to_takeoff_wall" and ce[-1]["t"] == 0.0


def test_friction_cone_left_where_the_casadi_simulator_leaves_it():
    from climb.planner.sim.hybrid import Simulator
    m, p, sec, s, x0 = gait("dsac")
    for mu in (0.05, 1.0, 5.0):
        out, ce = c_events(m, x0, "flight", p, "release", 2, friction=mu)
        tr = Simulator(m).simulate(x0, "flight", p, stop_guard="release", stops=2, record=False, friction=mu)
        assert out == tr.outcome == "left_friction_cone"
        lam = _vec(m.functions["stance_contact_force"](ce[-1]["x_minus"], p)[1])
        assert abs(ce[-1]["t"] - tr.events[-1].t) < 1e-9
        if mu > 0.05:   # left inside the stance, on the cone's boundary
            assert abs(abs(lam[1]) + mu * lam[0]) < 1e-8 * abs(lam[1])


def test_lenient_contact_reading_matches_casadi():
    """strict_entry=False (the thesis's adhesive reading): a stance that starts pulling goes on."""
    from climb.planner.sim.hybrid import Simulator
    m, p, sec, s, _x = gait("dsac")
    x0 = _vec(sec.to_state(s * [1, -20, 1], p))
    out, ce = c_events(m, x0, "flight", p, "release", 1, strict_entry=False)
    tr = Simulator(m, strict_entry=False).simulate(x0, "flight", p, stop_guard="release", stops=1, record=False)
    assert out == tr.outcome and out != "zero_length_stance"
    assert [e["guard"] for e in ce] == [e.guard for e in tr.events]
    assert max(abs(a["t"] - b.t) for a, b in zip(ce, tr.events)) < 1e-9


def test_dtar_flow_matches_scipy_over_its_timeout():
    """The DTAR has no guards: the engine is its flow; the run ends by the phase timeout."""
    from scipy.integrate import solve_ivp
    m = model("dtar")
    p = m.default_params()
    eng = engine(m)
    x0 = np.array([0.3, 0.0])
    out, phase, t, x, _J = eng.simulate("rotation", x0, p)
    assert out == "no_event_in_rotation" and phase == "rotation"
    T = 200.0 * float(np.array(m.functions["scales"](p)).ravel()[1])
    assert T <= t < T * 1.1
    f = m.functions["rotation_rhs"]
    ref = solve_ivp(lambda _t, z: _vec(f(z, p)), (0, t), x0, method="DOP853", rtol=1e-12, atol=1e-13)
    assert np.max(np.abs(ref.y[:, -1] - x)) < 1e-8 * max(1.0, np.max(np.abs(x)))


def test_mass_matrix_not_positive_definite_in_both_engines():
    """Zero masses and inertias (singular), a negative inertia (indefinite): both engines name the
    outcome of planner.sim.integrate.mass_matrix_problem; a positive definite one completes."""
    from climb.planner.sim.batch import batch_map
    from climb.planner.sim.integrate import mass_matrix_problem
    m, p, sec, s, x0 = gait("dsac")
    singular, indefinite = p.copy(), p.copy()
    for name in ("m1", "m2", "I1", "I2"):
        singular[m.param_index(name)] = 0.0
    indefinite[m.param_index("I2")] = -1.0
    assert "singular" in mass_matrix_problem(m, "flight", x0, singular)
    assert "indefinite" in mass_matrix_problem(m, "flight", x0, indefinite)
    for eng in ("compiled", "casadi"):
        r = batch_map(m, "release", [s, s, s], [p, singular, indefinite], engine=eng)
        assert r.outcomes == ["completed"] + ["mass_matrix_not_positive_definite"] * 2, (eng, r.outcomes)


def test_batch_threads_and_per_point_parameters():
    m, p, sec, s, _x = gait("dsac")
    eng = engine(m)
    rng = np.random.default_rng(1)
    S = s + 1e-3 * rng.standard_normal((40, 3))
    P = np.tile(p, (40, 1))
    P[::2, m.param_index("omega")] = 10.5
    a, oa = eng.batch_map("release", S, P, threads=1)
    b, ob = eng.batch_map("release", S, P, threads=2)
    assert oa == ob and np.array_equal(a, b, equal_nan=True)
    for i in (0, 1):
        one, oc, _ = eng.map("release", S[i], P[i])
        assert oc == oa[i] and np.array_equal(one, a[i], equal_nan=True)
    assert np.max(np.abs(a[0] - a[1])) > 1e-4     # the two omegas give different images


def test_fixed_point_from_the_compiled_newton_is_the_shooting_one():
    """find_fixed_point runs Newton on the compiled map; the CasADi shooting finds the same orbit."""
    from climb.planner.sim.shooting import find_fixed_point
    m, p, sec, s, _x = gait("dsac")
    o = find_fixed_point(m, "release", p, guesses=[s + 1e-3], warmup=0)
    eng = engine(m)
    s1, oc, _ = eng.map("release", o.points[0], p)
    assert oc == "completed" and np.max(np.abs(sec.diff(s1, o.points[0]))) < 1e-10
    assert np.max(np.abs(sec.diff(o.points[0], s))) < 1e-9


_BUILD = """
import sys
from climb.planner.sim.model import load_model
from climb.planner.sim.engine import load_engine
eng = load_engine(load_model(sys.argv[1]))
print("none" if eng is None else eng.lib_path)
"""


def test_concurrent_builds_share_one_cached_library(tmp_path):
    env = {**os.environ, "CLIMB_CACHE": str(tmp_path)}
    procs = [subprocess.Popen([PY, "-c", _BUILD, "slip_hopper"], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [pr.communicate(timeout=300) for pr in procs]
    paths = {o[0].strip() for o in outs}
    assert all(pr.returncode == 0 for pr in procs), outs
    assert len(paths) == 1 and "none" not in paths
    assert [f.name for f in tmp_path.iterdir()] == [os.path.basename(paths.pop())]   # no half-written files


_MAP_ONE = _BUILD + """
import numpy as np
m = load_model("dsac")
p = m.with_params({"I1": 1e-3, "omega": 10.0})
s1, oc, _ = eng.map("release", [0.47084664225296733, -2.4173557140460034, 3.4994116861035054], p)
print(oc, *[repr(float(v)) for v in s1])
"""


def test_native_and_portable_builds_agree_and_a_refusing_compiler_gets_the_portable_one(tmp_path):
    """The machine-specific library (FMA, -march=native) and the portable one are cached apart
    and agree to rounding; a compiler that refuses the native flags still builds the portable
    library (the fallback of planner.sim.engine.build_library)."""
    fake_cc = tmp_path / "cc-without-native"
    real = shutil.which("cc") or shutil.which("gcc")
    fake_cc.write_text(f"#!/bin/sh\nfor a in \"$@\"; do [ \"$a\" = -march=native ] && exit 1; done\nexec {real} \"$@\"\n")
    fake_cc.chmod(0o755)
    runs = {}
    for tag, extra in (("native", {}), ("portable", {"CLIMB_NATIVE": "0"}), ("refusing", {"CC": str(fake_cc)})):
        env = {**os.environ, "CLIMB_CACHE": str(tmp_path / tag), **extra}
        r = subprocess.run([PY, "-c", _MAP_ONE, "dsac"], env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0 and not r.stderr.strip(), r.stderr
        path, rest = r.stdout.splitlines()
        runs[tag] = (os.path.basename(path), rest.split())
    assert runs["native"][0] != runs["portable"][0]           # different flags, different cache keys
    for tag in runs:
        assert runs[tag][1][0] == "completed"
    a, b, c = (np.array([float(v) for v in runs[t][1][1:]]) for t in ("native", "portable", "refusing"))
    assert np.max(np.abs(a - b)) < 1e-11
    assert np.array_equal(b, c)                            # the refused native flags left the portable build


def test_no_compiler_warns_once_and_falls_back(tmp_path):
    code = _BUILD + """
import numpy as np
from climb.planner.sim.batch import batch_map
m = load_model(sys.argv[1])
r = batch_map(m, "apex", np.array([[0.95]]))
print(r.engine)
"""
    env = {**os.environ, "CLIMB_CACHE": str(tmp_path), "CC": str(tmp_path / "no-such-cc")}
    r = subprocess.run([PY, "-c", code, "slip_hopper"], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["none", "casadi"]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "no C compiler" in lines[0]


def test_spec_with_a_ten_times_too_long_time_scale_is_still_accurate(tmp_path):
    """The fixed-step CasADi flow follows the declared time scale and misses the orbit of a spec
    that declares ten times too long a one (test_trust); the compiled engine's steps are
    error-controlled: the same spec gives the shipped model's orbit to its tolerance."""
    from climb.modelgen.emit import write_spec
    from climb.modelgen.spec import spec_path
    from climb.planner.sim.model import load_model
    from climb.planner.sim.shooting import find_fixed_point
    text = spec_path("dsac").read_text()
    assert text.count('time = "1/omega"') == 1
    (tmp_path / "dsac.toml").write_text(text.replace('time = "1/omega"', 'time = "10/omega"'))
    write_spec(tmp_path / "dsac.toml", tmp_path / "root")
    fast = load_model("dsac", root=tmp_path / "root")
    true = find_fixed_point(model("dsac"), "release", model("dsac").with_params({"I1": 1e-3, "omega": 10}),
                            guesses=[[0.4708, -2.4174, 3.4994]])
    o = find_fixed_point(fast, "release", fast.with_params({"I1": 1e-3, "omega": 10}),
                         guesses=[[0.4708, -2.4174, 3.4994]])
    err = np.max(np.abs(o.points[0] - true.points[0]) / (1e-12 + 1e-10 * np.abs(true.points[0])))
    assert err <= 1.0, err
    assert np.max(np.abs(o.multipliers - true.multipliers)) < 1e-8
