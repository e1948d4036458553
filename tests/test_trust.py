"""Trust (issue 11): files are data, impossible parameters are refused, every orbit is verified.

* the safe expression reader refuses the issue's payload and a battery of sandbox escapes,
  in specs, unit strings and published-equation files, through the library and the CLI,
  and nothing they would run runs (a marker file is never created);
* admissible parameter ranges from the specs: `climb fixed-point dsac --set I1=-1` exits 2
  naming I1 and its range; the mass matrix must be positive definite at every phase start;
* accuracy: a user spec that declares a time scale ten times too slow (so the fixed step is
  ten times too long) is still right after verification, against the shipped model's orbit
  (the independent reference: the same robot with its true time scale, itself checked
  against solve_ivp in test_hybrid.py), or refused when refinement is not allowed;
* determinism: byte-identical JSON across runs and BLAS thread counts;
* docs/errors.md is what the code generates.
"""
from __future__ import annotations

import json
import os
import sys

import numpy as np
import pytest

from conftest import ROOT, model, run_cli_cases

from climb.modelgen.audit import AuditError, load_published
from climb.modelgen.safe_expr import ExpressionError, parse_expression
from climb.modelgen.spec import SpecError, load_spec

PY = sys.executable
DSAC_SPEC = (ROOT / "modelgen" / "specs" / "dsac.toml").read_text()
DSAC_PUBLISHED = (ROOT / "modelgen" / "published" / "dsac.toml").read_text()
PHI = 'expr = "A*sin(tau)"'
DSAC_SET = {"I1": 1e-3, "omega": 10}
DSAC_GUESS = [0.4708, -2.4174, 3.4994]


def payloads(marker):
    """The issue's payload and known sandbox escapes; MARKER would be created if one ran."""
    cmd = f"touch {marker}"
    return {
        "issue_payload": f"A*sin(tau) + 0*Symbol.__new__.__globals__['__builtins__']['__import__']('os').system('{cmd}')",
        "import": f"__import__('os').system('{cmd}')",
        "subclasses": "A*sin(tau) + ().__class__.__bases__[0].__subclasses__()[0]",
        "function_globals": "A*sin(tau) + sin.__globals__",
        "dunder_name": "A*__builtins__",
        "fstring": "f'{A}'",
        "string": "'A'",
        "bytes": "b'A'",
        "lambda": "(lambda: A)()",
        "comprehension": "[A for _ in (1, 2)]",
        "conditional": "A if tau else 0",
        "comparison": "A < tau",
        "keyword": "sin(tau, x=1)",
        "exec": f"exec(\"import os; os.system('{cmd}')\")",
        "eval": "eval('A')",
        "open": "open('/etc/passwd')",
        "sympy_constructor": "Symbol('A')",
        "statement": "A; import os",
        "walrus": "(x := A)",
        "huge_power": "9**9**9**9",
        "huge_power_float": "A*2.0**1e30",
        "deep_nesting": "-" * 3000 + "A",
        "deep_calls": "sin(" * 80 + "tau" + ")" * 80,
        "too_many_terms": "A" + "+A" * 1500,
        "too_long": "A+" * 3000 + "A",
        "complex": "A*1j",
    }


def _toml_string(s):
    return json.dumps(s)   # JSON string escapes are valid TOML basic-string escapes


# -- the reader itself ---------------------------------------------------------------------
def test_reader_builds_the_same_expression_as_arithmetic():
    import sympy as sp
    A, tau = sp.symbols("A tau", real=True)
    e = parse_expression("A*sin(tau)**2 - 3/4 + 2**-1*A + sqrt(tau)/1e-3", {"A": A, "tau": tau})
    want = A * sp.sin(tau) ** 2 - sp.Rational(3, 4) + A / 2 + sp.sqrt(tau) / sp.Float("1e-3")
    assert sp.simplify(e - want) == 0
    assert e.subs({A: 0.3, tau: 0.7}).evalf() == pytest.approx(
        0.3 * np.sin(0.7) ** 2 - 0.75 + 0.15 + np.sqrt(0.7) / 1e-3, rel=1e-14)


@pytest.mark.parametrize("case", sorted(payloads("/nonexistent/x")))
def test_reader_refuses_escapes_with_one_line(case, tmp_path):
    marker = tmp_path / "ran"
    text = payloads(marker)[case]
    with pytest.raises(ExpressionError) as exc:
        parse_expression(text, {"A": 1, "tau": 2})
    assert "\n" not in str(exc.value) and str(exc.value)
    assert not marker.exists()


