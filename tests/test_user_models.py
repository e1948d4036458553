"""A robot that is not the thesis's, from its spec alone (issue 20): the compass-gait walker of
Goswami, Thuilot and Espiau (1996) on a slope, written in stance-foot coordinates
(tests/specs/walker.toml: base x, y of the stance foot, a flip that moves them to the other foot,
the heel strike enabled only once the swing foot is ahead, normals and guards on a slope surface).

The independent source is a second implementation written here from the textbook model: two
pinned-pendulum coordinates (no x, y), Lagrange's equations by hand, the heel strike located in
two stages (the legs pass, then theta_s + theta_w = 2 slope), and the impact from the two
conservation laws of angular momentum (the whole walker about the new foot, the old stance leg
about the hip), all integrated by scipy's solve_ivp at 1e-12.
"""
from __future__ import annotations

import io
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from climb.modelgen.emit import write_spec
from climb.modelgen.linsolve import LinearSystem
from climb.modelgen.mechanics import derive
from climb.modelgen.spec import load_spec
from climb.planner.sim.model import ModelError, load_model, resolve_model

WALKER_SPEC = Path(__file__).parent / "specs" / "walker.toml"
PY = sys.executable


# -- the independent compass gait --------------------------------------------------------------
class CompassGait:
    def __init__(self, m=5.0, mH=10.0, a=0.5, b=0.5, g=9.81, slope=math.radians(3)):
        self.m, self.mH, self.a, self.b, self.g, self.slope = m, mH, a, b, g, slope
        self.l = a + b

    def rhs(self, _t, z):
        m, mH, a, b, g, l = self.m, self.mH, self.a, self.b, self.g, self.l
        ts, tw, dts, dtw = z
        c, s = math.cos(ts - tw), math.sin(ts - tw)
        M = np.array([[m * a * a + (mH + m) * l * l, -m * l * b * c], [-m * l * b * c, m * b * b]])
        f = np.array([m * l * b * s * dtw ** 2 + g * (m * a + (mH + m) * l) * math.sin(ts),
                      -m * l * b * s * dts ** 2 - g * m * b * math.sin(tw)])
        return np.r_[dts, dtw, np.linalg.solve(M, f)]

    def points(self, ts, tw, dts, dtw, foot=(0.0, 0.0)):
        """Positions and velocities of the stance leg's mass, the hip and the swing leg's mass."""
        a, b, l = self.a, self.b, self.l
        u = lambda th: np.array([math.sin(th), math.cos(th)])         # noqa: E731
        du = lambda th: np.array([math.cos(th), -math.sin(th)])       # noqa: E731
        foot = np.asarray(foot, float)
        r = [foot + a * u(ts), foot + l * u(ts), foot + l * u(ts) - b * u(tw)]
        v = [a * dts * du(ts), l * dts * du(ts), l * dts * du(ts) - b * dtw * du(tw)]
        return r, v

    def impact(self, z):
        """Post-impact (theta_s, theta_w, rates) and the new foot: the legs swap, the angular
        momentum of the walker about the new foot and of the old stance leg about the hip stay."""
        m, mH = self.m, self.mH
        masses = [m, mH, m]
        cross = lambda p, q: p[0] * q[1] - p[1] * q[0]                # noqa: E731
        ts, tw, dts, dtw = z
        r, v = self.points(ts, tw, dts, dtw)
        foot = r[1] - self.l * np.array([math.sin(tw), math.cos(tw)])
        L_foot = sum(mi * cross(ri - foot, vi) for mi, ri, vi in zip(masses, r, v))
        L_hip = m * cross(r[0] - r[1], v[0])

        def residual(w):
            r2, v2 = self.points(tw, ts, w[0], w[1], foot=foot)
            return np.array([sum(mi * cross(ri - foot, vi) for mi, ri, vi in zip(masses, r2, v2)) - L_foot,
                             m * cross(r2[2] - r2[1], v2[2]) - L_hip])
        A = np.column_stack([residual(e) - residual(np.zeros(2)) for e in np.eye(2)])
        w = np.linalg.solve(A, -residual(np.zeros(2)))
        return np.array([tw, ts, w[0], w[1]]), foot

    def step(self, s):
        """Section point (theta_s, theta_s_dot, theta_w_dot) just after heel strike -> the next, and
        the step's duration."""
        ts, dts, dtw = s
        z = np.array([ts, 2 * self.slope - ts, dts, dtw])
        passing = lambda _t, z: z[0] - z[1]                           # noqa: E731
        passing.terminal, passing.direction = True, 1
        s1 = solve_ivp(self.rhs, (0, 20), z, events=passing, rtol=1e-12, atol=1e-12, method="DOP853")
        strike = lambda _t, z: z[0] + z[1] - 2 * self.slope           # noqa: E731
        strike.terminal, strike.direction = True, 1
        t1, z1 = s1.t_events[0][0], s1.y_events[0][0]
        s2 = solve_ivp(self.rhs, (t1, t1 + 20), z1, events=strike, rtol=1e-12, atol=1e-12, method="DOP853")
        zp, _foot = self.impact(s2.y_events[0][0])
        return np.array([zp[0], zp[2], zp[3]]), float(s2.t_events[0][0])

    def fixed_point(self, guess):
        s = fsolve(lambda q: self.step(q)[0] - q, guess, xtol=1e-13)
        J = np.zeros((3, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1e-6
            J[:, k] = (self.step(s + e)[0] - self.step(s - e)[0]) / 2e-6
        mu = np.linalg.eigvals(J)
        return s, mu[np.argsort(-np.abs(mu))]


# -- the user's model, derived once ---------------------------------------------------------------
@pytest.fixture(scope="module")
def walker_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    log = io.StringIO()
    t0 = time.perf_counter()
    write_spec(WALKER_SPEC, root, log=log)
    return root, time.perf_counter() - t0, log.getvalue()


@pytest.fixture(scope="module")
def walker(walker_root):
    return load_model("walker", models=walker_root[0])


def _climb(*args, cwd=None, env=None):
    e = dict(os.environ, **(env or {}))
    r = subprocess.run([PY, "-m", "climb.cli", *args], capture_output=True, text=True, timeout=900, cwd=cwd, env=e)
    return r.returncode, r.stdout, r.stderr


def test_walker_in_stance_foot_coordinates_derives_in_under_30_s(walker_root):
    root, seconds, log = walker_root
    assert seconds < 30, f"{seconds:.1f} s"
    assert (root / "walker" / "model.json").exists() and (root / "walker" / "walker_engine.c").exists()
    # every stage printed its time
    stages = [ln.split(": ", 1)[1].rsplit(" ", 2)[0] for ln in log.splitlines()]
    assert stages == ["reading the spec", "equations of motion", "resets", "nondimensional groups and equations",
                      "CasADi functions", "equations.md", "C code of the functions", "compiled engine"]
    # the stages' times are printed to 0.01 s: their sum may exceed the total by half that per stage
    assert sum(float(ln.rsplit(" ", 2)[1]) for ln in log.splitlines()) <= seconds + 0.005 * len(stages)
    # the heel strike's 4 x 4 impact system is over the budget: kept as A x = b, solved at run time
    _phases, resets = derive(load_spec(WALKER_SPEC))
    (system,) = resets["heel_strike"].solves
    assert isinstance(system, LinearSystem) and system.A.shape == (4, 4) and resets["heel_strike"].impact_qd is None
    assert r"\dot{\theta_{s}}^{+}" in (root / "walker" / "equations.md").read_text()


def test_walker_heel_strike_is_the_impact_of_angular_momentum_conservation(walker):
    """The run-time solve of the reset against the two conservation laws, at pre-impact states."""
    cg = CompassGait()
    rng = np.random.default_rng(3)
    f = walker.f("reset_heel_strike")
    for _ in range(5):
        alpha = rng.uniform(0.1, 0.4)
        ts, tw = cg.slope + alpha, cg.slope - alpha
        dts, dtw = rng.uniform(0.5, 2.0), rng.uniform(-2.0, 2.0)
        x0, y0 = rng.uniform(-1, 1), rng.uniform(-1, 1)
        x = np.array([x0, y0, ts, tw, 0.0, 0.0, dts, dtw])
        out = np.array(f(x, walker.params)).ravel()
        zp, foot = cg.impact([ts, tw, dts, dtw])
        assert out[:2] == pytest.approx(np.array([x0, y0]) + foot, abs=1e-13)
        assert out[2:4] == pytest.approx(zp[:2], abs=1e-15)
        assert out[4:6] == pytest.approx([0.0, 0.0], abs=1e-12)       # the new stance foot stops
        assert out[6:8] == pytest.approx(zp[2:], rel=1e-12, abs=1e-13)


def test_walker_fixed_point_without_a_guess_is_the_stable_gait_of_the_independent_walker(walker):
    from climb.planner.sim.accuracy import find_verified_fixed_point
    from climb.planner.sim.shooting import orbit_to_dict
    cg = CompassGait()
    orbit = find_verified_fixed_point(walker, "step", walker.params)
    s, mu = cg.fixed_point(orbit.points[0])
    assert orbit.stable and orbit.max_abs_multiplier < 1
    assert orbit.points[0] == pytest.approx(s, abs=1e-9)
    assert orbit.multipliers == pytest.approx(mu, abs=1e-6)
    d = orbit_to_dict(walker, orbit)
    # names for any robot: the step's duration by its phase's name, the height lost per step
    _s1, T = cg.step(s)
    assert d["phase_durations"] == {"stance": pytest.approx(T, rel=1e-9)}
    assert d["period_duration"] == pytest.approx(T, rel=1e-9)
    half = cg.slope - s[0]                    # half the angle between the legs at heel strike
    assert d["height_change_per_period"] == pytest.approx(-2 * cg.l * math.sin(half) * math.sin(cg.slope), rel=1e-9)
    assert d["climb_per_leap"] == d["height_change_per_period"] and d["flight_time"] == 0.0   # the old keys stay
    # the search found the unstable gait too: reported, not returned
    assert d["orbits_found"] == 2 and len(d["other_orbits"]) == 1
    other = orbit.others[0]
    assert not other.stable
    s2, mu2 = cg.fixed_point(other.points[0])
    assert other.points[0] == pytest.approx(s2, abs=1e-8)
    assert other.max_abs_multiplier == pytest.approx(float(np.max(np.abs(mu2))), rel=1e-5)
    assert np.linalg.norm(s2 - s) > 0.1


def test_an_enabling_condition_is_what_lets_the_walker_step(walker_root):
    """The same walker without enabled_when: its heel-strike guard fires while the swing foot is
    still behind the stance foot (the foot sweeps through the slope near mid-stance), long
    before the step of the independent walker ends; with the condition the step is that step."""
    root = walker_root[0] / "no_condition"
    text = WALKER_SPEC.read_text().replace('name = "walker"', 'name = "walker_nc"').replace(
        'enabled_when = "theta_s - theta_w"\n', "")
    spec = walker_root[0] / "walker_nc.toml"
    spec.write_text(text)
    write_spec(spec, root)
    from climb.planner.sim.poincare import Section, poincare_map
    cg = CompassGait()
    gait = np.array([-0.2186688, 1.0923836, 0.3773740])
    _s, T = cg.step(gait)
    m = load_model(root / "walker_nc")
    assert "guard_heel_strike_enabled" not in m.functions
    for engine in ("auto", "casadi"):
        res = poincare_map(m, Section(m, "step"), gait, m.params, record=True, engine=engine)
        ev = res.trajectory.events[0]
        assert ev.guard == "heel_strike" and ev.x_minus[2] - ev.x_minus[3] < 0 and ev.t < 0.9 * T
        m2 = load_model("walker", root=walker_root[0])
        ref = poincare_map(m2, Section(m2, "step"), gait, m2.params, record=True, engine=engine)
        assert ref.ok and ref.trajectory.events[0].t == pytest.approx(T, rel=1e-8)
        assert ref.s == pytest.approx(cg.step(gait)[0], abs=1e-9)


def test_cli_takes_a_user_model_by_name_in_models_dir_env_or_path(walker_root):
    root = walker_root[0]
    rc, out, err = _climb("fixed-point", "walker", "--models", str(root), "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["model"] == "walker" and d["stable"] and d["orbits_found"] == 2
    assert "CasADi engine" not in err and "no engine sources" not in err
    # CLIMB_MODELS, and a relative path from the folder above
    rc, out2, err = _climb("fixed-point", "walker", "--json", env={"CLIMB_MODELS": os.pathsep.join(["/nonexistent", str(root)])})
    assert rc == 0, err
    assert json.loads(out2)["points"][0] == pytest.approx(d["points"][0], abs=1e-12)
    rc, out3, err = _climb("simulate", f"./{root.name}/walker", "--leaps", "3", "--json", cwd=root.parent)
    assert rc == 0, err
    assert json.loads(out3)["leaps_completed"] == 3 and "CasADi engine" not in err
    # an unknown name: one line saying where it was looked for
    rc, out4, err = _climb("params", "walkerr", "--models", str(root))
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and str(root) in lines[0] and "generated" in lines[0]
    with pytest.raises(ModelError, match="no model at"):
        resolve_model(str(root / "nothing_here"))
    with pytest.raises(ModelError, match="is a spec file"):
        resolve_model(str(WALKER_SPEC))


def test_compiled_engine_of_a_user_model_loaded_by_absolute_path(walker_root):
    from climb.planner.sim.engine import load_engine
    m = load_model(str(walker_root[0] / "walker"))
    assert m.name == "walker" and load_engine(m) is not None


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and a C compiler")
def test_export_c_of_a_user_model_by_relative_path_passes_its_golden_tests(walker_root, tmp_path):
    root = walker_root[0]
    pkg = tmp_path / "pkg"
    rc, out, err = _climb("export-c", f"./{root.name}/walker", "--out", str(pkg), "--json", cwd=root.parent)
    assert rc == 0, err
    assert json.loads(out)["golden_maps"] >= 1
    r = subprocess.run(["make", "-s", "-C", str(pkg), "test"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "all checks passed" in r.stdout


def test_continue_in_the_slope_on_a_user_model(walker_root):
    """climb continue on the walker: every reported orbit is a fixed point of the independent
    walker at its slope."""
    rc, out, err = _climb("continue", "walker", "--models", str(walker_root[0]), "--param", "slope",
                          "--range", "0.045:0.06", "--no-switch", "--json")
    assert rc == 0, err
    d = json.loads(out)
    pts = d["branches"][0]["points"]
    assert pts[0]["value"] <= 0.046 and pts[-1]["value"] >= 0.059
    for q in (pts[0], pts[len(pts) // 2], pts[-1]):
        cg = CompassGait(slope=q["value"])
        s = np.array(q["section_point"])
        assert np.max(np.abs(cg.step(s)[0] - s)) < 1e-8
        assert q["height_change_per_period"] < 0 and set(q["phase_durations"]) == {"stance"}


def test_graph_of_a_user_model_reloads_it_from_its_folder(tmp_path):
    """Basins and the transition graph of a user's copy of the rimless wheel (a model outside
    generated/): the tasks name its folder, and each node's gait is the closed form's."""
    from climb.modelgen.spec import spec_path
    from climb.planner.planning.graph import build_graph
    from climb.planner.sim.model import model_reference
    text = spec_path("rimless_wheel").read_text().replace('name = "rimless_wheel"', 'name = "my_wheel"')
    (tmp_path / "my_wheel.toml").write_text(text)
    write_spec(tmp_path / "my_wheel.toml", tmp_path / "models")
    m = load_model(str(tmp_path / "models" / "my_wheel"))
    assert model_reference(m) == ("my_wheel", str((tmp_path / "models").resolve()))
    assert model_reference(load_model("dsac")) == ("dsac", None)
    tg = build_graph(m, "step", ("r_gyr", [0.2]), ("slope", [0.08, 0.12]), grid_shape=(40,), maps=5, progress=False)
    for n in tg.nodes:
        l, r, a, s = 1.0, 0.2, math.pi / 8, n.terrain
        eta = 1 - l * l / (l * l + r * r) * (1 - math.cos(2 * a))
        K = 4 * 9.81 * l * math.sin(a) * math.sin(s) / (l * l + r * r)
        assert n.attractor["points"][0][0] == pytest.approx(math.sqrt(eta ** 2 * K / (1 - eta ** 2)), rel=1e-6)
