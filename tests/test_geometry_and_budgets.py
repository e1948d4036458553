"""Issue 20: normals and surfaces as expressions of parameters, guards with enabling conditions,
the derivation's measured budget for closed forms, every orbit a search finds, and honest
tolerance messages."""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from climb.modelgen.linsolve import CLOSED_FORM_BUDGET, closed_form_affordable, elimination_cost
from climb.modelgen.spec import SpecError, load_spec, spec_path

WHEEL = spec_path("rimless_wheel").read_text()
WALKER = (Path(__file__).parent / "specs" / "walker.toml").read_text()


def _spec(tmp_path, text, name="case"):
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def test_a_normal_of_parameters_is_normalised_symbolically(tmp_path):
    s = load_spec(_spec(tmp_path, WHEEL.replace('normal = ["sin(slope)", "cos(slope)"]',
                                                'normal = ["3*sin(slope)", "3*cos(slope)"]')))
    sl = sp.Symbol("slope", real=True)
    assert s.surfaces["slope"].normal == (sp.sin(sl), sp.cos(sl))
    assert s.contacts["foot"].normal == (sp.sin(sl), sp.cos(sl)) and s.contacts["foot"].surface == "slope"
    # a normal that does not simplify keeps its norm; numbers are normalised as before
    s2 = load_spec(_spec(tmp_path, WHEEL.replace('surface = "slope"\ndescription = "the stance',
                                                 'normal = ["alpha", "1"]\ndescription = "the stance'), "n2"))
    a = sp.Symbol("alpha", real=True)
    assert sp.simplify(s2.contacts["foot"].normal[0] - a / sp.sqrt(a ** 2 + 1)) == 0
    s3 = load_spec(_spec(tmp_path, WHEEL.replace('surface = "slope"\ndescription = "the stance',
                                                 'normal = [3, 4]\ndescription = "the stance'), "n3"))
    assert s3.contacts["foot"].normal == (0.6, 0.8)


def test_a_guard_on_a_surface_is_the_signed_distance(tmp_path):
    s = load_spec(_spec(tmp_path, WHEEL.replace('[surfaces.slope]\npoint = ["0", "0"]',
                                                '[surfaces.slope]\npoint = ["l", "-2*l"]')))
    x, y, th, l, a, sl = (sp.Symbol(n, real=True) for n in ("x", "y", "theta", "l", "alpha", "slope"))
    px = x + l * sp.sin(th) - l * sp.sin(th - 2 * a)
    py = y + l * sp.cos(th) - l * sp.cos(th - 2 * a)
    want = (px - l) * sp.sin(sl) + (py + 2 * l) * sp.cos(sl)
    assert sp.simplify(s.guards["next_spoke"].expr - want) == 0


