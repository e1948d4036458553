"""The ParkourBot's leg sweep and dead-beat leg placement (Sec 7.1.5, Fig 7.2; Seyfarth et al. 2003).

Independent sources: the recorded trajectory (the leg angle the stance starts with against the
sweep law at the flight's last vertical speed, the foot on the far wall; the highest point of
each flight against the apex the dead-beat controller aimed for), and the period-1 gaits of the
fitted sweep setting (shooting) against the fixed angle's."""
from __future__ import annotations

import numpy as np
import pytest

from climb.planner.planning.legsweep import (_row, absorbed_widths, dead_beat_run, fit_sweep, fixed_setting_run,
                                             gait)
from climb.planner.sim.poincare import Section, poincare_map

DEG = np.pi / 180
SETTING = {"zeta0_hat": 0.94, "d": 0.54, "sweep": 1.0, "psi0": 8.2837 * DEG}
SCHEDULE = [(0, 0.54), (12, 0.48), (24, 0.60)]


def test_the_leg_touches_down_at_the_swept_angle(parkourbot):
    m = parkourbot
    p = m.with_params(SETTING)
    sec = Section(m, "touchdown")
    o = gait(m, p)
    r = poincare_map(m, sec, o.points[0], p, leaps=1, record=True, engine="casadi")
    ev = [e for e in r.trajectory.events if e.guard == "touchdown"][-1]
    x, y, xd, yd = ev.x_minus                       # the flight state at touch-down
    zeta, psi = ev.x_plus[:2]
    assert psi == pytest.approx(SETTING["psi0"] - SETTING["sweep"] * yd, abs=1e-12)
    # the foot is on the far wall: x + zeta0 l0 cos(psi) = d/2
    l0 = p[m.param_names.index("l0")]
    assert x + SETTING["zeta0_hat"] * l0 * np.cos(psi) == pytest.approx(SETTING["d"] / 2, abs=1e-9)
    assert zeta == pytest.approx(SETTING["zeta0_hat"] * l0, abs=1e-12)


def test_dead_beat_holds_the_apex_through_the_wall_widths_of_fig_7_2(parkourbot):
    m = parkourbot
    p = m.with_params(SETTING)
    o = gait(m, p)
    run = dead_beat_run(m, p, o.points[0], SCHEDULE, 36)
    assert run.outcome == "completed" and not any(run.saturated)
    assert np.ptp(run.apexes) < 1e-8                   # in place: every flight tops out at the same height
    # the recorded flights reach exactly those apexes (the highest point of each flight phase)
    sec = Section(m, "touchdown")
    for k in (11, 12, 13, 25):
        s = np.asarray(run.points[k - 1])
        psi_prev = run.angles[k - 1]
        row = _row(m, p, psi0=run.angles[k], sweep=0.0, d=run.widths[k])
        start = _row(m, row, psi0=psi_prev, sweep=0.0)
        tr = poincare_map(m, sec, s, p, leaps=1, controls=[{"psi0": run.angles[k], "sweep": 0.0, "d": run.widths[k]},
                                                            {"psi0": psi_prev, "sweep": 0.0, "d": run.widths[k]}],
                          record=True, engine="casadi").trajectory
        flight = [g for g in tr.segments if g.phase == "flight"][0]
        _x, y_lo, _xd, yd_lo = flight.x[0]            # lift-off, from the recorded run
        g = p[m.param_names.index("g")]
        h0 = run.heights[k - 1]
        # the flight of leap k tops out at the apex the controller set for it one leap before
        assert h0 + y_lo + yd_lo ** 2 / (2 * g) == pytest.approx(run.apexes[k], abs=1e-8)
        assert h0 + np.max(flight.x[:, 1]) <= run.apexes[k] + 1e-9
        assert start[m.param_names.index("d")] == run.widths[k]


def test_a_constant_sweep_fits_the_dead_beat_angles_and_jumps_in_place_at_every_width(parkourbot):
    m = parkourbot
    p = m.with_params(SETTING)
    o = gait(m, p)
    run = dead_beat_run(m, p, o.points[0], SCHEDULE, 36)
    psi0, sweep, rms = fit_sweep(run)
    assert rms < 0.5 * DEG                            # Seyfarth's observation: the dead-beat leg sweeps
    assert 0.5 < sweep < 3.0
    fitted = m.with_params({"psi0": psi0, "sweep": sweep}, base=p)
    fo = gait(m, fitted)
    # the fixed angle the fitted sweep touches down with at 54 cm
    fixed = m.with_params({"psi0": psi0 - sweep * fo.points[0][1], "sweep": 0.0}, base=p)
    for d in (0.48, 0.54, 0.60):
        a = gait(m, _row(m, fitted, d=d))
        b = gait(m, _row(m, fixed, d=d))
        assert a is not None and abs(a.climb_per_leap) < 1.5e-3        # in place within 1.5 mm a leap
        if d != 0.54:      # (at 54 cm the two are the same gait)
            assert b is None or abs(b.climb_per_leap) > 2 * abs(a.climb_per_leap)


def test_one_sweep_setting_absorbs_a_range_of_widths(parkourbot):
    m = parkourbot
    p = m.with_params(SETTING)
    o = gait(m, p)
    rows = {round(r["d"], 2): r for r in absorbed_widths(m, p, o.points[0], [0.40, 0.48, 0.60, 0.70], leaps=60)}
    assert rows[0.48]["outcome"] == "completed" and rows[0.48]["stable"]
    assert rows[0.60]["outcome"] == "completed" and rows[0.60]["stable"]
    assert rows[0.40]["outcome"] != "completed"       # too narrow: the leg no longer reaches across
    # the fixed angle the sweep setting touches down with at 54 cm fails the same schedule
    fixed = m.with_params({"psi0": 14.0667 * DEG, "sweep": 0.0}, base=p)
    fo = gait(m, fixed)
    assert fo is not None and fo.max_abs_multiplier > 1
    run = fixed_setting_run(m, fixed, fo.points[0], SCHEDULE, 36)
    sweep_run = fixed_setting_run(m, p, o.points[0], SCHEDULE, 36)
    assert sweep_run.outcome == "completed"
    assert run.outcome != "completed" or np.ptp(run.heights) > np.ptp(sweep_run.heights)
