"""`climb reproduce` (planner.figures.gallery): the gallery is rebuilt from computed numbers.

* two cheap entries rebuilt into a temporary folder: gallery.md names them with the thesis,
  the toolchain's numbers and a verdict; the ParkourBot entry's numbers are those of a direct
  fixed-point computation (the same readings, computed here);
* an unknown entry is one clear error;
* entries with figures write their PNGs (--full: the whole fast gallery, a minute or two).
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from conftest import ROOT, model

PY = sys.executable


def _climb(*args, timeout=900):
    return subprocess.run([PY, "-m", "climb.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def test_reproduce_two_entries(tmp_path):
    from climb.planner.sim.shooting import find_fixed_point
    r = _climb("reproduce", "--fast", "--only", "parkourbot_fig56,dtar_readings", "--out", str(tmp_path), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert [e["id"] for e in d["entries"]] == ["parkourbot-fig56", "dtar-readings"]
    md = (tmp_path / "gallery.md").read_text()
    for word in ("**Thesis.**", "**Here.**", "**Verdict.**", "0.9007"):
        assert word in md
    m = model("parkourbot")
    o = find_fixed_point(m, "touchdown", m.with_params({"c_psi": 0.0, "c_zeta_hat": 0.4770, "c_t_hat": 0.4770}),
                         guesses=[[-0.4555, -0.1347]])
    assert f"{o.max_abs_multiplier:.4f}" in md


def test_parkourbot_default_is_the_gallerys_drag_reading():
    # the captions call the drag reading (c_psi = 0, c_zeta_hat = c_t_hat = 0.4770) the spec's
    # default: the default parameters give its multiplier to the 4 printed digits, and the
    # torque reading one --set away does not (Fig 5.6 (a): 0.9007 printed)
    from climb.planner.sim.shooting import find_fixed_point
    m = model("parkourbot")
    g = [-0.4555, -0.1347]
    drag = find_fixed_point(m, "touchdown", m.with_params({"c_psi": 0.0, "c_zeta_hat": 0.4770, "c_t_hat": 0.4770}),
                            guesses=[g]).max_abs_multiplier
    default = find_fixed_point(m, "touchdown", m.with_params({}), guesses=[g]).max_abs_multiplier
    torque = find_fixed_point(m, "touchdown", m.with_params({"c_t": 0.0, "c_zeta": 1.0, "c_psi": 1.0}),
                              guesses=[g]).max_abs_multiplier
    assert f"{default:.4f}" == f"{drag:.4f}" and abs(default - 0.9007) < 0.001
    assert abs(torque - default) > 0.01


def test_prototype_search_confirms_its_attractor_independently():
    # Table 3.2's prototype (unilateral contact): the grid search's confirmed orbit is a fixed
    # point of the CasADi engine's map too, its max |mu| is exp of the largest Lyapunov
    # exponent (Benettin, 300 leaps), and no start ends on a period-2 gait
    from climb.planner.sim.batch import batch_map
    from climb.planner.figures.gallery.dsac import _prototype_search
    from climb.planner.analysis.lyapunov import largest_exponent
    from climb.planner.sim.poincare import Section
    m = model("dsac")
    p = m.with_params(dict(m1=0.09, m2=0.3, l1=0.135, b1=0.13, b2=0.1, I1=2.5e-3, I2=1e-8, d_wall=0.08,
                           g=0.9807, omega=16.5, A=0.27))
    found, lost, starts = _prototype_search(m, p, 6, True)
    assert starts == 216 and sum(c for _o, c, _a in found) + sum(lost.values()) == 216
    orbits = [o for o, _c, _a in found if o is not None]
    assert orbits and all(o.period == 1 for o in orbits)
    o = orbits[0]
    sec = Section(m, "release")
    r = batch_map(m, sec, np.array([o.points[0]]), p, engine="casadi")
    assert r.ok[0] and np.max(np.abs(sec.diff(r.images[0], o.points[0]))) < 1e-6
    lam = largest_exponent(m, sec, o.points[0], p, iterations=300)
    assert abs(lam - np.log(o.max_abs_multiplier)) < 0.01
    assert o.climb_per_leap < 0                      # the gait descends


def test_reproduce_unknown_entry():
    r = _climb("reproduce", "--only", "nope")
    assert r.returncode != 0 and "unknown gallery entry 'nope'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_reproduce_entries_with_figures(tmp_path, full):
    only = [] if full else ["--only", "parkourbot_height_control"]
    r = _climb("reproduce", "--fast", "--out", str(tmp_path), "--json", *only)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for e in d["entries"]:
        if e["figure"]:
            assert (tmp_path / "gallery" / e["figure"]).stat().st_size > 10000
    assert np.all([e["verdict"] for e in d["entries"]])


def test_friction_entry_smallest_climbing_coefficient():
    # the gallery's friction entry (omega = 10, I1 = 1e-3): the branch through the mu = 0.8 gait,
    # its Neimark-Sacker point and the smallest mu_wall of a stable climbing gait, each checked by
    # shooting on either side (a second method: Newton on the fixed point, no continuation)
    from climb.planner.figures.gallery.friction import SECTION, _least_stable_climbing, _segments, friction_table
    from climb.planner.sim.shooting import find_fixed_point
    m = model("dsac")
    rows = friction_table(m, omegas=(10.0,), mus=(0.8,))
    assert rows[0]["modes"] == ["slip-", "slip+", "release"]
    segs = _segments(m, rows, 10.0)
    assert len(segs) == 1 and segs[0]["lo"] < 0.66 < 0.8 < segs[0]["hi"]
    ns = [b.value for b in segs[0]["bifs"] if b.type == "neimark_sacker"]
    least, _why, climb_there = _least_stable_climbing(m, 10.0, segs)
    assert len(ns) == 1 and ns[0] < least < 0.8 and abs(climb_there) < 1e-9
    guess = [rows[0]["orbit"].points[0]]

    def orbit(mu):
        return find_fixed_point(m, SECTION, m.with_params({"I1": 1e-3, "omega": 10.0, "mu_wall": mu}), guesses=guess)
    below, above = orbit(ns[0] - 3e-4), orbit(ns[0] + 3e-4)
    assert below.max_abs_multiplier > 1 > above.max_abs_multiplier
    lo, hi = orbit(least - 1e-4), orbit(least + 1e-4)
    assert lo.stable and hi.stable and lo.climb_per_leap < 0 < hi.climb_per_leap
