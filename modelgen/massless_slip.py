"""Coulomb friction at a massless leg's foot: derived slip modes (issue 16; thesis Ch 5, Sec 7.1.1).

The leg has no mass, so the wall's force on the foot equals the leg's force F on the body
(lambda = -F: the stance's leg_lambda = -J^-T Q_leg, modelgen.mechanics). While the foot slides
along the wall's tangent t with speed v_f the leg's rates are relative to the moving foot,
  qd_rel = J^-1 (v_b - v_f t),
and F (springs and dampers of the leg) is affine in them, so Coulomb's law on the cone's edge,
lambda_t = -s mu lambda_n, is LINEAR in v_f: v_f is an explicit function of the body's state and
the foot's position. A slip mode is therefore the phase with state (x, y, x_dot, y_dot, x_foot,
y_foot): m r_b'' = F + m g for the body, y_foot' = v_f for the foot (first order: the foot has no
mass). It exists only where a damper acts on the foot's motion: with a = lambda_t / mu + s lambda_n,
the slip compliance W_s = -da/dv_f must be > 0 (then s v_f > 0 exactly when the sticking force lies
beyond the cone's edge on side s); without dampers W_s = 0, the force's direction is fixed by the
geometry and no slip is consistent: the run ends with `no_consistent_contact_mode`.

Modes and transitions (phase names as modelgen.friction's, `<phase>_slip_pos` / `_neg`):
- stick -> slip s where s lambda_t / mu + lambda_n rises through 0 (also at the phase's first
  instant) and W_s > 0; where W_s <= 0 the outcome no_consistent_contact_mode;
- slip s -> stick where v_f crosses 0 and the wall pushes (the force is then on the cone's edge and
  moves inside it: W_s > 0), else the reversed slip if consistent, else the outcome;
- slip -> free where lambda_n rises through 0 (the wall never pulls, in every lift-off reading),
  and the spec's other stance guards (its lift-off readings, outcomes) in every slip mode.
Every switch is a coordinate change: the body keeps its position and velocity, the foot its place.
mu = inf disables every slip guard (1/mu = 0 is an enabling condition).
"""
from __future__ import annotations

import sympy as sp

from .spec import Guard, Phase, Reset, SpecError

SIDES = {1: "pos", -1: "neg"}
LEAVE_FIRST = "leave_first"
INCONSISTENT = "no_consistent_contact_mode"
# a stick mode entered with its force on the cone's edge (a slip that has just stopped) must not
# slide again on the rounding of that force: its slip guards fire at the phase's first instant
# only where the force lies beyond the edge now or ENTRY_HORIZON time scales later (linearly)
ENTRY_HORIZON = 1e-9


def S(name):
    return sp.Symbol(name, real=True)


def slip_phase_name(phase, side):
    return f"{phase}_slip_{SIDES[side]}"


def leg_friction_phases(spec):
    """{phase: contact} of the spec phases with a massless-leg contact that has friction."""
    out = {}
    for ph, phase in spec.phases.items():
        if phase.mode_of is not None:
            continue
        names = [c for c in phase.contacts if spec.contacts[c].kind == "massless_leg"
                 and spec.contacts[c].friction is not None]
        if len(names) > 1:
            raise SpecError(f"{spec.path.name}: phases.{ph}: at most one massless-leg contact with friction per phase")
        if names:
            out[ph] = names[0]
    return out