# -- specs ---------------------------------------------------------------------------------
@pytest.mark.parametrize("case", sorted(payloads("/nonexistent/x")))
def test_spec_expression_escape_is_a_spec_error_naming_the_key(case, tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / f"{case}.toml"
    path.write_text(DSAC_SPEC.replace(PHI, f"expr = {_toml_string(payloads(marker)[case])}", 1))
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{path.name}: prescribed.phi.expr: "), msg
    assert not marker.exists()


def test_unit_string_is_read_safely(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "unit.toml"
    path.write_text(DSAC_SPEC.replace('unit = "kg*m^2",  default = 1e-5',
                                      f'unit = {_toml_string(payloads(marker)["import"])},  default = 1e-5', 1))
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    assert str(exc.value).startswith(f"{path.name}: parameters.I1.unit: "), str(exc.value)
    assert not marker.exists()


def test_spec_ranges_are_validated(tmp_path):
    cases = {
        "outside": ('table = "Table 3.1", range = "[0, inf)" }\nI2', 'table = "Table 3.1", range = "[1, inf)" }\nI2',
                    "parameters.I1.default", "outside the range [1, inf)"),
        "malformed": ('range = "(0, inf)" }\nm2', 'range = "0 to inf" }\nm2', "parameters.m1.range", "not an interval"),
        "unsafe_bound": ('range = "(0, inf)" }\nm2', 'range = "(__import__(\'os\'), inf)" }\nm2',
                         "parameters.m1.range", "not a number"),
    }
    for name, (old, new, key, words) in cases.items():
        assert DSAC_SPEC.count(old) == 1, name
        path = tmp_path / f"{name}.toml"
        path.write_text(DSAC_SPEC.replace(old, new))
        with pytest.raises(SpecError) as exc:
            load_spec(path)
        assert str(exc.value).startswith(f"{path.name}: {key}: ") and words in str(exc.value), str(exc.value)


# -- published-equation files ----------------------------------------------------------------
@pytest.mark.parametrize("where", ["printed", "symbols", "define", "formula"])
def test_published_file_escape_refuses_the_whole_file(where, tmp_path):
    marker = tmp_path / "ran"
    bad = _toml_string(payloads(marker)["issue_payload"])
    edits = {
        "printed": ('printed = "m2/m1"', f"printed = {bad}", "items[", ".printed"),
        "symbols": ('theta_minus = "theta"', f"theta_minus = {bad}", "symbols.theta_minus", ""),
        "define": ('[[items]]\nref = "B.1"', f'[[items]]\nref = "X"\ndefine = {{ q = {bad} }}\n\n[[items]]\nref = "B.1"',
                   "items[0].define.q", ""),
        "formula": ('printed = "m2/m1"', f'table = {{ printed = "1", formula = {bad} }}', "items[", ".table.formula"),
    }
    old, new, key, key_end = edits[where]
    assert DSAC_PUBLISHED.count(old) >= 1
    path = tmp_path / "pub.toml"
    path.write_text(DSAC_PUBLISHED.replace(old, new, 1))
    with pytest.raises(AuditError) as exc:
        load_published(path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"pub.toml: {key}") and key_end in msg, msg
    assert "attribute access" in msg
    assert not marker.exists()


def test_shipped_published_files_pass_the_reader():
    for name in ("dsac", "parkourbot", "slip_hopper", "dtar"):
        load_published(ROOT / "modelgen" / "published" / f"{name}.toml")


# -- the CLI: derive, audit, fixed-point, in one interpreter ------------------------------------


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    marker = d / "ran"
    p = payloads(marker)
    cases = {}
    for name in ("issue_payload", "import", "fstring", "huge_power", "deep_nesting", "subclasses"):
        spec = d / f"{name}.toml"
        spec.write_text(DSAC_SPEC.replace(PHI, f"expr = {_toml_string(p[name])}", 1))
        cases[f"derive_{name}"] = ["derive", str(spec), "--out", str(d / "out")]
        pub = d / f"pub_{name}.toml"
        pub.write_text(DSAC_PUBLISHED.replace('printed = "m2/m1"', f"printed = {_toml_string(p[name])}", 1))
        cases[f"audit_{name}"] = ["audit", "dsac", "--published", str(pub)]
    cases["negative_inertia"] = ["fixed-point", "dsac", "--set", "I1=-1"]
    cases["negative_inertia_json"] = ["fixed-point", "dsac", "--set", "I1=-1", "--json"]
    cases["group_to_negative_g"] = ["simulate", "dsac", "--set", "Omega=-1"]
    cases["bad_rtol"] = ["fixed-point", "dsac", "--rtol", "nan"]
    cases["verified_json"] = ["fixed-point", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--guess",
                              ",".join(map(str, DSAC_GUESS)), "--json"]
    cases["controls_period2"] = ["fixed-point", "parkourbot", "--period", "2", "--set", "zeta0_hat_L=0.87",
                                 "--set", "zeta0_hat_R=0.90", "--json"]
    res = run_cli_cases(cases)
    return res, marker


def _one_line(rc, se):
    assert rc == 2, (rc, se)
    assert "Traceback" not in se
    lines = [ln for ln in se.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("climb: error:"), se
    return lines[0]


@pytest.mark.parametrize("name", ["issue_payload", "import", "fstring", "huge_power", "deep_nesting", "subclasses"])
def test_cli_derive_and_audit_refuse_escapes(cli, name):
    res, marker = cli
    line = _one_line(res[f"derive_{name}"][0], res[f"derive_{name}"][2])
    assert f"{name}.toml: prescribed.phi.expr:" in line
    line = _one_line(res[f"audit_{name}"][0], res[f"audit_{name}"][2])
    assert f"pub_{name}.toml: items[" in line and ".printed:" in line
    assert not marker.exists()


def test_cli_negative_inertia_names_parameter_and_range(cli):
    res, _ = cli
    line = _one_line(res["negative_inertia"][0], res["negative_inertia"][2])
    assert "I1 = -1" in line and "[0, inf)" in line and "kg*m^2" in line, line
    rc, so, se = res["negative_inertia_json"]
    assert rc == 2 and list(json.loads(so)) == ["error"] and "I1" in json.loads(so)["error"]
    line = _one_line(res["group_to_negative_g"][0], res["group_to_negative_g"][2])
    assert "parameter g = " in line and "group Omega" in line and "[0, inf)" in line, line
    _one_line(res["bad_rtol"][0], res["bad_rtol"][2])


def test_cli_fixed_point_json_carries_its_accuracy(cli):
    res, _ = cli
    rc, so, se = res["verified_json"]
    assert rc == 0, se
    acc = json.loads(so)["accuracy"]
    assert acc["verified"] is True and acc["rtol"] == 1e-8 and acc["atol"] == 1e-10
    assert "solve_ivp" in acc["method"]
    assert 0 <= acc["error_over_tolerance"] <= 1.0
    assert acc["map_difference"] <= 1e-10 + 1e-8 * 3.5
    assert acc["multiplier_difference_at_half_step"] < 1e-6
    # alternating per-leap controls (README example): the reference follows the same schedule
    rc, so, se = res["controls_period2"]
    assert rc == 0, se
    acc = json.loads(so)["accuracy"]
    assert acc["verified"] and acc["error_over_tolerance"] <= 1.0 and acc["step_refinement"] == 1


# -- positive-definite mass matrix -------------------------------------------------------------
def test_indefinite_mass_matrix_refused_at_the_start(dsac):
    from climb.planner.sim.model import ModelError
    from climb.planner.sim.shooting import find_fixed_point
    p = dsac.default_params()
    p[dsac.param_index("I1")] = -1.0      # bypasses with_params: the physics check still holds
    with pytest.raises(ModelError) as exc:
        find_fixed_point(dsac, "release", p, guesses=[DSAC_GUESS])
    assert "phase flight" in str(exc.value) and "indefinite" in str(exc.value)


def test_indefinite_mass_matrix_at_a_later_phase_start_is_an_outcome(dsac):
    """Parameters that become impossible after the first leap (a schedule) end the run with a
    named outcome at the first phase start that sees them, naming that phase."""
    from climb.planner.sim.hybrid import Simulator
    from climb.planner.sim.poincare import Section
    p0 = dsac.with_params(DSAC_SET)
    bad = p0.copy()
    bad[dsac.param_index("I1")] = -1.0
    sec = Section(dsac, "release")
    x0 = np.array(sec.to_state(DSAC_GUESS, p0)).ravel()
    tr = Simulator(dsac).simulate(x0, "flight", lambda i: p0 if i == 0 else bad, stop_guard="release", stops=3,
                                  record=False)
    assert tr.outcome == "mass_matrix_not_positive_definite"
    assert "phase flight" in tr.message
    assert [e.guard for e in tr.events] == ["impact", "release"]


# -- accuracy: a spec whose dynamics are ten times faster than it declares ------------------------
@pytest.fixture(scope="module")
def fast_dsac(tmp_path_factory):
    from climb.modelgen.emit import write_spec
    from climb.planner.sim.model import load_model
    d = tmp_path_factory.mktemp("fast")
    spec = d / "dsac.toml"
    assert DSAC_SPEC.count('time = "1/omega"') == 1
    spec.write_text(DSAC_SPEC.replace('time = "1/omega"', 'time = "10/omega"'))
    write_spec(spec, d / "root")
    return load_model("dsac", root=d / "root")


def test_fast_spec_coarse_orbit_is_off_and_verified_orbit_is_right(fast_dsac, monkeypatch):
    # the fixed-step CasADi flow, whose step follows the declared time scale (the compiled
    # engine's adaptive steps are not fooled by it: tests/test_engine.py)
    monkeypatch.setenv("CLIMB_ENGINE", "casadi")
    from climb.planner.sim.accuracy import find_verified_fixed_point
    from climb.planner.sim.shooting import find_fixed_point
    true = find_fixed_point(model("dsac"), "release", model("dsac").with_params(DSAC_SET), guesses=[DSAC_GUESS])
    p = fast_dsac.with_params(DSAC_SET)
    rtol, atol = 1e-10, 1e-12
    coarse = find_fixed_point(fast_dsac, "release", p, guesses=[DSAC_GUESS])
    err_coarse = np.max(np.abs(coarse.points[0] - true.points[0]) / (atol + rtol * np.abs(true.points[0])))
    assert err_coarse > 5, err_coarse       # the unverified fixed-step answer misses the tolerance
    orbit = find_verified_fixed_point(fast_dsac, "release", p, guesses=[DSAC_GUESS], rtol=rtol, atol=atol)
    acc = orbit.accuracy
    assert acc["step_refinement"] >= 2 and acc["refinements"][0]["error_over_tolerance"] > 1
    err = np.max(np.abs(orbit.points[0] - true.points[0]) / (atol + rtol * np.abs(true.points[0])))
    assert err <= 1.0, err
    assert np.max(np.abs(orbit.multipliers - true.multipliers)) < 1e-8


def test_fast_spec_without_refinement_is_refused(fast_dsac, monkeypatch):
    monkeypatch.setenv("CLIMB_ENGINE", "casadi")      # the fixed-step flow (see above)
    from climb.planner.sim.accuracy import AccuracyError, find_verified_fixed_point
    with pytest.raises(AccuracyError) as exc:
        find_verified_fixed_point(fast_dsac, "release", fast_dsac.with_params(DSAC_SET), guesses=[DSAC_GUESS],
                                  rtol=1e-10, atol=1e-12, max_refinement=1)
    assert "could not be verified" in str(exc.value) and "\n" not in str(exc.value)


# -- determinism ------------------------------------------------------------------------------------
def test_json_is_byte_identical_across_runs_and_thread_counts():
    cases = {"fp": ["fixed-point", "dsac", "--set", "I1=1e-3", "--set", "omega=10", "--guess",
                    ",".join(map(str, DSAC_GUESS)), "--json"],
             "sim": ["simulate", "parkourbot", "--leaps", "3", "--json"],
             "params": ["params", "slip_hopper", "--set", "alpha0=68deg", "--json"]}
    outs = []
    for threads in ("1", "4"):
        env = dict(os.environ, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
        res = run_cli_cases(cases, env=env)
        for k, (rc, so, se) in res.items():
            assert rc == 0, (k, se)
            json.loads(so)
        outs.append({k: v[1] for k, v in res.items()})
    assert outs[0] == outs[1]


# -- docs/errors.md -------------------------------------------------------------------------------
def test_errors_doc_is_current_and_complete(tmp_path):
    from climb.cli.errors import EXIT_CODES
    from climb.errors_doc import render
    text = render()
    assert (ROOT / "docs" / "errors.md").read_text() == text, "docs/errors.md is stale: python -m climb.errors_doc"
    for cls in ("SpecError", "ExpressionError", "UnitError", "AuditError", "ModelError", "NoOrbit", "AccuracyError"):
        assert f"`{cls}`" in text
    for code in EXIT_CODES:
        assert f"| {code} |" in text
    for m in ("dsac", "parkourbot", "slip_hopper"):
        desc = model(m).desc
        for g in desc["guards"].values():
            if g.get("outcome"):
                assert f"`{g['outcome']}`" in text


def test_simulation_accuracy_report_flags_the_fast_spec(fast_dsac, monkeypatch):
    """simulate's accuracy block: within tolerance for the shipped model, flagged (from the
    first leap) for the spec with the ten-times-too-long step at a tight tolerance (the
    fixed-step CasADi flow; the compiled engine's steps are error-controlled)."""
    monkeypatch.setenv("CLIMB_ENGINE", "casadi")
    from climb.planner.sim.accuracy import verify_simulation
    from climb.planner.sim.poincare import Section, poincare_map
    reports = {}
    for label, m in (("shipped", model("dsac")), ("fast", fast_dsac)):
        p = m.with_params(DSAC_SET)
        sec = Section(m, "release")
        tr = poincare_map(m, sec, DSAC_GUESS, p, leaps=3, record=True).trajectory
        pts = [np.array(sec.from_state(e.x_plus, e.p)).ravel() for e in tr.events if e.guard == "release"]
        reports[label] = verify_simulation(m, sec, np.array(DSAC_GUESS), p, pts, tr.outcome, 3, rtol=1e-10, atol=1e-12)
    assert reports["shipped"]["within_tolerance"] and reports["shipped"]["reference_leaps"] == 3
    assert max(reports["shipped"]["section_point_differences"]) < 1e-9
    assert not reports["fast"]["within_tolerance"] and reports["fast"]["first_leap_outside_tolerance"] == 1
    assert max(reports["fast"]["section_point_differences"]) > 10 * max(reports["shipped"]["section_point_differences"])


def test_work_bounds_end_with_named_outcomes(dsac, monkeypatch):
    """A phase that would need more steps than the bound ends with step_limit_reached, in the
    fixed-step simulator and in the reference integration (bounds lowered to make it so)."""
    from climb.planner.sim import accuracy
    from climb.planner.sim import hybrid
    from climb.planner.sim.poincare import Section, poincare_map
    p = dsac.with_params(DSAC_SET)
    sec = Section(dsac, "release")
    assert poincare_map(dsac, sec, DSAC_GUESS, p).ok
    monkeypatch.setattr(hybrid, "MAX_STEPS_PER_PHASE", 8)
    r = poincare_map(dsac, sec, DSAC_GUESS, p)
    assert not r.ok and r.outcome == "step_limit_reached" and np.all(np.isnan(r.s))
    monkeypatch.setattr(accuracy, "MAX_REFERENCE_EVALUATIONS", 50)
    img, outcome, _ = accuracy.reference_map(dsac, sec, DSAC_GUESS, p)
    assert img is None and outcome == "step_limit_reached"


def test_batch_accuracy_sample(fast_dsac, monkeypatch):
    """verify_batch: the shipped model's batch agrees with the reference on every sampled row;
    the ten-times-too-long step is flagged at a tight tolerance (the fixed-step CasADi flow)."""
    monkeypatch.setenv("CLIMB_ENGINE", "casadi")
    from climb.planner.sim.accuracy import verify_batch
    from climb.planner.sim.batch import batch_map
    S = np.array([DSAC_GUESS, [0.47, -2.3, 3.4], [0.5, -2.5, 3.6], [0.4708, -48.0, 3.5]])
    out = {}
    for label, m in (("shipped", model("dsac")), ("fast", fast_dsac)):
        p = m.with_params(DSAC_SET)
        res = batch_map(m, "release", S, p)
        out[label] = verify_batch(m, "release", S, p, res, sample=4, rtol=1e-10, atol=1e-12)
    assert out["shipped"]["rows_checked"] == 4 and out["shipped"]["rows_agreeing"] == 4
    assert "fell_back_to_takeoff_wall" in {r["outcome"] for r in out["shipped"]["rows"]}   # outcomes compared too
    assert out["fast"]["max_error_over_tolerance"] > 1 and out["fast"]["rows_agreeing"] < 4


# -- no code path that could parse text with eval -----------------------------------------------
def test_no_eval_sympify_or_parse_expr_on_text_in_the_sources():
    """Static check of every module of climb: no eval/exec/parse_expr, and sympify only with
    strict=True (which refuses strings), so file text can only become SymPy via safe_expr."""
    import ast
    offenders = []
    for folder in ("modelgen", "planner", "climb"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            tree = ast.parse(path.read_text())
            for node in ast.walk(tree):
                if not isinstance(node, ast.Call):
                    continue
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
                strict = any(k.arg == "strict" and isinstance(k.value, ast.Constant) and k.value.value is True
                             for k in node.keywords)
                if name in ("eval", "exec", "parse_expr") or (name == "sympify" and not strict
                                                               and node.args and not isinstance(node.args[0], ast.Constant)):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}")
    assert offenders == []
