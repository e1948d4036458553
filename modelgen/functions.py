"""Build the CasADi functions of a derived model and the hybrid description that names them.

Every function takes (x, p): the state of one phase and the parameter vector in
the order of the spec's [parameters]; the nondimensional ones take (xhat, groups).
"""
from __future__ import annotations

import casadi as ca
import sympy as sp

from .mechanics import S
from .to_casadi import SympyToCasadi


def constrained_accelerations(M, h, contacts):
    """(qdd, {name: lambda (x, y)}) of M qdd + h + sum A^T lambda = 0 under each contact's constraint.

    contacts: (name, A, bias, (n_x, n_y), sliding, mu). A sticking contact (sliding 0) keeps
    A qdd + bias = 0 with lambda free; a sliding one (+1 / -1 along t = (-n_y, n_x)) keeps only
    n . (A qdd + bias) = 0, its lambda = (n - sliding mu t) Lambda_n on the cone's edge."""
    n = M.shape[0]
    if not contacts:
        return ca.solve(M, -h), {}
    C, F, r, size = [], [], [], []
    for _name, A, b, (nx, ny), s, mu in contacts:
        if s == 0:
            C.append(A), F.append(A.T), r.append(-b), size.append(2)
        else:
            nv, tv = ca.vertcat(nx, ny), ca.vertcat(-ny, nx)
            C.append(ca.mtimes(nv.T, A)), F.append(ca.mtimes(A.T, nv - s * mu * tv))
            r.append(-ca.mtimes(nv.T, b)), size.append(1)
    k = sum(size)
    sol = ca.solve(ca.blockcat([[M, ca.horzcat(*F)], [ca.vertcat(*C), ca.SX(k, k)]]), ca.vertcat(-h, *r))
    lam, i = {}, n
    for (name, _A, _b, (nx, ny), s, mu), m in zip(contacts, size):
        lam[name] = sol[i:i + 2] if s == 0 else (ca.vertcat(nx, ny) - s * mu * ca.vertcat(-ny, nx)) * sol[i]
        i += m
    return sol[:n], lam


