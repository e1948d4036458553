"""Planar contact simulation of the DTAR in a vertical tube (Sec. 4.3 / future work).

Model
-----
* Rigid rectangle ``w x h`` (h = O-ring spacing), mass ``M``, inertia ``I`` about the
  CoM (the body centre), state ``(x, y, angle)``; tube walls at ``x = -d_wall/2`` and
  ``x = +d_wall/2``.
* Four candidate contact points: the body corners ``(+-w/2, +-h/2)`` (the O-rings),
  each tested against both walls.  Coulomb friction ``mu``, perfectly inelastic
  normal impacts (no restitution: the O-rings are soft).
* Gravity ``-M g`` at the CoM and the eccentric force of the motor,
  ``F(t) = m e omega^2 (cos(omega t + phase), sin(omega t + phase))`` expressed in the
  body frame (the motor is fixed to the body), applied on the body axis at height
  ``z_ecc`` above the body centre.  As in the thesis (Sec. 4.2.1) the eccentric
  mass is an external force: the CoM does not move with it.

Integrator
----------
Velocity-level time stepping with complementarity (Stewart-Trinkle / Anitescu):
per step ``dt``, contact impulses (normal ``>= 0``, friction in the Coulomb box
``|t| <= mu n``) are found so that the post-step normal velocity satisfies
``v_n >= -gap/dt`` (speculative contact, no penetration, small Baumgarte term for
residual penetration), complementary with the normal impulse; friction is maximal
dissipation.  The small mixed LCP is solved with projected Gauss-Seidel (fixed
iteration order, warm start from the previous step -> deterministic).  Positions
are then advanced with the new velocity (semi-implicit Euler).

No sympy; only numpy (the figure is climb.planner.figures.dtar.plot_simulation).
"""

from __future__ import annotations

import math
from typing import Dict, Iterable, List, Optional

import numpy as np

from climb.modelgen.dtar import resolve_params

__all__ = ["PLACEMENTS", "COMPARISON_POINTS", "placement_z", "simulate",
           "simulate_placements", "compare_with_conditions"]

#: The three eccentric-mass placements of Fig. 4.5 (see :func:`placement_z`).
PLACEMENTS = ("below", "between", "above")

_CONTACT_NAMES = ("BL", "BR", "TL", "TR")  # bottom/top, left/right corner (body frame)
OPEN, STICK, SLIP = 0, 1, 2


def placement_z(params: Optional[dict] = None, placement: str = "above") -> float:
    """z_ecc (height of the eccentric mass above the body centre) of a Fig. 4.5
    placement: 'above' -> h/2 + l_e (l_e above the top O-ring, the analysed
    design), 'below' -> -(h/2 + l_e) (mirror image), 'between' -> 0 (centre)."""
    p = resolve_params(params)
    if placement == "above":
        return 0.5 * p["h"] + p["l_e"]
    if placement == "below":
        return -(0.5 * p["h"] + p["l_e"])
    if placement == "between":
        return 0.0
    raise ValueError(f"parameter 'placement' must be one of {PLACEMENTS}, got {placement!r}")


