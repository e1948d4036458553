"""The model side of the audit: the derived model of one spec, and the points it is sampled at.

``ModelContext`` derives a model once and resolves a quantity name of a published file
(``rhs.theta_ddot``, ``M[0, 1]``, ``impact.phi_dot``, ``dtar.theta_m``, ...) to a SymPy
expression, a Matrix or, for the DTAR's analytic Chapter 4 conditions (``climb.modelgen.dtar``),
a numeric function. ``sample_points`` draws the seeded random admissible points that the
numeric comparisons use.
"""
from __future__ import annotations

import math
import re
import zlib

import numpy as np
import sympy as sp

from ..mechanics import derive
from ..spec import load_spec, spec_path
from .. import nondim as ND
from .printed import AuditError, S, _split_top

# the coordinate names of every model derived so far (ModelContext adds them): a denominator
# without them is a parameter constant to the explanation of differences (explain._trivial_den)
_COORD_NAMES = set()


class ModelContext:
    """Derived model data and the quantity resolver."""

    def __init__(self, model):
        self.name = model
        self.spec = load_spec(spec_path(model))
        self.phases, self.resets = derive(self.spec)
        self.nd = ND.analyse(self.spec)
        self._ndp = {}
        self.params = {p.name: p for p in self.spec.parameters}
        names = {c.name for c in self.spec.coordinates} | set(self.spec.prescribed)
        for ph in self.phases.values():
            names |= {q.name for q in ph.q} | {a.name for a in ph.anchors}
            if ph.clock is not None:
                names.add(ph.clock.name)
        _COORD_NAMES.update(names)
        self.groups = {g.name: g for g in self.spec.groups}

    def ndphase(self, phase):
        if phase not in self._ndp:
            self._ndp[phase] = ND.phase_equations(self.spec, self.phases[phase], self.nd)
        return self._ndp[phase]

    def default_phase(self):
        return next(iter(self.phases))

    # -- helpers
    def _phase(self, phase):
        phase = phase or self.default_phase()
        if phase not in self.phases:
            raise AuditError(f"unknown phase '{phase}' (phases: {', '.join(self.phases)})")
        return self.phases[phase]

    def accelerations(self, ph, M=None, h=None, pins=None):
        """q_ddot and lambda from the KKT system of Eq 2.5 with A q_ddot + bias = 0."""
        M = ph.M if M is None else M
        h = ph.h if h is None else h
        pins = [c for c in ph.contacts if c.kind == "pin"] if pins is None else pins
        n = M.shape[0]
        if not pins:
            sol = M.LUsolve(-h)
            return [sp.cancel(e) for e in sol], {}
        A = sp.Matrix.vstack(*[c.A for c in pins])
        b = sp.Matrix.vstack(*[c.bias for c in pins])
        k = A.shape[0]
        if not A.free_symbols:
            # constant constraint Jacobian: null-space reduction (fast and exact)
            Nm = sp.Matrix.hstack(*A.nullspace())
            qp = A.pinv() * (-b)
            rhs = -Nm.T * (h + M * qp)
            Mr = Nm.T * M * Nm
            z = Mr.LUsolve(rhs) if Mr.shape[0] > 1 else rhs / Mr[0, 0]
            qdd = (qp + Nm * z).applyfunc(sp.expand)
            lamv = -(A * A.T).inv() * A * (M * qdd + h)
            lam = {c.name: lamv[2 * i: 2 * i + 2, 0] for i, c in enumerate(pins)}
            return list(qdd), lam
        K = sp.Matrix(sp.BlockMatrix([[M, A.T], [A, sp.zeros(k, k)]]))
        sol = K.LUsolve(sp.Matrix.vstack(-h, -b))
        lam = {}
        for i, c in enumerate(pins):
            lam[c.name] = sol[n + 2 * i: n + 2 * i + 2, 0]
        return [sp.cancel(e) for e in sol[:n, 0]], lam

    def nd_impact(self, reset):
        """Post-impact velocities of a plastic impact in the hatted symbols and groups."""
        rs = self.resets[reset]
        ph = self.phases[rs.source]
        ndp = self.ndphase(ph.name)
        out = []
        for i, q in enumerate(ph.q):
            e = rs.impact_qd[i]
            qscale = ndp.subs[ph.qd[i]] / S(ph.qd[i].name + "_hat")
            e = (e / qscale).xreplace(ph.prescribed_subs).xreplace(ndp.subs)
            try:
                out.append(ND.to_groups(e, self.nd, self.spec, "impact"))
            except ND.NondimError as exc:
                raise AuditError(str(exc)) from None
        return out

    def resolve(self, quantity, phase=None):
        """A quantity name -> sympy expression, Matrix, float or a callable (numeric)."""
        q = quantity.strip()
        if q.startswith("[") and q.endswith("]"):
            return sp.Matrix([self.resolve(part, phase) for part in _split_top(q[1:-1])])
        m = re.fullmatch(r"(nd\.)?M\[(\d+),\s*(\d+)\]", q)
        if m:
            ph = self._phase(phase)
            M = self.ndphase(ph.name).M if m.group(1) else ph.M
            return M[int(m.group(2)), int(m.group(3))]
        m = re.fullmatch(r"(nd\.)?h\[(\d+)\]", q)
        if m:
            ph = self._phase(phase)
            h = self.ndphase(ph.name).h if m.group(1) else ph.h
            return h[int(m.group(2))]
        if q in ("M", "h"):
            ph = self._phase(phase)
            return getattr(ph, q)
        if q == "qdot":
            return sp.Matrix(self._phase(phase).qd)
        m = re.fullmatch(r"(A|Adot|bias)\.(\w+)", q)
        if m:
            ph = self._phase(phase)
            c = next((c for c in ph.contacts if c.name == m.group(2)), None)
            if c is None or c.kind != "pin":
                raise AuditError(f"phase {ph.name} has no pin contact '{m.group(2)}'")
            if m.group(1) == "A":
                return c.A
            if m.group(1) == "bias":
                return c.bias
            qa = list(ph.q) + [S(n) for n in self.spec.prescribed]
            qda = list(ph.qd) + [S(n + "_dot") for n in self.spec.prescribed]
            return c.A.applyfunc(lambda e: sum(sp.diff(e, a) * b for a, b in zip(qa, qda)))
        m = re.fullmatch(r"(nd\.)?rhs\.(\w+)_ddot", q)
        if m:
            ph = self._phase(phase)
            names = [s.name for s in ph.q]
            if m.group(2) not in names:
                raise AuditError(f"phase {ph.name} has no coordinate '{m.group(2)}'")
            if m.group(1):
                ndp = self.ndphase(ph.name)
                pins = [type("Pin", (), {"A": a, "bias": b, "name": f"c{i}"})
                        for i, (kind, a, b, *_rest) in enumerate(ndp.contacts) if kind == "pin"]
                qdd, _ = self.accelerations(ph, ndp.M, ndp.h, pins)
            else:
                qdd, _ = self.accelerations(ph)
            return qdd[names.index(m.group(2))]
        m = re.fullmatch(r"lambda\.(\w+)", q)
        if m:
            ph = self._phase(phase)
            _, lam = self.accelerations(ph)
            if m.group(1) not in lam:
                raise AuditError(f"phase {ph.name} has no pin contact '{m.group(1)}'")
            return lam[m.group(1)]
        m = re.fullmatch(r"(nd\.)?impact\.(\w+)_dot", q)
        if m:
            rname = next((k for k, r in self.resets.items() if r.impact_qd is not None), None)
            if rname is None:
                raise AuditError("the model has no plastic impact")
            rs = self.resets[rname]
            names = [s.name for s in self.phases[rs.source].q]
            vals = self.nd_impact(rname) if m.group(1) else list(rs.impact_qd)
            return vals[names.index(m.group(2))]
        m = re.fullmatch(r"reset\.(\w+)", q)
        if m:
            if m.group(1) not in self.resets:
                raise AuditError(f"unknown reset/guard '{m.group(1)}' (known: {', '.join(self.resets)})")
            return self.resets[m.group(1)].state_map
        m = re.fullmatch(r"reset\.(\w+)\[(\d+)\]", q)
        if m:
            if m.group(1) not in self.resets:
                raise AuditError(f"unknown reset/guard '{m.group(1)}' (known: {', '.join(self.resets)})")
            return self.resets[m.group(1)].state_map[int(m.group(2))]
        m = re.fullmatch(r"(com|velocity|acceleration|angle|omega)\.(\w+)", q)
        if m:
            ph = self._phase(phase)
            b = next((b for b in ph.bodies if b["name"] == m.group(2)), None)
            if b is None:
                raise AuditError(f"unknown body '{m.group(2)}'")
            kind = m.group(1)
            if kind == "com":
                return b["r"]
            if kind == "velocity":
                return b["v"]
            if kind == "angle":
                return b["angle"]
            if kind == "omega":
                return b["omega"]
            qa = list(ph.q) + [S(n) for n in self.spec.prescribed]
            qda = list(ph.qd) + [S(n + "_dot") for n in self.spec.prescribed]
            qdda = list(ph.qdd) + [S(n + "_ddot") for n in self.spec.prescribed]
            v = b["v"]
            return sp.Matrix([sum(sp.diff(e, a) * b_ for a, b_ in zip(qa, qda)) +
                              sum(sp.diff(e, a) * b_ for a, b_ in zip(qda, qdda)) for e in v])
        m = re.fullmatch(r"group\.(\w+)", q)
        if m:
            if m.group(1) not in self.groups:
                raise AuditError(f"unknown group '{m.group(1)}' (groups: {', '.join(self.groups)})")
            return self.groups[m.group(1)].expr
        if q in ("lagrangian", "kinetic", "potential"):
            ph = self._phase(phase)
            return {"lagrangian": ph.T - ph.V, "kinetic": ph.T, "potential": ph.V}[q]
        m = re.fullmatch(r"torque\.(\w+)", q)
        if m:
            ph = self._phase(phase)
            if m.group(1) not in ph.torque:
                raise AuditError(f"no prescribed joint '{m.group(1)}'")
            return ph.torque[m.group(1)]
        m = re.fullmatch(r"prescribed\.(\w+)", q)
        if m:
            ph = self._phase(phase)
            key = S(m.group(1))
            if key not in ph.prescribed_subs:
                raise AuditError(f"no prescribed quantity '{m.group(1)}'")
            return ph.prescribed_subs[key]
        m = re.fullmatch(r"default\.(\w+)", q)
        if m:
            if m.group(1) not in self.params:
                raise AuditError(f"unknown parameter '{m.group(1)}'")
            return sp.Float(self.params[m.group(1)].default)
        m = re.fullmatch(r"dtar\.(\w+)", q)
        if m:
            return _dtar_quantity(m.group(1))
        if q == "qddot":
            ph = self._phase(phase)
            return sp.Matrix(self.accelerations(ph)[0])
        m = re.fullmatch(r"zero\[(\d+)\]", q)
        if m:
            return sp.zeros(int(m.group(1)), 1)
        m = re.fullmatch(r"power\.(\w+)", q)
        if m:
            ph = self._phase(phase)
            return self.resolve(f"torque.{m.group(1)}", phase) * ph.prescribed_subs[S(m.group(1) + "_dot")]
        m = re.fullmatch(r"(.+)\[(\d+)(?::(\d+))?\]", q)
        if m:
            v = self.resolve(m.group(1), phase)
            if isinstance(v, sp.MatrixBase):
                v = sp.Matrix(v)
                if m.group(3) is not None:
                    return v[int(m.group(2)):int(m.group(3)), 0]
                return v[int(m.group(2))]
        raise AuditError(f"unknown quantity '{quantity}'")