class LegSlip:
    """The foot's slip of contact c in spec phase ph, as sympy expressions (module doc)."""

    def __init__(self, spec, ph, c):
        from .mechanics import derive_phase   # mechanics calls back into this module
        self.spec, self.ph, self.c = spec, ph, c
        contact = spec.contacts[c]
        if spec.prescribed or spec.clock:
            raise SpecError(f"{spec.path.name}: contacts.{c}: a massless leg with friction needs a model "
                            "without prescribed joints or clock")
        self.stance = st = derive_phase(spec, ph)
        leg = next(k for k in st.contacts if k.name == c)
        if leg.leg_system is not None:
            raise SpecError(f"{spec.path.name}: contacts.{c}: the leg force has no closed form; friction "
                            "needs one")
        foot = [S(str(e)) for e in contact.point]
        if [str(e) for e in contact.point] != [a.name for a in st.anchors] or len(st.q) != 2:
            raise SpecError(f"{spec.path.name}: contacts.{c}: with friction the foot's point must be the "
                            f"phase's anchors ({', '.join(a.name for a in st.anchors)}) and the phase must have "
                            "two coordinates")
        r, a = st.q
        base = [S(k.name) for k in spec.coordinates]
        emb = [st.base[k.name] for k in spec.coordinates]
        if len(base) != 2 or sp.simplify(emb[0] - foot[0] - r * sp.cos(a)) != 0 or \
                sp.simplify(emb[1] - foot[1] - r * sp.sin(a)) != 0:
            raise SpecError(f"{spec.path.name}: phases.{ph}: with friction at {c} the embedding must be polar "
                            "about the foot: x = x_foot + r cos(a), y = y_foot + r sin(a)")
        self.mu = contact.friction
        self.inv_mu = 1 / self.mu
        # a float normal (1.0, 0.0) as the exact numbers it stands for: shorter expressions
        nx, ny = (sp.nsimplify(v) if isinstance(v, float) else sp.sympify(v, strict=True) for v in contact.normal)
        self.n, self.t = sp.Matrix([nx, ny]), sp.Matrix([-ny, nx])
        self.v_f = S(f"v_{c}_t")
        J = sp.Matrix(emb).jacobian(st.q)
        Jinv = sp.simplify(J.inv())
        self.lam_stick = leg.leg_lambda
        # stance coordinates: the stance's rates are the foot-fixed ones; relative to a moving foot
        rel = Jinv * self.t * self.v_f
        self.lam_st = leg.leg_lambda.xreplace({q: q - dq for q, dq in zip(st.qd, rel)})
        # body coordinates of the slip mode
        dx, dy = base[0] - foot[0], base[1] - foot[1]
        self.r_of_body = sp.sqrt(dx ** 2 + dy ** 2)
        self.a_of_body = sp.atan2(dy, dx)
        self.base, self.base_dot = base, [S(b.name + "_dot") for b in base]
        self.polar = {sp.cos(a): dx / self.r_of_body, sp.sin(a): dy / self.r_of_body}
        self.polar_rest = {a: self.a_of_body, r: self.r_of_body}
        qd_body = Jinv * (sp.Matrix(self.base_dot) - self.t * self.v_f)
        self.qd_rel = {q: e for q, e in zip(st.qd, qd_body)}
        self.lam_slip = self.to_body(leg.leg_lambda.xreplace(self.qd_rel))

    def to_body(self, e):
        """A stance expression (its coordinates, rates relative to the foot) in the slip mode's state,
        v_f still a symbol."""
        e = sp.sympify(e, strict=True).xreplace(self.qd_rel) if not isinstance(e, sp.MatrixBase) else \
            e.xreplace(self.qd_rel)
        return e.xreplace(self.polar).xreplace(self.polar_rest)

    def margin(self, lam, s):
        """a = lambda_t / mu + s lambda_n: zero on the cone's edge of side s."""
        return self.inv_mu * self.t.dot(lam) + s * self.n.dot(lam)

    def compliance_stance(self, s):
        """W_s = -da/dv_f in the stance's state (> 0: slip along s consistent)."""
        return -sp.diff(self.margin(self.lam_st, s), self.v_f)

    def slip(self, s):
        """(v_f, lambda, W_s) of slip mode s in the slip mode's state."""
        a = self.margin(self.lam_slip, s)
        a1 = sp.diff(a, self.v_f)
        if sp.simplify(sp.diff(a1, self.v_f)) != 0:
            raise SpecError(f"{self.spec.path.name}: contacts.{self.c}: the leg force is not affine in its rates")
        v = -a.xreplace({self.v_f: 0}) / a1
        return v, self.lam_slip.xreplace({self.v_f: v}), -a1

    def in_slip(self, e, s):
        """A stance expression evaluated in slip mode s (the rates relative to the sliding foot)."""
        return self.to_body(e).xreplace({self.v_f: self.slip(s)[0]})


def leg_slip(spec, ph, c):
    cache = spec.__dict__.setdefault("_leg_slip", {})
    if (ph, c) not in cache:
        cache[(ph, c)] = LegSlip(spec, ph, c)
    return cache[(ph, c)]


def is_massless_slip(spec, phase):
    return phase.mode_of is not None and any(spec.contacts[c].kind == "massless_leg" for c in phase.sliding)


def release_guards(spec, ph, c):
    return [gd for gd in spec.guards.values() if gd.phase == ph and gd.outcome is None
            and c not in spec.phases[gd.next].contacts]


