"""Periodic coordinates: the spec's declaration is verified on the derived functions, and
section points a full turn apart are the same point.

Independent references: a spec whose equations depend on theta other than through sin and cos
of theta (a guard on theta itself, a body at 1.1 theta, a position linear in theta) must be
refused; the DSAC's Lagrangian sees theta only through sin and cos
(App B), so its declaration must pass; a map from (theta + 2 pi, ...) is the map from theta
shifted by 2 pi (the same configuration)."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT

from climb.modelgen.emit import render_model
from climb.modelgen.spec import SpecError, load_spec

DSAC = (ROOT / "modelgen" / "specs" / "dsac.toml").read_text()
THETA = 'theta = { unit = "rad", description = "leg angle from the downward vertical", periodic = true }'


def _variant(tmp_path, old, new, name="variant"):
    assert DSAC.count(old) == 1, old
    path = tmp_path / f"{name}.toml"
    path.write_text(DSAC.replace(old, new))
    return load_spec(path)


@pytest.mark.parametrize("old, new, culprit", [
    # a guard that fires at a value of theta itself (not of sin/cos theta)
    ('phase = "flight"\nexpr = "x - d_wall"', 'phase = "flight"\nexpr = "x - d_wall + 0.1*theta*sqrt(d_wall**2 - x**2)"',
     "guard_impact"),      # defined only between the walls: the samples must be real states
    ('phase = "flight"\nexpr = "x - d_wall"', 'phase = "flight"\nexpr = "x - d_wall + 0.01*l1*theta"', "guard_impact"),
    # a body placed at an angle that is not 2 pi periodic in theta (1.1 theta)
    ('com = ["x + l1*sin(theta) - b2*sin(theta + phi)"', 'com = ["x + l1*sin(theta) - b2*sin(1.1*theta + phi)"',
     "flight_"),
])
def test_a_coordinate_the_equations_see_directly_cannot_be_periodic(tmp_path, old, new, culprit):
    spec = _variant(tmp_path, old, new)
    with pytest.raises(SpecError) as err:
        render_model(spec)
    msg = str(err.value)
    assert "\n" not in msg and "coordinates.theta.periodic" in msg and culprit in msg and "2 pi" in msg


def test_periodic_is_for_angles_of_the_base_coordinates(tmp_path):
    with pytest.raises(SpecError, match="only an angle"):
        _variant(tmp_path, THETA, THETA.replace('unit = "rad"', 'unit = "m"'))
    with pytest.raises(SpecError, match="expected true or false"):
        _variant(tmp_path, THETA, THETA.replace("periodic = true", 'periodic = "yes"'))


def test_dsac_release_points_a_turn_apart_are_one_point_and_map_alike():
    from climb.planner.sim.model import load_model
    from climb.planner.sim.poincare import Section, poincare_map
    from climb.planner.sim.shooting import find_fixed_point
    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10.0})
    sec = Section(m, "release")
    assert [i for i, _ in sec.periodic] == [sec.state_names.index("theta")]
    o = find_fixed_point(m, "release", p)
    s = np.array(o.points[0])
    turned = s + np.array([2 * np.pi, 0, 0])
    assert np.max(np.abs(sec.diff(turned, s))) == 0
    a = poincare_map(m, sec, s, p).s
    b = poincare_map(m, sec, turned, p).s
    # the same configuration: the image of the turned point is the image turned
    assert np.max(np.abs(sec.diff(b, a))) < 1e-9     # (the flip turns theta the other way: equal mod 2 pi)
    # and a fixed point with its leg a full turn on is found as the same orbit
    o2 = find_fixed_point(m, "release", p, guesses=[turned], warmup=0)
    assert np.max(np.abs(sec.diff(o2.points[0], s))) < 1e-9
    assert np.allclose(sorted(np.abs(o2.multipliers)), sorted(np.abs(o.multipliers)), atol=1e-7)


def test_a_position_linear_in_theta_is_a_different_configuration(tmp_path):
    """theta entering a position linearly leaves the equations of motion 2 pi periodic (only its
    rate and a constant gravity torque enter), but the body is higher a turn on: not the same
    configuration, so the declaration is refused, naming the kinematics."""
    spec = _variant(tmp_path, 'com = ["x + b1*sin(theta)", "y - b1*cos(theta)"]',
                    'com = ["x + b1*sin(theta)", "y - b1*cos(theta) + 0.01*b1*theta"]')
    with pytest.raises(SpecError) as err:
        render_model(spec)
    assert "coordinates.theta.periodic" in str(err.value)
    assert any(w in str(err.value) for w in ("_energy", "_kinematics"))


def test_cell_mapping_charts_put_a_leg_a_turn_on_in_the_same_cell():
    from climb.planner.planning.cellmap import Chart, Grid, detect_period
    from climb.planner.sim.model import load_model
    m = load_model("dsac")
    chart = Chart(m, "release")
    assert chart.periodic == [(0, 2 * np.pi)]            # theta is the chart's first column
    grid = Grid([0.0, -12.0], [1.0, 0.0], (10, 12))
    pts = np.array([[0.43, -2.4, 3.5]])
    turned = pts + np.array([[2 * np.pi, 0, 0]])
    back = pts - np.array([[4 * np.pi, 0, 0]])
    cells = [int(grid.index(chart.into(chart.project(q), grid))[0]) for q in (pts, turned, back)]
    assert cells[0] >= 0 and cells == [cells[0]] * 3
    # an orbit whose leg turns over once a leap is period 1 in the chart
    orbit = np.array([pts[0] + np.array([2 * np.pi * k, 0, 0]) for k in range(6)])
    assert detect_period(chart, orbit, np.array([1e-9, 1e-9])) == 1
