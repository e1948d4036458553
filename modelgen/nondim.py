"""Nondimensionalisation (thesis Appendix A): groups, scales and scaled equations.

With characteristic length L*, time T* and mass m* from the spec, a coordinate q
of unit length^k is scaled as q = L*^k q_hat, time as t = T* t_hat, and each row of
M qdd + h = -A^T lambda is divided by the generalized-force scale of its
coordinate, m* L*^2 / (T*^2 q_scale). Every dimensional parameter is then written
through the groups (each group 'solves' one parameter); what is left must depend
on the groups alone, which checks that the groups are complete.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .mechanics import S, PhaseModel
from .spec import Spec
from . import units as U


class NondimError(ValueError):
    """A spec whose parameters do not admit the declared nondimensional groups."""


@dataclass
class Nondim:
    groups: list                 # Group objects
    group_symbols: list
    base_params: list            # parameters no group solves for
    solution: dict               # parameter symbol -> expr of groups and base parameters
    scales: dict                 # length/time/mass -> expr of parameters
    count: int                   # Buckingham pi count
    rank: int


def analyse(spec: Spec) -> Nondim:
    dims = [p.dim for p in spec.parameters]
    count = U.buckingham_count(dims)
    rank = len(dims) - count
    gsyms = [S(g.name + "__group") for g in spec.groups]
    solves = [S(g.solves) for g in spec.groups]
    eqs = [sp.Eq(gs, g.expr) for gs, g in zip(gsyms, spec.groups)]
    sol = sp.solve(eqs, solves, dict=True) if eqs else [{}]
    if len(sol) != 1:
        raise NondimError(f"{spec.path.name}: groups: cannot solve the groups uniquely for {', '.join(map(str, solves))}")
    solution = {k: sp.simplify(v) for k, v in sol[0].items()}
    base = [S(p.name) for p in spec.parameters if S(p.name) not in solves]
    if len(base) != rank:
        raise NondimError(f"{spec.path.name}: groups: {len(base)} parameters are left unsolved, expected {rank}")
    return Nondim(spec.groups, gsyms, base, solution, dict(spec.scales), count, rank)


def coordinate_scale(dim, scales):
    """Scale of a quantity of dimension (M, L, T) from the characteristic scales."""
    m, l, t = dim
    return scales["mass"] ** sp.Rational(m.numerator, m.denominator) \
        * scales["length"] ** sp.Rational(l.numerator, l.denominator) \
        * scales["time"] ** sp.Rational(t.numerator, t.denominator)


def to_groups(expr, nd: Nondim, spec: Spec, what: str):
    """Rewrite a dimensionless expression of parameters in terms of the groups."""
    e = sp.sympify(expr, strict=True).xreplace(nd.solution)
    # scales are positive quantities: sqrt(l0/g)*sqrt(g/l0) = 1
    e = sp.powsimp(sp.powdenest(sp.expand(e), force=True), force=True)
    e = sp.expand(sp.cancel(sp.expand(e)))
    e = e.xreplace({gs: S(g.name) for gs, g in zip(nd.group_symbols, nd.groups)})
    left = {s for s in e.free_symbols if s in set(nd.base_params)}
    if left:
        e = sp.simplify(e)
        left = {s for s in e.free_symbols if s in set(nd.base_params)}
    if left:
        raise NondimError(f"{spec.path.name}: groups: the nondimensional {what} still depends on "
                          f"{', '.join(sorted(map(str, left)))}")
    return e


@dataclass
class NondimPhase:
    M: sp.Matrix
    h: sp.Matrix
    contacts: list               # ('pin' | 'slide', A_hat, bias_hat, normal, sliding, mu), ('leg', lambda_hat, None) or ('leg_system', A_hat, b_hat)
    clock_rate: sp.Expr | None
    state_scale: list            # x = scale * x_hat
    subs: dict                   # dimensional state symbol -> scale * hat symbol
    hat_state: list
    anchor_rates: sp.Matrix | None = None   # d anchor_hat / d t_hat (a sliding massless foot)


def phase_equations(spec: Spec, ph: PhaseModel, nd: Nondim) -> NondimPhase:
    if ph.anchor_rates is not None:     # a sliding massless foot (modelgen.massless_slip)
        from .massless_slip import nondim_slip_phase
        return nondim_slip_phase(spec, ph, nd)
    sc = nd.scales
    dims = {c.name: c.dim for c in spec.coordinates}
    for p in spec.phases[ph.name].coordinates + spec.phases[ph.name].anchors:
        dims[p.name] = p.dim
    qs = [coordinate_scale(dims[q.name], sc) for q in ph.q]
    subs = {}
    hat = []
    scale = []
    for q, s in zip(ph.q, qs):
        subs[q] = s * S(q.name + "_hat")
    for qd, s in zip(ph.qd, qs):
        subs[qd] = s / sc["time"] * S(qd.name + "_hat")
    for a in ph.anchors:
        subs[a] = coordinate_scale(dims[a.name], sc) * S(a.name + "_hat")
    for name in ph.state:
        sym = S(name)
        if sym in subs:
            hat.append(S(name + "_hat"))
            scale.append(subs[sym] / S(name + "_hat"))
        else:  # the clock is already dimensionless
            hat.append(sym)
            scale.append(sp.Integer(1))
    # prescribed motion in terms of the clock
    presc = dict(ph.prescribed_subs)
    energy_scale = sc["mass"] * sc["length"] ** 2 / sc["time"] ** 2
    Sq = sp.diag(*qs)

    def dimless(e):
        return e.xreplace(presc).xreplace(subs)

    # row i is divided by energy_scale / q_scale_i; qdd_j = q_scale_j / T*^2 * qhat_j''
    M_hat = (Sq.T * ph.M.xreplace(presc) * Sq / (sc["mass"] * sc["length"] ** 2)).applyfunc(dimless)
    h_hat = sp.Matrix([dimless(ph.h[i].xreplace(presc)) * qs[i] / energy_scale for i in range(ph.n)])
    M_hat = M_hat.applyfunc(lambda e: to_groups(e, nd, spec, f"mass matrix of phase {ph.name}"))
    h_hat = h_hat.applyfunc(lambda e: to_groups(e, nd, spec, f"bias vector of phase {ph.name}"))
    contacts = []
    force_scale = sc["mass"] * sc["length"] / sc["time"] ** 2
    for cm in ph.contacts:
        if cm.kind in ("pin", "slide"):
            A_hat = (cm.A.xreplace(presc) * Sq / sc["length"]).applyfunc(
                lambda e: to_groups(dimless(e), nd, spec, f"contact Jacobian {cm.name}"))
            b_hat = (cm.bias.xreplace(presc) * sc["time"] ** 2 / sc["length"]).applyfunc(
                lambda e: to_groups(dimless(e), nd, spec, f"contact bias {cm.name}"))
            normal = tuple(v if isinstance(v, float) else to_groups(dimless(sp.sympify(v, strict=True)), nd, spec,
                                                                  f"contact normal {cm.name}") for v in cm.normal)
            mu = to_groups(dimless(cm.friction), nd, spec, f"friction of {cm.name}") if cm.sliding else None
            contacts.append((cm.kind, A_hat, b_hat, normal, cm.sliding, mu))
        elif cm.leg_system is None:
            lam = (cm.leg_lambda.xreplace(presc) / force_scale).applyfunc(
                lambda e: to_groups(dimless(e), nd, spec, f"leg force {cm.name}"))
            contacts.append(("leg", lam, None))
        else:
            # J^T lambda = -Q with lambda = force_scale lambda_hat: row i (coordinate q_i) divided
            # by the generalized-force scale of q_i, energy_scale / q_scale_i
            ls = cm.leg_system
            rows_A = sp.Matrix(ls.A.rows, ls.A.cols, lambda i, j: ls.A[i, j] * qs[i] * force_scale / energy_scale)
            rows_b = sp.Matrix(ls.b.rows, 1, lambda i, _j: ls.b[i] * qs[i] / energy_scale)
            A_hat = rows_A.xreplace(presc).applyfunc(lambda e: to_groups(dimless(e), nd, spec, f"leg Jacobian {cm.name}"))
            b_hat = rows_b.xreplace(presc).applyfunc(lambda e: to_groups(dimless(e), nd, spec, f"leg force {cm.name}"))
            contacts.append(("leg_system", A_hat, b_hat))
    rate = None
    if ph.clock is not None:
        rate = to_groups(ph.clock_rate * sc["time"], nd, spec, "clock rate")
    scale_p = [sp.sympify(s, strict=True) for s in scale]
    anchor_rates = None
    if ph.anchor_rates is not None:
        anchor_rates = sp.Matrix([to_groups(dimless(e) * sc["time"] / coordinate_scale(dims[a.name], sc), nd, spec,
                                            f"anchor rate {a.name}") for e, a in zip(ph.anchor_rates, ph.anchors)])
    return NondimPhase(M_hat, h_hat, contacts, rate, scale_p, subs, hat, anchor_rates)
