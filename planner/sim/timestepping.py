"""Moreau-Jean time-stepping of a wall climber with unilateral contact and Coulomb friction.

The second method beside the event-driven simulator (planner.sim.hybrid): no phases, no guards,
no mode logic, no mirror flip. The robot moves in its physical coordinates between BOTH walls of
its drawing (model.json "drawing" walls; the DSAC's x = -d_wall and x = +d_wall), and at every
step of fixed length h the contact problem of each touching wall is solved exactly.

Scheme (Moreau's midpoint rule; theta = 1/2 on the positions):

    q_m  = q_k + h/2 v_k,                 t_m = t_k + h/2
    M(q_m, t_m) (v_{k+1} - v_k) = -h b(q_m, v_k, t_m) + J(q_m)^T P
    q_{k+1} = q_m + h/2 v_{k+1}

with M and the bias b (gravity, Coriolis and the prescribed motor's terms) the emitted
flight_mass_matrix / flight_bias, and J the Jacobian (CasADi AD) of the contact point, the
drawing's "tip" point of flight_drawing, in the wall's frame (normal out of the wall, tangent +y).
A wall is active when the tip's gap at q_m is <= 0; then the impulse P = (P_n, P_t) solves

    u = u_free + W P,  W = J M^-1 J^T (the Delassus operator),  u_free = J v_free
    0 <= P_n  _|_  u_n >= 0                  (velocity Signorini; restitution 0, plastic)
    |P_t| <= mu P_n, and u_t = 0 (stick) or P_t = -mu P_n sign(u_t) (slip)   (Coulomb)

by enumerating its cases (free, stick, slip up, slip down), each a 2x2 linear solve: one
contact in the plane needs no iterative solver. mu = inf makes stick a bilateral tangential
constraint while the normal stays unilateral (the thesis's no-slip pin, released when the normal
impulse would pull). Where two distinct cases are consistent (Painleve-type non-uniqueness) the
`reading` decides: "keep_contact" (stick, then slip, then free) or "leave" (free first); the run
counts such steps.

A leap is the motion from one wall to the other. A stance lasts from its first to its last step
with P_n > 0; its release is where the normal impulse, interpolated linearly between that last
step's midpoint and the next one's (the signed impulse the last case would need there), drops to
zero, with the state interpolated there; it is recorded once the tip's gap turns positive. Release states are also given in the event-driven frame, where every stance is on
the spec's stance wall: the mirror flip is read off the emitted impact reset (its position part).
Every number is O(h) accurate: impacts and releases fall inside a step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .model import Model, ModelError, load_model

READINGS = ("keep_contact", "leave")
MODES = ("free", "stick", "slip+", "slip-")   # slip+: the tip slides along +y (up the wall)
_REL_TOL = 1e-10   # relative slack of the case conditions (a solution on a case border is in both)


def contact_cases(u, W, mu, mu_inf, keep_contact):
    """Exact solution of one planar frictional contact at velocity level, as CasADi expressions
    (SX or numbers): the stepper builds it into its step function, solve_contact evaluates it.

    u: (normal, tangential) contact velocity without impulse; W: 2x2 Delassus operator; mu:
    friction coefficient (ignored where mu_inf = 1: stick is then a bilateral tangential
    constraint and there is no slip); keep_contact: 1 prefers contact over leaving where both
    are consistent. Returns (P_n, P_t, mode index in MODES or -1 for no solution, number of
    distinct consistent cases, and the signed normal impulses that stick, slip+ and slip- need)."""
    un, ut = u[0], u[1]
    wnn, wnt, wtn, wtt = W[0][0], W[0][1], W[1][0], W[1][1]
    du = _REL_TOL * (ca.fabs(un) + ca.fabs(ut)) + 1e-300
    dp = du / ca.fmax(ca.fmin(ca.fabs(wnn), ca.fabs(wtt)), 1e-300)   # the same slack on impulses
    det = wnn * wtt - wnt * wtn
    cases = [("free", 0.0, 0.0, un >= -du)]
    pn_stick = -(wtt * un - wnt * ut) / det
    pt_stick = -(-wtn * un + wnn * ut) / det
    cases.append(("stick", ca.fmax(pn_stick, 0.0), pt_stick,
                  ca.logic_and(pn_stick >= -dp, ca.logic_or(mu_inf, ca.fabs(pt_stick) <= mu * pn_stick + dp))))
    signed = [pn_stick]
    for mode, s in (("slip+", 1.0), ("slip-", -1.0)):
        d = wnn - s * mu * wnt              # u_n = un + d P_n = 0 with P_t = -s mu P_n
        d_safe = ca.if_else(d == 0, 1.0, d)
        pn = -un / d_safe
        signed.append(ca.if_else(d == 0, -math.inf, pn))
        pn_c = ca.fmax(pn, 0.0)
        ut_plus = ut + (wtn - s * mu * wtt) * pn_c
        ok = ca.logic_and(ca.logic_and(ca.logic_not(mu_inf), d != 0),
                          ca.logic_and(pn >= -dp, s * ut_plus >= -du))
        cases.append((mode, pn_c, -s * mu * pn_c, ok))
    order = {name: i for i, (name, *_r) in enumerate(cases)}

    def pick(preference):
        pn, pt, mode = math.nan, math.nan, -1.0
        for name in reversed(preference):
            _n, c_pn, c_pt, ok = cases[order[name]]
            pn, pt, mode = (ca.if_else(ok, c_pn, pn), ca.if_else(ok, c_pt, pt),
                            ca.if_else(ok, float(MODES.index(name)), mode))
        return pn, pt, mode
    kept = pick(("stick", "slip+", "slip-", "free"))
    left = pick(("free", "stick", "slip+", "slip-"))
    pn, pt, mode = (ca.if_else(keep_contact, a, b) for a, b in zip(kept, left))
    distinct = 0
    for _n, c_pn, c_pt, ok in cases:
        differs = ca.fabs(c_pn - pn) + ca.fabs(c_pt - pt) > 1e3 * dp
        distinct = distinct + ca.if_else(ca.logic_and(ok, differs), 1.0, 0.0)
    n_solutions = ca.if_else(mode >= 0, distinct + 1.0, 0.0)
    return pn, pt, mode, n_solutions, signed


def _solver_function():
    u, W = ca.SX.sym("u", 2), ca.SX.sym("W", 2, 2)
    mu, mu_inf, keep = ca.SX.sym("mu"), ca.SX.sym("mu_inf"), ca.SX.sym("keep")
    pn, pt, mode, nsol, _signed = contact_cases(u, [[W[0, 0], W[0, 1]], [W[1, 0], W[1, 1]]], mu, mu_inf, keep)
    return ca.Function("contact_cases", [u, W, mu, mu_inf, keep], [ca.vertcat(pn, pt, mode, nsol)])


_SOLVER = []


def solve_contact(u_free, W, mu, reading="keep_contact"):
    """contact_cases evaluated: (P_n, P_t, mode name or 'none', number of distinct solutions)."""
    if not _SOLVER:
        _SOLVER.append(_solver_function())
    mu = float(mu)
    out = np.asarray(_SOLVER[0](np.asarray(u_free, float), np.asarray(W, float), 0.0 if math.isinf(mu) else mu,
                                float(math.isinf(mu)), float(reading == "keep_contact"))).ravel()
    mode = int(out[2])
    return float(out[0]), float(out[1]), MODES[mode] if mode >= 0 else "none", int(out[3])


@dataclass
class Release:
    """The end of one stance: where its normal impulse drops to zero (docs/timestepping.md)."""
    t: float
    wall: int                      # index in model.json's drawing walls
    state: np.ndarray              # physical state (coordinates, velocities, clock)
    event_state: np.ndarray        # the same in the event-driven frame (stance on the spec's wall)
    climb: float                   # tip height change since the previous release [m]
    t_impact: float                # start of the stance's first contact step
    modes: list                    # the stance's case sequence, run-length encoded [(mode, steps)]
    slip_steps: int
    max_ratio: float               # largest |P_t| / P_n of the stance
    recontacts: int                # returns to P_n > 0 after a free step inside the stance
    t_step: float                  # the end of the stance's last step with P_n > 0
    state_step: np.ndarray         # the state there (t and state interpolate to P_n = 0)


@dataclass
class TimeSteppingRun:
    model: str
    h: float
    mu_wall: float
    reading: str
    start: np.ndarray              # physical state at t = 0
    releases: list = field(default_factory=list)
    outcome: str = "completed"
    message: str = ""
    t_end: float = 0.0
    steps: int = 0
    contact_steps: int = 0
    slip_steps: int = 0
    ambiguous_steps: int = 0       # steps where two distinct cases were consistent
    max_ratio: float = 0.0         # largest |P_t| / P_n over the run
    max_cone_excess: float = 0.0   # largest |P_t| - mu P_n over the run (<= 0 holds the cone)
    # smallest gap to a wall of each other drawn point (hinge, centres of mass) at the step midpoints:
    # negative where a part other than the tip would touch a wall (the thesis assumes none does)
    point_gaps: dict = field(default_factory=dict)
    trajectory: dict | None = None # with record=True: t, state, wall, P_n, P_t, mode per step

    @property
    def climb_per_leap(self):
        return np.array([r.climb for r in self.releases])

    @property
    def release_times(self):
        return np.array([r.t for r in self.releases])

    @property
    def release_states(self):
        """Release states in the event-driven frame, one row per leap."""
        return np.array([r.event_state for r in self.releases])

    def to_dict(self):
        rel = [{"t": r.t, "wall": r.wall, "state": r.state.tolist(), "event_state": r.event_state.tolist(),
                "climb": r.climb, "t_impact": r.t_impact, "modes": [list(m) for m in r.modes],
                "slip_steps": r.slip_steps, "max_ratio": r.max_ratio, "recontacts": r.recontacts}
               for r in self.releases]
        return {"method": "Moreau-Jean midpoint time-stepping (theta = 1/2), exact planar contact "
                          "case enumeration", "model": self.model, "h": self.h,
                "mu_wall": None if math.isinf(self.mu_wall) else self.mu_wall, "reading": self.reading,
                "start": self.start.tolist(), "leaps_completed": len(self.releases), "outcome": self.outcome,
                "message": self.message, "t_end": self.t_end, "steps": self.steps,
                "contact_steps": self.contact_steps, "slip_steps": self.slip_steps,
                "ambiguous_steps": self.ambiguous_steps, "max_ratio": self.max_ratio,
                "max_cone_excess": self.max_cone_excess, "point_gaps": self.point_gaps, "releases": rel}


class ContactGeometry:
    """What the scheme needs of a model, all from its emitted functions: the step function, the
    walls, the stance wall and the mirror flip."""

    CHUNK = 512     # steps per call of the accumulated step function

    def __init__(self, model: Model):
        self.model = model
        flight = model.desc["phases"].get("flight")
        drawing = model.desc.get("drawing") or {}
        if flight is None or "tip" not in drawing.get("points", []) or len(drawing.get("walls", [])) < 2:
            raise ModelError(f"model {model.name}: the time-stepping simulation needs a flight phase, "
                             "a drawn 'tip' point and two drawn walls")
        self.nq = flight["n_coordinates"]
        self.clock_index = flight["clock_index"]
        self.state_names = flight["state"]
        self.clock_period = float((model.desc.get("clock") or {}).get("period") or math.inf)
        self.walls = drawing["walls"]
        # a wall whose solid side is on the left pushes towards +x
        self.normals = [1.0 if w["solid"] == "left" else -1.0 for w in self.walls]
        stance_normals = [c["normal"] for ph in model.desc["phases"].values() for c in ph["contacts"]]
        self.stance_wall = self.normals.index(float(stance_normals[0][0])) if stance_normals else 0
        self.point_names = list(drawing["points"])
        self.step = self._step_function(model, self.point_names.index("tip"))
        self.chunk = self.step.mapaccum("timestep_chunk", self.CHUNK)
        self.flip_matrix, self.flip_offset = self._mirror_flip(model)

    def _step_function(self, model, tip_index):
        """(x_k, p, h, mu, mu_inf, keep_contact) -> (x_{k+1}, info): one Moreau-Jean step;
        info = [active, wall, P_n, P_t, mode, n_solutions, two_walls, signed P_n of stick, slip+,
        slip-] of the wall nearest the tip at the midpoint, then each other drawn point's gap."""
        nq, ci = self.nq, self.clock_index
        nx = len(self.state_names)
        x = ca.SX.sym("x", nx)
        p = ca.SX.sym("p", len(model.param_names))
        h, mu, mu_inf, keep = ca.SX.sym("h"), ca.SX.sym("mu"), ca.SX.sym("mu_inf"), ca.SX.sym("keep")
        q, v = x[:nq], x[nq:2 * nq]
        rate = model.f("flight_rhs")(x, p)[ci]           # the clock's rate (omega)
        xm = ca.SX(x)
        xm[:nq] = q + h / 2 * v
        xm[ci] = x[ci] + h / 2 * rate
        M = model.f("flight_mass_matrix")(xm, p)
        bias = model.f("flight_bias")(xm, p)
        tip = model.f("flight_drawing")(xm, p)[2 * tip_index:2 * tip_index + 2]
        J = ca.jacobian(tip, q)                           # d tip/d q_m = d tip/d q (q_m = q + h/2 v)
        v_free = v - h * ca.solve(M, bias)
        wall_x = model.f("drawing_geometry")(p)[:len(self.walls)]
        gaps = [n * (tip[0] - wall_x[w]) for w, n in enumerate(self.normals)]
        wall, gap, normal = 0.0, gaps[0], self.normals[0]
        for w in range(1, len(gaps)):
            nearer = gaps[w] < gap
            wall, gap = ca.if_else(nearer, float(w), wall), ca.if_else(nearer, gaps[w], gap)
            normal = ca.if_else(nearer, self.normals[w], normal)
        active = gap <= 0
        two_walls = sum(ca.if_else(g <= 0, 1.0, 0.0) for g in gaps) > 1
        Jc = ca.vertcat(normal * J[0, :], J[1, :])        # rows: wall normal, tangent (+y)
        B = ca.solve(M, Jc.T)                             # M^-1 J^T
        W = Jc @ B                                        # Delassus operator
        u = Jc @ v_free
        pn, pt, mode, nsol, signed = contact_cases(
            u, [[W[0, 0], W[0, 1]], [W[1, 0], W[1, 1]]], mu, mu_inf, keep)
        pn, pt = ca.if_else(active, pn, 0.0), ca.if_else(active, pt, 0.0)
        mode, nsol = ca.if_else(active, mode, 0.0), ca.if_else(active, nsol, 1.0)
        v_new = v_free + B @ ca.vertcat(pn, pt)
        x_new = ca.vertcat(xm[:nq] + h / 2 * v_new, v_new, x[ci] + h * rate)
        points = model.f("flight_drawing")(xm, p)
        other = [ca.mmin(ca.vertcat(*[n * (points[2 * i] - wall_x[w]) for w, n in enumerate(self.normals)]))
                 for i in range(len(self.point_names)) if i != tip_index]
        info = ca.vertcat(active, wall, pn, pt, mode, nsol, two_walls, *signed, *other)
        return ca.Function("timestep", [x, p, h, mu, mu_inf, keep], [x_new, info])

    def _mirror_flip(self, model):
        """(F, c) with flip(x) = F x + c: the impact reset's position part (a plastic impact
        leaves positions alone), applied to velocities by the same linear map."""
        reset = model.functions.get("reset_impact")
        nx, nq, ci = len(self.state_names), self.nq, self.clock_index
        if reset is None:
            return np.eye(nx), np.zeros(nx)
        p = model.default_params()
        rng = np.random.default_rng(0)
        x0 = rng.normal(size=nx)
        Jr = np.asarray(ca.Function("rj", [xs := ca.SX.sym("x", nx)], [ca.jacobian(reset(xs, p), xs)])(x0))
        Fq = Jr[:nq, :nq]
        F = np.eye(nx)
        F[:nq, :nq] = Fq
        F[nq:2 * nq, nq:2 * nq] = Fq
        F[ci, ci] = Jr[ci, ci]
        xr = np.asarray(reset(x0, p)).ravel()
        c = np.zeros(nx)
        c[:nq] = xr[:nq] - Fq @ x0[:nq]
        c[ci] = xr[ci] - Jr[ci, ci] * x0[ci]
        return F, c

    def to_event_frame(self, state, wall):
        """A physical state in the event-driven frame (stance on the spec's stance wall)."""
        s = np.asarray(state, dtype=float)
        out = s.copy() if wall == self.stance_wall else self.flip_matrix @ s + self.flip_offset
        if math.isfinite(self.clock_period):
            out[self.clock_index] = out[self.clock_index] % self.clock_period
        return out


