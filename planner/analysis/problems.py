"""Continuation problems: the residual r(z, lambda) = 0 of a periodic orbit and its derivatives.

ShootingProblem is the multiple-shooting system of a generated model's period-k orbit (section
point and phase durations, planner.sim.shooting.Shooting) with the exact shooting Jacobian;
ParamSensitivity its derivative in the continued parameter by CasADi forward AD through the same
flows, guards, resets and section maps; MapProblem an explicit map (the tests' analytic
examples). Each has evaluate/verify/doubled, which is all that planner.analysis.continuation
needs of a problem.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..sim.hybrid import Simulator
from ..sim.integrate import phase_flow
from ..sim.model import ModelError
from ..sim.poincare import NoOrbit, Section, _schedule, poincare_map
from ..sim.shooting import Shooting, _sequence_of, find_fixed_point, orbit_at
class ShootingProblem:
    """Period-k orbits of a generated model's section map, continued in one parameter or group."""

    def __init__(self, model, section, p, name, period, sequence, controls=None, strict_entry=True):
        if name not in model.param_names and name not in model.group_names:
            valid = model.param_names + [g for g in model.group_names if g not in model.param_names]
            raise ModelError(f"unknown parameter '{name}' for model {model.name} (valid: {', '.join(valid)})")
        if controls and any(name in c for c in controls):
            raise ModelError(f"'{name}' is set per leap by the controls; continue another parameter")
        self.model, self.p, self.name, self.period = model, np.asarray(p, float), name, period
        self.section = section if isinstance(section, Section) else Section(model, section)
        self.sequence, self.controls = sequence, controls
        self.ns = len(self.section.state_names)
        self.n = self.ns + len(sequence)
        self.sim = Simulator(model, strict_entry=strict_entry)
        self.strict_entry = strict_entry

    def params(self, lam):
        return self.model.with_params({self.name: float(lam)}, base=self.p)

    def residual(self, z, lam):
        z = np.array(z, dtype=float)
        p = self.params(lam)
        # a diverging Newton iterate can ask for absurd phase durations (and the flow builds
        # one accumulated function per number of steps): refuse them
        for (phase, _g, _l), T in zip(self.sequence, z[self.ns:]):
            if not np.isfinite(T) or T > phase_flow(self.model, phase).max_duration(p):
                raise ModelError(f"phase {phase} duration {T:.3g} out of range")
        sh = Shooting(self.model, self.section, p, self.controls, self.sequence, self.period)
        r, J = sh.residual(z)
        return r, J, sh.monodromy

    exact_dlambda = True

    def dlambda(self, z, lam):
        """dr/dlambda: forward AD through the same discrete flows, guards, resets and section
        maps (ParamSensitivity); `exact_dlambda = False` gives the central difference."""
        if self.exact_dlambda:
            return ParamSensitivity.of(self.model).dlambda(self, z, lam)
        return self.dlambda_fd(z, lam)

    def dlambda_fd(self, z, lam):
        """dr/dlambda by a central difference of the residual."""
        h = 1e-6 * max(1.0, abs(lam))
        return (self.residual(z, lam + h)[0] - self.residual(z, lam - h)[0]) / (2 * h)

    def evaluate(self, z, lam):
        """(r, dr/dz, dr/dlambda, monodromy) at (z, lambda)."""
        r, J, mono = self.residual(z, lam)
        return r, J, self.dlambda(z, lam), mono

    def point(self, z):
        return self.section.wrap(z[:self.ns])

    def durations(self, z):
        return np.asarray(z[self.ns:])

    def verify(self, z, lam, mono):
        """The Orbit (event-located simulation agrees with the shooting solution), or raise NoOrbit."""
        T = self.durations(z)
        if np.any(T <= 0):
            j = int(np.argmin(T))
            raise NoOrbit(f"the {self.sequence[j][0]} phase before guard {self.sequence[j][1]} shrinks to zero length")
        p = self.params(lam)
        orbit = orbit_at(self.model, self.section, self.point(z), p, self.period, self.controls,
                         self.sim, expected=self.sequence, durations=T, monodromy_matrix=mono)
        # the simulation checks a start on a guard's surface more strictly than a pass through
        # it (a graze of the take-off wall at release is caught at t = 0, not always later):
        # start one leap from every point of the orbit, so that no ordering misses a border
        for j in range(1, self.period):
            ctl = None
            if self.controls:
                n = len(self.controls)
                ctl = [self.controls[(i + j) % n] for i in range(n)]
            r = poincare_map(self.model, self.section, orbit.points[j], p, leaps=1, controls=ctl, sim=self.sim)
            if not r.ok:
                raise NoOrbit(r.message)
        return orbit

    def normalise(self, z):
        z = np.array(z, dtype=float)
        z[:self.ns] = self.section.wrap(z[:self.ns])
        return z

    def doubled(self):
        k = self.period
        seq2 = list(self.sequence) + [(ph, g, leap + k) for ph, g, leap in self.sequence]
        return ShootingProblem(self.model, self.section, self.p, self.name, 2 * k, seq2, self.controls,
                               self.strict_entry)

    def lift(self, z):
        """Shooting unknowns of the same orbit seen as period 2k."""
        return np.r_[z[:self.ns], z[self.ns:], z[self.ns:]]

    def iterate_point(self, z, lam, leaps):
        """Section point after `leaps` maps (for telling a period-2k orbit from a period-k one)."""
        r = poincare_map(self.model, self.section, self.point(z), self.params(lam), leaps=leaps,
                         controls=self.controls, sim=self.sim)
        return r.s

    def gap(self, a, b):
        return float(np.linalg.norm(self.section.diff(a, b)))


