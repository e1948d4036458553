"""Item 7: readings of the thesis's equations as selectable model options.

* a linear drag on a velocity (`[[dampers]] velocity = ...`): the ParkourBot's tangential drag
  c_t on zeta psi_dot dissipates energy at c_t (zeta psi_dot)^2 (scipy integration of the
  emitted stance equations with the dissipation as a quadrature, against the emitted energy);
* its nondimensional stance equation is Eq 5.3's printed damping term -c_psi_hat psi_hat'
  (no 1/zeta_hat^2), with the Coriolis sign of the derivation;
* a damper with both rate_of and velocity, or a velocity that is not linear in the rates, is
  one clear error;
* Fig 5.6 (a)-(c) under the drag reading with Eq 5.3's coefficients read as
  c_zeta_hat = c_t_hat = 0.4770 (the printed c_zeta/sqrt(g/l0) with c_zeta = c_psi = 1)
  against the thesis's printed multipliers 0.9007, 0.8652, 0.5746.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import ev, integrate, model, params, rng

DEG = math.pi / 180
PK_GUESS = [-0.4555, -0.1347]


def test_tangential_drag_dissipates_at_its_rayleigh_rate():
    m = model("parkourbot")
    p = params(m, c_zeta=0.4, c_psi=0.0, c_t=0.9)
    P = dict(zip(m.param_names, p))
    x0 = np.array([0.8 * P["l0"], 0.6, 0.3, -0.8, -0.27, 0.0])
    ts = np.linspace(0, 0.15, 6)
    diss = lambda x: np.array([-(P["c_zeta"] * x[2] ** 2 + P["c_t"] * (x[0] * x[3]) ** 2)])
    sol = integrate(m, "stance_rhs", x0, p, ts[-1], t_eval=ts, extra=diss)
    E = np.array([ev(m.functions["stance_energy"], sol.y[:6, i], p)[0] for i in range(len(ts))])
    W = sol.y[6]
    assert W[-1] < -1e-3 * abs(E[0])
    assert np.allclose(E - E[0], W, rtol=0, atol=1e-9 * abs(E[0]))


def test_drag_reading_gives_eq_5_3_printed_damping_term():
    m = model("parkourbot")
    p = params(m, c_zeta=0.8, c_psi=0.0, c_t=0.7)
    G = dict(zip(m.group_names, m.groups(p)))
    gv = m.groups(p)
    r = rng(5)
    for _ in range(10):
        z, ps, zd, psd = r.uniform(0.4, 1.0), r.uniform(-1, 1), r.normal(), r.normal()
        xh = np.array([z, ps, zd, psd, -G["d_hat"] / 2, r.normal()])
        out = ev(m.functions["stance_rhs_nd"], xh, gv)[0]
        psdd = -(math.cos(ps) + 2 * zd * psd) / z - G["c_t_hat"] * psd
        assert out[3] == pytest.approx(psdd, rel=1e-11, abs=1e-11)


@pytest.mark.parametrize("damper,words", [
    ('[[dampers]]\nname = "bad"\ncoefficient = "c_t"\nrate_of = "psi"\nvelocity = "zeta*psi_dot"\n'
     'phases = ["stance"]\n', ["exactly one of rate_of", "velocity"]),
    ('[[dampers]]\nname = "bad"\ncoefficient = "c_t"\nvelocity = "zeta*psi_dot**2"\nphases = ["stance"]\n',
     ["do not make", "a power"]),
])
def test_bad_drag_damper_is_one_line(tmp_path, damper, words):
    from climb.modelgen.spec import SpecError, load_spec, spec_path
    text = spec_path("parkourbot").read_text() + "\n" + damper
    path = tmp_path / "pk_bad.toml"
    path.write_text(text)
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    msg = str(exc.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_nonlinear_drag_velocity_is_rejected_at_derivation(tmp_path):
    from climb.modelgen.mechanics import derive
    from climb.modelgen.spec import load_spec, spec_path
    # units of a power, but quadratic in the rates: not a linear drag
    damper = ('[[dampers]]\nname = "bad"\ncoefficient = "c_t"\nvelocity = "zeta*psi_dot*psi_dot/sqrt(g/l0)"\n'
              'phases = ["stance"]\n')
    path = tmp_path / "pk_nonlinear.toml"
    path.write_text(spec_path("parkourbot").read_text().replace('[[springs]]', damper + '\n[[springs]]', 1))
    with pytest.raises(ValueError, match="linear in the rates"):
        derive(load_spec(path))


def _fig56(m, p):
    from climb.planner.sim.shooting import find_fixed_point
    a = find_fixed_point(m, "touchdown", p, guesses=[PK_GUESS]).max_abs_multiplier
    b = find_fixed_point(m, "touchdown", p, period=2, controls=[{"zeta0_hat": 0.87}, {"zeta0_hat": 0.90}],
                         guesses=[PK_GUESS]).max_abs_multiplier
    c = find_fixed_point(m, "touchdown", p, period=4,
                         controls=[{"zeta0_hat": 0.90, "psi0": 30 * DEG}, {"zeta0_hat": 0.95, "psi0": 35 * DEG}],
                         guesses=[PK_GUESS]).max_abs_multiplier
    return np.array([a, b, c])


def test_fig_5_6_under_the_drag_reading():
    m = model("parkourbot")
    thesis = np.array([0.9007, 0.8652, 0.5746])
    drag = _fig56(m, m.with_params({"c_psi": 0.0, "c_zeta_hat": 0.4770, "c_t_hat": 0.4770}))
    torque = _fig56(m, m.with_params({"c_t": 0.0, "c_zeta_hat": 0.4770, "c_psi_hat": 0.2276}))
    # the drag reading with the printed coefficient is within 0.3 % of all three printed
    # multipliers; the torque reading with the printed values is 2.6-10 % off
    assert np.max(np.abs(drag - thesis) / thesis) < 3e-3
    assert np.max(np.abs(torque - thesis) / thesis) > 2e-2
    # the drag reading is the spec's default: the thesis's values give the thesis's numbers
    default = _fig56(m, m.default_params())
    assert np.max(np.abs(default - thesis) / thesis) < 3e-3
    assert np.allclose(default, drag, rtol=1e-3)


# -- the DTAR's eccentric force direction in the jammed pose -------------------------------------
def test_dtar_force_direction_readings():
    """Perpendicular to the body (Eq 4.8's sec theta_m, the default) against horizontal: the LP
    threshold for each, checked against an independent hand statics: with the force
    horizontal, the jam threshold is the LP's with the phase that makes u = (1, 0)."""
    from climb.modelgen import dtar
    p = dtar.resolve_params()
    th = dtar.theta_m(p)
    perp = dtar.jamming_omega_min(p, direction="perpendicular")
    horiz = dtar.jamming_omega_min(p, direction="horizontal")
    assert perp == dtar.jamming_omega_min(p, 0.0)
    # the world-frame direction of F at the horizontal phase is (1, 0)
    u = dtar.jammed_pose(p, dtar.force_phase("horizontal", p))["u"]
    assert np.allclose(u, [1.0, 0.0], atol=1e-12)
    # the vertex closed form (a different computation) agrees for both readings
    assert abs(dtar.jamming_omega_min_vertex(p, th) - horiz) < 1e-6 * horiz
    # perpendicular is the corrected Eq 4.8 (228.19 rad/s); horizontal is 4 % lower, within
    # 0.2 % of the printed formula's real reading (219.40 rad/s, docs/dtar.md)
    assert abs(perp - dtar.jamming_omega_min_corrected(p)) < 1e-6 * perp
    assert horiz < perp
    assert abs(horiz - dtar.jamming_omega_min_printed(p)) / horiz < 3e-3
    with pytest.raises(ValueError, match="valid: perpendicular, horizontal"):
        dtar.force_phase("diagonal")