def expand_massless_slip(spec):
    """The spec with the derived slip modes of its massless legs with friction (module doc)."""
    legs = leg_friction_phases(spec)
    for ph, c in legs.items():
        ls = leg_slip(spec, ph, c)
        st = ls.stance
        lam_n, lam_t = S(f"lambda_{c}_n"), S(f"lambda_{c}_t")
        releases = release_guards(spec, ph, c)
        if not releases:
            raise SpecError(f"{spec.path.name}: phases.{ph}: a contact with friction needs a guard that leaves it")
        spec.resets.setdefault("identity", Reset("identity", "identity"))
        stop_reset = f"{c}_slip_stops"
        anchors = {a.name: a for a in st.anchors}
        spec.resets[stop_reset] = Reset(stop_reset, "coordinate_change", to_phase=ph, set={
            st.q[0].name: ls.r_of_body, st.q[1].name: ls.a_of_body, **anchors})
        scale = spec.phases[ph].time_scale if spec.phases[ph].time_scale is not None else spec.scales["time"]
        new_guards = {}
        for s in (1, -1):
            name = slip_phase_name(ph, s)
            base = spec.phases[ph]
            spec.phases[name] = Phase(
                name, [c], [k for k in spec.coordinates], list(base.anchors), {},
                f"{ph}, foot {c} sliding along {'+' if s > 0 else '-'}t (Coulomb, mu = {ls.mu}): body coordinates, "
                "the foot's height first order", base.timeout_outcome, base.max_duration, base.time_scale,
                {c: s}, ph)
            begin_reset = f"{c}_slip_{SIDES[s]}_begins"
            spec.resets[begin_reset] = Reset(begin_reset, "coordinate_change", to_phase=name, set=dict(anchors))
            # stick -> slip s: the sticking force reaches the cone's edge on side s
            g = s * ls.inv_mu * ls.t.dot(ls.lam_stick) + ls.n.dot(ls.lam_stick)
            rate = sum(sp.diff(g, q) * qd for q, qd in zip(st.q, st.qd)) + \
                sum(sp.diff(g, qd) * qdd for qd, qdd in zip(st.qd, st.qdd))
            entry = g + ENTRY_HORIZON * scale * rate
            edge = s * ls.inv_mu * lam_t + lam_n
            W = ls.compliance_stance(s)
            new_guards[f"{name}_begins"] = Guard(
                f"{name}_begins", ph, edge, 1, name, begin_reset, None,
                f"the force of {c} reaches the friction cone's edge: the foot slides along {'+' if s > 0 else '-'}t",
                "fire", [ls.inv_mu, W, entry])
            new_guards[f"{name}_inconsistent"] = Guard(
                f"{name}_inconsistent", ph, edge, 1, None, None, INCONSISTENT,
                f"the force of {c} reaches the friction cone's edge where no slip is consistent (slip compliance "
                "-d(lambda_t/mu + s lambda_n)/dv_f <= 0: no damper acts on the foot's motion)",
                "fire", [ls.inv_mu, 1 - sp.sign(W), entry])
            # the spec's guards of the stance act in the slip mode too, in its state; the wall never
            # pulls a sliding foot: the release at lambda_n = 0 holds in every lift-off reading
            unloaded = False
            for gname, gd in list(spec.guards.items()):
                if gd.phase != ph:
                    continue
                g2 = Guard(f"{gname}_{name}", name, ls.in_slip(gd.expr, s), gd.direction, gd.next, gd.reset,
                           gd.outcome, gd.description, gd.at_entry, [ls.in_slip(e, s) for e in gd.enabled],
                           gd.family or gname)
                if gd.next == ph:
                    g2.next = name
                if gd in releases and gd.expr == lam_n and gd.direction == 1:
                    g2.enabled, unloaded = [], True
                new_guards[g2.name] = g2
            if not unloaded:
                rel = releases[0]
                new_guards[f"{name}_unloaded"] = Guard(
                    f"{name}_unloaded", name, lam_n, 1, rel.next, rel.reset, None,
                    f"the wall stops pushing the sliding foot {c}", None, [], rel.family or rel.name)
            # slip s stops (v_f back to zero): stick, reverse, or no consistent mode
            v, _lam, W_slip = ls.slip(s)
            v_rev, lam_rev, _W = ls.slip(-s)
            sticks = [-lam_n, W_slip]
            reverse = [-ls.n.dot(lam_rev), -s * v_rev, -sp.Min(*sticks)]
            new_guards[f"{name}_sticks"] = Guard(
                f"{name}_sticks", name, v, -s, ph, stop_reset, None,
                f"contact {c} stops sliding and the wall pushes it: it sticks", LEAVE_FIRST, sticks)
            new_guards[f"{name}_reverses"] = Guard(
                f"{name}_reverses", name, v, -s, slip_phase_name(ph, -s), "identity", None,
                f"contact {c} stops sliding where sticking is not consistent: the slip reverses", LEAVE_FIRST,
                reverse)
            new_guards[f"{name}_stops_inconsistently"] = Guard(
                f"{name}_stops_inconsistently", name, v, -s, None, None, INCONSISTENT,
                f"contact {c} stops sliding where neither sticking nor the reversed slip is consistent",
                LEAVE_FIRST, [-sp.Min(*sticks), -sp.Min(*reverse[:2])])
        spec.guards.update(new_guards)
    return spec


