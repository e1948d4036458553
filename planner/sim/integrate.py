"""Flow of one phase: an explicit 8th-order Runge-Kutta map built as CasADi functions.

CasADi's own `integrator` plugins are either slow per call at tight tolerance
(cvodes: about 1-5 ms for a DSAC stance at 1e-12, 10-50 ms with sensitivities) or of
low order (rk: RK4). A Poincare map needs hundreds of short flows, so the flow here
is a CasADi Function that takes K steps of Dormand-Prince 8 (the tableau of
scipy.integrate.DOP853) over a duration D, evaluated by CasADi's SX virtual
machine. Its Jacobian is the exact derivative of the same discrete map (CasADi AD),
so Newton converges quadratically and monodromy matrices agree with finite
differences of the map to rounding. The step is a fixed fraction of the model's
time scale; tests check the result against scipy's solve_ivp at rtol 1e-12.
`method="cvodes"` uses casadi.integrator instead, as a cross-check.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.integrate import DOP853

from .model import Model, ModelError

STEPS_PER_CHUNK = 4
STEPS_PER_TIME_SCALE = 12      # h = time scale / 12: ~1e-12 per time scale on the DSAC


def _rk_steps(f, x, p, D, K, quad=None):
    """K DOP853 steps of f over duration D; returns the states after each step."""
    A, B = DOP853.A, DOP853.B
    ns = DOP853.n_stages
    h = D / K
    out = []
    xk = x
    for _ in range(K):
        ks = []
        for i in range(ns):
            xi = xk
            for j in range(i):
                if A[i, j] != 0.0:
                    xi = xi + (h * float(A[i, j])) * ks[j]
            ks.append(f(xi, p))
        inc = 0
        for i in range(ns):
            if B[i] != 0.0:
                inc = inc + float(B[i]) * ks[i]
        xk = xk + h * inc
        out.append(xk)
    return out


class PhaseFlow:
    """Chunk functions and guards of one phase of a loaded model."""

    def __init__(self, model: Model, phase: str, method: str = "rk", refine: int = 1):
        self.model = model
        self.phase = phase
        self.method = method
        self.refine = int(refine)   # steps per time scale multiplied by this (accuracy checks)
        desc = model.desc["phases"][phase]
        self.state = desc["state"]
        self.nx = len(self.state)
        np_ = len(model.param_names)
        rhs = model.f(f"{phase}_rhs")
        power = model.functions.get(f"{phase}_motor")
        self.has_work = power is not None
        nxa = self.nx + (1 if self.has_work else 0)
        self.nxa = nxa
        xa = ca.SX.sym("x", nxa)
        p = ca.SX.sym("p", np_)
        D = ca.SX.sym("D")

        def faug(xx, pp):
            parts = [rhs(xx[:self.nx], pp)]
            if self.has_work:
                parts.append(ca.sum1(power(xx[:self.nx], pp)[1]))
            return ca.vertcat(*parts)

        K = STEPS_PER_CHUNK
        steps = _rk_steps(faug, xa, p, D, K)
        xend = steps[-1]
        self.chunk = ca.Function(f"{phase}_chunk", [xa, p, D], [ca.horzcat(*steps)])
        self.chunk_jac = ca.Function(f"{phase}_chunk_jac", [xa, p, D],
                                     [xend, ca.jacobian(xend, xa), faug(xend, p)])
        self.rhs = rhs
        self.faug = ca.Function(f"{phase}_faug", [xa, p], [faug(xa, p)])
        # n full chunks with the sensitivity product in one call (mapaccum), built per n on demand
        Phi = ca.SX.sym("Phi", nxa, nxa)
        self._jac_step = ca.Function(f"{phase}_jac_step", [xa, Phi, p, D],
                                     [xend, ca.mtimes(ca.jacobian(xend, xa), Phi)])
        self._jac_chunks: dict = {}
        if method == "cvodes":
            T = ca.SX.sym("T")
            dae = {"x": xa, "p": ca.vertcat(p, T), "ode": T * faug(xa, p)}
            self.cvodes = ca.integrator(f"{phase}_cvodes", "cvodes", dae, 0, 1,
                                        {"abstol": 1e-12, "reltol": 1e-12})
        # guards of this phase
        self.guards = [g for g, gd in model.desc["guards"].items() if gd["phase"] == phase]
        gx = ca.SX.sym("x", self.nx)
        gv = [model.f(f"guard_{g}")(gx, p) for g in self.guards]
        self.guard_values = ca.Function(f"{phase}_guards", [gx, p], [ca.vertcat(*gv)]) if gv else None
        self.guard_map = self.guard_values.map(K) if gv else None
        # guard rates dg/dt = grad g . f at a state: with the values at both ends of a step they
        # give the cubic Hermite interpolant of each guard over the step (hybrid.py looks there
        # for a guard that crosses zero and comes back inside one step)
        gr = [ca.mtimes(model.f(f"guard_{g}_jac")(gx, p), rhs(gx, p)) for g in self.guards]
        self.guard_rates = ca.Function(f"{phase}_guard_rates", [gx, p], [ca.vertcat(*gr)]) if gr else None
        self.guard_rate_map = self.guard_rates.map(K) if gr else None
        # enabling conditions (all > 0 where the guard may fire), None for a guard without
        self.enabled = [model.functions.get(f"guard_{g}_enabled") for g in self.guards]
        # one call per Newton step of the event search: x(D), g(x(D)) and dg/dD = grad g . f
        self.event_functions = []
        for i, g in enumerate(self.guards):
            xg = xend[:self.nx]
            gval = model.f(f"guard_{g}")(xg, p)
            dgdD = ca.mtimes(model.f(f"guard_{g}_jac")(xg, p), rhs(xg, p))
            self.event_functions.append(ca.Function(f"{phase}_event_{g}", [xa, p, D], [xend, gval, dgdD]))

    def enabled_at(self, i, x, p):
        """Whether guard i of the phase may fire at state x (its enabling conditions all > 0)."""
        f = self.enabled[i]
        return f is None or bool(np.all(np.asarray(f(x, p)).ravel() > 0))

    def time_step(self, p):
        f = self.model.functions.get(f"{self.phase}_time_scale")
        ts = float(f(p)) if f is not None else float(self.model.f("scales")(p)[1])
        return ts / (STEPS_PER_TIME_SCALE * self.refine)

    def max_duration(self, p):
        f = self.model.functions.get(f"{self.phase}_max_duration")
        if f is None:
            return 200.0 * float(self.model.f("scales")(p)[1])
        return float(f(p))

    def flow(self, xa, p, D):
        """State (augmented) after duration D >= 0, with the same discretisation as chunks."""
        if self.method == "cvodes":
            if D == 0:
                return np.array(xa, dtype=float)
            return np.array(self.cvodes(x0=xa, p=np.r_[p, D])["xf"]).ravel()
        if not np.isfinite(D):
            raise ModelError(f"phase {self.phase}: a flow needs a finite duration, got {D}")
        Dc = STEPS_PER_CHUNK * self.time_step(p)
        x = np.array(xa, dtype=float)
        n = int(np.floor(D / Dc))
        for _ in range(n):
            x = np.array(self.chunk(x, p, Dc)[:, -1]).ravel()
        rest = D - n * Dc
        if rest > 0:
            x = np.array(self.chunk(x, p, rest)[:, -1]).ravel()
        return x

    def flow_jac(self, xa, p, D):
        """(x(D), dx(D)/dx0, f(x(D))) of the discrete flow."""
        if not np.isfinite(D):
            raise ModelError(f"phase {self.phase}: a flow needs a finite duration, got {D}")
        Dc = STEPS_PER_CHUNK * self.time_step(p)
        x = np.array(xa, dtype=float)
        Phi = np.eye(self.nxa)
        n = int(np.floor(D / Dc))
        fend = np.array(self.faug(x, p)).ravel()
        if n > 0:
            acc = self._jac_chunks.get(n)
            if acc is None:
                acc = self._jac_chunks[n] = self._jac_step.mapaccum(f"{self.phase}_jac_{n}", n, 2)
            P = np.asarray(p, dtype=float).reshape(-1, 1)
            xs, Phis = acc(x, Phi, np.repeat(P, n, axis=1), np.full((1, n), Dc))
            x = np.array(xs[:, -1]).ravel()
            Phi = np.array(Phis[:, -self.nxa:])
            fend = np.array(self.faug(x, p)).ravel()
        rest = D - n * Dc
        if rest > 0:
            xe, J, fe = self.chunk_jac(x, p, rest)
            x, Phi, fend = np.array(xe).ravel(), np.array(J) @ Phi, np.array(fe).ravel()
        return x, Phi, fend


_FLOWS: dict = {}


def phase_flow(model: Model, phase: str, method: str = "rk") -> PhaseFlow:
    # keyed by the loaded functions, not the name: a user's model may share a built-in's name;
    # a model's step_refinement (planner.sim.accuracy) multiplies the steps per time scale
    refine = getattr(model, "step_refinement", 1)
    key = (id(model.functions), phase, method, refine)
    fl = _FLOWS.get(key)
    if fl is None:
        fl = _FLOWS[key] = PhaseFlow(model, phase, method, refine)
    return fl


def mass_matrix_problem(model: Model, phase: str, x, p):
    """None if the mass matrix of phase at x is symmetric positive definite, else why not.

    A kinetic energy that is not positive (a negative mass or inertia, or one zero where
    nothing else moves that coordinate) gives accelerations that look fine and orbits
    that are meaningless; a singular one has no accelerations at all.
    """
    M = np.array(model.f(f"{phase}_mass_matrix")(x[:len(model.desc['phases'][phase]['state'])], p))
    if not np.all(np.isfinite(M)):
        return f"mass matrix of phase {phase} is not finite for these parameters"
    scale = max(float(np.max(np.abs(M))), 1e-300)
    if np.max(np.abs(M - M.T)) > 1e-9 * scale:
        return f"mass matrix of phase {phase} is not symmetric"
    lam = np.linalg.eigvalsh(0.5 * (M + M.T))
    tiny = 1e-12 * max(abs(lam[-1]), 1e-300)
    if lam[0] <= tiny:
        kind = "singular" if abs(lam[0]) <= tiny else "indefinite"
        return (f"mass matrix of phase {phase} is {kind} (smallest eigenvalue {lam[0]:.3g}, largest "
                f"{lam[-1]:.3g}); it must be positive definite: check masses and inertias")
    return None


def check_mass_matrix(model: Model, phase: str, x, p):
    """Refuse (ModelError) to integrate a phase whose mass matrix is not positive definite at x."""
    problem = mass_matrix_problem(model, phase, x, p)
    if problem:
        raise ModelError(problem)