def _dtar_quantity(name):
    """The quantity 'dtar.NAME': a Chapter 4 condition as a function of a dict of parameter values."""
    from climb.modelgen import dtar

    def params(env):
        p = {k: float(env[k]) for k in ("w", "h", "d_wall", "mu", "m", "e", "M", "l_e", "omega", "g")
             if k in env}
        for k in ("L", "alpha"):
            if k in env:
                p[k] = float(env[k])
        if "I_body" in env:
            p["I"] = float(env["I_body"])
        return p

    def vertex_p(env):
        p = dtar.resolve_params(params(env))
        return dtar._plus_region_vertices(p, dtar.jammed_pose(p))["p"]

    def pose(env):
        p = dtar.resolve_params(params(env))
        return dtar.jammed_pose(p)

    def b_y(env):
        ps = pose(env)
        th, G, E = ps["theta"], ps["G"], ps["E"]
        return E[1] + (E[0] - G[0]) * math.tan(th)

    def f_jam(env):
        lo, _hi = dtar.jamming_force_range(params(env))
        return lo

    table = {
        "theta_m": lambda env: dtar.theta_m(params(env)),
        "rotation_theta_ddot": lambda env: dtar.rotation_theta_ddot(params(env), float(env.get("theta", 0.0))),
        "rotation_omega_min": lambda env: dtar.rotation_omega_min(params(env)),
        "rotation_force_min": lambda env: (lambda p: p["m"] * p["e"] * dtar.rotation_omega_min(p) ** 2)(
            dtar.resolve_params(params(env))),
        "jamming_omega_min": lambda env: dtar.jamming_omega_min(params(env)),
        "jamming_force_min": f_jam,
        "p_x": lambda env: vertex_p(env)[0],
        "p_y": lambda env: vertex_p(env)[1],
        "b_x": lambda env: pose(env)["G"][0],
        "b_y": b_y,
        "climb_rate": lambda env: dtar.climb_rate(params(env)),
    }
    if name not in table:
        raise AuditError(f"unknown DTAR function '{name}' (known: {', '.join(sorted(table))})")
    fn = table[name]
    fn.quantity_name = name
    return fn


