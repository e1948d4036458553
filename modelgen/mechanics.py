"""Lagrangian mechanics of a spec, phase by phase (thesis Sec 2.1, App B).

For each phase the generalized coordinates q are the phase's own; prescribed
joints (the DSAC motor) are treated as coordinates of the full Lagrangian so that
the motor torque is the prescribed rows of the same equations (the inverse
dynamics of Eq 3.18-3.21). The result is plain sympy data that emitters consume.

Sign convention (thesis Eq 2.5): M qdd + h = Q - A^T lambda, so the force the
wall exerts on the robot is -lambda.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp
from sympy.simplify.fu import TR10, TR10i

from . import impact_law
from .linsolve import LinearSystem, closed_form_affordable, placeholders
from .spec import Spec


def S(name):
    return sp.Symbol(name, real=True)


def trig_simplify(expr):
    """sin^2 + cos^2 = 1 and the angle-sum identities, fast enough for every entry.

    sympy's trigsimp gives the same forms here but costs seconds per entry.
    """
    e = sp.expand(TR10(sp.expand(expr)))
    for f in sorted(e.atoms(sp.cos), key=sp.default_sort_key):
        u = f.args[0]
        e = e.subs(sp.cos(u) ** 2, 1 - sp.sin(u) ** 2)
    return TR10i(sp.expand(e))


@dataclass
class ContactModel:
    name: str
    kind: str
    normal: tuple
    point: sp.Matrix | None = None     # 2-vector in phase coordinates
    A: sp.Matrix | None = None         # d point / d q            (2 x n)
    A_presc: sp.Matrix | None = None   # d point / d prescribed   (2 x k)
    bias: sp.Matrix | None = None      # contact acceleration not due to qdd ("Adot qdot")
    leg_lambda: sp.Matrix | None = None  # massless leg: lambda = -(force of the leg on the body)
    leg_system: LinearSystem | None = None  # ... or J^T lambda = -Q_leg, solved at run time (over the budget)
    # kind "slide" (a derived slip mode, modelgen.friction): the normal constraint only, the tangential
    # force lambda_t = -sliding * friction * lambda_n on the cone's edge against the sliding
    sliding: int = 0
    friction: sp.Expr | None = None
    vel: sp.Matrix | None = None       # velocity of the contact point (its tangential part: v_<c>_t)


@dataclass
class PhaseModel:
    name: str
    q: list
    qd: list
    qdd: list
    anchors: list
    clock: sp.Symbol | None
    clock_rate: sp.Expr | None
    state: list                        # names, in order
    base: dict                         # base coordinate name -> expr of phase coords/anchors
    base_dot: dict
    M: sp.Matrix
    h: sp.Matrix
    Q: sp.Matrix                       # generalized applied forces (dampers, forces), already in h with minus sign
    contacts: list
    torque: dict                       # prescribed joint -> expr (uses qdd symbols and lambda symbols)
    T: sp.Expr
    V: sp.Expr
    bodies: list                       # dicts: name, mass, inertia, r, v, angle, omega
    lagrangian_full: sp.Expr = None
    prescribed_subs: dict = field(default_factory=dict)
    # rates of the anchors (None: constant); a sliding massless foot moves (modelgen.massless_slip)
    anchor_rates: sp.Matrix | None = None

    @property
    def n(self):
        return len(self.q)

    def state_symbols(self):
        return [S(n) for n in self.state]


def prescribed_motion(spec: Spec):
    """name -> (phi, phi_dot, phi_ddot) as functions of the clock."""
    out = {}
    if not spec.prescribed:
        return out
    tau = S(spec.clock["name"])
    rate = spec.clock["rate"]
    for name, (expr, _u, _d) in spec.prescribed.items():
        d1 = sp.diff(expr, tau) * rate
        d2 = sp.diff(d1, tau) * rate
        out[name] = (expr, d1, d2)
    return out


def derive_phase(spec: Spec, phname: str) -> PhaseModel:
    ph = spec.phases[phname]
    from .massless_slip import derive_slip_phase, is_massless_slip
    if is_massless_slip(spec, ph):
        return derive_slip_phase(spec, phname)
    q = [S(c.name) for c in ph.coordinates]
    qd = [S(c.name + "_dot") for c in ph.coordinates]
    qdd = [S(c.name + "_ddot") for c in ph.coordinates]
    anchors = [S(a.name) for a in ph.anchors]
    presc = list(spec.prescribed)
    pq = [S(n) for n in presc]
    pqd = [S(n + "_dot") for n in presc]
    qa, qda = q + pq, qd + pqd

    if ph.embedding:
        base = {c.name: ph.embedding[c.name] for c in spec.coordinates}
    else:
        base = {c.name: S(c.name) for c in spec.coordinates}
    base_dot = {k: sum(sp.diff(v, a) * b for a, b in zip(qa, qda)) for k, v in base.items()}
    to_phase = {S(k): v for k, v in base.items()}
    to_phase.update({S(k + "_dot"): v for k, v in base_dot.items()})

    def inphase(expr):
        return sp.sympify(expr, strict=True).xreplace(to_phase)

    def rate(expr):
        e = inphase(expr)
        return sum(sp.diff(e, a) * b for a, b in zip(qa, qda))

    g = spec.gravity if spec.gravity is not None else sp.Integer(0)
    V = sp.Integer(0)
    bodies = []
    na = len(qa)
    Ma = sp.zeros(na, na)
    for b in spec.bodies:
        r = sp.Matrix([inphase(c) for c in b.com])
        ang = inphase(b.angle)
        Jr = r.jacobian(qa)
        Jw = sp.Matrix([ang]).jacobian(qa)
        for i in range(na):
            for j in range(i, na):
                Ma[i, j] += b.mass * Jr[:, i].dot(Jr[:, j]) + b.inertia * Jw[i] * Jw[j]
        V += b.mass * g * r[1]
        bodies.append({"name": b.name, "mass": b.mass, "inertia": b.inertia, "r": r,
                       "v": Jr * sp.Matrix(qda), "angle": ang, "omega": (Jw * sp.Matrix(qda))[0]})
    for i in range(na):
        for j in range(i, na):
            Ma[i, j] = Ma[j, i] = trig_simplify(Ma[i, j])
    V_springs = sp.Integer(0)
    for s in spec.springs:
        if phname in s["phases"]:
            V_springs += sp.Rational(1, 2) * s["stiffness"] * (inphase(s["length"]) - s["rest"]) ** 2
    V = trig_simplify(V + V_springs)
    D = sp.Integer(0)
    for d in spec.dampers:
        if phname in d["phases"]:
            if d.get("velocity") is not None:
                v = inphase(d["velocity"])
                # a drag: the velocity must be linear in the rates (D quadratic, Q = -c v dv/dqdot)
                if any(sp.simplify(sp.diff(v, a, b)) != 0 for a in qda for b in qda):
                    raise ValueError(f"{spec.path.name}: dampers.{d['name']}: velocity must be linear in the rates")
                if all(sp.diff(v, b) == 0 for b in qda):
                    raise ValueError(f"{spec.path.name}: dampers.{d['name']}: velocity has no rate in phase {phname}")
                D += sp.Rational(1, 2) * d["coefficient"] * v ** 2
            else:
                D += sp.Rational(1, 2) * d["coefficient"] * rate(d["rate_of"]) ** 2
    Qa = sp.zeros(len(qa), 1)
    for i, a in enumerate(qda):
        Qa[i] = sp.expand(-sp.diff(D, a))
    for f in spec.forces:
        if phname in f["phases"]:
            for cname, ex in f["generalized"].items():
                if S(cname) not in qa:
                    raise ValueError(f"{spec.path.name}: forces.{f['name']}: '{cname}' is not a coordinate of phase {phname}")
                Qa[qa.index(S(cname))] += inphase(ex)

    qdv = sp.Matrix(qda)
    T = sp.expand((qdv.T * Ma * qdv)[0] / 2)
    # Lagrange's equations: d/dt(M qd) - dT/dq + dV/dq = Q  ->  h = (d(M qd)/dq) qd - dT/dq + dV/dq - Q
    ha = ((Ma * qdv).jacobian(qa) * qdv - sp.Matrix([sp.diff(T, a) for a in qa])
          + sp.Matrix([sp.diff(V, a) for a in qa]) - Qa).applyfunc(sp.expand)

    n = len(q)
    motion = prescribed_motion(spec)
    motion_subs = {}
    for name, (e0, e1, e2) in motion.items():
        motion_subs[S(name)] = e0
        motion_subs[S(name + "_dot")] = e1
        motion_subs[S(name + "_ddot")] = e2
    # the equations keep phi, phi_dot, phi_ddot as symbols (as App B prints them);
    # emitters substitute the prescribed motion
    pacc = sp.Matrix([S(nm + "_ddot") for nm in presc]) if presc else sp.zeros(0, 1)

    def simp(e):
        return sp.expand(e)

    M = Ma[:n, :n]
    h = (Ma[:n, n:] * pacc + ha[:n, :]).applyfunc(simp) if presc else ha[:n, :].applyfunc(simp)
    Q = Qa[:n, :].applyfunc(sp.expand)

    contacts = []
    lam_syms = {}
    for cname in ph.contacts:
        c = spec.contacts[cname]
        cm = ContactModel(cname, "slide" if cname in ph.sliding else c.kind, c.normal,
                          sliding=ph.sliding.get(cname, 0), friction=c.friction)
        lam_syms[cname] = sp.Matrix([S(f"lambda_{cname}_x"), S(f"lambda_{cname}_y")])
        if c.kind == "pin":
            P = sp.Matrix([inphase(e) for e in c.point])
            A = P.jacobian(q)
            Ap = P.jacobian(pq) if pq else sp.zeros(2, 0)
            # contact acceleration = A qdd + bias; bias = Adot qdot + Ap phidd + Apdot phid
            vel = A * sp.Matrix(qd) + (Ap * sp.Matrix(pqd) if pq else sp.zeros(2, 1))
            bias = vel.jacobian(qa) * sp.Matrix(qda) + (Ap * pacc if pq else sp.zeros(2, 1))
            cm.point = P
            cm.vel = vel
            cm.A = A.applyfunc(trig_simplify)
            cm.A_presc = Ap
            cm.bias = bias.applyfunc(trig_simplify)
        else:  # massless leg: the wall force equals the force the leg puts on the body
            J = sp.Matrix([base[k.name] for k in spec.coordinates]).jacobian(q)
            Q_leg = sp.Matrix([-sp.diff(V_springs, a) for a in q]) + Qa[:n, :]
            if closed_form_affordable(J.T, -Q_leg):
                cm.leg_lambda = (-(J.T.inv() * Q_leg)).applyfunc(trig_simplify)
            else:
                cm.leg_system = LinearSystem(placeholders([f"lambda_{cname}_x", f"lambda_{cname}_y"], "__leg"),
                                             J.T, -Q_leg, f"multipliers of contact {cname}")
        contacts.append(cm)

    # motor torque: prescribed rows of the full equations, with the accelerations of the phase
    torque = {}
    for j, name in enumerate(presc):
        row = n + j
        expr = (Ma[row, :n] * sp.Matrix(qdd))[0] + (Ma[row, n:] * pacc)[0] + ha[row]
        for cm in contacts:
            if cm.kind in ("pin", "slide"):
                expr += (cm.A_presc[:, j].T * lam_syms[cm.name])[0]
        torque[name] = simp(expr)

    state = [c.name for c in ph.coordinates] + [c.name + "_dot" for c in ph.coordinates] + [a.name for a in ph.anchors]
    clock = None
    crate = None
    if spec.clock:
        clock = S(spec.clock["name"])
        crate = spec.clock["rate"]
        state.append(spec.clock["name"])
    return PhaseModel(
        name=phname, q=q, qd=qd, qdd=qdd, anchors=anchors, clock=clock, clock_rate=crate, state=state,
        base=base, base_dot=base_dot,
        M=M, h=h, Q=Q, contacts=contacts, torque=torque,
        T=T, V=V, bodies=bodies,
        lagrangian_full=T - V, prescribed_subs=motion_subs)


@dataclass
class ResetModel:
    name: str
    guard: str
    source: str
    target: str
    kind: str
    state_map: sp.Matrix          # target state in terms of source state symbols (and of `solves`' unknowns)
    impact_qd: sp.Matrix | None = None   # post-impact velocities before the flip (source coords), closed form
    # linear systems solved at run time, in order, before state_map is evaluated: their unknowns
    # appear in state_map (modelgen.linsolve: a closed form over the budget)
    solves: list = field(default_factory=list)
    # a plastic impact of a frictional contact: (A, Ap phid, n, t) in the source phase, from which
    # modelgen.functions computes the sticking impulse that decides stick or slide (modelgen.friction)
    stick_impulse: tuple | None = None


def _flip_subs(spec, flip, phase: PhaseModel):
    """Coordinates, velocities, anchors and clock of a phase after a flip."""
    fl = spec.flips[flip]
    q_new = []
    for qs in phase.q:
        q_new.append(fl.coordinates.get(qs.name, qs))
    Jf = sp.Matrix(q_new).jacobian(phase.q)
    qd_new = list(Jf * sp.Matrix(phase.qd))
    anc = [fl.coordinates.get(a.name, a) for a in phase.anchors]
    clk = []
    if phase.clock is not None:
        clk = [fl.clock if fl.clock is not None else phase.clock]
    return q_new, qd_new, anc, clk


def derive_reset(spec: Spec, guard, phases: dict) -> ResetModel:
    rs = spec.resets[guard.reset]
    src = phases[guard.phase]
    dst = phases[guard.next]
    q = list(src.q)
    qd = list(src.qd)
    impact_qd = None
    solves = []
    stick_impulse = None
    if rs.kind == "plastic_impact":
        cm = spec.contacts[rs.contact]
        P = sp.Matrix([e.xreplace({S(k): v for k, v in src.base.items()}) for e in cm.point])
        A = P.jacobian(src.q)
        presc = list(spec.prescribed)
        pq = [S(nm) for nm in presc]
        Ap_phi = sp.zeros(2, 1)
        if presc:
            Ap_phi = P.jacobian(pq) * sp.Matrix([S(nm + "_dot") for nm in presc])
        N = A.nullspace()
        rows = [(nv.T * src.M) for nv in N]
        lhs = sp.Matrix.vstack(*rows, A) if rows else A
        rhs = sp.Matrix.vstack(*[r * sp.Matrix(src.qd) for r in rows], -Ap_phi) if rows else -Ap_phi
        if rs.process:
            # Routh's rule (modelgen.impact_law): qd+ = qd- + M^-1 A^T (n P_n + t P_t), the impulse of
            # the branch in closed form in G = A M^-1 A^T's entries in the impact's (n, t) frame
            n_pre, t_pre = impact_frame(spec, rs, src)
            y_n = placeholders([v.name for v in src.qd], "__yn")
            y_t = placeholders([v.name for v in src.qd], "__yt")
            solves.append(LinearSystem(y_n, src.M, A.T * n_pre, f"M^-1 A^T n of reset {rs.name}"))
            solves.append(LinearSystem(y_t, src.M, A.T * t_pre, f"M^-1 A^T t of reset {rs.name}"))
            Yn, Yt = sp.Matrix(y_n), sp.Matrix(y_t)
            v = A * sp.Matrix(src.qd) + Ap_phi
            g_nn, g_nt, g_tt = (n_pre.T * A * Yn)[0], (n_pre.T * A * Yt)[0], (t_pre.T * A * Yt)[0]
            v_n, v_t = (n_pre.T * v)[0], (t_pre.T * v)[0]
            branch, side, e = rs.process
            p_n, p_t = impact_law.impulse(branch, g_nn, g_nt, g_tt, v_n, v_t, 1 / cm.friction, e,
                                          side if side else sp.sign(v_t))
            qd = list(sp.Matrix(src.qd) + Yn * p_n + Yt * p_t)
        elif rs.sliding:
            # the tip slides on: the normal velocity vanishes, the impulse lies on the cone's edge,
            # [M, F^T; A_n, 0] [qd+; Lambda_n] = [M qd-; -n . Ap phid] with F = (n - s mu t)^T A, n and t
            # the contact's normal and tangent before the flip (the impact is on the flip's image)
            n_pre, t_pre = impact_frame(spec, rs, src)
            A_n, A_t = n_pre.T * A, t_pre.T * A
            F = A_n - rs.sliding * cm.friction * A_t
            n = src.n
            lhs = sp.Matrix.vstack(sp.Matrix.hstack(src.M, F.T), sp.Matrix.hstack(A_n, sp.zeros(1, 1)))
            rhs = sp.Matrix.vstack(src.M * sp.Matrix(src.qd), -(n_pre.T * Ap_phi))
            unknowns = placeholders([v.name for v in src.qd] + ["Lambda_n"], "__slide")
            solves.append(LinearSystem(unknowns, lhs, rhs, f"post-impact velocities of sliding reset {rs.name}"))
            qd = unknowns[:n]
        elif closed_form_affordable(lhs, rhs):
            if cm.friction is not None:
                stick_impulse = (A, Ap_phi) + impact_frame(spec, rs, src)
            sol = lhs.LUsolve(rhs)
            impact_qd = sol.applyfunc(sp.cancel)
            qd = list(impact_qd)
        else:
            if cm.friction is not None:
                stick_impulse = (A, Ap_phi) + impact_frame(spec, rs, src)
            qd = placeholders([v.name for v in src.qd])
            solves.append(LinearSystem(qd, lhs, rhs, f"post-impact velocities of reset {rs.name}"))
    if rs.flip:
        # flip acts on the post-impact state
        fl_q, fl_qd, fl_anc, fl_clk = _flip_subs(spec, rs.flip, src)
        sub = {a: b for a, b in zip(src.qd, qd)}
        q = fl_q
        qd = [e.xreplace(sub) for e in fl_qd]
        anc = fl_anc
        clk = fl_clk
    else:
        anc = list(src.anchors)
        clk = [src.clock] if src.clock is not None else []
    if rs.kind == "coordinate_change" or src.q != dst.q:
        # source state after impact/flip -> base coordinates and velocities
        sub = {a: b for a, b in zip(src.q, q)}
        sub.update({a: b for a, b in zip(src.anchors, anc)})
        base = {k: v.xreplace(sub) for k, v in src.base.items()}
        bdot_sub = dict(sub)
        bdot_sub.update({a: b for a, b in zip(src.qd, qd)})
        base_dot = {k: v.xreplace(bdot_sub) for k, v in src.base_dot.items()}
        env = {S(k): v for k, v in base.items()}
        env.update({S(k + "_dot"): v for k, v in base_dot.items()})
        settings = {k: v.xreplace(env) for k, v in rs.set.items()}
        q_t = [settings.get(s.name, env.get(s)) for s in dst.q]
        if any(v is None for v in q_t):
            missing = [s.name for s, v in zip(dst.q, q_t) if v is None]
            raise ValueError(f"{spec.path.name}: resets.{rs.name}: set {', '.join(missing)} for phase {dst.name}")
        anc_t = []
        for a in dst.anchors:
            if a.name not in settings:
                raise ValueError(f"{spec.path.name}: resets.{rs.name}: set anchor {a.name} for phase {dst.name}")
            anc_t.append(settings[a.name])
        # target velocities: J_t qd_t = base_dot
        J_t = sp.Matrix([dst.base[c.name] for c in spec.coordinates]).jacobian(dst.q)
        tsub = {a: b for a, b in zip(dst.q, q_t)}
        tsub.update({a: b for a, b in zip(dst.anchors, anc_t)})
        J_t = J_t.xreplace(tsub)
        bd = sp.Matrix([base_dot[c.name] for c in spec.coordinates])
        if J_t == sp.eye(len(dst.q)):
            qd_t = list(bd)
        elif closed_form_affordable(J_t, bd):
            qd_t = list((J_t.inv() * bd).applyfunc(trig_simplify))
        else:
            qd_t = placeholders([v.name for v in dst.qd], "__target")
            solves.append(LinearSystem(qd_t, J_t, bd, f"velocities in phase {dst.name} after reset {rs.name}"))
        q, qd, anc = q_t, qd_t, anc_t
    state = sp.Matrix(list(q) + list(qd) + list(anc) + list(clk))
    return ResetModel(rs.name, guard.name, src.name, dst.name, rs.kind, state, impact_qd, solves, stick_impulse)


def impact_frame(spec: Spec, rs, src: PhaseModel):
    """(n, t): the contact's normal and tangent where a plastic impact happens, in the source
    phase's frame: the contact's own when the reset has no flip, else their images under the
    flip's linear part R (the flip must move the contact point by a constant orthogonal map)."""
    cm = spec.contacts[rs.contact]
    n = sp.Matrix([sp.sympify(v, strict=True) for v in cm.normal])
    t = sp.Matrix([-n[1], n[0]])
    if not rs.flip:
        return n, t
    base = {S(k): v for k, v in src.base.items()}
    P = sp.Matrix([sp.sympify(e, strict=True).xreplace(base) for e in cm.point])
    fl = spec.flips[rs.flip]
    Pf = P.xreplace({S(k): v for k, v in fl.coordinates.items()})
    A, Af = P.jacobian(src.q), Pf.jacobian(src.q)
    R = (Af * A.T * (A * A.T).inv()).applyfunc(sp.simplify)
    if R.free_symbols or sp.simplify(R.T * R - sp.eye(2)) != sp.zeros(2, 2):
        raise ValueError(f"{spec.path.name}: resets.{rs.name}: the flip {rs.flip} does not move contact "
                         f"{cm.name} by a constant reflection or rotation (needed for its friction)")
    return R.T * n, R.T * t


def derive_resets(spec: Spec, phases: dict) -> dict:
    return {gname: derive_reset(spec, gd, phases) for gname, gd in spec.guards.items() if gd.outcome is None}


def derive(spec: Spec):
    phases = {name: derive_phase(spec, name) for name in spec.phases}
    return phases, derive_resets(spec, phases)