_GEOMETRY: dict = {}


def _geometry(model: Model) -> ContactGeometry:
    key = str(model.path)
    if key not in _GEOMETRY:
        _GEOMETRY[key] = ContactGeometry(model)
    return _GEOMETRY[key]


def _resolve(model, params, mu_wall):
    """(Model, parameter vector, mu): params is a settings dict (mu_wall may be one of its keys,
    inf included, whether the model has that parameter or not) or a parameter vector; an explicit
    mu_wall wins. Where the model has mu_wall, the vector carries the value used."""
    m = load_model(model) if isinstance(model, str) else model
    has_mu = "mu_wall" in m.param_names
    if isinstance(params, dict):
        settings = dict(params)
        given = settings.pop("mu_wall", None)
        p = m.with_params(settings)
    else:
        given = None
        p = m.default_params() if params is None else np.asarray(params, dtype=float).copy()
    mu = mu_wall if mu_wall is not None else given
    if mu is None:
        mu = float(p[m.param_index("mu_wall")]) if has_mu else math.inf
    try:
        mu = float(mu)
    except (TypeError, ValueError):
        raise ModelError(f"mu_wall must be a number >= 0 (inf: no slip), got {mu!r}") from None
    if not mu >= 0:
        raise ModelError(f"mu_wall must be a number >= 0 (inf: no slip), got {mu}")
    if has_mu:
        p[m.param_index("mu_wall")] = mu
    return m, p, mu