def derive_slip_phase(spec, phname):
    """The PhaseModel of a slip mode of a massless leg: body coordinates, the foot's anchor rate v_f."""
    from .mechanics import ContactModel, PhaseModel
    phase = spec.phases[phname]
    (c, s), = phase.sliding.items()
    ls = leg_slip(spec, phase.mode_of, c)
    q = list(ls.base)
    qd = list(ls.base_dot)
    qdd = [S(k.name + "_ddot") for k in spec.coordinates]
    anchors = list(ls.stance.anchors)
    v, lam, _W = ls.slip(s)
    g = spec.gravity if spec.gravity is not None else sp.Integer(0)
    M = sp.zeros(2, 2)
    V_grav = sp.Integer(0)
    bodies = []
    for b in spec.bodies:
        r = sp.Matrix([sp.sympify(e, strict=True) for e in b.com])
        ang = sp.sympify(b.angle, strict=True)
        Jr, Jw = r.jacobian(q), sp.Matrix([ang]).jacobian(q)
        M += b.mass * Jr.T * Jr + b.inertia * Jw.T * Jw
        V_grav += b.mass * g * r[1]
        bodies.append({"name": b.name, "mass": b.mass, "inertia": b.inertia, "r": r, "v": Jr * sp.Matrix(qd),
                       "angle": ang, "omega": (Jw * sp.Matrix(qd))[0]})
    qdv = sp.Matrix(qd)
    T = sp.expand((qdv.T * M * qdv)[0] / 2)
    Q = -lam      # the leg's force on the body (lambda = -F)
    h = ((M * qdv).jacobian(q) * qdv - sp.Matrix([sp.diff(T, a) for a in q])
         + sp.Matrix([sp.diff(V_grav, a) for a in q]) - Q)
    V = ls.to_body(ls.stance.V)
    cm = ContactModel(c, "massless_leg", spec.contacts[c].normal, leg_lambda=lam, sliding=s,
                      friction=spec.contacts[c].friction)
    pm = PhaseModel(name=phname, q=q, qd=qd, qdd=qdd, anchors=anchors, clock=None, clock_rate=None,
                    state=[a.name for a in q] + [a.name for a in qd] + [a.name for a in anchors],
                    base={a.name: a for a in q}, base_dot={a.name: b for a, b in zip(q, qd)},
                    M=M, h=h, Q=Q, contacts=[cm], torque={}, T=T, V=V, bodies=bodies, lagrangian_full=T - V)
    # the foot moves along t at v_f: the anchors that are its point
    pm.anchor_rates = sp.Matrix([ls.t[i] * v for i in range(len(anchors))])
    return pm


def nondim_slip_phase(spec, ph, nd):
    """The nondimensional equations of a slip mode (modelgen.nondim.NondimPhase). Its expressions are
    rational in a square root of the state, which nondim.to_groups' expand-and-cancel cannot afford;
    they are dimensionally consistent, so with every base parameter 1 (all scales 1) each quantity
    is its own nondimensional value, and the other parameters are their groups."""
    from .nondim import NondimPhase, coordinate_scale
    sc = nd.scales
    groups = {gs: S(g.name) for gs, g in zip(nd.group_symbols, nd.groups)}
    unit = {b: sp.Integer(1) for b in nd.base_params}
    params = dict(unit)
    params.update({p: e.xreplace(groups).xreplace(unit) for p, e in nd.solution.items()})
    dims = {c.name: c.dim for c in spec.coordinates}
    for a in spec.phases[ph.name].anchors:
        dims[a.name] = a.dim
    scales = {q.name: coordinate_scale(dims[q.name], sc) for q in ph.q + ph.anchors}
    scales.update({qd.name: scales[q.name] / sc["time"] for q, qd in zip(ph.q, ph.qd)})
    subs = {S(n): scales[n] * S(n + "_hat") for n in ph.state}
    hat = {S(n): S(n + "_hat") for n in ph.state}

    def nd_of(e):
        return sp.sympify(e, strict=True).xreplace(params).xreplace(hat)
    lam = ph.contacts[0].leg_lambda.applyfunc(nd_of)
    return NondimPhase(ph.M.applyfunc(nd_of), ph.h.applyfunc(nd_of), [("leg", lam, None)], None,
                       [scales[n] for n in ph.state], subs, [hat[S(n)] for n in ph.state],
                       ph.anchor_rates.applyfunc(nd_of))
