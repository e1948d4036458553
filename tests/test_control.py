"""Per-leap feedback (planner.analysis.control): the ParkourBot's closed-loop height control of Sec 5.4
(a PI law on the energy input zeta0_hat at each touch-down, holding 55 cm, Fig 5.11-5.12).

Independent evidence: the input the integral action settles on is the jump-in-place input,
found separately as the root of the period-1 orbit's climb per leap (shooting + Brent); the open
loop at the thesis's default input keeps climbing.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from conftest import model

PK_GUESS = [-0.4555, -0.1347]
DRAG = {"c_psi": 0.0, "c_zeta_hat": 0.4770, "c_t_hat": 0.4770}


def _setup():
    from climb.planner.sim.shooting import find_fixed_point
    m = model("parkourbot")
    p = m.with_params(DRAG)
    o = find_fixed_point(m, "touchdown", p, guesses=[PK_GUESS])
    return m, p, o


def test_pi_height_control_holds_55_cm_at_the_jump_in_place_input():
    from climb.planner.analysis.control import PID, closed_loop
    from climb.planner.sim.shooting import find_fixed_point
    m, p, o = _setup()

    def climb(u):
        return find_fixed_point(m, "touchdown", m.with_params({"zeta0_hat": u}, base=p),
                                guesses=[o.points[0]]).climb_per_leap
    u_star = brentq(climb, 0.93, 0.97, xtol=1e-7)
    ctl = PID(target=0.55, kp=0.2, ki=0.05, u_ref=0.955)
    run = closed_loop(m, "touchdown", o.points[0], p, ctl, leaps=80)
    assert run.outcome == "completed", run.message
    assert np.max(np.abs(run.heights[-20:] - 0.55)) < 0.01
    assert abs(run.inputs[-1] - u_star) < 2e-3
    # the heights are chained: leap climbs are those of the gaits the inputs select
    assert run.heights[0] > 0 and np.all(np.diff(run.times) > 0)


def test_open_loop_at_the_default_input_keeps_climbing():
    from climb.planner.analysis.control import closed_loop
    m, p, o = _setup()
    run = closed_loop(m, "touchdown", o.points[0], p, lambda y: 0.93, leaps=40)
    assert run.outcome == "completed"
    # 40 leaps of the period-1 gait: 40 x its climb per leap (the gait is an attractor)
    assert abs(run.heights[-1] - 40 * o.climb_per_leap) < 0.02 * 40 * o.climb_per_leap
