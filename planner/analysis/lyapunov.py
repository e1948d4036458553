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

attractor_exponents is what `climb sweep` reports for one attractor: on a periodic one the
exact exponents from the monodromy of the orbit that shooting finds from it
(planner.sim.shooting.find_fixed_point, the search `climb fixed-point` runs), so the sweep and
`climb fixed-point` give the same multipliers; on the others Benettin's estimate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim.model import ModelError

# a multiplier this small relative to the largest is a direction the map collapses (the
# section's images lie on a lower-dimensional surface): its exact value is 0 and what the product
# of monodromies leaves there is rounding, so its exponent is reported as -inf, as Benettin's is
ZERO_MULTIPLIER = 1e-12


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


@dataclass
class Exponents:
    """All Lyapunov exponents of an attractor of a section map, largest first."""
    per_leap: np.ndarray          # per iterate of the section map; -inf: a collapsed direction
    per_second: np.ndarray | None  # per_leap / the mean leap duration over the orbit used
    method: str                   # "exact monodromy of the period-N orbit" or "Benettin over n leaps"
    leap_time: float | None       # that mean leap duration [s]
    multipliers: np.ndarray | None = None   # exact method: the eigenvalues of the period's monodromy


def exponents_of_multipliers(multipliers, period):
    """log|mu_i| / period, largest first; a multiplier below ZERO_MULTIPLIER times the largest
    modulus (at least 1) gives -inf."""
    a = np.abs(np.asarray(multipliers))
    floor = ZERO_MULTIPLIER * max(1.0, float(np.max(a)) if a.size else 1.0)
    with np.errstate(divide="ignore"):
        return np.sort(np.where(a > floor, np.log(np.where(a > floor, a, 1.0)), -np.inf) / period)[::-1]


def _duration(model, section, s, p, leaps, sim, chunk=50):
    """Seconds of `leaps` section maps from s (each map starts at t = 0); None if the orbit is
    lost. In chunks of `chunk` leaps: a longer run overflows the compiled engine's event log and
    goes to the CasADi simulator, whose strict entry check can stop it at the first section
    point that the compiled engine passes (the limping gait at omega = 23.3)."""
    from ..sim.poincare import poincare_map
    total, done = 0.0, 0
    while done < leaps:
        n = min(chunk, leaps - done)
        r = poincare_map(model, section, s, p, leaps=n, sim=sim, record=False)
        times = [ev.t for ev in r.trajectory.events if ev.guard == section.guard] if r.ok else []
        if len(times) != n:
            return None
        total, done, s = total + float(times[-1]), done + n, r.s
    return total


def _same_orbit(section, s, points, tol):
    return any(np.max(np.abs(section.diff(s, q))) <= tol * (1.0 + float(np.max(np.abs(q)))) for q in points)


def attractor_exponents(model, section, s, p, period, benettin_leaps, sim=None, engine="auto"):
    """Exponents of the attractor through section point s: period k (an int) gives the exact
    exponents log|mu_i| / k per leap and log|mu_i| / T per second (T: the period's duration),
    mu_i the multipliers of the period-k orbit that shooting (find_fixed_point, from s) finds
    through s; if shooting finds none there, Newton on the k-fold map with the same exact
    monodromy (periodic_exponents). period None: Benettin over benettin_leaps leaps from s, per
    second over those leaps' duration. Raises ModelError if the orbit is lost."""
    from ..sim.hybrid import Simulator
    from ..sim.poincare import NoOrbit, Section
    from ..sim.shooting import find_fixed_point, generic_quantities
    section = section if isinstance(section, Section) else Section(model, section)
    sim = sim or Simulator(model)
    if period:
        method = f"exact monodromy of the period-{period} orbit"
        try:
            o = find_fixed_point(model, section.name, p, period=period, guesses=[s], search="first",
                                 strict_entry=sim.strict_entry)
            # the attractor's points are periodic to the sweep's period test (1e-6 of the box)
            if not _same_orbit(section, s, o.points, 1e-4):
                raise NoOrbit("shooting from the attractor converged to another orbit")
            mu = np.asarray(o.multipliers)
            T = generic_quantities(o)["period_duration"]
        except (NoOrbit, ModelError) as exc:
            step = section_step(model, section, p, sim=sim, engine=engine)
            _e, mu, s_fixed = periodic_exponents(step, s, period, diff=section.diff)
            T = _duration(model, section, s_fixed, p, period, sim)
            method += f" (Newton on the {period}-fold map: {exc})"
        per_leap = exponents_of_multipliers(mu, period)
        per_second = None if not T else exponents_of_multipliers(mu, T)
        return Exponents(per_leap, per_second, method, None if not T else T / period, mu)
    step = section_step(model, section, p, sim=sim, engine=engine)
    per_leap, _x = lyapunov_spectrum(step, s, benettin_leaps)
    T = _duration(model, section, s, p, benettin_leaps, sim)
    leap_time = None if not T else T / benettin_leaps
    return Exponents(per_leap, None if leap_time is None else per_leap / leap_time,
                     f"Benettin over {benettin_leaps} leaps", leap_time)
