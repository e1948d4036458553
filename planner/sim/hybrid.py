"""Event-located hybrid simulation of a generated model.

The hybrid structure (phases, guards with crossing direction, resets, outcomes)
comes from model.json; nothing here is specific to one robot. Guards are
bracketed on the Runge-Kutta step grid and the crossing time is refined by a
safeguarded Newton iteration on the phase duration, g(x(T)) = 0, with
dg/dT = grad g . f from the emitted guard Jacobians. A guard with enabling conditions
(model.json enabled_when, guard_<g>_enabled) fires only at a crossing where they all hold; a
crossing where one fails is passed, and the guard must come back to zero to fire.

No crossing is missed inside a step: a guard whose values at both ends of a step lie on the
side before its crossing but whose rates say it turned towards zero and back inside the step
(the classic grazing miss) has the extremum of its cubic Hermite interpolant checked; when the
interpolant comes near zero the true guard's extremum is located on the flow (dg/dt = 0) and a
crossing before it is refined like any other (graze_crossing). A guard that starts on its surface
(zero to rounding) at rest relative to it crosses at once when its rate just after the start points
across (starts_across): the dip is then of any depth, however short, and no step grid resolves it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .integrate import STEPS_PER_CHUNK, STEPS_PER_TIME_SCALE, check_mass_matrix, mass_matrix_problem, phase_flow
from .model import Model, ModelError


# what each outcome means (docs/errors.md lists these with the models' own outcomes)
OUTCOME_TEXT = {
    "never_reached_wall": "the orbit never reaches the other wall",
    "fell_back_to_takeoff_wall": "the robot falls back into the take-off wall",
    "zero_length_stance": "zero-length stance: the normal force already pulls at impact",
    "left_friction_cone": "the contact force leaves the friction cone",
    "never_released": "the stance never ends (the normal force never crosses zero)",
    "leg_collapsed": "the leg collapses",
    "fell": "the body reaches the ground",
    "integration_failed": "the integration failed (non-finite state)",
    # the contact laws with friction (modelgen.friction)
    "no_consistent_contact_mode": "no contact mode is consistent when the slip stops (neither sticking nor the "
                                  "reversed slip satisfies the contact laws)",
    "impact_impulse_pulls": "the sticking impulse of an impact would pull the robot into the wall",
    "painleve_paradox": "Painleve's paradox: the contact force reaches the friction cone where sliding has a "
                        "non-positive normal compliance (no unique rigid-body continuation)",
}
MAX_STEPS_PER_PHASE = 100_000   # Runge-Kutta steps one phase may take before step_limit_reached

# outcomes the simulator itself gives (not a guard of the model): name -> meaning
SIMULATOR_OUTCOMES = {
    "completed": "the requested number of section crossings was reached (not an error)",
    "integration_failed": OUTCOME_TEXT["integration_failed"] + " or a reset gave a non-finite state",
    "left_friction_cone": OUTCOME_TEXT["left_friction_cone"] + " (with --friction)",
    "mass_matrix_not_positive_definite": "a phase begins where its mass matrix is not positive definite",
    "step_limit_reached": f"a phase took more than {MAX_STEPS_PER_PHASE} steps (its time scale is tiny "
                          "against its max_duration)",
    "section_not_reached": "the section's guard was not reached within the event budget (20 per leap + 20)",
    "too_many_events": "no stop within the event budget",
}


@dataclass
class Event:
    t: float
    guard: str
    phase: str               # phase the event ends (or interrupts)
    next_phase: str | None
    x_minus: np.ndarray
    x_plus: np.ndarray | None
    p: np.ndarray
    work: float = 0.0        # motor work accumulated since the previous event


@dataclass
class Segment:
    phase: str
    t: np.ndarray            # sample times
    x: np.ndarray            # states, shape (len(t), nx)
    p: np.ndarray


@dataclass
class Trajectory:
    segments: list = field(default_factory=list)
    events: list = field(default_factory=list)
    outcome: str = "completed"
    message: str = ""
    t_end: float = 0.0

    @property
    def ok(self):
        return self.outcome == "completed"


def _crossed(g_prev, g_next, direction):
    # a guard that starts exactly on zero and moves to the far side has crossed
    # (the DSAC tip starts on the take-off wall: moving into it is a fall-back)
    if direction > 0:
        return (g_prev < 0.0 <= g_next) or (g_prev == 0.0 < g_next)
    if direction < 0:
        return (g_prev > 0.0 >= g_next) or (g_prev == 0.0 > g_next)
    return g_prev * g_next < 0.0 or (g_prev != 0.0 and g_next == 0.0)


def hermite_extrema(h, g0, g1, r0, r1):
    """[(s, value)] of the interior extrema (0 < s < h) of the cubic Hermite interpolant on
    [0, h] with values g0, g1 and slopes r0, r1 at the ends."""
    if not h > 0.0:
        return []
    # c(s) = g0 + r0 s + a s^2 + b s^3, with c(h) = g1, c'(h) = r1
    a = (3.0 * (g1 - g0) / h - 2.0 * r0 - r1) / h
    b = (r0 + r1 - 2.0 * (g1 - g0) / h) / (h * h)
    roots = np.roots([3.0 * b, 2.0 * a, r0]) if (b != 0.0 or a != 0.0) else []
    out = []
    for s in roots:
        if abs(s.imag) <= 1e-12 * h and 0.0 < s.real < h:
            s = float(s.real)
            out.append((s, g0 + s * (r0 + s * (a + s * b))))
    return sorted(out)


def graze_suspect(direction, h, g0, g1, r0, r1):
    """s in (0, h) where a guard that is on its pre-crossing side at both ends of a step (or
    starts on zero, as a guard whose phase begins on its surface) may have crossed zero and come
    back inside it: the Hermite interpolant has an interior extremum that comes within a quarter
    of the nearer non-zero end value of zero or beyond (a margin for the interpolant's own
    error). None when not."""
    sides = (1.0, -1.0) if direction == 0 else (-float(np.sign(direction)),)
    for side in sides:           # side: the sign g has before the crossing
        if not (side * g0 >= 0.0 and side * g1 > 0.0) or (g0 == 0.0 and side * r0 > 0.0):
            continue
        ends = [abs(v) for v in (g0, g1) if v != 0.0]
        for s, gv in hermite_extrema(h, g0, g1, r0, r1):
            if side * gv <= 0.25 * min(ends):
                return s
    return None


class Simulator:
    def __init__(self, model: Model, method: str = "rk", strict_entry: bool = True):
        """strict_entry=False is the thesis's reading of a stance that begins with the
        normal force already pulling: no outcome, the contact holds (adhesion) until the
        force crosses zero the way the guard says."""
        self.model = model
        self.method = method
        self.strict_entry = strict_entry
        self.guards = model.desc["guards"]
        self.phases = model.desc["phases"]
        self.period = model.desc["clock"]["period"] if model.desc.get("clock") else None

    def _refine(self, flow, guard_idx, xc, p, a, b, ga, gb):
        """Duration in (a, b] from xc where guard guard_idx crosses zero."""
        event = flow.event_functions[guard_idx]
        # secant start, then Newton with bisection safeguard
        d = b if gb == ga else a + (b - a) * (-ga) / (gb - ga)
        d = min(max(d, a), b)
        lo, hi, glo = a, b, ga
        x = None
        tol = 1e-15 * max(1.0, abs(b))
        for _ in range(60):
            xe, g, dg = event(xc, p, d)
            x, g, dg = np.array(xe).ravel(), float(g), float(dg)
            if g == 0.0:
                break
            if np.sign(g) == np.sign(glo):
                lo, glo = d, g
            else:
                hi = d
            dn = d - g / dg if dg != 0.0 else np.inf
            if not (lo < dn < hi) or not np.isfinite(dn):
                dn = 0.5 * (lo + hi)
            if abs(dn - d) <= tol or hi - lo <= tol:
                d = dn
                x = np.array(event(xc, p, d)[0]).ravel()
                break
            d = dn
        return d, x

    def run_phase(self, phase, xa, p, t0, active, friction=None, record=True, disarm=()):
        """Integrate one phase until a guard in `active` fires.

        Returns (guard name or outcome, t_event, x_minus_augmented, samples).
        """
        flow = phase_flow(self.model, phase, self.method)
        nx = flow.nx
        idx = [i for i, g in enumerate(flow.guards) if g in active]
        dirs = [self.guards[flow.guards[i]]["direction"] for i in range(len(flow.guards))]
        samples_t = [t0]
        samples_x = [np.array(xa[:nx])]
        gvals = np.array(flow.guard_values(xa[:nx], p)).ravel() if flow.guards else np.zeros(0)
        for i in range(len(flow.guards)):
            ae = self.guards[flow.guards[i]].get("at_entry")
            # "leave_first" (modelgen.friction): a guard met on or past its surface arms once it has left
            lenient = ((ae == "leave_first" or (not self.strict_entry and ae not in (None, "fire")))
                       and dirs[i] * gvals[i] >= 0.0)
            if flow.guards[i] in disarm or lenient:
                # starting on this guard's surface: it must leave and come back to fire
                gvals[i] = dirs[i] * max(abs(gvals[i]), 1e-300) if dirs[i] else gvals[i]
        for i in idx:
            ae = self.guards[flow.guards[i]].get("at_entry")
            if ae and ae not in ("fire", "leave_first") and self.strict_entry and dirs[i] * gvals[i] >= 0.0:
                return ae, t0, xa, (samples_t, samples_x)
        for i in idx:
            # a mode switch at the phase's first instant (a stick mode entered outside its cone)
            if self.guards[flow.guards[i]].get("at_entry") == "fire" and dirs[i] * gvals[i] >= 0.0 \
                    and flow.enabled_at(i, xa[:nx], p):
                return flow.guards[i], t0, xa, (samples_t, samples_x)
        if friction is not None:
            fr = self._friction_violation(phase, xa[:nx], p, friction)
            if fr is not None and fr > 0:
                return "left_friction_cone", t0, xa, (samples_t, samples_x)
        T_max = flow.max_duration(p)
        Dc = STEPS_PER_CHUNK * flow.time_step(p)
        if not (np.isfinite(Dc) and Dc > 0 and np.isfinite(T_max)):
            return "integration_failed", t0, xa, (samples_t, samples_x)
        t = 0.0
        x = np.array(xa, dtype=float)
        rates = None             # guard rates at the chunk start (computed on first use)
        if idx:
            rates = np.array(flow.guard_rates(x[:nx], p)).ravel()
            i = self._starts_across(flow, idx, dirs, x, p, gvals, rates, disarm)
            if i is not None:
                return flow.guards[i], t0, xa, (samples_t, samples_x)
        chunks = 0
        while t < T_max:
            chunks += 1
            if chunks * STEPS_PER_CHUNK > MAX_STEPS_PER_PHASE:
                # bounded work whatever the parameters (a stiff spring with a long max_duration)
                return "step_limit_reached", t0 + t, x, (samples_t, samples_x)
            X = np.array(flow.chunk(x, p, Dc))
            G = np.array(flow.guard_map(X[:nx, :], p)) if flow.guards else np.zeros((0, STEPS_PER_CHUNK))
            if not np.all(np.isfinite(X)):
                return "integration_failed", t0 + t, x, (samples_t, samples_x)
            R = np.array(flow.guard_rate_map(X[:nx, :], p)) if idx else None
            if idx and rates is None:
                rates = np.array(flow.guard_rates(x[:nx], p)).ravel()
            best = None
            gprev, rprev = gvals, rates
            h = Dc / STEPS_PER_CHUNK
            for k in range(STEPS_PER_CHUNK):
                gk = G[:, k]
                rk = R[:, k] if R is not None else None
                cands = [i for i in idx if _crossed(gprev[i], gk[i], dirs[i])]
                a, b = k * h, (k + 1) * h
                grazes, backs = {}, {}
                for i in idx:
                    if i in cands:
                        continue
                    s = graze_suspect(dirs[i], h, gprev[i], gk[i], rprev[i], rk[i])
                    if s is None and dirs[i] != 0 and dirs[i] * gprev[i] >= 0.0 and dirs[i] * gk[i] > 0.0:
                        # on its far side at both ends (a guard that must leave its surface before it
                        # fires: a slip's v_t = 0 as the slip begins, a disarmed section event): a dip to
                        # the near side and back inside the step is a crossing after the dip's extremum
                        s = graze_suspect(-dirs[i], h, gprev[i], gk[i], rprev[i], rk[i])
                        found = None if s is None else self._graze_crossing(
                            flow, i, x, p, a, b, a + s, gprev[i], rprev[i], -dirs[i])
                        if found is not None and dirs[i] * found[1] < 0.0:
                            backs[i] = found
                            cands.append(i)
                        continue
                    if s is not None:
                        found = self._graze_crossing(flow, i, x, p, a, b, a + s, gprev[i], rprev[i], dirs[i])
                        if found is not None:
                            grazes[i] = found
                            cands.append(i)
                if friction is not None:
                    fr = self._friction_violation(phase, X[:nx, k], p, friction)
                    if fr is not None and fr > 0:
                        cands.append(-1)
                for i in cands:
                    if i == -1:
                        d, xe = self._refine_friction(flow, x, p, a, b, friction)
                        name = "left_friction_cone"
                    else:
                        if i in grazes:      # crossed before the extremum inside the step
                            s_ext, g_ext = grazes[i]
                            d, xe = self._refine(flow, i, x, p, a, s_ext, gprev[i], g_ext)
                        elif i in backs:     # back across after a dip to the near side
                            s_dip, g_dip = backs[i]
                            d, xe = self._refine(flow, i, x, p, s_dip, b, g_dip, gk[i])
                        else:
                            d, xe = self._refine(flow, i, x, p, a, b, gprev[i], gk[i])
                        name = flow.guards[i]
                        if not flow.enabled_at(i, xe[:nx], p):
                            continue      # a crossing where the guard's enabling condition fails
                    if best is None or d < best[0]:
                        best = (d, xe, name)
                if best is not None:
                    break
                gprev, rprev = gk, rk
            if best is None:
                if record:
                    samples_t += [t0 + t + h * (k + 1) for k in range(STEPS_PER_CHUNK)]
                    samples_x += [X[:nx, k].copy() for k in range(STEPS_PER_CHUNK)]
                x = X[:, -1].copy()
                gvals = G[:, -1].copy()
                rates = R[:, -1].copy() if R is not None else None
                t += Dc
                continue
            d, xe, name = best
            if record:
                for j in range(k):
                    samples_t.append(t0 + t + h * (j + 1))
                    samples_x.append(X[:nx, j].copy())
                samples_t.append(t0 + t + d)
                samples_x.append(xe[:nx].copy())
            return name, t0 + t + d, xe, (samples_t, samples_x)
        return self.phases[phase].get("timeout_outcome") or f"no_event_in_{phase}", t0 + t, x, (samples_t, samples_x)

    def _starts_across(self, flow, idx, dirs, xa, p, gvals, rates, disarm):
        """Index of the first active guard on its surface at the phase start (zero to rounding: a
        few ulps of the state's magnitude) at rest relative to it (its rate too, against the state
        derivative's magnitude: a velocity left at 1e-19 by a mode switch's linear solve is at
        rest) whose rate changes across it in 1e-9 of the
        phase's time scale points across it (the DSAC's tip released with an acceleration into
        the take-off wall), else None; the others on their surface get the value 0 exactly in
        gvals, so the graze check sees them start on zero. As the compiled engine's starts_across."""
        nx = flow.nx
        x = np.asarray(xa[:nx], dtype=float)
        f = np.array(flow.rhs(x, p)).ravel()
        eps = np.finfo(float).eps
        for i in idx:
            gd = self.guards[flow.guards[i]]
            if dirs[i] == 0 or flow.guards[i] in disarm or gd.get("at_entry"):
                continue
            dg = np.sum(np.abs(np.array(self.model.f(f"guard_{flow.guards[i]}_jac")(x, p)).ravel()))
            if not (abs(gvals[i]) <= 64 * eps * dg * np.max(np.abs(x))
                    and abs(rates[i]) <= 64 * eps * dg * np.max(np.abs(f))):
                continue
            rate0, gvals[i], rates[i] = rates[i], 0.0, 0.0
            delta = 1e-9 * flow.time_step(p) * STEPS_PER_TIME_SCALE * flow.refine
            # the change of the rate, not the rate: the start's own rate is rounding
            rate_after = float(flow.event_functions[i](xa, p, delta)[2]) - rate0
            if dirs[i] * rate_after > 0:
                return i
        return None

    def _graze_crossing(self, flow, i, xc, p, a, b, s0, g_a, r_a, direction):
        """(duration of the extremum, guard value there) when guard i, on its pre-crossing side
        at both ends of the step [a, b] of the flow from xc, crosses zero before its extremum in
        the step; None when the true guard stays on its side. The extremum (dg/dt = 0) is found
        by a safeguarded secant on the rate, bracketed by the step's ends, starting at s0. A guard
        that starts on its surface at rest (g_a = r_a = 0: _starts_across found it turning to its
        pre-crossing side) brackets with the sign of that side (a zero rate brackets nothing: the
        bisection would walk to the start, where the guard reads 0) and crosses only strictly past
        zero (as the compiled engine's graze_crossing)."""
        event = flow.event_functions[i]
        side = -float(np.sign(direction)) if direction else float(np.sign(g_a))
        at_rest = g_a == 0.0 and r_a == 0.0
        lo, hi, r_lo = a, b, (side if at_rest else r_a)
        d = min(max(s0, a), b)
        g = None
        for _ in range(40):
            _xe, gv, dg = event(xc, p, d)
            g, dg = float(gv), float(dg)
            if side * g < 0.0 or (side * g == 0.0 and not at_rest):
                break                    # crossed: the extremum is beyond, the crossing before d
            if dg == 0.0 or hi - lo <= 1e-14 * max(1.0, abs(b)):
                break
            if np.sign(dg) == np.sign(r_lo):
                lo, r_lo = d, dg
            else:
                hi = d
            d = 0.5 * (lo + hi)
        if g is None or side * g > 0.0 or (side * g == 0.0 and at_rest):
            return None
        return d, g

    def _friction_violation(self, phase, x, p, mu):
        f = self.model.functions.get(f"{phase}_contact_force")
        if f is None:
            return None
        nt = np.array(f(x, p)[1]).ravel()
        worst = -np.inf
        for j in range(0, len(nt), 2):
            ln, lt = nt[j], nt[j + 1]
            # wall pushes with -lambda; in contact lambda_n < 0
            worst = max(worst, abs(lt) - mu * max(-ln, 0.0))
        return worst

    def _refine_friction(self, flow, xc, p, a, b, mu):
        lo, hi = a, b
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            xm = flow.flow(xc, p, mid)
            if self._friction_violation(flow.phase, xm[:flow.nx], p, mu) > 0:
                hi = mid
            else:
                lo = mid
        return hi, flow.flow(xc, p, hi)

    def simulate(self, x0, phase, params, stop_guard=None, stops=1, max_events=None, friction=None,
                 record=True, t0=0.0):
        """Run the hybrid system from state x0 of `phase`.

        params: a parameter vector, or a function i -> vector giving the parameters
        after the i-th occurrence of stop_guard (per-leap controls, terrain steps).
        Stops after `stops` occurrences of stop_guard, an outcome, or max_events.
        """
        model = self.model
        schedule = params if callable(params) else (lambda i, _p=np.asarray(params, float): _p)
        p = np.asarray(schedule(0), dtype=float)
        traj = Trajectory()
        x = np.array(x0, dtype=float)
        if x.shape != (len(self.phases[phase]["state"]),) or not np.all(np.isfinite(x)):
            raise ModelError(f"initial state for phase {phase} must be {len(self.phases[phase]['state'])} finite numbers")
        check_mass_matrix(model, phase, x, p)
        # pure section guards (identity resets into the same phase) only matter when asked for
        active_all = {g for g, gd in self.guards.items()
                      if not (gd["next"] == gd["phase"] and model.family(g) != stop_guard)}
        if max_events is None:
            max_events = 20 * max(stops, 1) + 20
        count = 0
        t = t0
        disarm = {g for g in self.guards if model.family(g) == stop_guard} if stop_guard else set()
        checked = (phase, p)
        for _ in range(max_events):
            if checked[0] != phase or checked[1] is not p:
                # every phase starts with a positive definite mass matrix, or the run stops
                checked = (phase, p)
                problem = mass_matrix_problem(model, phase, x, p)
                if problem:
                    traj.outcome, traj.message, traj.t_end = "mass_matrix_not_positive_definite", problem, t
                    return traj
            flow = phase_flow(model, phase, self.method)
            xa = np.r_[x, 0.0] if flow.has_work else x
            name, t, xe, (ts, xs) = self.run_phase(phase, xa, p, t, active_all, friction, record, disarm)
            if record:
                traj.segments.append(Segment(phase, np.array(ts), np.array(xs), p))
            work = float(xe[-1]) if flow.has_work else 0.0
            xm = np.array(xe[:flow.nx])
            gd = self.guards.get(name)
            if gd is None or gd["outcome"] is not None:
                traj.events.append(Event(t, name, phase, None, xm, None, p, work))
                traj.outcome = name if gd is None else gd["outcome"]
                traj.message = self._outcome_message(traj.outcome, phase, t)
                traj.t_end = t
                return traj
            xp = np.array(model.f(f"reset_{name}")(xm, p)).ravel()
            nxt = gd["next"]
            ci = self.phases[nxt]["clock_index"]
            if ci is not None and self.period:
                xp[ci] = np.mod(xp[ci], self.period)
            if not np.all(np.isfinite(xp)):
                traj.outcome, traj.message = "integration_failed", f"reset {name} gave a non-finite state"
                return traj
            traj.events.append(Event(t, name, phase, nxt, xm, xp, p, work))
            # a section event continues the same phase on the guard's surface: it must
            # leave that surface before it can fire again
            disarm = {name} if nxt == phase else set()
            x, phase = xp, nxt
            if stop_guard is not None and model.family(name) == stop_guard:
                count += 1
                if count >= stops:
                    traj.t_end = t
                    return traj
                p = np.asarray(schedule(count), dtype=float)
        traj.outcome = "section_not_reached" if stop_guard else "too_many_events"
        traj.message = (f"guard {stop_guard} was not reached in {max_events} events" if stop_guard
                        else f"no stop after {max_events} events")
        traj.t_end = t
        return traj

    @staticmethod
    def _outcome_message(outcome, phase, t):
        text = OUTCOME_TEXT.get(outcome, outcome.replace("_", " "))
        return f"{text} (phase {phase}, t = {t:.6g} s)"