def _dtar_admissible(env):
    """Whether the parameters of a sample point give a valid DTAR gait (its conditions hold only there)."""
    from climb.modelgen import dtar
    p = {k: float(env[k]) for k in ("w", "h", "d_wall", "mu", "m", "e", "M", "l_e", "omega", "g")}
    try:
        ok, _ = dtar.gait_validity(p)
    except ValueError:
        return False
    return bool(ok)


N_POINTS = 50   # random points of a numeric comparison
_VEL = re.compile(r".*_dot(_hat)?$")    # velocity names
_ACC = re.compile(r".*_ddot(_hat)?$")   # acceleration names


def _seed(key):
    """The RNG seed of an item's points: from its reference, so every run draws the same."""
    return zlib.crc32(key.encode("utf-8")) & 0x7FFFFFFF


def sample_points(symbols, ctx, rng, n=N_POINTS, admissible=None):
    """n admissible random values per symbol (dict name -> array), deterministic."""
    names = sorted({s.name for s in symbols} | (set(ctx.params) if admissible else set()))
    rows = []
    tries = 0
    while len(rows) < n and tries < 50 * n:
        tries += 1
        env = {k: _sample_one(k, ctx, rng, near=admissible is not None) for k in names}
        if admissible is not None and not admissible(env):
            continue
        rows.append(env)
    return {k: np.array([r[k] for r in rows], dtype=float) for k in names}


def _sample_one(name, ctx, rng, near=False):
    if name in ctx.params:
        d = ctx.params[name].default
        if near:
            return d * rng.uniform(0.97, 1.03)
        unit = ctx.params[name].unit
        if unit == "rad":
            return rng.uniform(0.2, 1.4)
        if d > 0:
            return d * rng.uniform(0.5, 1.5)
        return rng.uniform(0.1, 1.0)
    if name in ("tau", "t"):
        return rng.uniform(0.0, 2 * math.pi)
    if _ACC.match(name) or _VEL.match(name):
        return rng.uniform(-2.0, 2.0)
    if name.startswith("lambda"):
        return rng.uniform(-2.0, 2.0)
    base = name[:-4] if name.endswith("_hat") else name
    if base in ("theta", "phi", "psi"):
        return rng.uniform(-1.5, 1.5) if base != "psi" else rng.uniform(0.2, 1.4)
    if base == "zeta":
        return rng.uniform(0.5, 1.2) * (1.0 if name.endswith("_hat") else _default(ctx, "l0", 1.0))
    return rng.uniform(0.3, 1.7)


def _default(ctx, name, fallback):
    return ctx.params[name].default if name in ctx.params else fallback
