"""The rimless wheel on a slope (McGeer 1990; modelgen/specs/rimless_wheel.toml) against its
closed-form step-to-step map.

Between impacts the wheel pivots on its foot: (I + m l^2) omega^2 / 2 + m g y_hub is conserved and
from theta = slope - alpha to slope + alpha the hub falls 2 l sin(alpha) sin(slope), so
omega-^2 = omega+^2 + K with K = 4 m g l sin(alpha) sin(slope) / (I + m l^2). At an impact the
angular momentum about the new foot is kept, (I + m l^2 cos 2 alpha) omega- = (I + m l^2) omega+:
omega+ = eta omega-, eta = 1 - sigma^2 (1 - cos 2 alpha), sigma^2 = m l^2 / (I + m l^2) (McGeer's
Eq 1). So the map is P(omega) = eta sqrt(omega^2 + K), its fixed point omega*^2 = eta^2 K / (1 - eta^2)
and its eigenvalue P'(omega*) = eta omega* / sqrt(omega*^2 + K) = eta^2, the same on every slope.
The wheel passes over its foot only when omega+^2 > c (1 - cos(alpha - slope)), c = 2 m g l / (I + m l^2),
which ends the gait at the slope where omega*^2 reaches that bound.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from climb import api
from climb.planner.sim.poincare import Section, poincare_map

DEFAULTS = {"m": 1.0, "l": 1.0, "r_gyr": 0.2, "g": 9.81, "alpha": math.pi / 8, "slope": 0.08}


class ClosedForm:
    def __init__(self, m, l, r_gyr, g, alpha, slope):
        self.l, self.alpha, self.slope = l, alpha, slope
        J = m * r_gyr ** 2 + m * l ** 2
        self.eta = 1 - m * l ** 2 / J * (1 - math.cos(2 * alpha))
        self.K = 4 * m * g * l * math.sin(alpha) * math.sin(slope) / J
        self.c = 2 * m * g * l / J

    def map(self, w):
        return self.eta * math.sqrt(w * w + self.K)

    @property
    def speed(self):
        return math.sqrt(self.eta ** 2 * self.K / (1 - self.eta ** 2))

    @property
    def eigenvalue(self):
        return self.eta ** 2

    @property
    def slowest(self):
        """The least omega+ that takes the hub over the foot."""
        return math.sqrt(self.c * (1 - math.cos(self.alpha - self.slope)))

    def step_time(self, w):
        a, s = self.alpha, self.slope
        return quad(lambda th: 1 / math.sqrt(w * w + self.c * (math.cos(s - a) - math.cos(th))), s - a, s + a,
                    epsabs=1e-14, epsrel=1e-13)[0]


@pytest.fixture(scope="module")
def wheel():
    return api.load("rimless_wheel")


@pytest.mark.parametrize("engine", ["auto", "casadi"])
def test_section_map_is_the_closed_form(wheel, engine):
    cf = ClosedForm(**DEFAULTS)
    sec = Section(wheel.model, "step")
    for w in np.linspace(1.02 * cf.slowest, 2.5, 7):
        r = poincare_map(wheel.model, sec, [w], wheel.p, engine=engine)
        assert r.ok, r.message
        assert r.s[0] == pytest.approx(cf.map(w), rel=1e-9)


@pytest.mark.parametrize("settings", [{}, {"slope": 0.15, "alpha": math.pi / 6, "r_gyr": 0.5},
                                      {"slope": 0.05, "alpha": math.pi / 10, "l": 0.7, "m": 3.0}])
def test_gait_speed_eigenvalue_step_time_and_drop(settings):
    robot = api.load("rimless_wheel", **settings)
    cf = ClosedForm(**{**DEFAULTS, **settings})
    gait = robot.gait()                   # no guess: the search box of the spec
    assert gait.points[0][0] == pytest.approx(cf.speed, rel=1e-9)
    assert len(gait.multipliers) == 1 and gait.multipliers[0].real == pytest.approx(cf.eigenvalue, rel=1e-7)
    assert gait.stable and gait.accuracy["verified"]
    d = robot.as_dict(gait)
    assert d["phase_durations"]["roll"] == pytest.approx(cf.step_time(cf.speed), rel=1e-9)
    drop = -2 * cf.l * math.sin(cf.alpha) * math.sin(cf.slope)
    assert d["height_change_per_period"] == pytest.approx(drop, rel=1e-10)
    assert d["orbits_found"] == 1


def test_too_slow_a_wheel_rolls_back(wheel):
    cf = ClosedForm(**DEFAULTS)
    sec = Section(wheel.model, "step")
    slow = poincare_map(wheel.model, sec, [0.999 * cf.slowest], wheel.p)
    fast = poincare_map(wheel.model, sec, [1.001 * cf.slowest], wheel.p)
    assert slow.outcome == "rolled_back" and fast.ok
    assert fast.s[0] == pytest.approx(cf.map(1.001 * cf.slowest), rel=1e-9)
    back = poincare_map(wheel.model, sec, [-0.5], wheel.p)
    assert back.outcome == "rolled_back"                     # at_entry: it starts rolling back


def test_contact_force_is_newtons_on_the_hub(wheel):
    """lambda = -(m a_hub + m g y), its normal component on the slope's normal (sin, cos)."""
    m, l, r, g, slope = (DEFAULTS[k] for k in ("m", "l", "r_gyr", "g", "slope"))
    f = wheel.model.f("roll_contact_force")
    for th, w in ((-0.2, 1.1), (0.05, 2.0), (0.4, 0.3)):
        lam, nt = (np.array(v).ravel() for v in f([0.3, -0.1, th, 0.0, 0.0, w], wheel.p))
        acc = m * g * l * math.sin(th) / (m * r * r + m * l * l)
        a_hub = l * acc * np.array([math.cos(th), -math.sin(th)]) - l * w * w * np.array([math.sin(th), math.cos(th)])
        F = m * a_hub + m * g * np.array([0.0, 1.0])
        n = np.array([math.sin(slope), math.cos(slope)])
        assert lam == pytest.approx(-F, rel=1e-12, abs=1e-12)
        assert nt[0] == pytest.approx(-F @ n, rel=1e-12, abs=1e-12)
        assert nt[1] == pytest.approx(-F @ np.array([-n[1], n[0]]), rel=1e-12, abs=1e-12)


def test_continuation_in_the_slope_follows_the_closed_form_and_ends_where_it_stops_passing(wheel):
    from climb.planner.analysis.continuation import continue_branch
    from climb.planner.analysis.problems import model_problem
    pb, z0, lam0 = model_problem(wheel.model, "step", wheel.p, "slope")
    branches, bifs = continue_branch(pb, z0, lam0, 0.05, 0.1, direction=-1, switch=False, ds_max=0.01)
    (branch,) = branches
    for q in branch.points[::10]:
        cf = ClosedForm(**{**DEFAULTS, "slope": q.value})
        assert q.z[0] == pytest.approx(cf.speed, rel=1e-8)
        assert abs(q.multipliers[0]) == pytest.approx(cf.eigenvalue, rel=1e-6)
    # below this slope omega* no longer takes the hub over the foot
    edge = brentq(lambda s: ClosedForm(**{**DEFAULTS, "slope": s}).speed
                  - ClosedForm(**{**DEFAULTS, "slope": s}).slowest, 0.01, 0.08, xtol=1e-14)
    (end,) = bifs
    assert end.type == "border_collision" and end.value == pytest.approx(edge, abs=1e-6)
    assert min(q.value for q in branch.points) == pytest.approx(edge, abs=1e-6)