class Builder:
    def __init__(self, spec, phases, resets, nd, nd_phases):
        self.spec, self.phases, self.resets, self.nd, self.nd_phases = spec, phases, resets, nd, nd_phases
        self.p = ca.SX.sym("p", len(spec.parameters))
        self.penv = {S(pp.name): self.p[i] for i, pp in enumerate(spec.parameters)}
        self.functions: dict = {}
        self.docs: dict = {}

    def add(self, name, inputs, in_names, outputs, out_names, doc):
        # the C symbol carries the model name so that several models link together
        f = ca.Function(f"{self.spec.name}_{name}", inputs, outputs, in_names, out_names, {"cse": True})
        self.functions[name] = f
        self.docs[name] = doc
        return f

    @staticmethod
    def normal(k, c):
        # a constant normal stays a float (as the shipped models emit it); one of parameters is converted
        return tuple(v if isinstance(v, float) else c(v) for v in k.normal)

    # -- one phase ------------------------------------------------------------
    def phase_env(self, ph):
        x = ca.SX.sym("x", len(ph.state))
        env = dict(self.penv)
        for i, name in enumerate(ph.state):
            env[S(name)] = x[i]
        return x, env

    def phase_core(self, ph, env):
        """Accelerations, multipliers and a converter for expressions of this phase."""
        conv = SympyToCasadi(env)
        presc = ph.prescribed_subs

        def c(e):
            return conv(sp.sympify(e, strict=True).xreplace(presc))

        def cm(m):
            return conv.matrix(sp.Matrix(m).xreplace(presc))

        M = cm(ph.M)
        h = cm(ph.h)
        n = ph.n
        rows = [(k.name, cm(k.A), cm(k.bias), self.normal(k, c), k.sliding, c(k.friction) if k.sliding else None)
                for k in ph.contacts if k.kind in ("pin", "slide")]
        qdd, lam = constrained_accelerations(M, h, rows)
        for k in ph.contacts:
            if k.kind == "massless_leg":
                # a closed form, or J^T lambda = -Q_leg over the derivation's budget (modelgen.linsolve)
                lam[k.name] = cm(k.leg_lambda) if k.leg_system is None else \
                    ca.solve(cm(k.leg_system.A), cm(k.leg_system.b))
        # bind derived symbols so guards and torques can use them
        for i, q in enumerate(ph.qdd):
            conv.env[q] = qdd[i]
        for k in ph.contacts:
            nx, ny = self.normal(k, c)
            lx, ly = lam[k.name][0], lam[k.name][1]
            conv.env[S(f"lambda_{k.name}_x")] = lx
            conv.env[S(f"lambda_{k.name}_y")] = ly
            conv.env[S(f"lambda_{k.name}_n")] = nx * lx + ny * ly
            conv.env[S(f"lambda_{k.name}_t")] = -ny * lx + nx * ly
            if k.friction is not None and k.vel is not None:
                v = cm(k.vel)
                conv.env[S(f"v_{k.name}_t")] = -ny * v[0] + nx * v[1]
        for nm, A, _b, (nx, ny), s, mu in rows:
            k = next(kk for kk in ph.contacts if kk.name == nm)
            if s == 0 and k.friction is not None:
                # the normal compliance of each slip mode here: slip is well posed only where it is > 0
                mu = c(k.friction)
                nv, tv = ca.vertcat(nx, ny), ca.vertcat(-ny, nx)
                MiAt = ca.solve(M, A.T)
                for side, sname in ((1, "pos"), (-1, "neg")):
                    conv.env[S(f"delassus_{nm}_{sname}")] = ca.mtimes([nv.T, A, MiAt, nv - side * mu * tv])
        if any(k.sliding for k in ph.contacts):
            # the forces the contacts would need to stick here (modelgen.friction's slip -> stick test)
            stick = [(nm, A, b, nrm, 0, None) for nm, A, b, nrm, _s, _mu in rows]
            _qdd, lam_stick = constrained_accelerations(M, h, stick)
            for nm, _A, _b, (nx, ny), _s, _mu in rows:
                lx, ly = lam_stick[nm][0], lam_stick[nm][1]
                conv.env[S(f"lambda_{nm}_stick_n")] = nx * lx + ny * ly
                conv.env[S(f"lambda_{nm}_stick_t")] = -ny * lx + nx * ly
            # ... and the normal force and tangential acceleration of the reversed slip
            rev = [(nm, A, b, nrm, -s, mu) for nm, A, b, nrm, s, mu in rows]
            qdd_rev, lam_rev = constrained_accelerations(M, h, rev)
            for nm, A, b, (nx, ny), s_rev, _mu in rev:
                if s_rev == 0:
                    continue
                acc = ca.mtimes(A, qdd_rev) + b
                conv.env[S(f"lambda_{nm}_reverse_n")] = nx * lam_rev[nm][0] + ny * lam_rev[nm][1]
                conv.env[S(f"a_{nm}_reverse_t")] = -ny * acc[0] + nx * acc[1]
        for rm in self.resets.values():
            if rm.source != ph.name or rm.stick_impulse is None:
                continue
            # the impulse a sticking plastic impact needs: [M, A^T; A, 0] [qd+; Lambda] = [M qd; -Ap phid]
            A, Ap_phid, n_pre, t_pre = (cm(e) for e in rm.stick_impulse)
            qd = ca.vertcat(*[conv.env[v] for v in ph.qd])
            kkt = ca.blockcat([[M, A.T], [A, ca.SX(2, 2)]])
            Lam = ca.solve(kkt, ca.vertcat(ca.mtimes(M, qd), -Ap_phid))[n:]
            conv.env[S(f"impulse_{rm.name}_n")] = ca.dot(n_pre, Lam)
            conv.env[S(f"impulse_{rm.name}_t")] = ca.dot(t_pre, Lam)
            # the impulse process's data (modelgen.impact_law): G = A M^-1 A^T in (n, t), the approach velocity
            G = ca.mtimes(A, ca.solve(M, A.T))
            vel = ca.mtimes(A, qd) + Ap_phid
            for key, val in (("G_nn", ca.mtimes([n_pre.T, G, n_pre])), ("G_nt", ca.mtimes([n_pre.T, G, t_pre])),
                             ("G_tt", ca.mtimes([t_pre.T, G, t_pre])), ("v_n", ca.dot(n_pre, vel)),
                             ("v_t", ca.dot(t_pre, vel))):
                conv.env[S(f"impact_{rm.name}_{key}")] = val
        # base coordinates and velocities when the phase has its own coordinates
        for bname, bexpr in ph.base.items():
            if S(bname) not in conv.env:
                conv.env[S(bname)] = c(bexpr)
            if S(bname + "_dot") not in conv.env:
                conv.env[S(bname + "_dot")] = c(ph.base_dot[bname])
        return M, h, qdd, lam, c, cm

    def build_phase(self, ph):
        spec = self.spec
        x, env = self.phase_env(ph)
        M, h, qdd, lam, c, cm = self.phase_core(ph, env)
        n = ph.n
        qd = x[n:2 * n]
        parts = [qd, qdd]
        if ph.anchors:
            parts.append(ca.SX(len(ph.anchors), 1) if ph.anchor_rates is None else cm(ph.anchor_rates))
        if ph.clock is not None:
            parts.append(c(ph.clock_rate))
        xdot = ca.vertcat(*parts)
        P = self.p
        self.add(f"{ph.name}_rhs", [x, P], ["x", "p"], [xdot], ["xdot"], f"state derivative in phase {ph.name} (Eq 2.7)")
        self.add(f"{ph.name}_mass_matrix", [x, P], ["x", "p"], [M], ["M"], f"mass matrix M(q) of phase {ph.name}")
        self.add(f"{ph.name}_bias", [x, P], ["x", "p"], [h], ["h"], f"bias vector h(q, qdot, t) of phase {ph.name}")
        if lam:
            nt = []
            for k in ph.contacts:
                nt += [c(S(f"lambda_{k.name}_n")), c(S(f"lambda_{k.name}_t"))]
            self.add(f"{ph.name}_contact_force", [x, P], ["x", "p"],
                     [ca.vertcat(*[lam[k.name] for k in ph.contacts]), ca.vertcat(*nt)], ["lambda", "lambda_nt"],
                     f"contact multipliers of phase {ph.name} (Eq 2.6; wall force on the robot is -lambda); "
                     "lambda_nt: normal and tangential components")
        self.add(f"{ph.name}_energy", [x, P], ["x", "p"], [c(ph.T + ph.V)], ["E"],
                 f"total mechanical energy T + V in phase {ph.name}")
        kin = []
        for b in ph.bodies:
            kin += [c(b["r"][0]), c(b["r"][1]), c(b["v"][0]), c(b["v"][1]), c(b["angle"]), c(b["omega"])]
        self.add(f"{ph.name}_kinematics", [x, P], ["x", "p"], [ca.vertcat(*kin)], ["bodies"],
                 "per body: x, y, vx, vy, angle, angular velocity (bodies in spec order)")
        base = [c(S(k.name)) for k in spec.coordinates] + [c(S(k.name + "_dot")) for k in spec.coordinates]
        self.add(f"{ph.name}_base", [x, P], ["x", "p"], [ca.vertcat(*base)], ["base"],
                 "base coordinates and their velocities (the flight coordinates)")
        if ph.torque:
            tq = [c(ph.torque[j]) for j in spec.prescribed]
            pw = [t * c(S(j + "_dot")) for t, j in zip(tq, spec.prescribed)]
            self.add(f"{ph.name}_motor", [x, P], ["x", "p"], [ca.vertcat(*tq), ca.vertcat(*pw)], ["torque", "power"],
                     "torque of each prescribed joint by inverse dynamics (Eq 3.18-3.21) and its power tau*phi_dot")
        ts = spec.phases[ph.name].time_scale
        if ts is not None:
            self.add(f"{ph.name}_time_scale", [P], ["p"], [SympyToCasadi(dict(self.penv))(ts)], ["t_scale"],
                     f"fastest time scale of phase {ph.name}: sets the integration step")
        md = spec.phases[ph.name].max_duration
        if md is not None:
            self.add(f"{ph.name}_max_duration", [P], ["p"], [SympyToCasadi(dict(self.penv))(md)], ["T_max"],
                     f"longest duration of phase {ph.name} before its timeout outcome")
        return x, c

    def build_nondim(self, ph, ndp):
        g = ca.SX.sym("groups", len(self.nd.groups))
        xh = ca.SX.sym("xhat", len(ph.state))
        env = {S(gr.name): g[i] for i, gr in enumerate(self.nd.groups)}
        for i, sym in enumerate(ndp.hat_state):
            env[sym] = xh[i]
        conv = SympyToCasadi(env)
        n = ph.n
        M = conv.matrix(ndp.M)
        h = conv.matrix(ndp.h)
        rows = [(i, conv.matrix(cc[1]), conv.matrix(cc[2]), tuple(v if isinstance(v, float) else conv(v) for v in cc[3]),
                 cc[4], conv(cc[5]) if cc[4] else None)
                for i, cc in enumerate(ndp.contacts) if cc[0] in ("pin", "slide")]
        qdd, lam_of = constrained_accelerations(M, h, rows)
        lam = [lam_of[i] for i, *_ in rows]
        for cc in ndp.contacts:
            if cc[0] == "leg":
                lam.append(conv.matrix(cc[1]))
            elif cc[0] == "leg_system":
                lam.append(ca.solve(conv.matrix(cc[1]), conv.matrix(cc[2])))
        parts = [xh[n:2 * n], qdd]
        if ph.anchors:
            parts.append(ca.SX(len(ph.anchors), 1) if ndp.anchor_rates is None else conv.matrix(ndp.anchor_rates))
        if ph.clock is not None:
            parts.append(conv(ndp.clock_rate))
        outs = [ca.vertcat(*parts)]
        names = ["xhat_dot"]
        if lam:
            outs.append(ca.vertcat(*lam))
            names.append("lambda_hat")
        self.add(f"{ph.name}_rhs_nd", [xh, g], ["xhat", "groups"], outs, names,
                 f"nondimensional state derivative d xhat / d that in phase {ph.name} (App A, B.18-B.24)")
        conv_p = SympyToCasadi(dict(self.penv))
        scale = ca.vertcat(*[conv_p(s) for s in ndp.state_scale])
        self.add(f"{ph.name}_state_scale", [self.p], ["p"], [scale], ["scale"],
                 f"x = scale * xhat in phase {ph.name}")

    def build_guards(self, converters):
        for gname, gd in self.spec.guards.items():
            x, c = converters[gd.phase]
            expr = gd.expr
            gval = c(expr)
            if gd.enabled:
                self.add(f"guard_{gname}_enabled", [x, self.p], ["x", "p"], [ca.vertcat(*[c(e) for e in gd.enabled])],
                         ["conditions"], f"enabling conditions of guard {gname}: it fires only where all are > 0")
            self.add(f"guard_{gname}", [x, self.p], ["x", "p"], [gval], ["g"],
                     f"guard {gname} in phase {gd.phase}: event when g crosses 0 "
                     f"({'rising' if gd.direction > 0 else 'falling' if gd.direction < 0 else 'either way'})")
            self.add(f"guard_{gname}_jac", [x, self.p], ["x", "p"], [ca.jacobian(gval, x)], ["dg_dx"],
                     f"Jacobian of guard {gname} (for saltation matrices)")

    def build_resets(self):
        for gname, rm in self.resets.items():
            src = self.phases[rm.source]
            x, env = self.phase_env(src)
            conv = SympyToCasadi(env)
            for ls in rm.solves:
                # a closed form over the derivation's budget (modelgen.linsolve): solved here, in the graph
                sol = ca.solve(conv.matrix(ls.A.xreplace(src.prescribed_subs)),
                               conv.matrix(ls.b.xreplace(src.prescribed_subs)))
                for i, u in enumerate(ls.unknowns):
                    conv.env[u] = sol[i]
            xp = conv.matrix(rm.state_map.xreplace(src.prescribed_subs))
            self.add(f"reset_{gname}", [x, self.p], ["x", "p"], [xp], ["x_plus"],
                     f"reset at guard {gname}: {rm.kind} from {rm.source} to {rm.target}")
            self.add(f"reset_{gname}_jac", [x, self.p], ["x", "p"], [ca.jacobian(xp, x)], ["dxplus_dx"],
                     f"Jacobian of reset {gname} (for saltation matrices)")

    def build_sections(self):
        spec = self.spec
        out = {}
        for sname, sec in spec.sections.items():
            gd = spec.guards[sec.guard]
            phname = gd.next if gd.next else gd.phase
            ph = self.phases[phname]
            s = ca.SX.sym("s", len(sec.state))
            env = dict(self.penv)
            for i, nm in enumerate(sec.state):
                env[S(nm)] = s[i]
            conv = SympyToCasadi(env)
            fixed = {k: conv(v) for k, v in sec.fixed.items()}
            comps = []
            pending_vel = []
            for i, nm in enumerate(ph.state):
                if nm in sec.state:
                    comps.append(s[sec.state.index(nm)])
                elif nm in fixed:
                    comps.append(fixed[nm])
                elif ph.clock is not None and nm == ph.clock.name and sec.clock_value is not None:
                    comps.append(conv(sec.clock_value))
                elif nm in [q.name for q in ph.qd]:
                    pending_vel.append(i)
                    comps.append(None)
                else:
                    comps.append(ca.SX(0))  # y-like coordinates that the dynamics do not depend on
            if pending_vel:
                # velocities from base velocities given by the section: J(q) qdot = base_dot
                for i, nm in enumerate(ph.state):
                    if comps[i] is not None:
                        env[S(nm)] = comps[i]
                conv2 = SympyToCasadi(env)
                J = conv2.matrix(sp.Matrix([ph.base[k.name] for k in spec.coordinates]).jacobian(ph.q))
                bd = []
                for k in spec.coordinates:
                    nm = k.name + "_dot"
                    if nm not in sec.state and nm not in fixed:
                        raise ValueError(f"{spec.path.name}: sections.{sname}: needs {nm} or the phase velocities")
                    bd.append(s[sec.state.index(nm)] if nm in sec.state else fixed[nm])
                qd = ca.solve(J, ca.vertcat(*bd))
                for j, i in enumerate(pending_vel):
                    comps[i] = qd[j]
            xs = ca.vertcat(*comps)
            self.add(f"section_{sname}_to_state", [s, self.p], ["s", "p"], [xs], ["x"],
                     f"full {phname} state of a point of section {sname}")
            x, env2 = self.phase_env(ph)
            _M, _h, _q, _l, c, _cm = self.phase_core(ph, env2)
            back = [c(S(nm)) for nm in sec.state]
            self.add(f"section_{sname}_from_state", [x, self.p], ["x", "p"], [ca.vertcat(*back)], ["s"],
                     f"coordinates of section {sname} of a {phname} state")
            if sec.search:
                cp = SympyToCasadi(dict(self.penv))
                lo = [cp(sec.search[n][0]) if n in sec.search else ca.SX(0) for n in sec.state]
                hi = [cp(sec.search[n][1]) if n in sec.search else ca.SX(0) for n in sec.state]
                self.add(f"section_{sname}_search_box", [self.p], ["p"], [ca.vertcat(*lo), ca.vertcat(*hi)],
                         ["low", "high"], f"box of section {sname} where fixed-point searches start")
            out[sname] = phname
        return out

    def build_groups(self):
        nd = self.nd
        conv = SympyToCasadi(dict(self.penv))
        gvals = ca.vertcat(*[conv(g.expr) for g in nd.groups])
        self.add("params_to_groups", [self.p], ["p"], [gvals], ["groups"], "nondimensional groups of a parameter vector")
        gs = ca.SX.sym("groups", len(nd.groups))
        env = dict(self.penv)
        for i, sym in enumerate(nd.group_symbols):
            env[sym] = gs[i]
        conv2 = SympyToCasadi(env)
        comps = []
        for pp in self.spec.parameters:
            sym = S(pp.name)
            comps.append(conv2(nd.solution[sym]) if sym in nd.solution else self.penv[sym])
        self.add("groups_to_params", [gs, self.p], ["groups", "p"], [ca.vertcat(*comps)], ["p_new"],
                 "parameters with the given groups, keeping the unsolved (base) parameters of p")
        sc = [conv(self.nd.scales[k]) for k in ("length", "time", "mass")]
        self.add("scales", [self.p], ["p"], [ca.vertcat(*sc)], ["length_time_mass"], "characteristic length, time, mass")

    def build_all(self):
        converters = {}
        for name, ph in self.phases.items():
            converters[name] = self.build_phase(ph)
        for name, ph in self.phases.items():
            self.build_nondim(ph, self.nd_phases[name])
        self.build_guards(converters)
        self.build_resets()
        section_phase = self.build_sections()
        self.build_groups()
        return section_phase
