"""Measured walls: profile files (CSV and TOML arrays) read as data, their interpolation and
discretisation, and plans that climb them verified on the interpolated profile.

Independent sources: numpy's interpolation of the file's own numbers against the terrain the
closed-loop run used at every leap; the CSV and TOML forms of one profile against each other."""
from __future__ import annotations

import numpy as np
import pytest

from climb.planner.planning.graph import build_graph
from climb.planner.planning.plan import parse_node
from climb.planner.planning.profile import discretize, is_profile, load_profile, plan_profile
from climb.planner.sim.model import ModelError
from conftest import ROOT

CSV = "# a wall\n# resolution = 0.05\nheight,d\n0.0,0.52\n1.0,0.53\n1.5,0.60\n3.0,0.67\n"
TOML = 'parameter = "d"\nresolution = 0.05\n[profile]\nat = [0.0, 1.0, 1.5, 3.0]\nvalue = [0.52, 0.53, 0.60, 0.67]\n'


def _write(tmp_path, name, text):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_csv_and_toml_read_the_same_profile(tmp_path):
    a = load_profile(_write(tmp_path, "w.csv", CSV), "d")
    b = load_profile(_write(tmp_path, "w.toml", TOML), "d")
    assert np.array_equal(a.at, b.at) and np.array_equal(a.values, b.values) and a.resolution == b.resolution == 0.05
    assert a.value_at(1.25) == pytest.approx(0.565) and a.value_at(-1) == 0.52 and a.value_at(9) == 0.67
    assert is_profile(tmp_path / "w.csv") and is_profile(tmp_path / "w.toml")
    assert not is_profile(ROOT / "planner/terrains/parkourbot_sec_6_5.toml")
    seq = discretize(a, [0.5167, 0.6833])
    assert [s.value for s in seq.segments] == [0.5167, 0.6833]
    # the change is where the interpolated width passes the midpoint 0.6 of the two terrains
    assert seq.segments[0].end == pytest.approx(1.55) and seq.segments[-1].end == 3.0


@pytest.mark.parametrize("text, name, message", [
    ("height,d\n0,0.5\n1,0.6\n", "a.csv", "resolution"),
    ("# resolution = 0.1\nheight,d\n0,0.5\n", "a.csv", "at least two rows"),
    ("# resolution = 0.1\nwidth,d\n0,0.5\n1,0.6\n", "a.csv", "first column must be height"),
    ("# resolution = 0.1\nheight,d\n0,0.5\n0,0.6\n", "a.csv", "must increase"),
    ("# resolution = 0.1\nheight,d\n0,0.5\n0.05,0.6\n", "a.csv", "closer than the resolution"),
    ("# resolution = 0.1\nheight,d\n0,0.5\n1,abc\n", "a.csv", "not a number"),
    ("# resolution = 0.1\nheight,d\n0,0.5\n1,inf\n", "a.csv", "not a finite number"),
    ("# resolution = 0.1\nheight,D\n0,0.5\n1,0.6\n", "a.csv", "the graph's terrain is 'd'"),
    ('parameter = "d"\nresolution = 0.1\n[profile]\nat = [0, 1]\nvalue = [0.5]\n', "a.toml", "2 positions but 1"),
    ('parameter = "d"\nresolution = 0.1\n[profile]\nat = [0, 1]\n', "a.toml", "needs the arrays"),
    ('parameter = "d"\nres = 0.1\n[profile]\nat = [0, 1]\nvalue = [0.5, 0.6]\n', "a.toml", "unknown key"),
    ('parameter = "d"\nresolution = "__import__(\'os\')"\n[profile]\nat = [0, 1]\nvalue = [0.5, 0.6]\n', "a.toml",
     "not a number"),
])
def test_bad_profiles_are_one_line_errors(tmp_path, text, name, message):
    with pytest.raises(ModelError, match=message) as exc:
        load_profile(_write(tmp_path, name, text), "d")
    assert "\n" not in str(exc.value)


def test_a_plan_climbs_the_measured_profile_on_its_interpolated_widths(parkourbot, tmp_path):
    tg = build_graph(parkourbot, "touchdown", ("psi0", [0.35, 0.5]), ("d", [0.5167, 0.6833]), {"zeta0_hat": 0.85},
                     grid_shape=(8, 8), maps=3, erosion=1, check="simulation", workers=1, progress=False)
    prof = load_profile(_write(tmp_path, "w.csv", CSV), "d")
    pl = plan_profile(tg, prof, parse_node(tg, "psi0=0.35,d=0.5167"))
    assert pl.found and pl.verified, pl.reason
    from climb.planner.planning.profile import simulate_profile
    sim, bad = simulate_profile(tg, prof, pl.path, [s["at_height"] for s in pl.switches])
    assert bad is None and sim["outcome"] == "completed" and sim["height_gained"] >= 3.0
    heights = [0.0] + [e["height"] for e in sim["log"][:-1]]
    for h, e in zip(heights, sim["log"]):
        assert e["terrain"] == pytest.approx(np.interp(h, [0.0, 1.0, 1.5, 3.0], [0.52, 0.53, 0.60, 0.67]), abs=1e-12)
    # widths between the graph's terrains were climbed
    assert any(0.53 < e["terrain"] < 0.66 for e in sim["log"])


def test_the_shipped_profile_reads(tmp_path):
    p = load_profile(ROOT / "planner/terrains/parkourbot_measured_wall.csv", "d")
    assert p.resolution == 0.05 and len(p.at) == 181 and 0.35 < p.values.min() < p.values.max() < 0.7


def test_the_dtar_climbs_a_measured_tube_until_its_gait_stops(tmp_path):
    from climb.modelgen.dtar import climb_rate
    from climb.planner.planning.profile import dtar_climb
    good = load_profile(_write(tmp_path, "t.csv", "# resolution = 0.01\nheight,d_wall\n0,0.0133\n0.5,0.0135\n1.0,0.0134\n"))
    r = dtar_climb(good)
    assert r["climbs"] and r["reached"] == 1.0
    # the time: the integral of dh / V(d_wall(h)) (Eq 4.13), here by a fine midpoint sum
    hh = np.linspace(0, 1, 4001)
    mid = 0.5 * (hh[1:] + hh[:-1])
    t = np.sum(np.diff(hh) / np.array([climb_rate({"d_wall": float(np.interp(x, [0, 0.5, 1], [0.0133, 0.0135, 0.0134]))})
                                        for x in mid]))
    assert r["time"] == pytest.approx(t, rel=1e-3)
    wide = load_profile(_write(tmp_path, "w.csv", "# resolution = 0.01\nheight,d_wall\n0,0.0133\n1.0,0.0140\n"))
    r = dtar_climb(wide)
    assert not r["climbs"] and 0.5 < r["reached"] < 0.7 and "wedged" in r["reason"]
    with pytest.raises(ModelError, match="varies d_wall"):
        dtar_climb(load_profile(_write(tmp_path, "p.csv", CSV)))
