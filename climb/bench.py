"""`climb bench`: this toolchain against the plain scipy code a Python user would write.

The baseline is measured in the same run: the DSAC equations lambdified by sympy
(numpy), scipy's solve_ivp (DOP853) with terminal, directed events for impact and
release, and the same plastic impact and flip. Both compute one release-to-release
Poincare map from the same section point; the ratio is baseline time over ours.
"""
from __future__ import annotations

import time

import numpy as np


def _scipy_dsac(p_vec):
    """A hand-rolled scipy implementation of the DSAC map (the baseline)."""
    import sympy as sp
    from scipy.integrate import solve_ivp

    from climb.modelgen.mechanics import derive
    from climb.modelgen.spec import load_spec, spec_path

    spec = load_spec(spec_path("dsac"))
    phases, resets = derive(spec)
    fl = phases["flight"]
    names = spec.param_names
    psyms = [sp.Symbol(n, real=True) for n in names]
    state = [sp.Symbol(n, real=True) for n in fl.state]
    subs = fl.prescribed_subs
    M = sp.lambdify([state, psyms], fl.M.xreplace(subs), "numpy")
    h = sp.lambdify([state, psyms], fl.h.xreplace(subs), "numpy")
    reset = sp.lambdify([state, psyms], resets["impact"].state_map.xreplace(subs), "numpy")
    p = list(p_vec)
    omega = p[names.index("omega")]
    d = p[names.index("d_wall")]

    def flight(t, z):
        qd = z[3:6]
        qdd = np.linalg.solve(np.array(M(z, p), float), -np.array(h(z, p), float).ravel())
        return np.r_[qd, qdd, omega]

    def stance_acc(z):
        Mm = np.array(M(z, p), float)
        hh = np.array(h(z, p), float).ravel()
        A = np.array([[1.0, 0, 0], [0, 1.0, 0]])
        K = np.block([[Mm, A.T], [A, np.zeros((2, 2))]])
        sol = np.linalg.solve(K, np.r_[-hh, 0.0, 0.0])
        return sol[:3], sol[3:]

    def stance(t, z):
        qdd, _ = stance_acc(z)
        return np.r_[z[3:6], qdd, omega]

    def impact(t, z):
        return z[0] - d
    impact.terminal, impact.direction = True, 1

    def release(t, z):
        return stance_acc(z)[1][0]
    release.terminal, release.direction = True, 1

    tol = dict(rtol=1e-11, atol=1e-12, method="DOP853")

    def poincare(s):
        z = np.array([-d, 0.0, s[0], 0.0, 0.0, s[1], s[2]])
        r1 = solve_ivp(flight, (0, 60 / omega), z, events=impact, **tol)
        zm = r1.y_events[0][0]
        zp = np.array(reset(zm, p), float).ravel()
        zp[6] = np.mod(zp[6], 2 * np.pi)
        r2 = solve_ivp(stance, (0, 60 / omega), zp, events=release, **tol)
        zr = r2.y_events[0][0]
        return np.array([zr[2], zr[5], np.mod(zr[6], 2 * np.pi)])

    return poincare


def run_bench(repeats=20):
    from climb.planner.model import load_model
    from climb.planner.poincare import Section, find_fixed_point, poincare_map

    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10.0})
    orbit = find_fixed_point(m, "release", p)
    s = orbit.points[0]
    sec = Section(m, "release")
    poincare_map(m, sec, s, p)  # warm-up
    t0 = time.perf_counter()
    for _ in range(repeats):
        ours = poincare_map(m, sec, s, p).s
    t_ours = (time.perf_counter() - t0) / repeats
    scipy_map = _scipy_dsac(p)
    scipy_map(s)
    t0 = time.perf_counter()
    for _ in range(max(3, repeats // 4)):
        theirs = scipy_map(s)
    t_scipy = (time.perf_counter() - t0) / max(3, repeats // 4)
    find_fixed_point(m, "release", p, guesses=[s])
    t0 = time.perf_counter()
    n_fp = max(3, repeats // 4)
    for _ in range(n_fp):
        find_fixed_point(m, "release", p, guesses=[s + 1e-3], warmup=0)
    t_fp = (time.perf_counter() - t0) / n_fp
    return {"map_speedup_vs_scipy": t_scipy / t_ours, "map_us": t_ours * 1e6, "scipy_map_us": t_scipy * 1e6,
            "fixed_point_ms": t_fp * 1e3, "map_agreement": float(np.max(np.abs(ours - theirs))),
            "case": "dsac, I1=1e-3, omega=10, section release"}
