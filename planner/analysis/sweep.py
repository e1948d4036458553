"""Orbit diagrams by forward iteration: many initial conditions per parameter value, transient
discarded, attractors told apart and counted, their period detected, and for each its climb
per leap and Lyapunov exponents (all of them, per leap and per second): exact on a periodic
attractor (log|mu_i| / k, mu_i the multipliers of the period-k orbit that shooting finds from
the attractor, as `climb fixed-point` would), Benettin's estimate on the others; each
attractor names its method.

All forward iteration goes through planner.sim.batch.batch_map (every value x initial condition
in one call per recorded leap, the transient in one call), so the compiled engine is used
when it is available. The per-attractor quantities (climb, Lyapunov exponent from the exact
monodromy, planner.analysis.lyapunov) are computed once per attractor from one representative point,
the attractors shared among threads when the compiled engine runs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sim.batch import batch_map
from ..sim.hybrid import Simulator
from .lyapunov import attractor_exponents
from ..sim.model import ModelError, param_value
from ..sim.poincare import Section, _height, poincare_map
from ..sim.progress import Progress


@dataclass
class Attractor:
    period: int | None              # None: no period up to max_period (quasi-periodic or chaotic)
    points: np.ndarray              # the recorded section points of the representative (period k: k points)
    count: int                      # initial conditions that end on it
    climb_per_leap: float | None
    lyapunov: float | None          # the largest exponent, per leap
    members: list = field(default_factory=list, repr=False)
    exponents: object = None        # planner.analysis.lyapunov.Exponents: all of them, the method


@dataclass
class SweepPoint:
    value: float
    attractors: list
    lost: dict                      # outcome -> number of initial conditions that failed


def _scale(model, section, p):
    box = model.functions.get(f"section_{section.name}_search_box")
    ns = len(section.state_names)
    if box is None:
        return np.zeros(ns), np.ones(ns)
    lo, hi = (np.array(v).ravel() for v in box(p))
    return lo, hi


def initial_conditions(model, section, p, n, seed=11):
    """n points of a scrambled Sobol sample of the section's search box."""
    lo, hi = _scale(model, section, p)
    ns = len(lo)
    if ns == 1:
        return lo + (hi - lo) * (np.arange(n) + 0.5)[:, None] / n
    from scipy.stats import qmc
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # n need not be a power of 2 here
        return qmc.scale(qmc.Sobol(ns, scramble=True, seed=seed).random(n), lo, hi)


def _diff(section, A, B):
    return section.diff(A, B)        # the clock and the periodic coordinates wrapped