class ParamSensitivity:
    """Directional parameter derivative of the shooting residual, d r / d lambda, by CasADi's
    forward AD (jtimes) through the Runge-Kutta chunks of planner.sim.integrate (the same tableau,
    chunks and step grid; the grid is held fixed, so this is the sensitivity of the ODE's
    discretisation, not of the grid), the guards, resets and section maps. The direction
    dp/dlambda of the parameter vector (a unit vector for a parameter; through groups_to_params
    and the per-leap controls for a group) is a central difference of with_params, which is
    algebraic."""

    _BY_MODEL: dict = {}

    @classmethod
    def of(cls, model):
        key = id(model.functions)
        if key not in cls._BY_MODEL:
            cls._BY_MODEL[key] = cls(model)
        return cls._BY_MODEL[key]

    def __init__(self, model):
        self.model = model
        self._fns, self._steps, self._acc = {}, {}, {}

    def fn(self, name):
        """(x, p, dp) -> (f(x, p), (df/dp) dp) of a model function."""
        out = self._fns.get(name)
        if out is None:
            F = self.model.f(name)
            x = ca.SX.sym("x", F.size1_in(0))
            p = ca.SX.sym("p", F.size1_in(1))
            dp = ca.SX.sym("dp", F.size1_in(1))
            y = F(x, p)
            out = self._fns[name] = ca.Function(f"{name}_dp", [x, p, dp], [y, ca.jtimes(y, p, dp)])
        return out

    def _step(self, phase):
        st = self._steps.get(phase)
        if st is None:
            from ..sim.integrate import STEPS_PER_CHUNK, _rk_steps
            flow = phase_flow(self.model, phase)
            n = flow.nxa
            xa, psi = ca.SX.sym("x", n), ca.SX.sym("psi", n)
            p, dp = ca.SX.sym("p", len(self.model.param_names)), ca.SX.sym("dp", len(self.model.param_names))
            D = ca.SX.sym("D")
            xend = _rk_steps(lambda xx, pp: flow.faug(xx, pp), xa, p, D, STEPS_PER_CHUNK)[-1]
            dx = ca.jtimes(xend, ca.vertcat(xa, p), ca.vertcat(psi, dp))
            st = self._steps[phase] = ca.Function(f"{phase}_step_dp", [xa, psi, p, dp, D], [xend, dx])
        return st

    def flow(self, phase, xa, psi, p, dp, D):
        """(x(D), dx(D)/dlambda) along the discrete flow, with the chunking of PhaseFlow.flow_jac."""
        from ..sim.integrate import STEPS_PER_CHUNK
        flow = phase_flow(self.model, phase)
        Dc = STEPS_PER_CHUNK * flow.time_step(p)
        n = int(np.floor(D / Dc))
        step = self._step(phase)
        x, s = np.asarray(xa, float), np.asarray(psi, float)
        if n > 0:
            acc = self._acc.get((phase, n))
            if acc is None:
                acc = self._acc[(phase, n)] = step.mapaccum(f"{phase}_dp_{n}", n, 2)
            P = np.asarray(p, float).reshape(-1, 1)
            dP = np.asarray(dp, float).reshape(-1, 1)
            xs, ss = acc(x, s, np.repeat(P, n, axis=1), np.repeat(dP, n, axis=1), np.full((1, n), Dc))
            x, s = np.array(xs[:, -1]).ravel(), np.array(ss[:, -1]).ravel()
        rest = D - n * Dc
        if rest > 0:
            xe, se = step(x, s, p, dp, rest)
            x, s = np.array(xe).ravel(), np.array(se).ravel()
        return x, s

    def dlambda(self, pb, z, lam):
        m, sec = self.model, pb.section
        h = 1e-6 * max(1.0, abs(lam))
        sc = _schedule(m, pb.params(lam), pb.controls)
        sp_, sm = (_schedule_in_range(m, pb, v) for v in (lam + h, lam - h))
        # one-sided on the edge of the parameter's range (e_wall = 0: a central step leaves it)
        (above, hp), (below, hm) = (sp_, h) if sp_ else (sc, 0.0), (sm, h) if sm else (sc, 0.0)
        if hp + hm == 0.0:
            raise ModelError(f"{pb.name} = {lam:g}: no neighbouring value inside its range for the derivative")

        def at(i):
            a, b = np.asarray(above(i), float), np.asarray(below(i), float)
            # a parameter at +inf (mu_wall's no-slip pin) does not move with lam: no inf - inf
            with np.errstate(invalid="ignore"):
                return sc(i), np.where(a == b, 0.0, a - b) / (hp + hm)
        ns = pb.ns
        z = np.asarray(z, float)
        s, T = z[:ns], z[ns:]
        p0, dp0 = at(-1) if pb.controls else at(0)
        x, psi = (np.array(v).ravel() for v in self.fn(f"section_{sec.name}_to_state")(s, p0, dp0))
        dr = np.zeros(len(z))
        for j, (phase, guard, leap) in enumerate(pb.sequence):
            p, dp = at(leap)
            flow = phase_flow(m, phase)
            nx = flow.nx
            xa = np.r_[x, 0.0] if flow.has_work else x
            pa = np.r_[psi, 0.0] if flow.has_work else psi
            xe, se = self.flow(phase, xa, pa, p, dp, max(float(T[j]), 0.0))
            xm, sm_ = xe[:nx], se[:nx]
            _g, dgp = self.fn(f"guard_{guard}")(xm, p, dp)
            dgx = np.array(m.f(f"guard_{guard}_jac")(xm, p)).ravel()
            dr[ns + j] = float(dgx @ sm_ + float(dgp))
            xr, drp = self.fn(f"reset_{guard}")(xm, p, dp)
            DR = np.array(m.f(f"reset_{guard}_jac")(xm, p))
            psi = DR @ sm_ + np.array(drp).ravel()
            x = np.array(xr).ravel()
        p_end, dp_end = at(pb.sequence[-1][2])
        _s, dsp = self.fn(f"section_{sec.name}_from_state")(x, p_end, dp_end)
        Jf = np.array(sec.from_jac(x, p_end))
        dr[:ns] = Jf @ psi + np.array(dsp).ravel()
        return dr


