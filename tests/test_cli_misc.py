"""CLI paths not covered elsewhere: a user's own spec, the DTAR commands, the audit command."""
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

PY = sys.executable

PENDULUM = '''
[model]
name = "pendulum"
title = "Simple pendulum"
[parameters]
m = { unit = "kg", default = 2.0, description = "bob mass" }
l = { unit = "m", default = 0.5, description = "rod length" }
g = { unit = "m/s^2", default = 9.81, description = "gravity" }
[coordinates]
theta = { unit = "rad", description = "angle from the downward vertical" }
[gravity]
g = "g"
[[bodies]]
name = "bob"
mass = "m"
com = ["l*sin(theta)", "-l*cos(theta)"]
[phases.swing]
contacts = []
[scales]
length = "l"
time = "sqrt(l/g)"
mass = "m"
[groups]
'''


def climb(*args):
    r = subprocess.run([PY, "-m", "climb.cli", *args], capture_output=True, text=True, timeout=600)
    return r.returncode, r.stdout, r.stderr


def test_derive_of_a_built_in_model_honours_out(tmp_path):
    """`climb derive slip_hopper --out DIR` writes DIR/slip_hopper/, byte-identical to the committed
    generated/slip_hopper/ (a second derivation of the same spec), and says where."""
    from pathlib import Path
    rc, out, err = climb("derive", "slip_hopper", "--out", str(tmp_path))
    assert rc == 0, err
    assert f"written under {tmp_path}" in err
    committed = Path(__file__).resolve().parents[1] / "generated" / "slip_hopper"
    written = sorted(f.name for f in (tmp_path / "slip_hopper").iterdir())
    assert written == sorted(f.name for f in committed.iterdir() if f.is_file())
    for name in written:
        assert (tmp_path / "slip_hopper" / name).read_bytes() == (committed / name).read_bytes(), name


def test_user_spec_derives_and_loads(tmp_path):
    """A spec outside the package derives into --out; its equations are the pendulum's."""
    spec = tmp_path / "pendulum.toml"
    spec.write_text(PENDULUM)
    rc, out, err = climb("derive", str(spec), "--out", str(tmp_path / "gen"))
    assert rc == 0, err
    from climb.planner.sim.model import load_model
    m = load_model("pendulum", root=tmp_path / "gen")
    p = m.default_params()
    th, thd = 0.7, -1.3
    M = float(m.f("swing_mass_matrix")([th, thd], p))
    assert M == pytest.approx(2.0 * 0.5 ** 2, rel=1e-14)                     # m l^2
    xdot = np.array(m.f("swing_rhs")([th, thd], p)).ravel()
    assert xdot[1] == pytest.approx(-9.81 / 0.5 * math.sin(th), rel=1e-13)  # -g/l sin(theta)
    E = float(m.f("swing_energy")([th, thd], p))
    assert E == pytest.approx(0.5 * 2.0 * 0.25 * thd ** 2 - 2.0 * 9.81 * 0.5 * math.cos(th), rel=1e-13)
    assert m.desc["buckingham"] == {"parameters": 3, "rank": 3, "groups": 0}
    # deriving again is byte-identical
    rc, out, err = climb("derive", str(spec), "--out", str(tmp_path / "gen"), "--check")
    assert rc == 0, err