def _vanishing_separation(section, X, scale, d):
    """True when the separation |X[i + d] - X[i]| decays geometrically towards zero over the
    window (Aitken's extrapolation of its start, middle and end), i.e. the iterates are still
    converging onto a period-d orbit. A slowly converging period-1 gait with a multiplier near
    -1 repeats every 2 leaps to tol long before it repeats every leap, and must not be called
    period 2."""
    e = np.max(np.abs(_diff(section, X[d:], X[:-d])) / scale, axis=1)
    m = len(e)
    if m < 3:
        return False
    e0, e1, e2 = e[0], e[m // 2], e[-1]
    if not (e0 > e1 > e2 and e0 - e2 > 1e-3 * e0):
        return False                     # constant (a genuine orbit) or not monotone
    den = e0 + e2 - 2.0 * e1
    limit = (e0 * e2 - e1 * e1) / den if den > 0 else 0.0
    return limit < 0.01 * e2


def detect_period(section, X, scale, max_period=32, tol=1e-6):
    """Smallest k with X[i + k] = X[i] (to tol, in units of scale) over the recorded points;
    a divisor of k onto whose orbit the iterates are still converging is returned instead."""
    X = np.asarray(X)
    n = len(X)
    for k in range(1, min(max_period, n // 2) + 1):
        d = np.abs(_diff(section, X[k:], X[:-k])) / scale
        if np.max(d) < tol:
            for q in range(1, k):
                if k % q == 0 and _vanishing_separation(section, X, scale, q):
                    return q
            return k
    return None


def climb_rate(model, section, s, p, leaps, sim=None):
    """Mean climb per leap over `leaps` leaps from section point s."""
    sim = sim or Simulator(model)
    r = poincare_map(model, section, s, p, leaps=leaps, sim=sim, record=False)
    if not r.ok:
        return None
    y0 = _height(model, section.phase, np.array(section.to_state(s, p)).ravel(), p)
    ys = [_height(model, ev.next_phase, ev.x_plus, ev.p) for ev in r.trajectory.events if ev.guard in section.members]
    return float((ys[-1] - y0) / leaps) if ys else None


def orbit_diagram(model, section, p, name, values, ics=20, leaps=300, discard=200, max_period=32,
                  tol=1e-6, lyapunov_leaps=100, engine="auto", strict_entry=True, progress=None):
    """Forward-iteration orbit diagram of `name` (parameter or group) over `values`.

    ics: a number of initial conditions (Sobol in the search box) or an (N, ns) array.
    Returns (list of SweepPoint, engine that ran).
    """
    section = section if isinstance(section, Section) else Section(model, section)
    values = np.asarray(values, dtype=float)
    if discard >= leaps:
        raise ModelError(f"--discard ({discard}) must be less than --leaps ({leaps})")
    S0 = initial_conditions(model, section, p, ics) if np.isscalar(ics) else np.atleast_2d(np.asarray(ics, float))
    N, ns = S0.shape
    V = len(values)
    Pv = np.array([model.with_params({name: v}, base=p) for v in values])
    S = np.tile(S0, (V, 1))
    P = np.repeat(Pv, N, axis=0)
    outcomes = np.array(["completed"] * (V * N), dtype=object)
    engine_used = None

    def advance(S, k):
        nonlocal engine_used
        res = batch_map(model, section, S, P, leaps=k, engine=engine, strict_entry=strict_entry)
        engine_used = res.engine
        bad = ~res.ok & (outcomes == "completed")
        outcomes[bad] = np.array(res.outcomes, dtype=object)[bad]
        return res.images
    if discard > 0:
        S = advance(S, discard)
        if progress is not None:
            progress.step(discard)
    K = leaps - discard
    rec = np.full((K, V * N, ns), np.nan)
    for k in range(K):
        S = advance(S, 1)
        rec[k] = S
        if progress is not None:
            progress.step()
    out = []
    for iv, v in enumerate(values):
        lo, hi = _scale(model, section, Pv[iv])
        scale = np.maximum(np.abs(hi - lo), 1e-12)
        atts = []
        lost = {}
        for j in range(N):
            idx = iv * N + j
            X = rec[:, idx, :]
            if not np.all(np.isfinite(X)):
                o = outcomes[idx] if outcomes[idx] != "completed" else "invalid_input"
                lost[o] = lost.get(o, 0) + 1
                continue
            k = detect_period(section, X, scale, max_period, tol)
            pts = X[-k:] if k else X
            for a in atts:
                if a.period == k:
                    near = np.min(np.max(np.abs(_diff(section, a.points, X[-1])) / scale, axis=1))
                    if near < (10 * tol if k else 1e-2):
                        a.count += 1
                        a.members.append(j)
                        break
            else:
                atts.append(Attractor(k, pts, 1, None, None, [j]))
        out.append(SweepPoint(float(v), atts, lost))
    _attractor_quantities(model, section, Pv, out, lyapunov_leaps, strict_entry, engine, engine_used)
    for q in out:
        q.attractors.sort(key=lambda a: -a.count)
    return out, engine_used


def _attractor_quantities(model, section, Pv, points, lyapunov_leaps, strict_entry, engine, engine_used):
    """Climb per leap and largest Lyapunov exponent of every attractor, from its representative
    point. With the compiled engine (which releases the GIL, one workspace per thread) the
    attractors are shared among threads, one Simulator each for any CasADi fallback."""
    import threading
    jobs = [(iv, a) for iv, q in enumerate(points) for a in q.attractors]
    local = threading.local()

    def one(job):
        iv, a = job
        sim = getattr(local, "sim", None)
        if sim is None:
            sim = local.sim = Simulator(model, strict_entry=strict_entry)
        s = a.points[-1]
        a.climb_per_leap = climb_rate(model, section, s, Pv[iv], a.period or 20, sim)
        if lyapunov_leaps:
            try:
                a.exponents = attractor_exponents(model, section, s, Pv[iv], a.period, lyapunov_leaps, sim=sim,
                                                  engine=engine)
                a.lyapunov = float(a.exponents.per_leap[0])
            except ModelError:
                a.lyapunov = a.exponents = None

    threads = 1
    if engine_used == "compiled" and len(jobs) > 1:
        import os
        threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if threads <= 1:
        for job in jobs:
            one(job)
        return
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(min(threads, len(jobs))) as pool:
        list(pool.map(one, jobs))


def _finite_or_none(values):
    return None if values is None else [float(v) if np.isfinite(v) else None for v in values]


def exponents_to_dict(e):
    """An attractor's Exponents in JSON (-inf, a collapsed direction, as null)."""
    if e is None:
        return {"lyapunov_method": None, "lyapunov_exponents": None, "lyapunov_exponents_per_second": None,
                "leap_time": None}
    return {"lyapunov_method": e.method, "lyapunov_exponents": _finite_or_none(e.per_leap),
            "lyapunov_exponents_per_second": _finite_or_none(e.per_second), "leap_time": e.leap_time}


LYAPUNOV_UNITS = ("lyapunov (the largest) and lyapunov_exponents: per leap (iterate of the section map); "
                  "lyapunov_exponents_per_second: per second (per leap over leap_time, the mean leap duration "
                  "of the orbit used); null: -inf, a direction the map collapses. lyapunov_method: exact "
                  "(log|multiplier| / period from the monodromy of the orbit shooting finds) on periodic "
                  "attractors, Benettin's estimate over --lyapunov-leaps on the others")


def sweep_to_dict(model_name, parameter, points, engine=None, state_names=None):
    """The JSON form of `climb sweep`."""
    return {
        "model": model_name, "parameter": parameter,
        **({"state_names": state_names} if state_names else {}),
        **({"engine": engine} if engine else {}),
        "lyapunov_units": LYAPUNOV_UNITS,
        "points": [{"value": q.value,
                    "attractors": [{"period": a.period, "points": [[float(x) for x in pt] for pt in a.points],
                                    "climb_per_leap": a.climb_per_leap, "lyapunov": a.lyapunov,
                                    **exponents_to_dict(a.exponents), "count": a.count}
                                   for a in q.attractors],
                    "lost": q.lost} for q in points],
    }


def sweep_diagram(model, section: str, p, name: str, interval, ics=20, guesses=None, leaps=300, discard=200,
                  lyapunov_leaps=100, strict_entry=True):
    """`climb sweep`: (the dict of sweep_to_dict, number of initial conditions) of the orbit diagram
    in `name` over interval (A, B, STEP), from the guesses and a Sobol sample of the section's
    search box (`ics` in all, at least the guesses)."""
    param_value(model, p, name)
    a, b, step = interval
    values = np.arange(min(a, b), max(a, b) + step * 1e-9, step)
    if len(values) > 100000:
        raise ModelError(f"--range gives {len(values)} values; use a larger STEP")
    sec = Section(model, section)
    guesses = guesses or []
    for g in guesses:
        if len(g) != len(sec.state_names):
            raise ModelError(f"a guess needs {len(sec.state_names)} values ({', '.join(sec.state_names)}), "
                             f"got {len(g)}")
    n_box = max(ics - len(guesses), 0)
    starts = np.array(guesses, dtype=float).reshape(-1, len(sec.state_names))
    if n_box:
        starts = np.vstack([starts, initial_conditions(model, sec, p, n_box)])
    with Progress(leaps, f"sweeping {name}") as bar:
        pts, engine = orbit_diagram(model, sec, p, name, values, ics=starts, leaps=leaps, discard=discard,
                                    lyapunov_leaps=lyapunov_leaps, strict_entry=strict_entry, progress=bar)
    return sweep_to_dict(model.name, name, pts, engine=engine, state_names=sec.state_names), len(starts)