class MapProblem:
    """Period-k points of an explicit map x -> f(x, lambda) with Jacobian df(x, lambda) and
    parameter derivative dfl(x, lambda) (analytic examples; no model needed)."""

    def __init__(self, f, df, dfl, period=1, name="lambda"):
        self.f, self.df, self.dfl, self.period, self.name = f, df, dfl, period, name

    def residual(self, z, lam):
        r, J, _dl, M = self.evaluate(z, lam)
        return r, J, M

    def dlambda(self, z, lam):
        return self.evaluate(z, lam)[2]

    def evaluate(self, z, lam):
        x = np.array(z, dtype=float)
        n = len(x)
        M = np.eye(n)
        dl = np.zeros(n)
        for _ in range(self.period):
            A = np.atleast_2d(self.df(x, lam))
            dl = A @ dl + np.atleast_1d(self.dfl(x, lam))
            M = A @ M
            x = np.atleast_1d(self.f(x, lam)).astype(float)
        return x - z, M - np.eye(n), dl, M

    def point(self, z):
        return np.array(z, dtype=float)

    def verify(self, z, lam, mono):
        return None

    def normalise(self, z):
        return np.array(z, dtype=float)

    def doubled(self):
        return MapProblem(self.f, self.df, self.dfl, 2 * self.period, self.name)

    def lift(self, z):
        return np.array(z, dtype=float)

    def iterate_point(self, z, lam, leaps):
        x = np.array(z, dtype=float)
        for _ in range(leaps):
            x = np.atleast_1d(self.f(x, lam)).astype(float)
        return x

    def gap(self, a, b):
        return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))


# -- results ----------------------------------------------------------------------------------


def model_problem(model, section, p, name, period=1, guesses=None, controls=None, strict_entry=True):
    """(ShootingProblem, z0, lambda0): the orbit at p found by shooting, ready to continue."""
    section = section if isinstance(section, Section) else Section(model, section)
    lam0 = float(p[model.param_index(name)]) if name in model.param_names else \
        float(model.groups(p)[model.group_names.index(name)])
    orbit = find_fixed_point(model, section.name, p, period=period, guesses=guesses, controls=controls,
                             strict_entry=strict_entry)
    r = poincare_map(model, section, orbit.points[0], p, leaps=period, controls=controls,
                     sim=Simulator(model, strict_entry=strict_entry))
    seq, durs = _sequence_of(r.trajectory, section)
    pb = ShootingProblem(model, section, p, name, period, seq, controls, strict_entry)
    return pb, np.r_[orbit.points[0], durs], lam0


def _schedule_in_range(m, pb, lam):
    """The parameter schedule at lam, or None where lam is outside the parameter's range."""
    try:
        return _schedule(m, pb.params(lam), pb.controls)
    except ModelError:
        return None
