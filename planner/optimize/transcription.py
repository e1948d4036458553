"""The periodic gait as a multiple-shooting NLP over its phase sequence.

Decision variables: the varied parameters and groups (design and control, `Design`), the section
point, one duration per phase of the event sequence, and the states at the start of every
shooting interval (several inside each phase; the motor's work as an extra state). Constraints:
continuity between intervals, each phase's start is the reset of the previous phase's end (the
section embedding for the first), its guard is zero at its end and every armed guard keeps, at
the interior nodes, the sign it has on the starting orbit, the section point after the period
is the starting one (the clock and periodic coordinates up to their whole turns), and the
quantities the user bounds (planner.optimize.quantities). Stability: the Schur-Cohn conditions
(planner.optimize.stability) on the monodromy assembled from the intervals' exact Jacobians and
the saltation at each event, exactly as planner.sim.poincare.monodromy does it along a
simulated orbit.

Each interval takes a fixed number of the DOP853 steps of planner.sim.integrate, so its
duration is T_phase / intervals: the discrete flow is a smooth function of the durations and
CasADi differentiates all of it exactly (IPOPT gets exact first derivatives; its Hessian is the
limited-memory quasi-Newton one, since second derivatives of a monodromy are third derivatives
of the flow). The bounds of the constraints are NLP parameters, so a Pareto sweep re-solves the
same NLP with new bounds from the previous solution.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..sim.integrate import _rk_steps, phase_flow
from ..sim.model import ModelError
from .motor import voltage_function
from .quantities import QUANTITIES, clearance_function, friction_function, loaded, torque_function
from .stability import spectral_radius_conditions

STEPS_PER_INTERVAL = 4
# the NLP's step over the planner's (time scale / 12): DOP853's error grows as the 8th power of the
# step, about 1e-10 per time scale at twice the step, and the optimum is re-found by shooting anyway
STEP_FACTOR = 2.0
# the Schur-Cohn conditions are kept this far above zero: strictly positive conditions are exact
# (spectral radius < rho), while their closure also holds at degenerate points outside it
STABILITY_MARGIN = 1e-8
# a guard keeps its sign with this margin (relative to its scale along the orbit): an optimum on the
# edge of its event sequence (a zero-length stance, a grazing) stays a gait the simulator confirms
SIGN_MARGIN = 1e-6
# each event's guard rate at its crossing, relative to the guard's scale over the phase's duration
TRANSVERSALITY = 1e-2


class Design:
    """The parameter vector as a CasADi function of the varied parameters and groups, with the
    semantics of Model.with_params (parameters first, then groups through groups_to_params,
    keeping the other groups and the base parameters)."""

    def __init__(self, model, base, names):
        self.model, self.names = model, list(names)
        self.base = np.asarray(base, dtype=float)
        th = ca.SX.sym("theta", len(self.names))
        p = ca.SX(ca.DM(self.base))
        groups = []
        for i, n in enumerate(self.names):
            if n in model.param_names:
                p[model.param_index(n)] = th[i]
            elif n in model.group_names:
                groups.append((i, n))
            else:
                valid = model.param_names + [g for g in model.group_names if g not in model.param_names]
                raise ModelError(f"unknown parameter '{n}' for model {model.name} (valid: {', '.join(valid)})")
        if groups:
            g = model.f("params_to_groups")(p)
            for i, n in groups:
                g[model.group_names.index(n)] = th[i]
            p = model.f("groups_to_params")(g, p)
        self.fn = ca.Function("design", [th], [p])

    def params(self, theta):
        return np.asarray(self.fn(np.asarray(theta, dtype=float))).ravel()

    def values(self, p):
        """The varied names' values at parameter vector p."""
        g = self.model.groups(p)
        return np.array([p[self.model.param_index(n)] if n in self.model.param_names
                         else g[self.model.group_names.index(n)] for n in self.names], dtype=float)


