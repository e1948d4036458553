"""Shooting fixed points of section maps and the orbits they give.

Shooting is the single-shooting system in (section state, phase durations) for a fixed event
sequence, solved by Newton with its exact Jacobian (CasADi AD through the flows, saltation at
each event); find_fixed_point searches from guesses (default_guesses: a Sobol sample of the
section's search box ranked by how little one map moves them), in the compiled engine when it
is loaded; Orbit is the verified result with its multipliers, durations and energetics.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from .hybrid import Simulator, Trajectory
from .integrate import phase_flow
from .model import ModelError
from .poincare import NoOrbit, Section, _compiled, _height, _schedule, monodromy, poincare_map
from .progress import Progress


@dataclass
class Orbit:
    model: str
    section: str
    period: int
    state_names: list
    points: list
    multipliers: np.ndarray
    monodromy: np.ndarray
    durations: list              # [(phase, duration)] over the period
    events: list                 # [(t, guard)] over the period
    climb_per_leap: float
    leap_climbs: list
    flight_time: float
    stance_time: float
    work: float
    efficiency: float | None
    energy_change: float
    params: np.ndarray
    trajectory: Trajectory = field(repr=False, default=None)
    accuracy: dict | None = None     # how the orbit was verified (planner.sim.accuracy), when it was
    others: list = field(repr=False, default_factory=list)   # other orbits the search found, most stable first

    @property
    def max_abs_multiplier(self):
        return float(np.max(np.abs(self.multipliers))) if len(self.multipliers) else 0.0

    @property
    def stable(self):
        return self.max_abs_multiplier < 1.0


class Shooting:
    """Single-shooting system in (section state, phase durations) for a fixed event sequence."""

    def __init__(self, model, section, p, controls, sequence, leaps):
        self.model, self.section, self.leaps = model, section, leaps
        self.sched = _schedule(model, p, controls)
        self.p_start = self.sched(-1) if controls else self.sched(0)
        self.sequence = sequence          # [(phase, guard, leap index)]
        self.ns = len(section.state_names)
        self.nonfinite = 0                # iterates with a non-finite section point or phase duration

    def residual(self, z):
        m = self.model
        ns = self.ns
        if not np.all(np.isfinite(z)):
            # a solver step that diverged (a singular or non-finite Jacobian): no flow has a NaN
            # or infinite duration, so the residual is non-finite and the solver reports failure
            self.nonfinite += 1
            return np.full(len(z), np.nan), np.full((len(z), len(z)), np.nan)
        s = z[:ns]
        T = z[ns:]
        x = np.array(self.section.to_state(s, self.p_start)).ravel()
        D = np.zeros((len(x), len(z)))
        D[:, :ns] = np.array(self.section.to_jac(s, self.p_start))
        r = np.zeros(len(z))
        J = np.zeros((len(z), len(z)))
        mono = np.array(self.section.to_jac(s, self.p_start))   # saltation product, as in monodromy()
        for j, (phase, guard, leap) in enumerate(self.sequence):
            p = self.sched(leap)
            flow = phase_flow(m, phase, "rk")
            nx = flow.nx
            xa = np.r_[x, 0.0] if flow.has_work else x
            if T[j] < 0:
                T[j] = 0.0
            if T[j] > flow.max_duration(p):
                # an iterate past the phase's timeout is no orbit, and its flow would take (and the
                # flow builds one accumulated function per number of steps) without bound
                self.nonfinite += 1
                return np.full(len(z), np.nan), np.full((len(z), len(z)), np.nan)
            if m.desc["guards"][guard].get("at_entry") == "fire" and m.fires_at_entry(guard, x, p):
                # a mode switch at the phase's first instant: duration 0, no saltation
                r[ns + j], J[ns + j, ns + j] = T[j], 1.0
                x_new = np.array(m.f(f"reset_{guard}")(x, p)).ravel()
                DR = np.array(m.f(f"reset_{guard}_jac")(x, p))
                D, mono, x = DR @ D, DR @ mono, x_new
                continue
            xe, Phi, fe = flow.flow_jac(xa, p, T[j])
            xm, Phi, fe = xe[:nx], Phi[:nx, :nx], fe[:nx]
            Dm = Phi @ D
            Dm[:, ns + j] += fe
            g = float(m.f(f"guard_{guard}")(xm, p))
            dg = np.array(m.f(f"guard_{guard}_jac")(xm, p)).ravel()
            r[ns + j] = g
            J[ns + j] = dg @ Dm
            x = np.array(m.f(f"reset_{guard}")(xm, p)).ravel()
            DR = np.array(m.f(f"reset_{guard}_jac")(xm, p))
            D = DR @ Dm
            denom = dg @ fe
            # a grazing event (denom = 0) has no saltation; Newton moves on, the final
            # orbit is checked for transversality in monodromy()
            proj = np.eye(nx) - np.outer(fe, dg) / denom if denom != 0.0 else np.eye(nx)
            mono = DR @ proj @ Phi @ mono
        p_end = self.sched(self.sequence[-1][2])
        s_end = np.array(self.section.from_state(x, p_end)).ravel()
        r[:ns] = self.section.diff(s_end, s)
        Jf = np.array(self.section.from_jac(x, p_end))
        J[:ns] = Jf @ D
        J[:ns, :ns] -= np.eye(ns)
        self.monodromy = Jf @ mono
        return r, J

    def newton(self, z0, tol, max_iterations):
        """Newton on the exact Jacobian with a backtracking line search; None if it stalls."""
        z = np.array(z0, dtype=float)
        r, J = self.residual(z)
        nr = np.max(np.abs(r))
        for _ in range(max_iterations):
            if not np.isfinite(nr):
                return None
            if nr <= tol:
                return z
            try:
                step = np.linalg.solve(J, -r)
            except np.linalg.LinAlgError:
                return None
            lam = 1.0
            while lam > 1e-4:
                zt = z + lam * step
                rt, Jt = self.residual(zt)
                nt = np.max(np.abs(rt))
                if np.isfinite(nt) and nt < nr:
                    break
                lam *= 0.5
            else:
                return None
            z, r, J, nr = zt, rt, Jt, nt
        return z if nr <= tol else None


def _sequence_of(tr, section):
    seq = []
    leap = 0
    t_prev = 0.0
    durations = []
    for ev in tr.events:
        seq.append((ev.phase, ev.guard, leap))
        durations.append(ev.t - t_prev)
        t_prev = ev.t
        if ev.guard in section.members:
            leap += 1
    return seq, durations


def find_fixed_point(model, section_name, p, period=1, guesses=None, controls=None, tol=1e-11,
                     max_iterations=50, warmup=30, strict_entry=True, search=None):
    """Period-k orbit of the section map by shooting; raises NoOrbit with the reason.

    search="all" (the default without guesses, which are then the section's search box) tries
    every guess and returns the most stable of the distinct orbits found, the others, most
    stable first, in its `others`; search="first" (the default with guesses) returns the first
    orbit found."""
    orbits = find_fixed_points(model, section_name, p, period=period, guesses=guesses, controls=controls, tol=tol,
                               max_iterations=max_iterations, warmup=warmup, strict_entry=strict_entry,
                               search=search)
    best = orbits[0]
    best.others = orbits[1:]
    return best


def _same_orbit(section, s, orbit):
    """Whether section point s lies on `orbit` (any of its points: a period-k orbit may be met at
    any phase), to a millionth of the point's size."""
    return any(np.max(np.abs(section.diff(s, q))) <= 1e-6 * (1.0 + float(np.max(np.abs(q)))) for q in orbit.points)


def find_fixed_points(model, section_name, p, period=1, guesses=None, controls=None, tol=1e-11,
                      max_iterations=50, warmup=30, strict_entry=True, search=None):
    """The distinct period-k orbits found from the guesses (default: the search box), the most
    stable (least max |multiplier|) first; raises NoOrbit when there is none. See find_fixed_point."""
    section = Section(model, section_name)
    sim = Simulator(model, strict_entry=strict_entry)
    if search is None:
        search = "all" if guesses is None or len(guesses) == 0 else "first"
    if search not in ("all", "first"):
        raise ModelError(f"search must be 'all' or 'first', got {search!r}")
    if guesses is None or len(guesses) == 0:
        guesses = default_guesses(model, section, p, sim=sim)
        if not guesses:
            raise NoOrbit(f"no period-{period} orbit of {model.name} on section {section_name}: "
                          "no point of the search box completes a single map")
    reasons = []
    found: list = []
    for g in guesses:
        g = np.asarray(g, dtype=float).ravel()
        if len(g) != len(section.state_names) or not np.all(np.isfinite(g)):
            raise ModelError(f"a guess needs {len(section.state_names)} finite values "
                             f"({', '.join(section.state_names)}), got "
                             f"{len(g) if len(g) != len(section.state_names) else ', '.join(f'{v:g}' for v in g)}")
        s = section.wrap(g)
        # settle on the attractor (if any) first: a few map iterations
        settled = s
        for _ in range(warmup):
            r = poincare_map(model, section, settled, p, leaps=period, controls=controls, sim=sim)
            if not r.ok:
                break
            if np.linalg.norm(section.diff(r.s, settled)) < 1e-9:
                settled = r.s
                break
            settled = r.s
        for start in ([settled, s] if not np.allclose(settled, s) else [s]):
            if any(_same_orbit(section, start, o) for o in found):
                continue              # it would converge to an orbit already found
            try:
                orbit = _shoot_from(model, section, sim, start, p, period, controls, tol, max_iterations)
            except NoOrbit as exc:
                reasons.append(str(exc))
                continue
            if search == "first":
                return [orbit]
            if not any(_same_orbit(section, orbit.points[0], o) for o in found):
                found.append(orbit)
    if found:
        return sorted(found, key=lambda o: o.max_abs_multiplier)
    reason = max(set(reasons), key=reasons.count) if reasons else "no starting guess"
    raise NoOrbit(f"no period-{period} orbit of {model.name} on section {section_name}: {reason}")


def _compiled_newton(eng, model, section, sim, s0, p, period, controls, tol, max_iterations):
    """Newton on the compiled section map with its exact monodromy: (point, monodromy) or None."""
    sched = _schedule(model, p, controls)
    p_start = sched(-1) if controls else sched(0)
    rows = np.array([sched(i) for i in range(period)])
    ns = len(section.state_names)

    def residual(z):
        s1, oc, M = eng.map(section.name, z, p_start, rows, leaps=period, monodromy=True,
                            strict_entry=sim.strict_entry)
        if oc != "completed":
            return None, np.inf, None
        r = section.diff(s1, z)
        return r, float(np.max(np.abs(r))), M

    z = section.wrap(s0)
    r, nr, M = residual(z)
    for _ in range(max_iterations):
        if not np.isfinite(nr):
            return None
        if nr <= tol:
            return z, M
        try:
            step = np.linalg.solve(M - np.eye(ns), -r)
        except np.linalg.LinAlgError:
            return None
        lam = 1.0
        while lam > 1e-4:
            zt = section.wrap(z + lam * step)
            rt, nt, Mt = residual(zt)
            if nt < nr:
                break
            lam *= 0.5
        else:
            return None
        z, r, nr, M = zt, rt, nt, Mt
    return (z, M) if nr <= tol else None


def _shoot_from(model, section, sim, s0, p, period, controls, tol, max_iterations):
    eng = _compiled(model, sim)
    if eng is not None:
        found = _compiled_newton(eng, model, section, sim, s0, p, period, controls, tol, max_iterations)
        if found is not None:
            try:
                return orbit_at(model, section, found[0], p, period, controls, sim, monodromy_matrix=found[1])
            except NoOrbit:
                pass         # the shooting below has other solvers and its own checks
    r0 = poincare_map(model, section, s0, p, leaps=period, controls=controls, sim=sim)
    if not r0.ok:
        raise NoOrbit(r0.message)
    seq, durations = _sequence_of(r0.trajectory, section)
    sh = Shooting(model, section, p, controls, seq, period)
    z0 = np.r_[s0, durations]

    def fun(z):
        return sh.residual(np.array(z, dtype=float))

    ns = len(section.state_names)
    reasons = []
    # several solvers: they may converge to different roots, and a root is only an
    # orbit once the event-located simulation confirms it (contact sign, sequence)
    for method in ("newton", "hybr", "lm"):
        if method == "newton":
            z = sh.newton(z0, tol, max_iterations)
        else:
            opts = {"xtol": 1e-13, "maxfev": 40 * max_iterations} if method == "hybr" else \
                {"xtol": 1e-14, "ftol": 1e-14, "maxiter": 100 * max_iterations}
            sol = optimize.root(fun, z0, jac=True, method=method, options=opts)
            z = sol.x if np.all(np.isfinite(sol.x)) and np.max(np.abs(sol.fun)) <= tol else None
        if z is None:
            why = " (an iterate had a non-finite phase duration)" if sh.nonfinite else ""
            reasons.append(f"{method} did not converge{why}")
            sh.nonfinite = 0
            continue
        if np.any(z[ns:] <= 0):
            reasons.append("a phase of non-positive duration")
            continue
        sh.residual(z)
        try:
            return orbit_at(model, section, section.wrap(z[:ns]), p, period, controls, sim, expected=seq,
                            durations=z[ns:], monodromy_matrix=sh.monodromy)
        except NoOrbit as exc:
            reasons.append(str(exc))
    raise NoOrbit(reasons[-1] if reasons else "shooting failed")


def orbit_at(model, section, s, p, period=1, controls=None, sim=None, expected=None, durations=None,
             monodromy_matrix=None):
    """Verify a periodic point by event-located simulation and compute its quantities."""
    sim = sim or Simulator(model)
    sched = _schedule(model, p, controls)
    p_start = sched(-1) if controls else sched(0)
    res = poincare_map(model, section, s, p, leaps=period, controls=controls, sim=sim, record=True)
    if not res.ok:
        raise NoOrbit(res.message)
    tr = res.trajectory
    seq, durs = _sequence_of(tr, section)
    if expected is not None and [q[:2] for q in seq] != [q[:2] for q in expected]:
        raise NoOrbit("the converged orbit crosses another guard than the shooting sequence assumed")
    if durations is not None and np.max(np.abs(np.array(durs) - durations)) > 1e-7 * max(1.0, max(durs)):
        raise NoOrbit("the event-located orbit does not match the shooting solution")
    gap = np.linalg.norm(section.diff(res.s, s))
    if gap > 1e-7 * max(1.0, np.linalg.norm(s)):
        raise NoOrbit(f"the point is not periodic (gap {gap:.2e})")
    DP = monodromy(model, section, tr, s, p_start) if monodromy_matrix is None else monodromy_matrix
    mult = np.linalg.eigvals(DP)
    mult = mult[np.argsort(-np.abs(mult))]
    # points of the orbit on the section, climbs, times, work
    points = [section.wrap(s)]
    climbs, flight, stance, work = [], 0.0, 0.0, 0.0
    y_prev = _height(model, section.phase, np.array(section.to_state(s, p_start)).ravel(), p_start)
    t_prev = 0.0
    for ev in tr.events:
        dt = ev.t - t_prev
        t_prev = ev.t
        if "flight" in ev.phase:
            flight += dt
        else:
            stance += dt
        work += ev.work
        if ev.guard in section.members:
            y = _height(model, ev.next_phase, ev.x_plus, ev.p)
            climbs.append(y - y_prev)
            y_prev = y
            points.append(section.wrap(np.array(section.from_state(ev.x_plus, ev.p)).ravel()))
    points = points[:period]
    e0 = float(model.f(f"{section.phase}_energy")(np.array(section.to_state(s, p_start)).ravel(), p_start))
    last = tr.events[-1]
    e1 = float(model.f(f"{last.next_phase}_energy")(last.x_plus, last.p))
    dE = e1 - e0
    eff = dE / work if work > 0 else None
    return Orbit(model.name, section.name, period, section.state_names, points, mult, DP,
                 [(q[0], d) for q, d in zip(seq, durs)], [(ev.t, ev.guard) for ev in tr.events],
                 float(np.mean(climbs)), climbs, flight / period, stance / period, work, eff, dE,
                 np.asarray(p_start), tr)


def default_guesses(model, section, p, samples=128, keep=6, sim=None):
    """Starting points for a search: a deterministic Sobol sample of the section's search
    box (from the spec), ranked by how little one map moves them."""
    box = model.functions.get(f"section_{section.name}_search_box")
    ns = len(section.state_names)
    if box is None:
        return [np.zeros(ns)]
    lo, hi = (np.array(v).ravel() for v in box(p))
    from scipy.stats import qmc
    pts = qmc.scale(qmc.Sobol(ns, scramble=True, seed=7).random(samples), lo, hi) if ns > 1 \
        else lo + (hi - lo) * (np.arange(samples) + 0.5)[:, None] / samples
    sim = sim or Simulator(model)
    ranked = []
    with Progress(len(pts), f"searching the {section.name} section") as bar:
        for s in pts:
            r = poincare_map(model, section, s, p, sim=sim)
            bar.step()
            if not r.ok:
                continue
            ranked.append((float(np.linalg.norm(section.diff(r.s, s) / np.maximum(hi - lo, 1e-12))), tuple(s)))
    ranked.sort()
    return [np.array(s) for _d, s in ranked[:keep]]


def generic_quantities(orbit: Orbit) -> dict:
    """Names for any robot, beside the climbing ones (climb_per_leap, flight_time, stance_time):
    the height change over one period of the orbit (all its section crossings), the time of
    each phase over the period by the phase's name, and the period's duration."""
    durations: dict = {}
    for phase, d in orbit.durations:
        durations[phase] = durations.get(phase, 0.0) + float(d)
    return {"height_change_per_period": float(np.sum(orbit.leap_climbs)), "phase_durations": durations,
            "period_duration": float(sum(durations.values()))}


def orbit_summary(orbit: Orbit) -> dict:
    """An orbit in brief: its points, multipliers and stability (the other orbits of a search)."""
    return {"points": [[float(v) for v in pt] for pt in orbit.points],
            "multipliers": [[float(np.real(mu)), float(np.imag(mu))] for mu in orbit.multipliers],
            "max_abs_multiplier": orbit.max_abs_multiplier, "stable": bool(orbit.stable),
            **generic_quantities(orbit)}


def contact_modes(model, orbit):
    """The orbit's contact modes in order (repeats merged), each bounce off a wall a "bounce"."""
    from .contact_modes import is_bounce, mode_label
    tr = orbit.trajectory
    runs = [(seg.phase, ev.guard) for seg, ev in zip(tr.segments, tr.events)] if tr is not None else \
        [(ph, None) for ph, _d in orbit.durations]
    out = []
    for ph, guard in runs:
        if model.desc["phases"][ph]["contacts"]:
            lab = mode_label(model, ph)
            if not out or out[-1] != lab:
                out.append(lab)
        if guard is not None and is_bounce(model, guard):
            out.append("bounce")
    return out


def _touches(model, orbit):
    from .touches import touch_clearances
    return touch_clearances(model, orbit.trajectory) if orbit.trajectory is not None else None


def orbit_to_dict(model, orbit: Orbit, all_orbits=False) -> dict:
    """The JSON form of an orbit (climb fixed-point --json): with all_orbits, "all_orbits" holds
    the full form of every orbit found (this one first), else "other_orbits" their summaries."""
    extra = {"orbits_found": 1 + len(orbit.others)}
    if all_orbits:
        extra["all_orbits"] = [orbit_to_dict(model, o) for o in [orbit] + list(orbit.others)]
    else:
        extra["other_orbits"] = [orbit_summary(o) for o in orbit.others]
    return {
        "model": model.name, "period": orbit.period, "section": orbit.section,
        "state_names": orbit.state_names,
        "points": [[float(v) for v in pt] for pt in orbit.points],
        "multipliers": [[float(np.real(mu)), float(np.imag(mu))] for mu in orbit.multipliers],
        "max_abs_multiplier": orbit.max_abs_multiplier, "stable": bool(orbit.stable),
        "climb_per_leap": orbit.climb_per_leap, "leap_climbs": [float(c) for c in orbit.leap_climbs],
        "flight_time": orbit.flight_time, "stance_time": orbit.stance_time,
        "work": orbit.work, "efficiency": orbit.efficiency, "energy_change": orbit.energy_change,
        "durations": [[ph, float(d)] for ph, d in orbit.durations],
        # the contact modes of the period's stances in order (stick, slip+, slip-: issue 16)
        "contact_modes": contact_modes(model, orbit),
        # the smallest gap of each other point that may touch a surface over the period ([touches])
        "touches": _touches(model, orbit),
        "params": {n: float(v) for n, v in zip(model.param_names, orbit.params)},
        "groups": {n: float(v) for n, v in zip(model.group_names, model.groups(orbit.params))},
        **({"accuracy": orbit.accuracy} if orbit.accuracy is not None else {}),
        **generic_quantities(orbit), **extra,
    }
