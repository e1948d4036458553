"""Poincare maps and exact Floquet multipliers (shooting fixed points: planner.sim.shooting).

A section (model.json "sections") is a guard plus the state coordinates kept on it;
section_<s>_to_state / _from_state (emitted by modelgen) embed and extract them.

Monodromy: along an orbit, each event e contributes DR_e (I - f_e grad g_e / (grad g_e . f_e)),
the reset Jacobian times the projection that accounts for the event time moving
with the initial state (the saltation of a flow that runs until its own guard);
between events the flow sensitivity Phi comes from AD of the Runge-Kutta map.
DP = D(from_state) . prod_e [DR_e P_e Phi_e] . D(to_state).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .hybrid import Event, Segment, Simulator, Trajectory
from .integrate import check_mass_matrix, mass_matrix_problem, phase_flow
from .model import Model, ModelError


class NoOrbit(ModelError):
    """No periodic orbit was found; the message says why."""


@dataclass
class Section:
    model: Model
    name: str

    def check_fixed(self, x, p):
        """Refuse a crossing the section cannot represent: its fixed velocities (those not in its
        state) must hold there, as `release` fixes y_dot = 0, which a release while sliding breaks."""
        x = np.asarray(x, dtype=float).ravel()
        back = np.asarray(self.to_state(self.from_state(x, p), p)).ravel()
        names = self.model.desc["phases"][self.phase]["state"]
        # the velocities only: a fixed position is a symmetry reduction (a translation: the walker's
        # stance foot, the ParkourBot's foot height) that a crossing elsewhere satisfies as well
        pd = self.model.desc["phases"][self.phase]
        fixed = set(self.desc.get("fixed", ())) & {c + "_dot" for c in pd["coordinates"]}
        bad = [(n, a) for n, a, b in zip(names, x, back) if n in fixed and abs(a - b) > 1e-9 * (1.0 + abs(a))]
        if bad:
            others = [s for s, d in self.model.desc["sections"].items()
                      if d["guard"] == self.guard and s != self.name]
            raise ModelError(f"section {self.name} fixes {', '.join(n for n, _a in bad)} but the run crosses it with "
                             + ", ".join(f"{n} = {a:.3g}" for n, a in bad)
                             + (f": use --section {others[0]}" if others else ""))

    def __post_init__(self):
        desc = self.model.desc["sections"].get(self.name)
        if desc is None:
            raise ModelError(f"model {self.model.name} has no section '{self.name}' "
                             f"(valid: {', '.join(self.model.desc['sections'])})")
        self.desc = desc
        self.guard = desc["guard"]
        # the guard and its copies in derived contact modes (a release while sliding is a release)
        self.members = frozenset(g for g in self.model.desc["guards"] if self.model.family(g) == self.guard)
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
        if completed_guard is not None and guards[completed_guard].get("family", completed_guard) == stop_guard \
                and outcome == "completed":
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
        if ev.t == t_prev and model.fires_at_entry(ev.guard, ev.x_minus, ev.p):
            # a mode switch at the phase's first instant: its time does not move with the state
            J = np.array(model.f(f"reset_{ev.guard}_jac")(ev.x_minus, ev.p)) @ J
            x = ev.x_plus
            continue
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


def _height(model, phase, x, p):
    base = np.array(model.f(f"{phase}_base")(x, p)).ravel()
    names = [c["name"] for c in model.desc["coordinates"]]
    return float(base[names.index("y")]) if "y" in names else 0.0