@dataclass
class Guess:
    """A starting orbit: section point, phase durations and its event sequence at design theta."""
    s: np.ndarray
    durations: np.ndarray
    theta: np.ndarray
    sequence: list                 # [(phase, guard, leap)]


@dataclass
class Tag:
    """What one constraint row is (for the report of active constraints)."""
    kind: str                      # entry | continuity | guard | sign | entry_sign | periodic | bound | objective_epigraph
    name: str = ""
    detail: str = ""
    rows: list = field(default_factory=list)
    index: int | None = None       # the user constraint it belongs to (kind "bound")


# (id of the model's loaded functions, refinement, phase, steps, design) -> (those functions, F).
# The entry holds the functions dict itself and a hit must be that very object: an id is unique
# only among live objects, and the reference keeps it live while the entry exists.
_INTERVALS: dict = {}


def _interval_function(model, phase, steps, design):
    """(x_aug, theta, D) -> (state after D, the states after each of the steps, d x_end / d x).

    The design variables theta, not the whole parameter vector, are its input: the NLP's
    derivatives then have as many parameter directions as there are varied names."""
    key = (id(model.functions), getattr(model, "step_refinement", 1), phase, steps, tuple(design.names),
           design.base.tobytes())
    hit = _INTERVALS.get(key)
    if hit is not None and hit[0] is model.functions:
        return hit[1]
    if len(_INTERVALS) > 256:
        _INTERVALS.clear()
    F = _build_interval_function(model, phase, steps, design)
    _INTERVALS[key] = (model.functions, F)
    return F


def _build_interval_function(model, phase, steps, design):
    flow = phase_flow(model, phase)
    x = ca.SX.sym("x", flow.nx)
    xa = ca.vertcat(x, ca.SX.sym("w")) if flow.has_work else x
    th = ca.SX.sym("theta", len(design.names))
    D = ca.SX.sym("D")
    out = _rk_steps(lambda xx, pp: flow.faug(xx, pp), xa, design.fn(th), D, steps)
    xend = out[-1]
    return ca.Function(f"{phase}_interval_{steps}", [xa, th, D],
                       [xend, ca.horzcat(*out), ca.jacobian(xend[:flow.nx], x)])


def _of_theta(F, design):
    """An (x, p) function of the model as an (x, theta) function (see _interval_function)."""
    x = ca.SX.sym("x", F.size1_in(0))
    th = ca.SX.sym("theta", len(design.names))
    return ca.Function(F.name() + "_theta", [x, th], F.call([x, design.fn(th)]))


def guard_rates(model, phase, guard):
    """(x, p) -> [dg/dt, d2g/dt2] along the phase's flow."""
    flow = phase_flow(model, phase)
    x = ca.SX.sym("x", flow.nx)
    p = ca.SX.sym("p", len(model.param_names))
    f = flow.rhs(x, p)
    g1 = ca.mtimes(ca.jacobian(model.f(f"guard_{guard}")(x, p), x), f)
    g2 = ca.mtimes(ca.jacobian(g1, x), f)
    return ca.Function(f"{phase}_{guard}_rates", [x, p], [ca.vertcat(g1, g2)])


def _height(model, phase, x, p):
    names = [c["name"] for c in model.desc["coordinates"]]
    if "y" not in names:
        return 0
    return model.f(f"{phase}_base")(x, p)[names.index("y")]


def _armed(model, phase, stop_guard):
    """Guards the simulator watches in a phase (pure section guards only when they stop the map)."""
    return [g for g, gd in model.desc["guards"].items()
            if gd["phase"] == phase and not (gd["next"] == gd["phase"] and g != stop_guard)]


