"""Poincare maps, shooting fixed points and exact Floquet multipliers.

A section (model.json "sections") is a guard plus the state coordinates kept on it;
section_<s>_to_state / _from_state (emitted by modelgen) embed and extract them.

Monodromy: along an orbit, each event e contributes DR_e (I - f_e grad g_e / (grad g_e . f_e)),
the reset Jacobian times the projection that accounts for the event time moving
with the initial state (the saltation of a flow that runs until its own guard);
between events the flow sensitivity Phi comes from AD of the Runge-Kutta map.
DP = D(from_state) . prod_e [DR_e P_e Phi_e] . D(to_state).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy import optimize

from .hybrid import Event, Segment, Simulator, Trajectory
from .integrate import check_mass_matrix, mass_matrix_problem, phase_flow
from .model import Model, ModelError
from .progress import Progress


class NoOrbit(ModelError):
    """No periodic orbit was found; the message says why."""


@dataclass
class Section:
    model: Model
    name: str

    def __post_init__(self):
        desc = self.model.desc["sections"].get(self.name)
        if desc is None:
            raise ModelError(f"model {self.model.name} has no section '{self.name}' "
                             f"(valid: {', '.join(self.model.desc['sections'])})")
        self.desc = desc
        self.guard = desc["guard"]
        self.phase = desc["phase"]
        self.state_names = desc["state"]
        self.to_state = self.model.f(f"section_{self.name}_to_state")
        self.from_state = self.model.f(f"section_{self.name}_from_state")
        ns = len(self.state_names)
        nx = len(self.model.desc["phases"][self.phase]["state"])
        s = ca.SX.sym("s", ns)
        x = ca.SX.sym("x", nx)
        p = ca.SX.sym("p", len(self.model.param_names))
        self.to_jac = ca.Function("to_jac", [s, p], [ca.jacobian(self.to_state(s, p), s)])
        self.from_jac = ca.Function("from_jac", [x, p], [ca.jacobian(self.from_state(x, p), x)])
        clock = self.model.desc.get("clock")
        self.angle_index = None
        if clock and clock["name"] in self.state_names:
            self.angle_index = self.state_names.index(clock["name"])
            self.period = clock["period"]
        # coordinates the spec declares periodic (verified at derivation, modelgen.periodic): points
        # that differ by a period there are the same point (diff), though wrap keeps their values
        self.periodic = [(self.state_names.index(c["name"]), float(c["period"]))
                         for c in self.model.desc.get("coordinates", ())
                         if c.get("period") and c["name"] in self.state_names]

    def wrap(self, s):
        s = np.array(s, dtype=float)
        if self.angle_index is not None:
            s[self.angle_index] = np.mod(s[self.angle_index], self.period)
        return s

    def diff(self, a, b):
        """a - b (rows: the last axis is the section state), the clock and the periodic
        coordinates taken to the nearest difference in [-period/2, period/2)."""
        d = np.array(np.asarray(a, float) - np.asarray(b, float))
        wraps = self.periodic + ([(self.angle_index, self.period)] if self.angle_index is not None else [])
        for i, P in wraps:
            d[..., i] = (d[..., i] + P / 2) % P - P / 2
        return d


def _schedule(model, p, controls=None, changes=None):
    """Per-leap parameter vectors.

    controls: list of {name: value} applied cyclically (alternating legs); changes: list of
    (leap, {name: value}) applied from that leap on (a terrain step), on top of the controls.
    """
    p = np.asarray(p, dtype=float)
    controls = controls or [{}]
    changes = sorted(changes or [], key=lambda c: c[0])
    cache = {}

    def at(i):
        active = tuple(k for k, (leap, _s) in enumerate(changes) if i >= leap)
        key = (i % len(controls), active)
        if key not in cache:
            settings = dict(controls[key[0]])
            for k in active:
                settings.update(changes[k][1])
            cache[key] = model.with_params(settings, base=p) if settings else p
        return cache[key]
    return at


@dataclass
class MapResult:
    s: np.ndarray
    trajectory: Trajectory
    ok: bool
    outcome: str
    message: str


def poincare_map(model, section: Section, s, p, leaps=1, controls=None, sim=None, record=False, friction=None,
                 strict_entry=True, changes=None, engine="auto"):
    """Iterate the section map `leaps` times from section point s (see _schedule for
    per-leap controls and parameter changes).

    engine: "auto" runs the compiled engine when it is available (planner.sim.engine) and `sim`
    is not a cvodes Simulator, else the CasADi Simulator; "casadi" forces the latter."""
    if sim is not None:
        strict_entry = sim.strict_entry
    eng = _compiled(model, sim, engine)
    if eng is not None:
        res = _compiled_map(eng, model, section, s, p, leaps, controls, changes, strict_entry, friction, record)
        if res is not None:
            return res
    sim = sim or Simulator(model, strict_entry=strict_entry)
    sched = _schedule(model, p, controls, changes)
    # the section point of leap 0 belongs to the last control of the cycle
    p_start = sched(-1) if controls else sched(0)
    x0 = np.array(section.to_state(s, p_start)).ravel()
    tr = sim.simulate(x0, section.phase, lambda i: sched(i), stop_guard=section.guard, stops=leaps,
                      record=record, friction=friction)
    if not tr.ok:
        return MapResult(np.full(len(section.state_names), np.nan), tr, False, tr.outcome, tr.message)
    last = tr.events[-1]
    s1 = section.wrap(np.array(section.from_state(last.x_plus, last.p)).ravel())
    return MapResult(s1, tr, True, "completed", "")


# -- the compiled engine (planner.sim.engine) behind poincare_map and find_fixed_point ---------------
def _compiled(model, sim=None, engine="auto"):
    if engine == "casadi" or (sim is not None and sim.method != "rk"):
        return None
    if getattr(model, "step_refinement", 1) != 1:
        return None     # a refined fixed-step flow was asked for (planner.sim.accuracy): the CasADi path
    try:
        from .engine import loaded_engine
    except ImportError:         # no ctypes here: the CasADi path
        return None
    return loaded_engine(model)


class CompiledTrajectory(Trajectory):
    """A Trajectory from the compiled engine: the events, and with record=True the segments
    sampled at every accepted step and at 3 dense-output points inside it.

    The events are built on first access from the arrays the engine logged (most callers of a
    map only need its image: building Event objects was half the cost of a compiled map). What
    it keeps for that is plain data (the arrays and the engine's name tables), so it pickles and
    copies like any Trajectory."""

    def __init__(self, eng, raw, rows, leaps, stop_guard, outcome, message, t_end, guards):
        self.segments = []
        self.outcome, self.message, self.t_end = outcome, message, t_end
        self._source = (raw, rows, leaps, stop_guard, guards,
                        (eng.guards, eng.phases, eng.outcomes, eng.nx))
        self._events = None

    @property
    def events(self):
        if self._events is None:
            self._events = _compiled_events(*self._source)
            self._source = None
        return self._events

    @events.setter
    def events(self, value):
        self._events = value
        self._source = None


def _compiled_events(raw, rows, leaps, stop_guard, guards, names):
    """Event objects of the engine's event log; each with (a copy of) the parameters of its leap."""
    guard_names, phase_names, outcome_names, nx = names
    tw, ids, xm, xp = raw
    if len(rows) == 1 and leaps > 1:
        rows = np.repeat(rows, leaps, axis=0)     # one parameter row per leap, as the schedule gives
    events, count = [], 0
    for i in range(len(tw)):
        g, ph, nxt, oc = (int(v) for v in ids[i])
        name = guard_names[g] if g >= 0 else None
        outcome = outcome_names[oc]
        completed_guard = name
        if outcome != "completed" and not (name and guards[name]["outcome"] == outcome):
            name = outcome               # at-entry, friction and timeout outcomes are named by the outcome
        pe = rows[min(count, len(rows) - 1)]
        events.append(Event(float(tw[i, 0]), name, phase_names[ph], phase_names[nxt] if nxt >= 0 else None,
                            xm[i, :nx[ph]].copy(), xp[i, :nx[nxt]].copy() if nxt >= 0 else None, pe,
                            float(tw[i, 1])))
        if completed_guard == stop_guard and outcome == "completed":
            count += 1
    return events


_MASS_CHECKED: dict = {}


def _check_mass_once(model, phase, x, p):
    """check_mass_matrix at the first state met with each parameter vector (the singular
    cases are parameter choices: zero masses and inertias)."""
    key = (id(model.functions), phase, np.asarray(p, float).tobytes())
    if key not in _MASS_CHECKED:
        check_mass_matrix(model, phase, x, p)
        if len(_MASS_CHECKED) > 4096:
            _MASS_CHECKED.clear()
        _MASS_CHECKED[key] = True


def _compiled_map(eng, model, section, s, p, leaps, controls, changes, strict_entry, friction, record):
    if controls or changes:
        sched = _schedule(model, p, controls, changes)
        p_start = sched(-1) if controls else sched(0)
        rows = np.array([sched(i) for i in range(max(int(leaps), 1))])
    else:
        # the same parameters every leap: p_start (a copy: the events keep it) serves them all
        p_start = np.array(p, dtype=float)
        rows = None
    row0 = p_start if rows is None else rows[0]
    key = (id(model.functions), section.phase, row0.tobytes())
    if key not in _MASS_CHECKED:
        x0 = np.array(section.to_state(s, p_start)).ravel()
        nx0 = len(model.desc["phases"][section.phase]["state"])
        if x0.shape != (nx0,) or not np.all(np.isfinite(x0)):
            raise ModelError(f"initial state for phase {section.phase} must be {nx0} finite numbers")
        _check_mass_once(model, section.phase, x0, row0)
    samples = None
    if record:
        x0 = np.array(section.to_state(s, p_start)).ravel()
        outcome, samples = eng.simulate_record(section.phase, x0, p_start if rows is None else rows,
                                               stop_guard=section.guard, stops=leaps,
                                               strict_entry=strict_entry, friction=friction)
        s1 = None
    else:
        s1, outcome, _ = eng.map(section.name, s, p_start, rows, leaps=leaps, strict_entry=strict_entry,
                                 friction=friction)
    if outcome == "invalid_input":
        nx0 = len(model.desc["phases"][section.phase]["state"])
        raise ModelError(f"initial state for phase {section.phase} must be {nx0} finite numbers")
    raw, n = eng.events_raw()
    if n > len(raw[0]):
        return None          # more events than the log keeps: the CasADi path records them all
    t_end = float(raw[0][-1, 0]) if n else 0.0
    tr = CompiledTrajectory(eng, raw, p_start[None] if rows is None else rows, max(int(leaps), 1), section.guard,
                            outcome, "", t_end, model.desc["guards"])
    if outcome == "completed":
        pass
    elif outcome == "section_not_reached":
        tr.message = f"guard {section.guard} was not reached in {20 * max(leaps, 1) + 20} events"
    else:
        events = tr.events
        if outcome == "mass_matrix_not_positive_definite" and events:
            tr.message = (mass_matrix_problem(model, events[-1].phase, events[-1].x_minus, events[-1].p)
                          or Simulator._outcome_message(outcome, events[-1].phase, t_end))
        else:
            tr.message = Simulator._outcome_message(outcome, events[-1].phase if events else section.phase, t_end)
    message = tr.message
    if samples is not None:
        # one segment per phase run, with the parameters of its event
        events = tr.events
        tr.segments.extend(Segment(ph, t, x, events[min(k, len(events) - 1)].p) for k, ph, t, x in samples)
    if outcome != "completed":
        return MapResult(np.full(len(section.state_names), np.nan), tr, False, outcome, message)
    if s1 is None:
        last = tr.events[-1]
        s1 = section.wrap(np.array(section.from_state(last.x_plus, last.p)).ravel())
    return MapResult(s1, tr, True, "completed", "")


def monodromy(model, section: Section, tr: Trajectory, s0, p_start):
    """Exact Jacobian of the section map along a simulated trajectory."""
    J = np.array(section.to_jac(s0, p_start))
    x = np.array(section.to_state(s0, p_start)).ravel()
    t_prev = 0.0
    for ev in tr.events:
        flow = phase_flow(model, ev.phase, "rk")
        nx = flow.nx
        xa = np.r_[x, 0.0] if flow.has_work else x
        _xe, Phi, _fe = flow.flow_jac(xa, ev.p, ev.t - t_prev)
        Phi = Phi[:nx, :nx]
        f = np.array(flow.rhs(ev.x_minus, ev.p)).ravel()
        dg = np.array(model.f(f"guard_{ev.guard}_jac")(ev.x_minus, ev.p)).ravel()
        denom = dg @ f
        if abs(denom) < 1e-14 * (np.linalg.norm(dg) * np.linalg.norm(f) + 1e-300):
            raise NoOrbit(f"the orbit grazes guard {ev.guard} (transversality lost at t = {ev.t:.6g})")
        Pj = np.eye(nx) - np.outer(f, dg) / denom
        DR = np.array(model.f(f"reset_{ev.guard}_jac")(ev.x_minus, ev.p))
        J = DR @ Pj @ Phi @ J
        x = ev.x_plus
        t_prev = ev.t
    return np.array(section.from_jac(x, tr.events[-1].p)) @ J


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
        if ev.guard == section.guard:
            leap += 1
    return seq, durations


def find_fixed_point(model, section_name, p, period=1, guesses=None, controls=None, tol=1e-11,
                     max_iterations=50, warmup=30, strict_entry=True):
    """Period-k orbit of the section map by shooting; raises NoOrbit with the reason."""
    section = Section(model, section_name)
    sim = Simulator(model, strict_entry=strict_entry)
    if guesses is None or len(guesses) == 0:
        guesses = default_guesses(model, section, p, sim=sim)
        if not guesses:
            raise NoOrbit(f"no period-{period} orbit of {model.name} on section {section_name}: "
                          "no point of the search box completes a single map")
    reasons = []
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
            try:
                return _shoot_from(model, section, sim, start, p, period, controls, tol, max_iterations)
            except NoOrbit as exc:
                reasons.append(str(exc))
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
        if ev.guard == section.guard:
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


def _height(model, phase, x, p):
    base = np.array(model.f(f"{phase}_base")(x, p)).ravel()
    names = [c["name"] for c in model.desc["coordinates"]]
    return float(base[names.index("y")]) if "y" in names else 0.0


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


def orbit_to_dict(model, orbit: Orbit) -> dict:
    """The JSON form of an orbit (climb fixed-point --json)."""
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
        "params": {n: float(v) for n, v in zip(model.param_names, orbit.params)},
        "groups": {n: float(v) for n, v in zip(model.group_names, model.groups(orbit.params))},
        **({"accuracy": orbit.accuracy} if orbit.accuracy is not None else {}),
    }