def simulate(params: Optional[dict] = None, z_ecc: Optional[float] = None,
             t_end: float = 0.3, dt: float = 2e-5, *, phase: float = 0.0,
             t_transient: Optional[float] = None, x0: float = 0.0,
             angle0: float = 0.0, iterations: int = 40, record_every: int = 5,
             placement: Optional[str] = None) -> dict:
    """Simulate the planar DTAR.

    Parameters
    ----------
    params : partial dict merged over ``dtar.DEFAULTS`` (same names/validation).
    z_ecc : eccentric-mass height above the body centre [m] (default: 'above').
    t_end, dt : simulated time and time step [s].
    phase : initial phase of the eccentric force (body frame) [rad].
    t_transient : start of the averaging window for ``climb_rate``
        (default ``min(0.1 s, t_end/3)``).
    x0, angle0 : initial horizontal offset of the centre [m] and tilt [rad]; the
        body starts at rest.
    placement : alternatively one of PLACEMENTS (overrides z_ecc).

    Returns
    -------
    dict with ``t, x, y, angle`` (recorded every ``record_every`` steps),
    ``contacts`` (int array [n_rec, 4] of OPEN/STICK/SLIP for corners
    BL, BR, TL, TR), ``contact_names``, ``climb_rate`` (mean vertical velocity
    of the centre over [t_transient, t_end], m/s), ``max_abs_angle``,
    ``max_penetration``, ``z_ecc``, ``params``, ``dt``, ``t_transient``.
    """
    p = resolve_params(params)
    if placement is not None:
        z_ecc = placement_z(p, placement)
    if z_ecc is None:
        z_ecc = placement_z(p, "above")
    for name, val, cond in (("t_end", t_end, t_end > 0), ("dt", dt, 0 < dt <= t_end),
                            ("z_ecc", z_ecc, True), ("phase", phase, True)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and cond):
            raise ValueError(f"parameter {name!r} invalid: {val!r}")
    if p["d_wall"] <= p["w"]:
        raise ValueError(f"parameter 'd_wall' must exceed w for the body to fit "
                         f"(d_wall={p['d_wall']:g}, w={p['w']:g})")
    if t_transient is None:
        t_transient = min(0.1, t_end / 3.0)
    M, I, g, mu = p["M"], p["I"], p["g"], p["mu"]
    F0 = p["m"] * p["e"] * p["omega"] ** 2
    om = p["omega"]
    half_d = 0.5 * p["d_wall"]
    corners = [(-0.5 * p["w"], -0.5 * p["h"]), (0.5 * p["w"], -0.5 * p["h"]),
               (-0.5 * p["w"], 0.5 * p["h"]), (0.5 * p["w"], 0.5 * p["h"])]
    invM, invI = 1.0 / M, 1.0 / I
    beta = 0.2                      # Baumgarte factor for residual penetration
    n_steps = int(round(t_end / dt))
    n_rec = n_steps // record_every + 1

    x, y, th = float(x0), 0.0, float(angle0)
    vx = vy = wz = 0.0
    T = np.empty(n_rec)
    X = np.empty(n_rec)
    Y = np.empty(n_rec)
    A = np.empty(n_rec)
    C = np.zeros((n_rec, 4), dtype=np.int8)
    warm: Dict[tuple, list] = {}
    state = [OPEN] * 4
    max_pen = 0.0
    rec = 0
    for k in range(n_steps + 1):
        t = k * dt
        if k % record_every == 0 and rec < n_rec:
            T[rec], X[rec], Y[rec], A[rec] = t, x, y, th
            C[rec] = state
            rec += 1
        if k == n_steps:
            break
        c, s = math.cos(th), math.sin(th)
        # eccentric force in the body frame -> world, applied at (0, z_ecc) body
        ph = om * t + phase
        fbx, fby = F0 * math.cos(ph), F0 * math.sin(ph)
        fx, fy = c * fbx - s * fby, s * fbx + c * fby
        rex, rey = -s * z_ecc, c * z_ecc
        tau = rex * fy - rey * fx
        # free velocity
        vx += dt * fx * invM
        vy += dt * (fy * invM - g)
        wz += dt * tau * invI
        # contact candidates
        speed = abs(vx) + abs(wz) * 0.5 * (p["w"] + p["h"])
        margin = 2.0 * speed * dt + 1e-7
        cons = []
        for i, (bx, by) in enumerate(corners):
            rx, ry = c * bx - s * by, s * bx + c * by
            px = x + rx
            for nx, gap in ((1.0, px + half_d), (-1.0, half_d - px)):
                if gap < margin:
                    max_pen = max(max_pen, -gap)
                    # J_n = (nx, 0, -nx*ry); J_t = (0, 1, rx)
                    jn = (nx, -nx * ry)
                    jt = rx
                    wnn = invM + invI * jn[1] * jn[1]
                    wtt = invM + invI * jt * jt
                    bias = gap / dt if gap > 0 else beta * gap / dt
                    key = (i, nx)
                    ln, lt = warm.get(key, (0.0, 0.0))
                    cons.append([i, nx, jn, jt, wnn, wtt, bias, ln, lt, key])
        # warm start
        for cn in cons:
            ln, lt = cn[7], cn[8]
            if ln or lt:
                jn, jt = cn[2], cn[3]
                vx += invM * jn[0] * ln
                vy += invM * lt
                wz += invI * (jn[1] * ln + jt * lt)
        for _ in range(iterations if cons else 0):
            delta = 0.0
            for cn in cons:
                _, nx, jn, jt, wnn, wtt, bias, ln, lt, _k = cn
                vn = jn[0] * vx + jn[1] * wz
                new_ln = max(0.0, ln - (vn + bias) / wnn)
                dln = new_ln - ln
                if dln:
                    vx += invM * jn[0] * dln
                    wz += invI * jn[1] * dln
                vt = vy + jt * wz
                lim = mu * new_ln
                new_lt = min(lim, max(-lim, lt - vt / wtt))
                dlt = new_lt - lt
                if dlt:
                    vy += invM * dlt
                    wz += invI * jt * dlt
                cn[7], cn[8] = new_ln, new_lt
                delta = max(delta, abs(dln), abs(dlt))
            if delta < 1e-12 * M:
                break
        warm = {}
        state = [OPEN] * 4
        for cn in cons:
            i, ln, lt = cn[0], cn[7], cn[8]
            if ln > 0.0:
                warm[cn[9]] = (ln, lt)
                st = SLIP if abs(lt) >= mu * ln * (1 - 1e-6) else STICK
                state[i] = max(state[i], st) if state[i] != OPEN else st
        x += dt * vx
        y += dt * vy
        th += dt * wz
    T, X, Y, A, C = T[:rec], X[:rec], Y[:rec], A[:rec], C[:rec]
    mask = T >= t_transient
    if mask.sum() >= 2:
        tt, yy = T[mask], Y[mask]
        climb = float((yy[-1] - yy[0]) / (tt[-1] - tt[0]))
    else:
        climb = float("nan")
    return {"t": T, "x": X, "y": Y, "angle": A, "contacts": C,
            "contact_names": _CONTACT_NAMES, "climb_rate": climb,
            "max_abs_angle": float(np.max(np.abs(A[mask]))) if mask.any() else float("nan"),
            "max_penetration": max_pen, "z_ecc": float(z_ecc), "params": p,
            "dt": dt, "t_transient": float(t_transient)}