def start_state(model: Model, p, section_point, section="release"):
    """The physical state of a section point (the event-driven run's start)."""
    return np.asarray(model.f(f"section_{section}_to_state")(np.asarray(section_point, float), p)).ravel()


class _Stance:
    """Bookkeeping of one stance: its case sequence and the steps that bracket its release."""

    def __init__(self, wall, t_impact):
        self.wall, self.t_impact = wall, t_impact
        self.modes, self.slip, self.ratio, self.recontacts = [], 0, 0.0, 0
        self.free_since = False
        self.last = None        # (t_mid, P_n, mode, x at its start, x at its end) of the last contact step
        self.release = None     # (t, x): the instant the normal impulse reaches zero
        self.step_release = None

    def contact(self, mode, pn, pt, t_prev, h, x_prev, x_new):
        if self.free_since:
            self.recontacts += 1
            self.free_since = False
        if self.modes and self.modes[-1][0] == mode:
            self.modes[-1][1] += 1
        else:
            self.modes.append([mode, 1])
        self.slip += mode.startswith("slip")
        self.ratio = max(self.ratio, abs(pt) / pn)
        self.last = (t_prev + h / 2, pn, mode, x_prev, x_new)
        self.step_release = (t_prev + h, x_new)
        self.release = self.step_release

    def free(self, pn_next, t_prev, h, x_new):
        """The first free step after a contact step: the release instant, where the normal
        impulse interpolated linearly between the two steps' midpoints is zero (pn_next: the
        signed impulse the last contact case would need now)."""
        self.free_since = True
        if self.last is None or self.release is not self.step_release:
            return
        t_a, pa, _mode, x_a, x_b = self.last
        frac = min(max(pa / (pa - pn_next), 0.0), 1.0) if pa - pn_next > 0 else 1.0
        t_star = t_a + frac * h
        t_b = t_prev        # the end of the last contact step
        if t_star <= t_b:
            x_star = x_b + (x_a - x_b) * (t_b - t_star) / h
        else:
            x_star = x_b + (x_new - x_b) * (t_star - t_b) / h
        self.release = (t_star, x_star)


