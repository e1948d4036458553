"""Lyapunov exponents of a map from the product of its exact Jacobians.

On a periodic orbit of period k the exponents are exact: log|mu_i| / k, with mu_i the
eigenvalues of the monodromy of the k-fold map at the orbit (periodic_exponents; the orbit's
point is first polished by Newton on the k-fold map). Elsewhere (quasi-periodic or chaotic
attractors) Benettin's method: the tangent map applied to an orthonormal frame,
re-orthonormalised by QR every iterate; the exponents are the mean logs of R's diagonal, per
iterate of the map. Benettin's mean over n iterates converges like 1/n (slower still when a
complex pair rotates the frame), so on a periodic attractor it is only an estimate of the
exact value.

For a section map the Jacobian of each leap is the exact monodromy (flow sensitivities with
the saltation at every impact): the compiled engine's where it runs, else
planner.sim.poincare.monodromy along the event-located CasADi trajectory, so the exponents are
correct across the resets. Units: per leap (iterate of the section map),
as in the thesis's Eq 2.8; divide by the mean leap time for per second.
"""
from __future__ import annotations

import numpy as np

from ..sim.model import ModelError


def lyapunov_spectrum(step, x0, iterations, discard=0, frame=None):
    """All exponents of x -> step(x)[0], where step(x) = (next x, Jacobian at x).

    Returns (exponents sorted descending, final x). Raises ModelError if the orbit is lost.
    """
    x = np.array(x0, dtype=float)
    for _ in range(discard):
        x, _J = step(x)
    n = len(x)
    Q = np.eye(n) if frame is None else np.array(frame, dtype=float)
    sums = np.zeros(Q.shape[1])
    for _ in range(iterations):
        x_next, J = step(x)
        Q, R = np.linalg.qr(np.asarray(J, dtype=float) @ Q)
        d = np.abs(np.diag(R))
        # a zero direction (a section whose images lie on a lower-dimensional surface) has no
        # finite exponent: it is reported as -inf, the others are unaffected
        with np.errstate(divide="ignore"):
            sums += np.log(d)
        x = x_next
    return np.sort(sums / iterations)[::-1], x


def periodic_exponents(step, s0, period, diff=None, newton=4, tol=1e-12):
    """Exact exponents (per iterate, sorted descending) of the period-`period` orbit through s0
    of x -> step(x)[0]: log|mu_i| / period, mu_i the eigenvalues of the product of the
    Jacobians over one period. s0 is polished first by Newton on the k-fold map (kept only
    while it converges, so a point already on the orbit to tol stays as it is).

    diff(a, b): a - b on the map's space (periodic coordinates wrapped); default a - b.
    Returns (exponents, multipliers, polished point)."""
    diff = diff or (lambda a, b: np.asarray(a, float) - np.asarray(b, float))

    def around(s):
        x, M = np.array(s, dtype=float), np.eye(len(s))
        for _ in range(period):
            x, J = step(x)
            M = np.asarray(J, dtype=float) @ M
        return x, M

    s = np.array(s0, dtype=float)
    x, M = around(s)
    r = np.asarray(diff(x, s), float)
    for _ in range(newton):
        if np.max(np.abs(r)) <= tol * max(1.0, np.max(np.abs(s))):
            break
        try:
            ds = np.linalg.solve(M - np.eye(len(s)), -r)
        except np.linalg.LinAlgError:
            break
        s_new = s + ds
        try:
            x_new, M_new = around(s_new)
        except ModelError:
            break
        r_new = np.asarray(diff(x_new, s_new), float)
        if not np.max(np.abs(r_new)) < np.max(np.abs(r)):
            break
        s, M, r = s_new, M_new, r_new
    mu = np.linalg.eigvals(M)
    with np.errstate(divide="ignore"):
        exps = np.sort(np.log(np.abs(mu)) / period)[::-1]
    return exps, mu, s


def section_step(model, section, p, controls=None, sim=None, engine="auto"):
    """step(s) -> (P(s), DP(s)) of a model's section map (one leap), exact Jacobian.

    With the compiled engine (planner.sim.engine; engine="auto" and no controls, the default
    Runge-Kutta simulator), image and Jacobian come from one compiled map: its monodromy is
    the same product of flow sensitivities and saltation matrices, integrated alongside the
    state (tests/test_engine.py checks it against central differences and the CasADi AD).
    Otherwise: planner.sim.poincare.monodromy along the event-located CasADi trajectory.
    """
    from ..sim.hybrid import Simulator
    from ..sim.poincare import Section, _compiled, monodromy, poincare_map
    section = section if isinstance(section, Section) else Section(model, section)
    sim = sim or Simulator(model)
    eng = _compiled(model, sim, engine) if not controls else None

    def step_casadi(s):
        r = poincare_map(model, section, s, p, controls=controls, sim=sim)
        if not r.ok:
            raise ModelError(f"the orbit is lost while computing Lyapunov exponents: {r.message}")
        return r.s, monodromy(model, section, r.trajectory, s, p)

    if eng is None:
        return step_casadi

    def step(s):
        s1, oc, M = eng.map(section.name, s, p, monodromy=True, strict_entry=sim.strict_entry)
        if oc != "completed" or not (np.all(np.isfinite(s1)) and np.all(np.isfinite(M))):
            return step_casadi(s)      # the CasADi path names the failure (lost orbit, grazing)
        return section.wrap(s1), M
    return step


def largest_exponent(model, section, s0, p, iterations=200, discard=0, sim=None, engine="auto"):
    """The largest Lyapunov exponent (per leap) of the section map from s0."""
    exps, _x = lyapunov_spectrum(section_step(model, section, p, sim=sim, engine=engine), s0, iterations, discard)
    return float(exps[0])