def simulate_placements(params: Optional[dict] = None, t_end: float = 0.3,
                        dt: float = 2e-5, angle0: float = 1e-3,
                        **kw) -> Dict[str, dict]:
    """Run :func:`simulate` for the three Fig. 4.5 placements.  A small initial
    tilt ``angle0`` (default 1e-3 rad) breaks the exact left/right symmetry that
    would otherwise keep the 'between' body in a (unstable) purely translating
    motion."""
    return {pl: simulate(params, placement=pl, t_end=t_end, dt=dt, angle0=angle0, **kw)
            for pl in PLACEMENTS}


#: Points compared in docs/dtar.md (simulation vs the analytic conditions).
COMPARISON_POINTS = (
    ("Table 4.1", {}),
    ("omega=300", {"omega": 300.0}),
    ("omega=400", {"omega": 400.0}),
    ("omega=800", {"omega": 800.0}),
    ("mu=0.1", {"mu": 0.1}),
    ("mu=0.3", {"mu": 0.3}),
    ("mu=0.8", {"mu": 0.8}),
    ("d_wall=13.2mm", {"d_wall": 0.0132}),
    ("d_wall=14.0mm", {"d_wall": 0.014}),
    ("Fig4.7a d=14mm", {"w": 0.0128, "h": 0.0154, "d_wall": 0.014}),
    ("Fig4.7a d=16mm", {"w": 0.0128, "h": 0.0154, "d_wall": 0.016}),
    ("Fig4.7a d=18mm", {"w": 0.0128, "h": 0.0154, "d_wall": 0.018}),
    ("Fig4.7a d=20mm", {"w": 0.0128, "h": 0.0154, "d_wall": 0.020}),
)


def compare_with_conditions(points: Optional[Iterable] = None, full: bool = False,
                            placement: str = "above") -> List[dict]:
    """Simulated climb rate vs the analytic conditions at a few parameter points.

    ``full=False``: 0.3 s simulated, dt = 2e-5 s (a few seconds per point);
    ``full=True``: 1.0 s, dt = 1e-5 s.  Returns one dict per point with the
    :func:`modelgen.dtar.analyse` keys plus ``label``, ``params``, ``V_sim``.
    """
    from climb.modelgen.dtar import analyse

    t_end, dt = (1.0, 1e-5) if full else (0.3, 2e-5)
    rows = []
    for label, pp in (points if points is not None else COMPARISON_POINTS):
        a = analyse(pp)
        r = simulate(pp, placement=placement, t_end=t_end, dt=dt)
        rows.append(dict(a, label=label, params=dict(pp), V_sim=r["climb_rate"]))
    return rows