def simulate_timestepping(model, params=None, h=1e-4, leaps=30, start=None, mu_wall=None,
                          reading="keep_contact", record=False, section="release"):
    """Moreau-Jean run of `leaps` leaps (see the module doc).

    model: a name or a Model; params: settings dict (names of parameters or groups, and mu_wall)
    or a parameter vector; h: fixed step [s]; start: a point of `section` (default: the first
    point of its search box that completes a map, as `climb simulate` picks) or a full physical
    state; mu_wall: overrides params (inf: the no-slip pin). Returns a TimeSteppingRun; with
    record, its trajectory holds every step (t, state, active wall or -1, P_n, P_t, mode)."""
    m, p, mu = _resolve(model, params, mu_wall)
    if reading not in READINGS:
        raise ModelError(f"unknown contact reading '{reading}' (valid: {', '.join(READINGS)})")
    if not (h > 0 and math.isfinite(h)):
        raise ModelError(f"time step h must be positive and finite, got {h}")
    if int(leaps) < 1:
        raise ModelError(f"leaps must be a positive integer, got {leaps}")
    geo = _geometry(m)
    if start is None:
        from .poincare import Section
        from .shooting import default_guesses
        guesses = default_guesses(m, Section(m, section), p)
        if not guesses:
            raise ModelError(f"no point of the {section} section completes a map of {m.name}; give start")
        start = guesses[0]
    start = np.asarray(start, dtype=float)
    x = start.copy() if start.size == len(geo.state_names) else start_state(m, p, start, section)
    fixed = (p, h, 0.0 if math.isinf(mu) else mu, float(math.isinf(mu)), float(reading == "keep_contact"))
    rate = float(m.f("flight_rhs")(x, p)[geo.clock_index])
    max_phase = 60.0 / rate if rate > 0 else math.inf      # the spec's max_duration 60/omega
    run = TimeSteppingRun(m.name, float(h), mu, reading, x.copy())
    traj = {"t": [0.0], "state": [x.copy()], "wall": [-1], "P_n": [0.0], "P_t": [0.0], "mode": ["free"]}

    # the start (a release) ends a stance on the stance wall; that stance is not a leap
    stance = _Stance(geo.stance_wall, 0.0)
    stance.release = stance.step_release = (0.0, x.copy())
    in_stance, first, y_prev, t_last_contact = True, True, float(x[1]), 0.0
    k, t, done = 0, 0.0, False
    while not done:
        xs, info = geo.chunk(x, *fixed)
        xs, info = np.asarray(xs).T, np.asarray(info).T
        if record:
            keep = np.isfinite(xs).all(axis=1)
            traj["t"].extend((k + 1 + np.arange(len(xs)))[keep] * h)
            traj["state"].extend(xs[keep])
            traj["wall"].extend(np.where(info[keep, 0] > 0, info[keep, 1], -1).astype(int))
            traj["P_n"].extend(info[keep, 2])
            traj["P_t"].extend(info[keep, 3])
            traj["mode"].extend(MODES[int(c)] if c >= 0 else "none" for c in info[keep, 4])
        used = len(info)
        for j, row in enumerate(info.tolist()):
            active, aw, pn, pt, mode_code, nsol, two_walls = row[:7]
            x_prev, x, t_prev = x, xs[j], t
            k += 1
            t = k * h
            aw = int(aw) if active > 0 else -1
            if two_walls > 0:
                run.outcome, run.message = "two_walls", f"the tip touches both walls at t = {t_prev:.6g} s"
            elif active > 0 and mode_code < 0:
                run.outcome = "no_contact_solution"
                run.message = f"the contact problem on wall {aw} has no solution at t = {t_prev:.6g} s"
            elif not np.all(np.isfinite(x)):
                run.outcome, run.message = "integration_failed", f"non-finite state at t = {t:.6g} s"
            if run.outcome != "completed":
                x, t, k, done, used = x_prev, t_prev, k - 1, True, j
                break
            run.ambiguous_steps += nsol > 1
            if pn > 0.0:
                mode = MODES[int(mode_code)]
                run.contact_steps += 1
                run.max_ratio = max(run.max_ratio, abs(pt) / pn)
                if not math.isinf(mu):
                    run.max_cone_excess = max(run.max_cone_excess, abs(pt) - mu * pn)
                run.slip_steps += mode.startswith("slip")
                if not in_stance and aw == stance.wall:
                    run.outcome = "fell_back_to_takeoff_wall"
                    run.message = f"the tip comes back to the take-off wall at t = {t:.6g} s"
                    done, used = True, j + 1
                    break
                if not in_stance:       # impact on the other wall: a new stance
                    stance, in_stance = _Stance(aw, t_prev), True
                stance.contact(mode, pn, pt, t_prev, h, x_prev, x)
                t_last_contact = t
            elif in_stance:
                if stance.last is not None and not stance.free_since and int(row[1]) == stance.wall:
                    # the signed normal impulse the last contact case would need now
                    stance.free(row[7 + MODES.index(stance.last[2]) - 1], t_prev, h, x)
                stance.free_since = True
                if aw != stance.wall:      # the tip's gap is positive: the stance is over
                    in_stance = False
                    t_r, x_r = stance.release
                    if not first:
                        run.releases.append(Release(
                            t_r, stance.wall, x_r, geo.to_event_frame(x_r, stance.wall), float(x_r[1]) - y_prev,
                            stance.t_impact, [tuple(mm) for mm in stance.modes], stance.slip, stance.ratio,
                            stance.recontacts, stance.step_release[0], stance.step_release[1]))
                        if len(run.releases) >= leaps:
                            done, used = True, j + 1
                            break
                    y_prev, first = float(x_r[1]), False
            if in_stance and t - stance.t_impact > max_phase:
                run.outcome = "never_released"
                run.message = f"the stance from t = {stance.t_impact:.6g} s never ends"
                done, used = True, j + 1
                break
            if not in_stance and t - t_last_contact > max_phase:
                run.outcome, run.message = "never_reached_wall", f"no wall reached after t = {t_last_contact:.6g} s"
                done, used = True, j + 1
                break
        if used:
            for name, g in zip((n for n in geo.point_names if n != "tip"), info[:used, 10:].min(axis=0)):
                run.point_gaps[name] = min(run.point_gaps.get(name, math.inf), float(g))
    run.t_end, run.steps = t, k
    if record:
        n = k + 1
        run.trajectory = {key: (np.array(val[:n]) if key != "mode" else val[:n]) for key, val in traj.items()}
    return run