def test_malformed_user_spec_is_one_line(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text(PENDULUM.replace('com = ["l*sin(theta)"', 'com = ["l*sin(theta) + m"'))
    rc, out, err = climb("derive", str(spec), "--out", str(tmp_path / "gen"))
    assert rc != 0 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "bad.toml" in lines[0] and "bodies[0].com[0]" in lines[0] and "do not balance" in lines[0]


def test_dtar_cli_eq_4_14():
    """climb dtar --json gives Eq 4.14's 0.1673 m/s at the straight-tube column of Table 4.1."""
    rc, out, err = climb("dtar", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["climb_rate"] == pytest.approx(0.1673, abs=5e-5)
    assert d["gait_holds"] is True
    assert d["limiting_condition"] in ("rotation", "jamming")
    # Eq 4.7 closed form with the body-centre CoM (L = sqrt(w^2+h^2)/2, alpha = atan(w/h))
    w, h, M, m, e, le, g = 0.013, 0.008, 0.0025, 0.0005, 0.0013, 0.005, 9.81
    L, alpha = math.hypot(w, h) / 2, math.atan(w / h)
    assert d["omega_min_rotation"] == pytest.approx(math.sqrt(M * g * L * math.sin(alpha) / (m * e * le)), rel=1e-9)


def test_dtar_cli_wide_tube_says_why():
    rc, out, err = climb("dtar", "--json", "--set", "d_wall=0.02")
    assert rc == 0, err
    d = json.loads(out)
    assert d["climb_rate"] is None and d["gait_holds"] is False and "theta_m" in d["reason"]


def test_dtar_cli_unknown_parameter():
    rc, out, err = climb("dtar", "--set", "nosuch=1")
    assert rc == 2 and "unknown parameter 'nosuch'" in err and "d_wall" in err
    assert len(err.strip().splitlines()) == 1


def test_main_job(tmp_path):
    """The README's main job: derives, prints the DSAC summary and the two gaits, draws them.
    Thesis: both robots have stable period-1 gaits at their defaults (Sec 3.3, Fig 5.6a)."""
    rc, out, err = climb("run", "--out", str(tmp_path))
    assert rc == 0, err
    assert "guard release: lambda_tip_n crossing up in stance" in out
    rows = [ln for ln in out.splitlines() if ln.startswith(("dsac", "parkourbot"))]
    assert len(rows) == 2
    for row in rows:
        cells = [c.strip() for c in row.split("|")]
        assert cells[3] == "yes" and float(cells[2]) < 1.0, row
    assert (tmp_path / "dsac_gait.png").stat().st_size > 50000
    assert (tmp_path / "parkourbot_gait.png").stat().st_size > 50000
    # issue 9: the main job ends with a plan for a known terrain sequence, verified by simulation;
    # Sec 6.4: at d = 0.35 m only a steep leg (psi0 = 0.65 here) climbs after the narrowing
    assert "verified by simulation:" in out and "outcome completed" in out
    assert re.search(r"passive    psi0=0.(5|65),d=0.5167 -> psi0=0.(5|65),d=0.35 at 1.200 m", out), out
    assert "psi0=0.35,d=0.35" not in out
    for f in ("parkourbot_basins.png", "parkourbot_graph.png", "parkourbot_plan_run.png"):
        assert (tmp_path / f).stat().st_size > 20000
    _check_main_job_friction(out)
    _check_main_job_parkourbot_friction(out)


def _rows(out, *prefixes):
    """The cells of the main job's table rows whose first cell starts with one of the prefixes."""
    return [[c.strip() for c in ln.split("|")] for ln in out.splitlines()
            if ln.split("|")[0].strip().startswith(prefixes)]


def _iterate_to_attractor(m, sec, p, start, n, fit):
    """n maps of the CasADi simulator (not the compiled engine, no shooting) from start: the last
    point and the rate at which the distance to it contracts over iterates 10 .. fit (the largest
    |multiplier|; a complex pair turns as it contracts, so the fit is of the log distance)."""
    from climb.planner.sim.poincare import poincare_map
    x, pts = np.array(start, float), []
    for _k in range(n):
        r = poincare_map(m, sec, x, p, leaps=1, engine="casadi")
        assert r.ok, r.message
        x = r.s
        pts.append(x)
    d = np.array([np.linalg.norm(sec.diff(q, pts[-1])) for q in pts[:fit]])
    return pts[-1], float(np.exp(np.polyfit(np.arange(10, fit), np.log(d[10:]), 1)[0]))


def _check_main_job_parkourbot_friction(out):
    """issue 16 item 5: the main job prints what the ParkourBot's Fig 5.6a gait becomes on a wall of
    mu = 0.8. The pinned foot: the CasADi simulator (not the compiled engine) without a cone from
    the thesis's gait; the first instant where the foot's |lambda_t / lambda_n| exceeds 0.8 or the
    wall pulls, found on its recorded stance, is the printed time the run left the cone. The
    Coulomb foot: forward iteration of the CasADi map (no shooting, no compiled engine) contracts
    at the printed max |multiplier| to a gait that climbs what the row says with its stance modes."""
    from conftest import model
    from climb.planner.sim.accuracy import find_verified_fixed_point
    from climb.planner.sim.contact_modes import stance_modes
    from climb.planner.sim.poincare import Section, poincare_map
    m = model("parkourbot")
    sec = Section(m, "touchdown")
    rows = {c[0].split(" (")[0].split(",")[0]: c for c in _rows(out, "pinned foot", "Coulomb, mu_wall = 0.8, lift-off")}
    assert set(rows) == {"pinned foot", "Coulomb"}, out
    pin = rows["pinned foot"]
    when = re.fullmatch(r"left_friction_cone after 0 leaps \(t = ([0-9.]+) s\)", pin[6])
    assert when and pin[1] == "stick -> release", pin
    p = m.with_params({})
    o = find_verified_fixed_point(m, "touchdown", p)
    assert abs(o.max_abs_multiplier - float(pin[2])) < 5e-5
    r = poincare_map(m, sec, o.points[0], p, leaps=1, record=True, engine="casadi")
    seg = next(s for s in r.trajectory.segments if m.desc["phases"][s.phase]["contacts"])
    force = m.functions[f"{seg.phase}_contact_force"]
    ts, xs = np.array(seg.t), np.array(seg.x)
    lam = np.array([np.array(force(x, p)[1]).ravel()[:2] for x in xs])
    outside = (lam[:, 0] >= 0) | (np.abs(lam[:, 1]) > 0.8 * -lam[:, 0])
    k = int(np.argmax(outside))
    assert outside[k] and k > 0
    # the recorded samples bracket the exit: the printed time lies between them, before lift-off
    assert ts[k - 1] - 1e-6 <= float(when.group(1)) <= ts[k] + 1e-6 < ts[-1], (ts[k - 1], ts[k], pin)
    slip = rows["Coulomb"]
    assert slip[3] == "yes" and slip[6] == "climbs"
    p = m.with_params({"mu_wall": 0.8, "liftoff_reading": 1})
    last, rate = _iterate_to_attractor(m, sec, p, o.points[0], 260, 200)
    assert abs(rate - float(slip[2])) < 3e-3, (rate, slip)
    rr = poincare_map(m, sec, last, p, leaps=2, record=True, engine="casadi")
    # the body's height at the end of each flight (the touch-downs), a leap apart
    yi = m.desc["phases"]["flight"]["state"].index("y")
    y = [seg.x[-1][yi] for seg in rr.trajectory.segments if seg.phase == "flight"]
    assert len(y) == 2 and abs((y[1] - y[0]) * 1e3 - float(slip[4])) < 0.01, (y, slip)
    leap = stance_modes(m, rr.trajectory, sec)[-1]
    assert " -> ".join(leap["modes"] + ["release"]) == slip[1]


def _check_main_job_friction(out):
    """issue 16: the main job prints the DSAC gait (I1 = 1e-3, omega = 10) with a Coulomb tip at
    mu_wall = 0.8 beside the no-slip pin. Second method: forward iteration of the CasADi map (not
    the compiled engine, no shooting): its attractor's leap climbs what the row says, its distance
    to the attractor contracts at the printed max |multiplier|, and the no-slip row is the gait
    that descends 9.73 mm a leap (README, Fig 3.8a)."""
    from conftest import model
    from climb.planner.sim.poincare import Section, poincare_map
    m = model("dsac")
    rows = {c[0]: c for c in _rows(out, "no-slip pin", "Coulomb, mu_wall")}
    pin, slip = rows["no-slip pin (mu_wall = inf)"], rows["Coulomb, mu_wall = 0.8"]
    assert pin[1:3] == ["release", "stick -> release"] and abs(float(pin[5]) + 9.73) < 0.005
    assert slip[1] == "release_sliding" and slip[4] == "yes"
    sec = Section(m, "release_sliding")
    p = m.with_params({"I1": 1e-3, "omega": 10.0, "mu_wall": 0.8})
    last, rate = _iterate_to_attractor(m, sec, p, [0.47, -2.4, 0.0, 3.5], 160, 110)
    assert abs(rate - float(slip[3])) < 3e-3, (rate, slip)
    rr = poincare_map(m, sec, last, p, leaps=1, record=True, engine="casadi")
    segs = rr.trajectory.segments

    def height(seg, k):
        return seg.x[k][m.desc["phases"][seg.phase]["state"].index("y")]
    assert abs((height(segs[-1], -1) - height(segs[0], 0)) * 1e3 - float(slip[5])) < 2e-3
    modes = ["slip" + ("+" if "pos" in s.phase else "-") if "slip" in s.phase else "stick"
             for s in segs if m.desc["phases"][s.phase]["contacts"]]
    assert " -> ".join(modes + ["release"]) == slip[2]


@pytest.mark.parametrize("args, want", [
    (["simulate", "dsac", "--leaps", "0"], "--leaps: must be at least 1"),
    (["fixed-point", "dsac", "--period", "0"], "--period: must be at least 1"),
    (["simulate", "dsac", "--friction", "-1"], "--friction: must be a finite number >= 0"),
    (["fixed-point"], "required: model"),
    (["nosuch"], "invalid choice"),
])
def test_usage_errors_are_one_line(args, want):
    rc, out, err = climb(*args)
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("climb: error:") and want in lines[0], err


def test_usage_errors_have_one_prefix_and_point_at_the_commands_help():
    """One `climb: error:` and argparse's own message after it (not `climb: error: climb: ...`),
    exit 2, nothing on stdout; an option a command does not have points at that command's help."""
    from conftest import run_cli_cases
    res = run_cli_cases({
        "unknown_option": ["fixed-point", "dsac", "--bogus"],
        "unknown_option_json": ["params", "dsac", "--json", "--bogus", "x"],
        "unknown_top_option": ["--bogus", "models"],
        "bad_value": ["simulate", "dsac", "--leaps", "0"],
        "no_command": [],
    })
    want = {
        "unknown_option": "climb: error: unrecognized arguments: --bogus (see climb fixed-point --help)",
        "unknown_option_json": "climb: error: unrecognized arguments: --bogus x (see climb params --help)",
        "unknown_top_option": "climb: error: unrecognized arguments: --bogus (see climb models --help)",
        "bad_value": "climb: error: argument --leaps: must be at least 1, got 0 (see climb simulate --help)",
        "no_command": "climb: error: the following arguments are required: command (see climb --help)",
    }
    for key, line in want.items():
        rc, out, err = res[key]
        assert (rc, out, err) == (2, "", line + "\n"), (key, rc, out, err)


def test_malformed_option_text_with_json_is_one_error_object():
    """--set, --range, --section and --guess text is parsed by planner.sim.model: with --json the
    refusal is one {"error": ...} object on stdout, the same message as the one line on stderr."""
    from conftest import run_cli_cases
    res = run_cli_cases({
        "set": ["params", "dsac", "--set", "I1", "--json"],
        "range": ["continue", "dsac", "--param", "omega", "--range", "8:x", "--json"],
        "section": ["fixed-point", "dsac", "--section", "nope", "--json"],
        "guess": ["simulate", "dsac", "--guess", "1,2", "--json"],
    })
    needles = {"set": "--set expects NAME=VALUE, got 'I1'", "range": "--range expects A:B with numbers",
               "section": "no section 'nope' (valid: release, release_sliding, phase)", "guess": "--guess needs 3 values"}
    for key, needle in needles.items():
        rc, out, err = res[key]
        assert rc == 2 and needle in err, (key, rc, err)
        assert json.loads(out) == {"error": err.strip()[len("climb: error: "):]}, (key, out)


def test_simulate_without_a_start_that_completes_a_map_is_one_line():
    """A wall gap no leap can cross (d = 1e9 m): the search box has no start, exit 3, one line."""
    rc, out, err = climb("simulate", "parkourbot", "--leaps", "2", "--set", "d=1e9")
    lines = err.strip().splitlines()
    assert rc == 3 and out == "" and len(lines) == 1
    assert "search box" in lines[0] and "--guess" in lines[0], err


def test_ranges_take_degrees_and_name_a_nan_guess():
    rc, out, err = climb("continue", "dsac", "--param", "omega", "--range", "8:nan")
    assert rc == 2 and "must be finite" in err and len(err.strip().splitlines()) == 1
    rc, out, err = climb("continue", "dsac", "--param", "omega", "--range", "8:x")
    assert rc == 2 and "--range expects A:B" in err and len(err.strip().splitlines()) == 1
    rc, out, err = climb("fixed-point", "dsac", "--guess", "nan,1,2")
    assert rc == 2 and "got nan, 1, 2" in err and len(err.strip().splitlines()) == 1
    # 67deg:68deg:0.5deg is three values of alpha0 in radians
    rc, out, err = climb("sweep", "slip_hopper", "--param", "alpha0", "--range", "67deg:68deg:0.5deg", "--ics", "2",
                         "--leaps", "4", "--discard", "1", "--json")
    assert rc == 0, err
    import json
    import math
    vals = [q["value"] for q in json.loads(out)["points"]]
    assert vals == pytest.approx([math.radians(67), math.radians(67.5), math.radians(68)], rel=1e-12)
