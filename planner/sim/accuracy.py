"""Accuracy of reported orbits: an independent, error-controlled check of every fixed point.

The planner's flow (planner.sim.integrate) takes fixed DOP853 steps of a fraction of the
time scale a spec declares. That is accurate when the declaration is right; a spec
whose dynamics are faster than it says gets a wrong map without an error estimate.
So before a fixed point is reported, its section map is recomputed here by a second,
independent integration: scipy's solve_ivp (adaptive DOP853 with its embedded error
estimate, at rtol/100 and atol/100) with scipy's own event location on the emitted
guards and the same resets. Only the vector fields, guards and resets are shared.

If the two disagree by more than atol + rtol |s| on the section, the fixed-step flow is
refined (2x, 4x, ... more steps per time scale) and the orbit is found again from the
last point, up to MAX_REFINEMENT; if the agreement is still not reached the orbit is
refused with AccuracyError. The multipliers are checked the same way against the exact
monodromy of the next finer fixed-step map. Orbit.accuracy records all of it.
`climb simulate` reports the same comparison leap by leap (verify_simulation).
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.integrate import solve_ivp

from .model import Model, ModelError
from .poincare import NoOrbit, Section, _schedule, monodromy, poincare_map
from .shooting import find_fixed_point

DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-10
MAX_REFINEMENT = 16
VERIFY_FACTOR = 1e-2       # the reference integration runs this much tighter than rtol/atol
MAX_REFERENCE_EVALUATIONS = 200_000   # vector-field calls of one reference run (bounded work)
# solve_ivp raises any rtol below 100 eps to 100 eps (with a warning): its tightest tolerance
REFERENCE_RTOL_FLOOR = 100 * np.finfo(float).eps


def reference_tolerances(rtol, atol):
    """(rtol, atol, note) of the reference integration for a check to rtol/atol: VERIFY_FACTOR
    tighter, but never below what solve_ivp delivers (it clamps rtol at 100 eps); `note` says so
    when it had to (else None)."""
    want = rtol * VERIFY_FACTOR
    if want >= REFERENCE_RTOL_FLOOR:
        return want, atol * VERIFY_FACTOR, None
    note = (f"rtol {rtol:g} asks the reference integration for rtol {want:.3g}, below what scipy's solve_ivp "
            f"can deliver (it clamps rtol at 100 eps = {REFERENCE_RTOL_FLOOR:.3g}); the reference runs at "
            f"{REFERENCE_RTOL_FLOOR:.3g}, its tightest, so it is less than {1 / VERIFY_FACTOR:g} times tighter "
            f"than the check (rtol >= {REFERENCE_RTOL_FLOOR / VERIFY_FACTOR:.3g} keeps that margin)")
    return REFERENCE_RTOL_FLOOR, atol * VERIFY_FACTOR, note


class _Budget(Exception):
    pass


class AccuracyError(NoOrbit):
    """A fixed point whose independent verification did not reach the requested tolerance."""


def refined(model: Model, factor: int) -> Model:
    """The same loaded model whose fixed-step flow takes `factor` times more steps."""
    m = dataclasses.replace(model)
    m.step_refinement = int(factor)
    return m


def _vec(v):
    return np.asarray(v.full() if hasattr(v, "full") else v, dtype=float).ravel()


def reference_map(model: Model, section: Section, s, p, leaps=1, controls=None, strict_entry=True,
                  rtol=1e-10, atol=1e-12, max_events=None, changes=None, points=None):
    """The section map by solve_ivp (adaptive, error-controlled) with scipy's event location.

    Returns (image or None, outcome, [guard names of the events]); the section point of
    every crossing is appended to `points` when a list is given.
    """
    desc, G = model.desc, model.desc["guards"]
    sched = _schedule(model, p, controls, changes)
    # as poincare_map: the section point belongs to the last control of the cycle, the
    # flow of leap 0 to the first
    x = _vec(section.to_state(s, sched(-1) if controls else sched(0)))
    p_cur = np.asarray(sched(0), dtype=float)
    phase = section.phase
    stop = section.guard
    clock = desc.get("clock")
    names: list = []
    max_events = max_events or 20 * leaps + 20
    scale_t = float(_vec(model.f("scales")(p_cur))[1])
    budget = [MAX_REFERENCE_EVALUATIONS]
    try:
        return _reference_events(model, section, desc, G, sched, p_cur, x, phase, stop, clock, leaps, max_events,
                                 scale_t, strict_entry, rtol, atol, points, names, budget)
    except _Budget:
        return None, "step_limit_reached", names


def _reference_events(model, section, desc, G, sched, p_cur, x, phase, stop, clock, leaps, max_events, scale_t,
                      strict_entry, rtol, atol, points, names, budget):
    t, count, first = 0.0, 0, True
    for _ in range(max_events):
        hit = None
        # guards that cannot fire at these parameters (a reading or 1/mu = 0 disables them) are left out
        guards = [g for g, gd in G.items()
                  if gd["phase"] == phase and not (gd["next"] == gd["phase"] and model.family(g) != stop)
                  and not model.never_enabled(g, p_cur)]
        if strict_entry:
            for g in guards:
                ae = G[g].get("at_entry")
                if ae and ae not in ("fire", "leave_first") and G[g]["direction"] * float(model.f(f"guard_{g}")(x, p_cur)) >= 0:
                    return None, ae, names
        # a mode switch at the phase's first instant (modelgen.friction), as the simulators do
        hit = next((g for g in guards if model.fires_at_entry(g, x, p_cur)), None)
        rhs = model.f(f"{phase}_rhs")
        n = len(x)

        def f(_t, z, rhs=rhs, p=p_cur):
            budget[0] -= 1
            if budget[0] < 0:
                raise _Budget
            return _vec(rhs(z, p))
        tmax = model.functions.get(f"{phase}_max_duration")
        T = float(tmax(p_cur)) if tmax is not None else 200.0 * scale_t
        t_start = t
        # guards that start on (or past) their surface and must leave it before they fire: the stop
        # guard at the run's start, and "leave_first" guards (a slip's v_t = 0 as the slip begins;
        # scipy would locate their return inside its first step at the start, the root it starts on)
        leaving = {g for g in guards if (first and model.family(g) == stop) or
                   (G[g].get("at_entry") == "leave_first"
                    and G[g]["direction"] * float(model.f(f"guard_{g}")(x, p_cur)) >= 0)}
        if hit is not None:
            guards = []
        elif leaving:
            delta = 1e-6 * scale_t
            others = [g for g in guards if g not in leaving]
            hit, t, x = _segment(model, f, others, x, p_cur, t, t + delta, rtol, atol, delta)
            if hit is not None:
                guards = []   # an event in the first microsecond: handled below
        first = False
        if guards:
            hit, t, x = _segment(model, f, guards, x, p_cur, t, t_start + T, rtol, atol, 1e-6 * scale_t)
        if hit is None:
            return None, desc["phases"][phase].get("timeout_outcome") or f"no_event_in_{phase}", names
        names.append(hit)
        gd = G[hit]
        if gd["outcome"] is not None:
            return None, gd["outcome"], names
        xp = _vec(model.f(f"reset_{hit}")(x[:n], p_cur))
        nxt = gd["next"]
        ci = desc["phases"][nxt]["clock_index"]
        if ci is not None and clock:
            xp[ci] = np.mod(xp[ci], clock["period"])
        x, phase = xp, nxt
        if model.family(hit) == stop:
            if points is not None:
                points.append(section.wrap(_vec(section.from_state(x, p_cur))))
            count += 1
            if count >= leaps:
                return section.wrap(_vec(section.from_state(x, p_cur))), "completed", names
            p_cur = np.asarray(sched(count), dtype=float)
    return None, "too_many_events", names


def _segment(model, f, guards, x, p, t0, t1, rtol, atol, delta=None):
    """(guard or None, t, x) of the first crossing of an enabled guard in (t0, t1]. A crossing
    where the guard's enabling condition fails (guard_<g>_enabled) is passed: the run goes on
    from it with that guard left out for `delta`, so that it must come back to zero to fire."""
    delta = delta if delta is not None else 1e-9 * max(t1 - t0, 1e-300)
    while True:
        hits, t, xe = _segment_once(model, f, guards, x, p, t0, t1, rtol, atol)
        if not hits:
            return None, t, xe
        # guards crossing at the same instant (one surface, different enabling conditions: the
        # slip stops and sticks, reverses or is inconsistent): the first that is enabled there
        hit, t, xe = hits[0]
        for g, tg, xg in hits:
            if tg - t > 1e-12 * max(1.0, abs(t)):
                break
            en = model.functions.get(f"guard_{g}_enabled")
            if en is None or np.all(_vec(en(xg, p)) > 0):
                return g, tg, xg
        t_on = min(t + delta, t1)
        if not t_on > t:
            return None, t, xe
        passed = {g for g, tg, _x in hits if tg - t <= 1e-12 * max(1.0, abs(t))}
        hit, t, xe = _segment(model, f, [g for g in guards if g not in passed], xe, p, t, t_on, rtol, atol, delta)
        if hit is not None or t >= t1:
            return hit, t, xe
        x, t0 = xe, t


def _segment_once(model, f, guards, x, p, t0, t1, rtol, atol):
    evs = []
    for g in guards:
        gf = model.f(f"guard_{g}")

        def e(_t, z, gf=gf):
            return float(gf(z, p))
        e.terminal = True
        e.direction = model.desc["guards"][g]["direction"]
        evs.append(e)
    sol = solve_ivp(f, (t0, t1), x, method="DOP853", rtol=rtol, atol=atol, events=evs or None)
    if sol.status < 0:
        raise NoOrbit(f"the reference integration failed: {sol.message}")
    hits = sorted(((g, float(te[0]), np.asarray(ye[0], dtype=float))
                   for g, te, ye in zip(guards, sol.t_events or [], sol.y_events or []) if len(te)),
                  key=lambda h: h[1])
    if not hits:
        return [], float(sol.t[-1]), sol.y[:, -1]
    # a terminal event ends the integration before scipy records the others of its instant: the
    # guards on the same surface (equal values there) cross with it
    g0, t0_hit, x0_hit = hits[0]
    v0 = float(model.f(f"guard_{g0}")(x0_hit, p))
    for g in guards:
        if g != g0 and all(h[0] != g for h in hits) and \
                model.desc["guards"][g]["direction"] == model.desc["guards"][g0]["direction"] and \
                abs(float(model.f(f"guard_{g}")(x0_hit, p)) - v0) <= 1e-12 * (1.0 + abs(v0)):
            hits.insert(1, (g, t0_hit, x0_hit))
    return hits, hits[0][1], hits[0][2]


def _relative_error(section, a, b, rtol, atol):
    d = np.abs(section.diff(a, b))
    return float(np.max(d / (atol + rtol * np.abs(b))))


def find_verified_fixed_point(model: Model, section_name: str, p, period=1, guesses=None, controls=None,
                              strict_entry=True, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL,
                              max_refinement=MAX_REFINEMENT, search=None, verify_others=False):
    """find_fixed_point, then the independent check above; Orbit.accuracy says how close.

    The other orbits the search found are in Orbit.others (planner.sim.shooting.find_fixed_point);
    with verify_others each of them is verified the same way (its accuracy; an AccuracyError
    leaves it with accuracy {"verified": False, "reason": ...})."""
    if not (np.isfinite(rtol) and np.isfinite(atol) and rtol > 0 and atol > 0):
        raise ModelError(f"rtol and atol must be positive finite numbers, got rtol={rtol}, atol={atol}")
    section = Section(model, section_name)
    factor = 1
    m = refined(model, factor) if getattr(model, "step_refinement", 1) != 1 else model
    orbit = find_fixed_point(m, section_name, p, period=period, guesses=guesses, controls=controls,
                             strict_entry=strict_entry, search=search)
    others = orbit.others
    if verify_others:
        checked = []
        for o in others:
            try:
                checked.append(find_verified_fixed_point(model, section_name, p, period=period, guesses=[o.points[0]],
                                                         controls=controls, strict_entry=strict_entry, rtol=rtol,
                                                         atol=atol, max_refinement=max_refinement))
            except AccuracyError as exc:
                o.accuracy = {"verified": False, "reason": str(exc)}
                checked.append(o)
            except NoOrbit:
                checked.append(o)
        others = checked
    history = []
    ref_rtol, ref_atol, note = reference_tolerances(rtol, atol)
    while True:
        s = orbit.points[0]
        ref, outcome, names = reference_map(model, section, s, p, leaps=period, controls=controls,
                                            strict_entry=strict_entry, rtol=ref_rtol, atol=ref_atol)
        same_events = [g for _t, g in orbit.events] == names
        err = _relative_error(section, ref, s, rtol, atol) if ref is not None else float("inf")
        history.append({"step_refinement": factor, "error_over_tolerance": err})
        if ref is not None and same_events and err <= 1.0:
            break
        if factor >= max_refinement:
            why = (f"the reference integration ends with {outcome}" if ref is None else
                   "the reference integration crosses other guards" if not same_events else
                   f"the section map differs from the reference by {err:.3g} times atol + rtol|s|")
            raise AccuracyError(f"the orbit could not be verified to rtol={rtol:g}, atol={atol:g} with up to "
                                f"{max_refinement}x refined steps: {why}" + (f" ({note})" if note else ""))
        factor *= 2
        m = refined(model, factor)
        try:
            orbit = find_fixed_point(m, section_name, p, period=period, guesses=[s], controls=controls,
                                     strict_entry=strict_entry)
        except NoOrbit:
            orbit = find_fixed_point(m, section_name, p, period=period, guesses=guesses, controls=controls,
                                     strict_entry=strict_entry)
    # multipliers: against the exact monodromy of the next finer fixed-step map at the same point
    fine = refined(model, 2 * factor)
    sched = _schedule(fine, p, controls)
    p_start = sched(-1) if controls else sched(0)
    res = poincare_map(fine, section, orbit.points[0], p, leaps=period, controls=controls,
                       strict_entry=strict_entry)
    mult_diff = None
    if res.ok:
        mu = np.linalg.eigvals(monodromy(fine, section, res.trajectory, orbit.points[0], p_start))
        mu = mu[np.argsort(-np.abs(mu))]
        if len(mu) == len(orbit.multipliers):
            mult_diff = float(np.max(np.abs(mu - orbit.multipliers)))
    orbit.accuracy = {
        "verified": True,
        "method": "independent re-integration of the section map: scipy solve_ivp DOP853 "
                  "(adaptive, embedded error estimate) with scipy event location",
        "rtol": rtol, "atol": atol,
        "reference_rtol": ref_rtol, "reference_atol": ref_atol,
        **({"reference_note": note} if note else {}),
        "map_difference": float(np.max(np.abs(section.diff(ref, orbit.points[0])))),
        "error_over_tolerance": history[-1]["error_over_tolerance"],
        "step_refinement": factor,
        "refinements": history,
        "multiplier_difference_at_half_step": mult_diff,
    }
    orbit.others = others
    return orbit


def verify_simulation(model: Model, section: Section, s0, p, section_points, outcome, leaps, controls=None,
                      changes=None, strict_entry=True, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL):
    """How far the section points of a fixed-step simulation are from the reference integration's.

    A report (dict), not a refusal: a long simulation of a chaotic or unstable orbit drifts
    from any second integration, and the numbers say by how much, leap by leap.
    """
    ref_points: list = []
    ref_rtol, ref_atol, note = reference_tolerances(rtol, atol)
    try:
        _img, ref_outcome, _names = reference_map(model, section, s0, p, leaps=leaps, controls=controls,
                                                  strict_entry=strict_entry, rtol=ref_rtol,
                                                  atol=ref_atol, changes=changes, points=ref_points)
    except NoOrbit as exc:
        ref_outcome = f"reference_failed: {exc}"
    n = min(len(ref_points), len(section_points))
    diffs = [float(np.max(np.abs(section.diff(a, b)))) for a, b in zip(section_points[:n], ref_points[:n])]
    errs = [_relative_error(section, np.asarray(a), np.asarray(b), rtol, atol)
            for a, b in zip(section_points[:n], ref_points[:n])]
    first_bad = next((i for i, e in enumerate(errs) if e > 1.0), None)
    return {
        "method": "independent re-integration: scipy solve_ivp DOP853 (adaptive, embedded error estimate) "
                  "with scipy event location",
        "rtol": rtol, "atol": atol, "reference_rtol": ref_rtol, "reference_atol": ref_atol,
        **({"reference_note": note} if note else {}),
        "reference_outcome": ref_outcome, "same_outcome": ref_outcome == outcome,
        "reference_leaps": len(ref_points),
        "section_point_differences": diffs,
        "within_tolerance": bool(first_bad is None and ref_outcome == outcome and len(ref_points) == len(section_points)),
        "first_leap_outside_tolerance": None if first_bad is None else first_bad + 1,
    }


def verify_batch(model: Model, section, S, P, result, sample: int = 8, leaps: int = 1, strict_entry=True,
                 rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL) -> dict:
    """The accuracy of a batch_map result, from the reference integration of a sample of it.

    Mass consumers (basins, sweeps) map thousands of points; re-integrating all of them would
    cost more than the maps, so an evenly spread, deterministic sample of the rows is checked:
    completed rows against the reference image, failed rows against the reference outcome.
    """
    section = section if isinstance(section, Section) else Section(model, section)
    S = np.atleast_2d(np.asarray(S, dtype=float))
    P = model.params if P is None else np.asarray(P, dtype=float)
    P = np.broadcast_to(np.atleast_2d(P), (S.shape[0], len(model.param_names)))
    rows = np.unique(np.linspace(0, S.shape[0] - 1, min(sample, S.shape[0])).round().astype(int))
    worst, agree, checked = 0.0, 0, []
    for i in rows:
        if not (np.all(np.isfinite(S[i])) and model.params_valid(P[i])):
            continue
        try:
            ref, outcome, _ = reference_map(model, section, S[i], P[i], leaps=leaps, strict_entry=strict_entry,
                                            rtol=reference_tolerances(rtol, atol)[0], atol=atol * VERIFY_FACTOR)
        except NoOrbit as exc:
            ref, outcome = None, f"reference_failed: {exc}"
        got = result.outcomes[i]
        row = {"row": int(i), "outcome": got, "reference_outcome": outcome}
        if ref is not None and got == "completed":
            row["error_over_tolerance"] = _relative_error(section, result.images[i], ref, rtol, atol)
            worst = max(worst, row["error_over_tolerance"])
        ok = (got == outcome) and row.get("error_over_tolerance", 0.0) <= 1.0
        agree += int(ok)
        checked.append(row)
    return {"method": "reference re-integration (scipy solve_ivp DOP853, scipy event location) of a sample of rows",
            "engine": result.engine, "rtol": rtol, "atol": atol, "rows_checked": len(checked),
            "rows_agreeing": agree, "max_error_over_tolerance": worst, "rows": checked}