GUARD = 'direction = -1\nnext = "roll"\nreset = "spoke_impact"'
CASES = {
    "normal_of_a_coordinate": ('normal = ["sin(slope)", "cos(slope)"]', 'normal = ["sin(theta)", "cos(slope)"]',
                               "surfaces.slope.normal[0]", ["unknown symbol", "theta"]),
    "normal_zero": ('normal = ["sin(slope)", "cos(slope)"]', 'normal = ["slope - 0.08", "0"]',
                    "surfaces.slope.normal", ["zero"]),
    "normal_mixed_units": ('normal = ["sin(slope)", "cos(slope)"]', 'normal = ["l", "1"]',
                           "surfaces.slope.normal", ["different units"]),
    "normal_and_surface": ('surface = "slope"\ndescription = "the stance',
                           'surface = "slope"\nnormal = [0, 1]\ndescription = "the stance',
                           "contacts.foot", ["either a normal or a surface"]),
    "unknown_surface": ('surface = "slope"\ndescription = "the stance', 'surface = "ground"\ndescription = "the stance',
                        "contacts.foot.surface", ["unknown surface", "ground", "slope"]),
    "guard_expr_and_surface": (GUARD, GUARD + '\nexpr = "theta"', "guards.next_spoke", ["either expr or a point"]),
    "enabled_not_text": (GUARD, GUARD + "\nenabled_when = [1]", "guards.next_spoke.enabled_when", ["expression"]),
    "enabled_unknown_symbol": (GUARD, GUARD + '\nenabled_when = ["theta", "zz"]',
                               "guards.next_spoke.enabled_when[1]", ["unknown symbol", "zz"]),
    "enabled_with_at_entry": ('at_entry = "rolled_back"', 'at_entry = "rolled_back"\nenabled_when = "theta"',
                              "guards.rolled_back.enabled_when", ["at_entry"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_malformed_geometry_is_one_line_naming_the_key(tmp_path, case):
    old, new, key, words = CASES[case]
    assert old in WHEEL
    with pytest.raises(SpecError) as exc:
        load_spec(_spec(tmp_path, WHEEL.replace(old, new, 1)))
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("case.toml: ") and f": {key}: " in msg, msg
    for w in words:
        assert w in msg, msg


def test_an_enabling_conjunction_is_emitted_and_every_condition_counts(tmp_path):
    from climb.modelgen.emit import write_spec
    from climb.planner.sim.model import load_model
    text = WALKER.replace('enabled_when = "theta_s - theta_w"', 'enabled_when = ["theta_s - theta_w", "theta_s_dot"]')
    write_spec(_spec(tmp_path, text, "walker"), tmp_path / "out")
    m = load_model("walker", root=tmp_path / "out")
    assert m.desc["guards"]["heel_strike"]["enabled_when"] == ["theta_s - theta_w", "theta_s_dot"]
    f = m.f("guard_heel_strike_enabled")
    x = np.array([0, 0, 0.3, -0.2, 0, 0, -1.5, 0.4])
    assert np.array(f(x, m.params)).ravel() == pytest.approx([0.5, -1.5])
    assert "enabled_when" not in m.desc["guards"]["fell"] and "guard_fell_enabled" not in m.functions


def test_the_budget_is_a_count_that_stops_early():
    x = sp.symbols("x0:6", real=True)
    diag = sp.diag(*[1 + xi ** 2 for xi in x])
    assert elimination_cost(diag, sp.Matrix(x)) is not None
    # a dense matrix of trigonometric entries: the unsimplified elimination swells past the budget
    dense = sp.Matrix(6, 6, lambda i, j: sp.cos(x[i] - x[j]) + (i + 1) * sp.sin(x[(i + j) % 6]))
    t0 = time.perf_counter()
    assert elimination_cost(dense, sp.Matrix(x)) is None
    assert time.perf_counter() - t0 < 10
    # and it is the number it says: within the budget the count is the solution's operations or more
    A = sp.Matrix([[2, x[0]], [x[1], 3]])
    cost = elimination_cost(A, sp.Matrix([1, x[2]]))
    assert cost is not None and cost <= CLOSED_FORM_BUDGET and cost >= sp.count_ops(A.LUsolve(sp.Matrix([1, x[2]])))
    assert closed_form_affordable(A, sp.Matrix([1, 1]))


def test_the_shipped_impacts_keep_their_closed_form():
    from conftest import derived
    _phases, resets = derived("dsac")
    assert resets["impact"].impact_qd is not None and resets["impact"].solves == []


def test_a_tolerance_below_what_the_reference_delivers_is_said_and_the_tightest_is_used():
    from climb import api
    from climb.planner.sim.accuracy import REFERENCE_RTOL_FLOOR, AccuracyError, find_verified_fixed_point
    robot = api.load("rimless_wheel")
    ok = robot.gait(rtol=1e-8, atol=1e-10)
    assert "reference_note" not in ok.accuracy and ok.accuracy["reference_rtol"] == pytest.approx(1e-10)
    tight = robot.gait(rtol=1e-12, atol=1e-12)
    assert tight.accuracy["reference_rtol"] == REFERENCE_RTOL_FLOOR == 100 * np.finfo(float).eps
    note = tight.accuracy["reference_note"]
    assert "1e-14" in note and "2.22e-14" in note and "clamps" in note
    with pytest.raises(AccuracyError) as exc:
        find_verified_fixed_point(robot.model, "step", robot.p, rtol=1e-16, atol=1e-18, max_refinement=1)
    assert "clamps rtol at 100 eps" in str(exc.value) and "\n" not in str(exc.value)


def test_fixed_point_all_lists_every_orbit_verified_most_stable_first():
    r = subprocess.run([sys.executable, "-m", "climb.cli", "fixed-point", "slip_hopper", "--all", "--json"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    orbits = d["all_orbits"]
    assert d["orbits_found"] == len(orbits) >= 2
    mus = [o["max_abs_multiplier"] for o in orbits]
    assert mus == sorted(mus) and orbits[0]["points"] == d["points"] and orbits[0]["stable"]
    pts = [o["points"][0] for o in orbits]
    assert min(abs(a[0] - b[0]) for i, a in enumerate(pts) for b in pts[i + 1:]) > 1e-3
    for o in orbits:
        assert o["accuracy"]["verified"] and o["accuracy"]["error_over_tolerance"] <= 1.0
    # without --all: the same answer, the others in brief
    r2 = subprocess.run([sys.executable, "-m", "climb.cli", "fixed-point", "slip_hopper", "--json"],
                        capture_output=True, text=True, timeout=600)
    d2 = json.loads(r2.stdout)
    assert d2["points"] == d["points"] and d2["orbits_found"] == d["orbits_found"]
    assert [o["max_abs_multiplier"] for o in d2["other_orbits"]] == pytest.approx(mus[1:], rel=1e-9)
    assert "all_orbits" not in d2 and "climb_per_leap" in d2 and math.isfinite(d2["height_change_per_period"])


@pytest.mark.parametrize("name", ["dsac", "slip_hopper", "parkourbot"])
def test_run_time_solves_give_the_numbers_of_the_closed_forms(tmp_path, monkeypatch, name):
    """With no budget at all every impact, coordinate change and massless-leg force of the
    shipped models is emitted as a run-time solve: each function gives the committed closed
    forms' numbers (the two derivations share nothing past the linear systems)."""
    from climb.modelgen import linsolve
    from climb.modelgen.emit import write_spec
    from climb.planner.sim.model import load_model
    monkeypatch.setattr(linsolve, "CLOSED_FORM_BUDGET", 0)
    spec = spec_path(name)
    if name == "parkourbot":
        # the foot's slip modes need the leg force in closed form (modelgen.massless_slip refuses a
        # run-time solve with a one-line SpecError): the spec without its friction line, compared on
        # every function the two share
        text = spec.read_text()
        assert 'friction = "mu_wall"' in text
        spec = tmp_path / "spec" / "parkourbot.toml"
        spec.parent.mkdir()
        spec.write_text(text.replace('friction = "mu_wall"', ""))
    write_spec(spec, tmp_path)
    run_time, closed = load_model(name, root=tmp_path), load_model(name)
    eq = (tmp_path / name / "equations.md").read_text()
    assert "solve $A x = b$ at run time" in eq                               # impacts, coordinate changes
    assert (r"\right)^{-1}" in eq) == (name != "dsac")                       # the massless legs
    rng = np.random.default_rng(11)
    p = np.array(closed.params, dtype=float)
    p[np.isinf(p)] = 0.8        # the slip modes need a finite friction coefficient
    compared = 0
    groups = np.array(closed.f("params_to_groups")(p)).ravel()
    for fname, f in sorted(closed.functions.items()):
        if name == "parkourbot" and fname not in run_time.functions:
            assert "slip" in fname, fname          # only the foot's slip modes are not shared
            continue
        if fname.endswith("_rhs_nd"):          # the nondimensional equations (lambda_hat of the legs)
            for _ in range(4):
                xh = rng.uniform(-1, 1, f.size1_in(0))
                for a, b in zip(f.call([xh, groups]), run_time.f(fname).call([xh, groups])):
                    assert np.array(b).ravel() == pytest.approx(np.array(a).ravel(), rel=1e-9, abs=1e-12), fname
            continue
        if f.n_in() != 2 or f.name_in(0) != "x":
            continue
        g = run_time.f(fname)
        phase = next((ph for ph in closed.desc["phases"] if fname.startswith(ph + "_")), None)
        if phase is None:
            gd = closed.desc["guards"].get(fname.split("_", 1)[1].rsplit("_jac", 1)[0])
            phase = gd["phase"] if gd else None
        scale = np.abs(np.array(closed.f(f"{phase}_state_scale")(p)).ravel()) if phase else np.ones(f.size1_in(0))
        for _ in range(4):
            x = rng.uniform(-1, 1, f.size1_in(0)) * scale[:f.size1_in(0)]
            for a, b in zip(f.call([x, p]), g.call([x, p])):
                a, b = np.array(a).ravel(), np.array(b).ravel()
                ok = np.isfinite(a)
                assert np.array_equal(ok, np.isfinite(b)), fname
                assert b[ok] == pytest.approx(a[ok], rel=1e-9, abs=1e-9 * (1 + np.max(np.abs(a[ok]), initial=0))), fname
                compared += int(ok.sum())
    assert compared > 100