class GaitNLP:
    """The NLP of one event sequence. `objective`: (quantity, sense) with sense +1 maximise,
    -1 minimise; `constraints`: [(quantity, op, value)] with op '<=' or '>='; `box`: (lo, hi)
    of the design variables."""

    def __init__(self, model, section, period, design, box, guess, objective, constraints,
                 intervals=None, steps=STEPS_PER_INTERVAL, ipopt=None):
        self.model, self.section, self.period, self.design = model, section, period, design
        self.lo, self.hi = (np.asarray(v, dtype=float) for v in box)
        self.objective, self.constraints = objective, list(constraints)
        self.sequence = list(guess.sequence)
        self.steps = steps
        p0 = design.params(guess.theta)
        self.intervals = intervals or self.default_intervals(guess, p0)
        self._build(guess, p0)
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.hessian_approximation": "limited-memory", "ipopt.tol": 1e-9,
                "ipopt.acceptable_tol": 1e-6, "ipopt.max_iter": 150, "ipopt.mu_strategy": "adaptive",
                "ipopt.constr_viol_tol": 1e-9}
        opts.update(ipopt or {})
        self.solver = ca.nlpsol("gait", "ipopt", {"x": self.w, "p": self.P, "f": self.f, "g": self.g}, opts)

    def default_intervals(self, guess, p):
        """Intervals per phase: the planner's step (time scale / 12) at the guess's durations."""
        out = []
        for (phase, _g, _l), T in zip(guess.sequence, guess.durations):
            h = phase_flow(self.model, phase).time_step(p)
            out.append(max(2, int(np.ceil(T / (STEP_FACTOR * h) / self.steps))))
        return out

    def step_ratio(self, z):
        """Largest step of the solution over the NLP's target step at its parameters (> 1: coarser)."""
        theta, _s, T, _X = self.unpack(z)
        p = self.design.params(theta)
        return max(T[j] / (n * self.steps) / (STEP_FACTOR * phase_flow(self.model, ph).time_step(p))
                   for j, ((ph, _g, _l), n) in enumerate(zip(self.sequence, self.intervals)))

    # -- construction ---------------------------------------------------------------------------
    def _var(self, name, shape, lb, ub, x0, scale):
        sym = ca.MX.sym(name, *shape)

        def fit(v):
            a = np.asarray(v, dtype=float)
            return a.reshape(shape, order="F") if a.size == np.prod(shape) else np.broadcast_to(a, shape)
        scale = fit(scale).copy()
        scale[~(scale > 0)] = 1.0
        self._w.append(sym)
        self._blocks.append((name, shape, scale))
        f = lambda v: (fit(v) / scale).ravel(order="F")  # noqa: E731
        self._lbw.append(f(lb))
        self._ubw.append(f(ub))
        self._w0.append(f(x0))
        self._wscale.append(scale.ravel(order="F"))
        return sym * ca.DM(scale)

    def _con(self, expr, lb, ub, tag):
        n = expr.shape[0] * expr.shape[1]
        start = sum(len(v) for v in self._lbg)
        self._g.append(ca.vec(expr))
        self._lbg.append(np.broadcast_to(np.asarray(lb, dtype=float), (n,)).copy())
        self._ubg.append(np.broadcast_to(np.asarray(ub, dtype=float), (n,)).copy())
        tag.rows = list(range(start, start + n))
        self.tags.append(tag)

    def _build(self, guess, p0):
        m, sec = self.model, self.section
        self._w, self._lbw, self._ubw, self._w0, self._wscale, self._blocks = [], [], [], [], [], []
        self._g, self._lbg, self._ubg, self.tags = [], [], [], []
        nd = len(self.design.names)
        span = np.maximum(self.hi - self.lo, 1e-12)
        theta = self._var("theta", (nd, 1), self.lo, self.hi, guess.theta, np.maximum(np.abs(guess.theta), span))
        p = self.design.fn(theta)
        ns = len(sec.state_names)
        traj = self._simulate_guess(guess, p0, guess.theta)
        s_scale = np.maximum(np.abs(guess.s), max(0.1 * float(np.max(np.abs(guess.s))), 1e-9))
        s = self._var("s", (ns, 1), -np.inf, np.inf, guess.s, s_scale)
        nseq = len(self.sequence)
        T = self._var("T", (nseq, 1), 1e-6 * guess.durations, 20 * guess.durations, guess.durations,
                      guess.durations)
        # the user's bounds are NLP parameters: [one per constraint]
        self.P = ca.MX.sym("bounds", len(self.constraints))
        x = sec.to_state(s, p)
        y_start = _height(m, sec.phase, x, p)
        e_start = m.f(f"{sec.phase}_energy")(x, p)
        mono = sec.to_jac(s, p)
        work = 0
        self.samples = {"torque": [], "power": [], "friction": [], "clearance": [], "voltage": []}
        self._X = []
        self.transversality = []
        for j, ((phase, guard, _leap), N) in enumerate(zip(self.sequence, self.intervals)):
            flow = phase_flow(m, phase)
            nx, nxa = flow.nx, flow.nxa
            X0 = traj["nodes"][j]
            xscale = np.maximum(np.max(np.abs(X0), axis=1), 1e-3 * max(np.max(np.abs(X0)), 1e-9))[:, None]
            X = self._var(f"X{j}", (nxa, N), -np.inf, np.inf, X0, np.repeat(xscale, N, axis=1))
            self._X.append(X)
            start = ca.vertcat(x, 0) if flow.has_work else x
            self._con((X[:, 0] - start) / xscale, 0, 0, Tag("entry", phase, f"start of phase {j} ({phase})"))
            F = _interval_function(m, phase, self.steps, self.design).map(N)
            Xend, Xsteps, J = F(X, ca.repmat(theta, 1, N), ca.repmat(T[j] / N, 1, N))
            if N > 1:
                self._con((X[:, 1:] - Xend[:, :-1]) / ca.DM(np.repeat(xscale, N - 1, axis=1)), 0, 0,
                          Tag("continuity", phase, f"phase {j} ({phase})"))
            xm = Xend[:nx, -1]
            gscale = traj["guard_scale"][j]
            self._con(m.f(f"guard_{guard}")(xm, p) / gscale[guard], 0, 0,
                      Tag("guard", guard, f"guard {guard} ends phase {j} ({phase})"))
            # every armed guard keeps its sign (that of the starting orbit) at the interior nodes
            for gname in _armed(m, phase, sec.guard):
                G = m.f(f"guard_{gname}")
                vals = traj["guard_nodes"][j][gname]
                for i in range(N):
                    if i == 0 and j == 0:
                        continue            # the section point lies on the section's own surface
                    sign = np.sign(vals[i]) if abs(vals[i]) > 1e-6 * gscale[gname] else 0.0
                    if sign == 0.0:
                        continue
                    kind = "entry_sign" if i == 0 else "sign"
                    self._con(sign * G(X[:nx, i], p) / gscale[gname], SIGN_MARGIN, np.inf,
                              Tag(kind, gname, f"guard {gname} keeps its sign at node {i} of phase {j} ({phase})"))
                # a guard that starts on its own surface (the DSAC's tip on the take-off wall at
                # release: position and velocity at the wall) must leave it the way its sign says:
                # its first time derivative that does not vanish at the start points away
                if abs(vals[0]) <= 1e-9 * gscale[gname]:
                    # over the guard's value at the phase's end (the DSAC tip's path, 2 d_wall):
                    # a quantity of the gait alone, that any other method can evaluate
                    norm = ca.fabs(G(xm, p)) if gname != guard else gscale[gname]
                    self._departure(j, phase, gname, X[:nx, 0], p, T[j], norm, traj["departure"][j][gname])
                # and at the Runge-Kutta steps between the nodes (a tip that dips into the wall
                # and out again between two nodes), without the margin
                steps = traj["guard_steps"][j][gname]
                cols = [c for c in range(N * self.steps)
                        if (c + 1) % self.steps and abs(steps[c]) > 1e-9 * gscale[gname]
                        and not (gname == guard and c == N * self.steps - 1)]
                if cols:
                    signs = ca.DM(np.sign(steps[cols]))
                    vals_s = G.map(len(cols))(Xsteps[:nx, cols], ca.repmat(p, 1, len(cols)))
                    self._con(signs.T * vals_s / gscale[gname], 0, np.inf,
                              Tag("step_sign", gname, f"guard {gname} keeps its sign between the nodes of phase {j} ({phase})"))
            # samples of the peak and floor quantities: every Runge-Kutta step of the phase
            S = ca.horzcat(X[:nx, 0], Xsteps[:nx, :])
            K = S.shape[1]
            tf = torque_function(m, phase)
            if tf is not None:
                tq, pw = _of_theta(tf, self.design).map(K)(S, ca.repmat(theta, 1, K))
                self.samples["torque"].append(ca.vec(tq))
                self.samples["power"].append(ca.vec(pw))
            vf = voltage_function(m, phase)
            if vf is not None:
                self.samples["voltage"].append(ca.vec(_of_theta(vf, self.design).map(K)(S, ca.repmat(theta, 1, K))))
            ff = friction_function(m, phase)
            if ff is not None:
                # at the samples where the contact is loaded on the starting orbit (quantities.loaded)
                lam = _of_theta(ff, self.design).map(K)(S, ca.repmat(theta, 1, K))
                rows = np.flatnonzero(traj["loaded"][j].ravel(order="F"))
                self.samples["friction"].append((ca.vec(lam[0::2, :])[rows], ca.vec(lam[1::2, :])[rows]))
            cf = clearance_function(m, phase)
            if cf is not None:
                self.samples["clearance"].append(ca.vec(_of_theta(cf, self.design).map(K)(S, ca.repmat(theta, 1, K))))
            if flow.has_work:
                work = work + Xend[nx, -1]
            # monodromy: interval Jacobians, then the saltation and the reset at the event
            Phi = ca.MX.eye(nx)
            for i in range(N):
                Phi = ca.mtimes(J[:, i * nx:(i + 1) * nx], Phi)
            f = flow.rhs(xm, p)
            dg = m.f(f"guard_{guard}_jac")(xm, p)
            # the event is crossed transversally: its guard's rate at the crossing, over the
            # guard's scale per phase duration, stays above a margin (a grazing crossing is the
            # edge of the gait family, where the saltation and the monodromy blow up)
            rate = self.model.desc["guards"][guard]["direction"] * ca.mtimes(dg, f) * T[j] / gscale[guard]
            self.transversality.append(rate)
            self._con(rate, TRANSVERSALITY, np.inf,
                      Tag("transversality", guard, f"guard {guard} is crossed transversally at the end of phase {j} ({phase})"))
            Psalt = ca.MX.eye(nx) - ca.mtimes(f, dg) / ca.mtimes(dg, f)
            mono = ca.mtimes(m.f(f"reset_{guard}_jac")(xm, p), ca.mtimes(Psalt, ca.mtimes(Phi, mono)))
            x = m.f(f"reset_{guard}")(xm, p)
        s_end = sec.from_state(x, p)
        self._con((s_end - s - ca.DM(traj["turns"])) / s_scale, 0, 0, Tag("periodic", sec.name, "periodicity"))
        self.monodromy = ca.mtimes(sec.from_jac(x, p), mono)
        climb = _height(m, sec.phase, x, p) - y_start
        Ttot = ca.sum1(T)
        e_end = m.f(f"{sec.phase}_energy")(x, p)
        self.expr = {"climb_rate": climb / Ttot, "climb_per_leap": climb / self.period, "leap_time": Ttot / self.period,
                     "work": work, "work_per_metre": work / climb, "efficiency": (e_end - e_start) / work}
        self.theta, self.s, self.T = theta, s, T
        self._objective_and_bounds(guess)
        self.w = ca.vertcat(*[ca.vec(v) for v in self._w])
        self.g = ca.vertcat(*self._g)
        self.lbw, self.ubw, self.w0 = (np.concatenate(v) for v in (self._lbw, self._ubw, self._w0))
        self.wscale = np.concatenate(self._wscale)
        self.lbg, self.ubg = np.concatenate(self._lbg), np.concatenate(self._ubg)
        self.evaluate = ca.Function("evaluate", [self.w], [theta, s, T, self.monodromy] +
                                    [self.expr[k] for k in self.expr])
        self.crossing_rates = ca.Function("crossing_rates", [self.w], [ca.vertcat(*self.transversality)])

    def _departure(self, j, phase, gname, x0, p, T, gscale, guess_rates):
        """The first non-vanishing time derivative (of order 1 or 2) of a guard that starts at zero
        has the sign of the guard's values on the starting orbit (the direction it leaves in), at
        least TRANSVERSALITY in units of gscale per phase duration (squared)."""
        order, sign = guess_rates
        if sign == 0.0:
            return
        F = guard_rates(self.model, phase, gname)
        rate = F(x0, p)[order - 1] * T ** order / gscale
        self._con(sign * rate, TRANSVERSALITY, np.inf,
                  Tag("departure", gname, f"guard {gname} leaves zero at the start of phase {j} ({phase}) "
                                          f"(its derivative of order {order})"))

    def _samples_of(self, name):
        if name == "peak_torque":
            return self.samples["torque"]
        if name == "peak_power":
            return self.samples["power"]
        if name == "friction_needed":
            return self.samples["friction"]
        if name == "motor_voltage":
            return self.samples["voltage"]
        if name == "takeoff_clearance":
            return self.samples["clearance"]
        return None

    def _peak(self, name, v, tag_detail, is_objective=False, index=None):
        """Rows that hold a peak (or floor) quantity at v: every sample within its bound."""
        samples = self._samples_of(name)
        if not samples:
            what = {"peak_torque": "motor", "peak_power": "motor", "friction_needed": "contact force",
                    "motor_voltage": "DC motor (parameters tau_stall and omega_noload, as dsac_fourier declares)",
                    "takeoff_clearance": "flight outcome guard on the coordinate x"}[name]
            raise ModelError(f"model {self.model.name} has no {name.replace('_', ' ')}: no {what} in its phases")
        kind = QUANTITIES[name].kind
        for smp in samples:
            if name == "friction_needed":
                ln, lt = smp
                # |lambda_t| <= v (-lambda_n), the wall pushing (lambda_n < 0 in contact)
                rows = ca.vertcat(lt + v * ln, -lt + v * ln)
                self._con(rows, -np.inf, 0, self._bound_tag(name, tag_detail, is_objective, index))
            elif kind == "peak":
                self._con(ca.vertcat(smp - v, -smp - v), -np.inf, 0, self._bound_tag(name, tag_detail, is_objective, index))
            else:
                self._con(smp - v, 0, np.inf, self._bound_tag(name, tag_detail, is_objective, index))

    @staticmethod
    def _bound_tag(name, detail, is_objective, index):
        return Tag("objective_epigraph" if is_objective else "bound", name, detail, index=index)

    def _objective_and_bounds(self, guess):
        name, sense = self.objective
        q = QUANTITIES[name]
        self.epigraph = None
        z0 = self._initial_values()
        if q.kind == "smooth":
            val = self.expr[name]
            f0 = float(ca.Function("f0", [self.w_tmp], [val])(z0))
            self.fscale = max(abs(f0), 1e-12)
            self.f = -sense * val / self.fscale
        else:
            t0 = self._initial_quantity(name, z0)
            self.fscale = max(abs(t0), 1e-9)
            lo, hi = (1e-3 * t0, 10 * t0 + 1) if q.kind == "stability" else (-np.inf, np.inf)
            t = self._var("epigraph", (1, 1), lo, hi, t0 * (1.05 if q.natural < 0 else 0.95), self.fscale)
            self.epigraph = t
            if q.kind == "stability":
                self._con(ca.vertcat(*spectral_radius_conditions(self.monodromy, t)), STABILITY_MARGIN, np.inf,
                          Tag("objective_epigraph", name, "Schur-Cohn conditions at the epigraph radius"))
            else:
                self._peak(name, t, f"{name} epigraph", is_objective=True)
            self.f = -sense * t / self.fscale
        for k, (cname, op, _v) in enumerate(self.constraints):
            cq = QUANTITIES[cname]
            v = self.P[k]
            detail = f"{cname} {op} bound"
            if cq.kind == "smooth":
                expr = self.expr[cname]
                if op == "<=":
                    self._con(expr - v, -np.inf, 0, Tag("bound", cname, detail, index=k))
                else:
                    self._con(expr - v, 0, np.inf, Tag("bound", cname, detail, index=k))
            elif cq.kind == "stability":
                self._con(ca.vertcat(*spectral_radius_conditions(self.monodromy, v)), STABILITY_MARGIN, np.inf,
                          Tag("bound", cname, "Schur-Cohn conditions at the bound radius", index=k))
            else:
                self._peak(cname, v, detail, index=k)

    def _initial_values(self):
        """Variables so far at their starting values, as (MX of them, numeric vector)."""
        self.w_tmp = ca.vertcat(*[ca.vec(v) for v in self._w])
        return np.concatenate(self._w0)

    def _initial_quantity(self, name, z0):
        if name == "max_abs_multiplier":
            M = np.asarray(ca.Function("M", [self.w_tmp], [self.monodromy])(z0))
            return float(np.max(np.abs(np.linalg.eigvals(M))))
        samples = self._samples_of(name)
        if not samples:
            self._peak(name, 0, "")        # raises the error naming what is missing
        if name == "friction_needed":
            vals = []
            for ln, lt in samples:
                a, b = (np.asarray(ca.Function("q", [self.w_tmp], [e])(z0)).ravel() for e in (ln, lt))
                vals.append(np.max(np.abs(b) / np.maximum(-a, 1e-12)))
            return float(max(vals))
        vals = [np.asarray(ca.Function("q", [self.w_tmp], [e])(z0)).ravel() for e in samples]
        if QUANTITIES[name].kind == "peak":
            return float(max(np.max(np.abs(v)) for v in vals))
        return float(min(np.min(v) for v in vals))

    def _simulate_guess(self, guess, p, theta):
        """The guess's orbit under this NLP's own discretisation: node states, guard values at the
        nodes, their scales and the whole turns of the periodic section coordinates."""
        m, sec = self.model, self.section
        x = np.asarray(sec.to_state(guess.s, p)).ravel()
        nodes, gnodes, gscales, gsteps_all, deps, load = [], [], [], [], [], []
        for (phase, guard, _l), N, Tj in zip(self.sequence, self.intervals, guess.durations):
            flow = phase_flow(m, phase)
            F = _interval_function(m, phase, self.steps, self.design)
            xa = np.r_[x, 0.0] if flow.has_work else x
            X = np.zeros((flow.nxa, N))
            steps = []
            for i in range(N):
                X[:, i] = xa
                xe, xs, _J = F(xa, theta, Tj / N)
                steps.append(np.asarray(xs))
                xa = np.asarray(xe).ravel()
            nodes.append(X)
            S = np.hstack([X[:flow.nx, :1]] + [st[:flow.nx] for st in steps])
            gv, gs, gsteps, dep = {}, {}, {}, {}
            for gname in set(_armed(m, phase, sec.guard)) | {guard}:
                G = m.f(f"guard_{gname}")
                gv[gname] = [float(G(X[:flow.nx, i], p)) for i in range(N)]
                vals = np.asarray(G.map(S.shape[1])(S, np.repeat(p[:, None], S.shape[1], axis=1))).ravel()
                gs[gname] = max(float(np.max(np.abs(vals))), 1e-12)
                gsteps[gname] = vals[1:]
                # the order and the sign in which a guard starting at zero leaves it
                rates = np.asarray(guard_rates(m, phase, gname)(X[:flow.nx, 0], p)).ravel()
                T_ = Tj
                r1 = rates[0] * T_ / gs[gname]
                first = next((v for v in vals[1:] if abs(v) > 1e-12 * gs[gname]), 0.0)
                order = 1 if abs(r1) > 1e-6 else 2
                dep[gname] = (order, float(np.sign(first)))
            gnodes.append(gv)
            deps.append(dep)
            ff = friction_function(m, phase)
            if ff is not None:
                lam = np.asarray(ff.map(S.shape[1])(S, np.repeat(p[:, None], S.shape[1], axis=1)))
                load.append(loaded(-lam[0::2]))
            else:
                load.append(None)
            gsteps_all.append(gsteps)
            gscales.append(gs)
            x = np.asarray(m.f(f"reset_{guard}")(xa[:flow.nx], p)).ravel()
        s_end = np.asarray(sec.from_state(x, p)).ravel()
        turns = np.zeros(len(guess.s))
        for i, P in sec.periodic + ([(sec.angle_index, sec.period)] if sec.angle_index is not None else []):
            turns[i] = P * np.round((s_end[i] - guess.s[i]) / P)
        return {"nodes": nodes, "guard_nodes": gnodes, "guard_steps": gsteps_all, "guard_scale": gscales,
                "departure": deps, "loaded": load, "turns": turns}

    def start_vector(self, guess):
        """The (scaled) variables of another starting orbit with this NLP's event sequence."""
        p = self.design.params(guess.theta)
        traj = self._simulate_guess(guess, p, guess.theta)
        values = {"theta": guess.theta, "s": guess.s, "T": guess.durations}
        values.update({f"X{j}": X for j, X in enumerate(traj["nodes"])})
        parts = []
        for name, shape, scale in self._blocks:
            if name == "epigraph":
                break
            parts.append((np.asarray(values[name], float).reshape(shape, order="F") / scale).ravel(order="F"))
        z = np.concatenate(parts)
        if self.epigraph is not None:
            t0 = self._initial_quantity(self.objective[0], z)
            scale = self._blocks[-1][2].ravel()[0]
            z = np.r_[z, t0 * (1.05 if QUANTITIES[self.objective[0]].natural < 0 else 0.95) / scale]
        return z

    # -- results ----------------------------------------------------------------------------------
    def unpack(self, z):
        out = self.evaluate(z)
        return (np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel(), np.asarray(out[2]).ravel(), out[3:])

    def solve(self, bounds, z0=None, lam_g0=None, lam_x0=None):
        args = {"x0": self.w0 if z0 is None else z0, "lbx": self.lbw, "ubx": self.ubw, "lbg": self.lbg,
                "ubg": self.ubg, "p": np.asarray(bounds, dtype=float)}
        if lam_g0 is not None:
            args["lam_g0"], args["lam_x0"] = lam_g0, lam_x0
        sol = self.solver(**args)
        stats = self.solver.stats()
        return {"z": np.asarray(sol["x"]).ravel(), "f": float(sol["f"]), "lam_g": np.asarray(sol["lam_g"]).ravel(),
                "lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_p": np.asarray(sol["lam_p"]).ravel(),
                "g": np.asarray(sol["g"]).ravel(), "status": stats["return_status"],
                "success": bool(stats["success"]), "iterations": int(stats["iter_count"])}

    def objective_value(self, res):
        """The objective in its own units at a solution."""
        return -self.objective[1] * res["f"] * self.fscale
