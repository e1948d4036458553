"""Spec validation: malformed copies of dsac.toml must fail with one SpecError line
'file: key: problem'; the CLI's parameter errors are one line on stderr."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from conftest import ROOT

from climb.modelgen.spec import SpecError, load_spec, spec_path, model_names

DSAC = (ROOT / "modelgen" / "specs" / "dsac.toml").read_text()

LEG_COM = 'com = ["x + b1*sin(theta)", "y - b1*cos(theta)"]'
IMPACT = 'phase = "flight"\nexpr = "x - d_wall"'

# name: (text to replace, replacement, key the message must name, words the problem must contain)
CASES = {
    "unknown_symbol": (LEG_COM, 'com = ["x + b1*sin(theta) + zz", "y - b1*cos(theta)"]',
                       "bodies[0].com[0]", ["unknown symbol", "zz"]),
    "units_length_squared": (LEG_COM, 'com = ["x + b1*theta*l1", "y - b1*cos(theta)"]',
                             "bodies[0].com[0]", ["do not balance", "m^2"]),
    "units_mass_plus_length": (LEG_COM, 'com = ["x + m1", "y - b1*cos(theta)"]',
                               "bodies[0].com[0]", ["do not balance", "kg"]),
    "units_trig_argument": (LEG_COM, 'com = ["x + b1*sin(l1)", "y - b1*cos(theta)"]',
                            "bodies[0].com[0]", ["argument of sin", "m"]),
    "mass_not_a_mass": ('mass = "m1"', 'mass = "l1"', "bodies[0].mass", ["units", "expected kg"]),
    "no_default": ('m1     = { unit = "kg",      default = 0.3,', 'm1     = { unit = "kg",',
                   "parameters.m1", ["no default"]),
    "default_not_finite": ('default = 0.3,', 'default = nan,', "parameters.m1.default", ["finite"]),
    "unknown_unit": ('unit = "kg*m^2",  default = 1e-5', 'unit = "kg*furlong",  default = 1e-5',
                     "parameters.I1.unit", ["unknown unit", "furlong"]),
    "guard_unknown_phase": (IMPACT, 'phase = "flying"\nexpr = "x - d_wall"',
                            "guards.impact.phase", ["unknown phase", "flying", "flight, stance"]),
    "guard_unknown_next": ('next = "stance"\nreset = "impact_flip"', 'next = "stand"\nreset = "impact_flip"',
                           "guards.impact.next", ["unknown phase", "stand"]),
    "guard_unknown_reset": ('reset = "impact_flip"', 'reset = "bounce"', "guards.impact.reset",
                            ["unknown reset", "bounce"]),
    "guard_bad_direction": ('expr = "x - d_wall"\ndirection = 1', 'expr = "x - d_wall"\ndirection = 2',
                            "guards.impact.direction", ["direction"]),
    "duplicate_name": ('[coordinates]\nx     =', '[coordinates]\nm1 = { unit = "m" }\nx     =',
                       "coordinates.m1", ["duplicate name", "m1"]),
    "duplicate_body": ('name = "body"\nmass = "m2"', 'name = "leg"\nmass = "m2"', "bodies[1].name",
                       ["duplicate body", "leg"]),
    "group_count": ('rho2   = { expr', '#rho2   = { expr', "groups",
                    ["15 parameters", "12 independent groups", "declares 11"]),   # Table 3.1's 11, mu_wall, e_wall, v_bounce, touch_check
    "group_not_dimensionless": ('expr = "l1/d_wall"', 'expr = "l1"', "groups.delta.expr",
                                ["units", "expected 1"]),
    "group_solves_unknown": ('solves = "l1"', 'solves = "ell"', "groups.delta.solves", ["not a parameter"]),
    "group_solves_absent": ('solves = "l1"', 'solves = "m1"', "groups.delta.solves", ["does not depend", "m1"]),
    "unknown_contact": ('contacts = ["tip"]', 'contacts = ["toe"]', "phases.stance.contacts",
                        ["unknown contact", "toe"]),
    "unknown_flip": ('then_flip = "mirror"', 'then_flip = "mirrorr"', "resets.impact_flip.flip",
                     ["unknown flip", "mirrorr"]),
    "unknown_reset_kind": ('kind = "plastic_impact"', 'kind = "elastic"', "resets.impact_flip.kind",
                           ["unknown reset kind", "elastic"]),
    "unknown_section": ('[model]', '[modell]\nx = 1\n[model]', "modell", ["unknown section"]),
    "section_unknown_guard": ('guard = "motor_phase"\nclock_value', 'guard = "motorphase"\nclock_value',
                              "sections.phase.guard", ["unknown guard", "motorphase"]),
    "unparsable_expression": ('expr = "A*sin(tau)"', 'expr = "A*sin(tau"', "prescribed.phi.expr",
                              ["cannot parse"]),
    "clock_rate_units": ('rate = "omega"', 'rate = "omega*d_wall"', "clock.rate", ["units", "s^-1"]),
    # a guard's impact after a bounce (issue 16): the reset must hit the next phase's contact with restitution
    "after_bounce_unknown_key": ('next = "stance", reset = "return_impact",',
                                 'next = "stance", reset = "return_impact", flip = "mirror",',
                                 "guards.fall_back.after_bounce.flip", ["unknown key"]),
    "after_bounce_existing_name": ('after_bounce = { name = "return_impact"', 'after_bounce = { name = "impact"',
                                   "guards.fall_back.after_bounce.name", ["already exists", "impact"]),
    "after_bounce_not_an_impact": ('next = "stance", reset = "return_impact",', 'next = "stance", reset = "identity",',
                                   "guards.fall_back.after_bounce.reset", ["plastic_impact", "restitution"]),
    "after_bounce_free_phase": ('next = "stance", reset = "return_impact",', 'next = "flight", reset = "return_impact",',
                                "guards.fall_back.after_bounce.reset", ["phase flight"]),
    "after_bounce_not_a_table": ('after_bounce = { name = "return_impact"', 'after_bounce = 3\nx_ = { name = "return_impact"',
                                 "guards.fall_back.after_bounce", ["expected a table"]),
    "after_bounce_of_an_impact": ('reset = "impact_flip"\n', 'reset = "impact_flip"\nafter_bounce = { name = "again", next = '
                                  '"stance", reset = "return_impact" }\n', "guards.impact.after_bounce", ["outcome"]),
}


def _write(tmp_path, name, old, new):
    assert DSAC.count(old) >= 1, f"{name}: pattern not in dsac.toml"
    path = tmp_path / f"{name}.toml"
    path.write_text(DSAC.replace(old, new, 1))
    return path


def test_committed_specs_load():
    assert model_names() == ["dsac", "dsac_fourier", "dtar", "parkourbot", "rimless_wheel", "slip_hopper"]
    for name in model_names():
        s = load_spec(spec_path(name))
        assert s.name == name


@pytest.mark.parametrize("case", sorted(CASES))
def test_malformed_spec_is_one_line_naming_file_key_problem(tmp_path, case):
    old, new, key, words = CASES[case]
    path = _write(tmp_path, case, old, new)
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path.name}: {key}: "), msg
    problem = msg[len(f"{path.name}: {key}: "):]
    for w in words:
        assert w in problem, (w, msg)


def test_invalid_toml_names_file_and_line(tmp_path):
    path = _write(tmp_path, "broken", "[clock]", "[clock")
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("broken.toml: ") and "TOML" in msg and "line" in msg, msg


def test_missing_file_is_spec_error(tmp_path):
    with pytest.raises(SpecError) as exc:
        load_spec(tmp_path / "nope.toml")
    assert "nope.toml" in str(exc.value) and "\n" not in str(exc.value)


def test_unmodified_copy_loads(tmp_path):
    """The cases above fail because of the edit, not because the copy is elsewhere."""
    path = tmp_path / "dsac.toml"
    path.write_text(DSAC)
    s = load_spec(path)
    assert [p.name for p in s.parameters][:3] == ["m1", "m2", "l1"]
    # Eq 3.10's eight, the friction coefficient, the restitution and its bounce threshold, and the two
    # reading switches (painleve, derived with the friction modes, and touch_check)
    assert len(s.groups) == 13 and {"mu_wall", "e_wall", "v_bounce_hat", "painleve", "touch_check"} <= \
        {g.name for g in s.groups}


# -- CLI error path ---------------------------------------------------------------------
def climb(*args):
    return subprocess.run([sys.executable, "-m", "climb.cli", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


def _one_line_error(r):
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, r.stderr
    return lines[0]


def test_cli_unknown_parameter_lists_valid_names():
    line = _one_line_error(climb("params", "dsac", "--set", "nosuch=1"))
    assert "nosuch" in line
    for name in ("m1", "m2", "l1", "b1", "b2", "I1", "I2", "d_wall", "g", "omega", "A",
                 "mu", "beta", "gamma", "delta", "Omega", "rho1", "rho2"):
        assert name in line.split("valid:")[1], (name, line)


def test_cli_nan_value_rejected():
    line = _one_line_error(climb("params", "dsac", "--set", "A=nan"))
    assert "A" in line and "finite" in line


def test_cli_unknown_model():
    line = _one_line_error(climb("params", "nosuchmodel"))
    assert "nosuchmodel" in line
    for name in ("dsac", "parkourbot", "slip_hopper", "dtar"):
        assert name in line


def test_cli_params_json_is_one_object():
    r = climb("params", "dsac", "--json", "--set", "Omega=3.2", "--set", "A=30deg")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)  # fails on anything but exactly one JSON document
    assert set(obj) == {"model", "parameters", "groups"}
    assert obj["model"] == "dsac"
    assert list(obj["parameters"])[:11] == ["m1", "m2", "l1", "b1", "b2", "I1", "I2", "d_wall", "g", "omega", "A"]
    assert set(list(obj["parameters"])[11:]) == {"mu_wall", "e_wall", "v_bounce", "painleve", "touch_check"}
    for v in obj["parameters"].values():
        assert set(v) == {"value", "unit"}
    assert obj["parameters"]["l1"]["unit"] == "m" and obj["parameters"]["l1"]["value"] == 0.075
    # A is both a parameter and a group; 30deg is read in radians
    assert obj["parameters"]["A"]["value"] == pytest.approx(math.pi / 6, rel=1e-15)
    # Omega = g/(omega^2 d_wall) set by solving for g (omega, d_wall untouched)
    assert obj["groups"]["Omega"] == pytest.approx(3.2, rel=1e-12)
    assert obj["parameters"]["g"]["value"] == pytest.approx(3.2 * 15.0 ** 2 * 0.045, rel=1e-12)
    assert set(obj["groups"]) == {"mu", "beta", "gamma", "delta", "Omega", "A", "rho1", "rho2",
                                  "mu_wall", "e_wall", "v_bounce_hat", "painleve", "touch_check"}
