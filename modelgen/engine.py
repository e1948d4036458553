"""Emit the compiled hybrid engine of a model: <model>_engine.{c,h} and <model>_engine_functions.{c,h}.

The engine is C99 generated from the same hybrid description as model.json (phases,
guards with direction, resets, sections, outcomes) by the jinja2 templates engine.*.j2.
The vector fields it needs are CasADi functions composed here from the model's own
functions (so nothing is re-derived; modelgen.sxrewrite only rewrites sin/cos of sums by the
addition theorems, so that each angle costs one sincos): per phase the augmented right-hand side (state and
motor power), its Jacobian (the variational equations), all guard values in one call,
the contact forces, the time scale and the timeout; per guard its Jacobian, reset and
reset Jacobian; per section the embedding, the extraction and their Jacobians. They go
into their own CasADi-generated file so that the model's <model>_functions.c is untouched.
"""
from __future__ import annotations

import math
import os
import re
import tempfile
from pathlib import Path

import casadi as ca

from .emit import _TEMPLATES as TEMPLATES, mark_unused_parameters
from .sxrewrite import hoist_parameters, share_trigonometry

ENGINE_VERSION = "4"

# outcomes every engine has besides the model's own (guard outcomes, at-entry outcomes, timeouts)
GENERIC_OUTCOMES = ["left_friction_cone", "integration_failed", "mass_matrix_not_positive_definite",
                    "step_limit_reached", "section_not_reached", "too_many_events", "invalid_input", "grazing_event"]


def _dense(e):
    return ca.densify(e)


def engine_functions(name: str, funcs: dict, desc: dict) -> list:
    """The CasADi functions the engine calls, in a fixed order."""
    npar = len(desc["parameters"])
    p = ca.SX.sym("p", npar)
    out = []
    opts = {"cse": True}

    def add(fname, ins, in_names, outs, out_names):
        f = ca.Function(f"{name}_e_{fname}", ins, [_dense(o) for o in outs], in_names, out_names, opts)
        out.append(share_trigonometry(f))

    scales = funcs["scales"]
    for ph in desc["phase_order"]:
        pd = desc["phases"][ph]
        nx = len(pd["state"])
        x = ca.SX.sym("x", nx)
        rhs = funcs[f"{ph}_rhs"](x, p)
        parts = [rhs]
        motor = funcs.get(f"{ph}_motor")
        if motor is not None:
            parts.append(ca.sum1(motor(x, p)[1]))
        nxa = nx + (1 if motor is not None else 0)
        xa = ca.SX.sym("x", nxa)
        fa = ca.substitute(ca.vertcat(*parts), x, xa[:nx])
        guards = [g for g in sorted(desc["guards"]) if desc["guards"][g]["phase"] == ph]
        gv = [funcs[f"guard_{g}"](x, p) for g in guards] or [ca.SX.zeros(1)]
        # f and the guards at the end of a step in one call (they share the trigonometry); both
        # take [p; pre(p)]: the parameter-only part is evaluated once per phase run
        fg = share_trigonometry(ca.Function("fg", [xa, p], [fa, ca.substitute(ca.vertcat(*gv), x, xa[:nx])],
                                            ["x", "p"], ["xdot", "g"], opts))
        ps, c, xs, pext, (f_main, g_main) = hoist_parameters(fg)
        add(f"{ph}_pre", [ps], ["p"], [c], ["c"])
        add(f"{ph}_f", [xs, pext], ["x", "pc"], [f_main], ["xdot"])
        add(f"{ph}_jac", [x, p], ["x", "p"], [ca.jacobian(rhs, x)], ["df_dx"])
        add(f"{ph}_mass", [x, p], ["x", "p"], [funcs[f"{ph}_mass_matrix"](x, p)], ["M"])
        add(f"{ph}_guards", [x, p], ["x", "p"], [ca.vertcat(*gv)], ["g"])
        add(f"{ph}_fg", [xs, pext], ["x", "pc"], [f_main, g_main], ["xdot", "g"])
        # the guards' rates dg/dt = grad g . xdot at a step end, from f there (the engine has it):
        # with the values they give each guard's cubic Hermite interpolant over a step, where a
        # guard that crosses zero and comes back inside the step shows (hybrid.graze_suspect)
        xdot = ca.SX.sym("xdot", nx)
        gr = [ca.mtimes(ca.reshape(funcs[f"guard_{g}_jac"](x, p), 1, -1), xdot) for g in guards] or [ca.SX.zeros(1)]
        add(f"{ph}_rates", [x, xdot, p], ["x", "xdot", "p"], [ca.vertcat(*gr)], ["dg_dt"])
        ts = funcs.get(f"{ph}_time_scale")
        tsv = ts(p) if ts is not None else scales(p)[1]
        md = funcs.get(f"{ph}_max_duration")
        mdv = md(p) if md is not None else 200.0 * scales(p)[1]
        add(f"{ph}_times", [p], ["p"], [ca.vertcat(tsv, mdv)], ["ts_tmax"])
        cf = funcs.get(f"{ph}_contact_force")
        if cf is not None:
            add(f"{ph}_contact", [x, p], ["x", "p"], [cf(x, p)[1]], ["nt"])
        if any(f"guard_{g}_enabled" in funcs for g in guards):
            # per guard of the phase the least of its enabling conditions (1 for a guard without)
            en = [ca.mmin(funcs[f"guard_{g}_enabled"](x, p)) if f"guard_{g}_enabled" in funcs else ca.SX(1.0)
                  for g in guards]
            add(f"{ph}_enabled", [x, p], ["x", "p"], [ca.vertcat(*en)], ["enabled"])
    for g in sorted(desc["guards"]):
        gd = desc["guards"][g]
        pd = desc["phases"][gd["phase"]]
        x = ca.SX.sym("x", len(pd["state"]))
        add(f"guard_{g}_jac", [x, p], ["x", "p"], [ca.reshape(funcs[f"guard_{g}_jac"](x, p), 1, -1)], ["dg_dx"])
        if gd["outcome"] is None:
            add(f"reset_{g}", [x, p], ["x", "p"], [funcs[f"reset_{g}"](x, p)], ["x_plus"])
            add(f"reset_{g}_jac", [x, p], ["x", "p"], [funcs[f"reset_{g}_jac"](x, p)], ["dR_dx"])
    for sname in desc["section_order"]:
        sd = desc["sections"][sname]
        s = ca.SX.sym("s", len(sd["state"]))
        x = ca.SX.sym("x", len(desc["phases"][sd["phase"]]["state"]))
        to = funcs[f"section_{sname}_to_state"](s, p)
        fr = funcs[f"section_{sname}_from_state"](x, p)
        add(f"section_{sname}_to", [s, p], ["s", "p"], [to, ca.jacobian(to, s)], ["x", "dx_ds"])
        add(f"section_{sname}_from", [x, p], ["x", "p"], [fr, ca.jacobian(fr, x)], ["s", "ds_dx"])
    return out


_OPTIONAL_INPUT = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")


def inputs_required(code: str) -> str:
    """CasADi's C reads an input as `arg[i]? arg[i][k] : 0` (a NULL input reads as zeros). The
    engine passes every input, and the test on every read splits the code into paths on which
    GCC no longer pairs sin(a) with cos(a) into one sincos (7 libm calls instead of 3 in the
    DSAC's flight right-hand side): the engine's functions read their inputs directly. (Outputs
    stay optional: the engine asks for Jacobians only sometimes.)"""
    return _OPTIONAL_INPUT.sub(r"arg[\1][\2]", code)


# The real type's libm, shared by <model>_engine.h and <model>_engine_functions.c (which includes no
# engine header): CLIMB_F(sin) is sinf when casadi_real is float and sin when it is double,
# CLIMB_R(0.5) the literal 0.5f or 0.5. The float build so calls no double function and promotes
# nothing to double (-Wdouble-promotion), and the double build compiles to the code it was.
# The real type is told apart in the preprocessor by pasting its name onto CLIMB_REAL_KIND_.
REAL_MATH = """/* the real type's math: CLIMB_F(sin)(x) is sinf(x) for casadi_real = float, sin(x) for
 * double; CLIMB_R(0.5) is 0.5f or 0.5 (no double arithmetic in the float build) */
#ifndef CLIMB_REAL_MATH
#define CLIMB_REAL_MATH
#define CLIMB_REAL_KIND_float 1
#define CLIMB_REAL_KIND_double 2
#define CLIMB_REAL_KIND_PASTE_(r) CLIMB_REAL_KIND_##r
#define CLIMB_REAL_KIND_(r) CLIMB_REAL_KIND_PASTE_(r)
#if CLIMB_REAL_KIND_(casadi_real) == 1
#define CLIMB_F(fn) fn##f
#define CLIMB_R(lit) lit##f
#define CLIMB_HUGE HUGE_VALF
#elif CLIMB_REAL_KIND_(casadi_real) == 2
#define CLIMB_F(fn) fn
#define CLIMB_R(lit) lit
#define CLIMB_HUGE HUGE_VAL
#else
#error "casadi_real must be float or double"
#endif
#endif
"""

# the C99 <math.h> functions CasADi's generated C may call (each has an f-suffixed float version)
_LIBM = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh",
         "atanh", "exp", "expm1", "log", "log10", "log1p", "sqrt", "cbrt", "pow", "hypot", "fabs", "fmod",
         "fmin", "fmax", "floor", "ceil", "round", "trunc", "copysign", "erf", "erfc", "lgamma", "tgamma")
_LIBM_CALL = re.compile(r"\b(%s)\(" % "|".join(_LIBM))
_FLOAT_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
_COMMENT_OR_STRING = re.compile(r'/\*.*?\*/|//[^\n]*|"(?:\\.|[^"\\])*"', re.S)
_CASADI_INT_DEFAULT = "#ifndef casadi_int\n#define casadi_int long long int\n#endif\n"


def real_type_math(code: str) -> str:
    """CasADi's C in the real type: libm calls through CLIMB_F, floating literals through CLIMB_R
    (comments and strings untouched), and the REAL_MATH block after the casadi_int default."""
    out, pos = [], 0
    for m in _COMMENT_OR_STRING.finditer(code):
        out.append(_FLOAT_LITERAL.sub(r"CLIMB_R(\1)", _LIBM_CALL.sub(r"CLIMB_F(\1)(", code[pos:m.start()])))
        out.append(m.group(0))
        pos = m.end()
    out.append(_FLOAT_LITERAL.sub(r"CLIMB_R(\1)", _LIBM_CALL.sub(r"CLIMB_F(\1)(", code[pos:])))
    code = "".join(out)
    if _CASADI_INT_DEFAULT not in code:
        raise ValueError("CasADi's generated C has no casadi_int default to put the real-type math after")
    return code.replace(_CASADI_INT_DEFAULT, _CASADI_INT_DEFAULT + "\n" + REAL_MATH, 1)


def _c_ident(text: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in text).upper()


def engine_context(name: str, desc: dict, fns: list) -> dict:
    phases = desc["phase_order"]
    guards = sorted(desc["guards"])      # model.json's (sorted) order, as planner sees it
    fsize = {f.name(): f.size1_out(0) for f in fns}
    outcomes = ["completed"]

    def oc(o):
        if o not in outcomes:
            outcomes.append(o)
        return outcomes.index(o)

    ph_ctx = []
    for i, ph in enumerate(phases):
        pd = desc["phases"][ph]
        nx = len(pd["state"])
        has_work = f"{ph}_motor" in desc["functions"]
        gl = [guards.index(g) for g in guards if desc["guards"][g]["phase"] == ph]
        ph_ctx.append({"name": ph, "NAME": _c_ident(ph), "index": i, "nx": nx, "nxa": nx + int(has_work),
                       "has_enabled": f"{name}_e_{ph}_enabled" in fsize,
                       "has_work": has_work, "guards": gl, "ng": len(gl),
                       "has_contact": f"{ph}_contact_force" in desc["functions"],
                       "n_contact": fsize.get(f"{name}_e_{ph}_contact", 0),
                       "npc": len(desc["parameters"]) + fsize[f"{name}_e_{ph}_pre"],
                       "nq": fsize[f"{name}_e_{ph}_mass"],
                       "clock_index": -1 if pd["clock_index"] is None else pd["clock_index"],
                       "timeout": oc(pd.get("timeout_outcome") or f"no_event_in_{ph}"),
                       "state": pd["state"]})
    # the touch guards (modelgen.touches): enabled by a parameter alone, so decided once per phase
    gated = {gg for pr in (desc.get("touches") or {}).get("pairs", []) for gg in pr["guards"].values()}
    # ... and every guard whose enabling conditions read no state (a reading switch: the ParkourBot's
    # lift-off readings): its rows of the phase's enabled function have an empty Jacobian in x
    fn_by_name = {f.name(): f for f in fns}
    for ph in phases:
        en = fn_by_name.get(f"{name}_e_{ph}_enabled")
        if en is None:
            continue
        jac = en.sparsity_jac(0, 0)
        local = [g for g in guards if desc["guards"][g]["phase"] == ph]
        for li, g in enumerate(local):
            if desc["guards"][g].get("enabled_when") and jac.colind() is not None and \
                    not any(jac.row()[k] == li for k in range(jac.nnz())):
                gated.add(g)
    g_ctx = []
    for gi, g in enumerate(guards):
        gd = desc["guards"][g]
        same_phase = [gg for gg in guards if desc["guards"][gg]["phase"] == gd["phase"]]
        local = same_phase.index(g)
        # the first guard of the phase with the same expression (a derived mode's copies of one
        # surface): its values are this one's, so a step locates the surface once
        twin = next(k for k, gg in enumerate(same_phase) if desc["guards"][gg]["expr"] == gd["expr"])
        tw = same_phase[twin]
        # ... and its graze check is its twin's when both fire from the same side and neither waits
        # for a parameter gate (the same values and rates at a step's ends)
        graze_twin = twin < local and int(desc["guards"][tw]["direction"]) == int(gd["direction"]) \
            and g not in gated and tw not in gated
        g_ctx.append({"name": g, "NAME": _c_ident(g), "index": gi, "phase": phases.index(gd["phase"]),
                      "local": local, "twin": twin, "graze_twin": graze_twin, "direction": int(gd["direction"]),
                      "next": -1 if gd["next"] is None else phases.index(gd["next"]),
                      "outcome": -1 if gd["outcome"] is None else oc(gd["outcome"]),
                      "at_entry": -1 if not gd.get("at_entry") else -2 if gd["at_entry"] == "fire" else -3 if gd["at_entry"] == "leave_first" \
                          else oc(gd["at_entry"]),
                      "family": guards.index(gd.get("family") or g),
                      "section_only": gd["next"] is not None and gd["next"] == gd["phase"],
                      "param_gated": g in gated,
                      "has_reset": gd["outcome"] is None})
    for o in GENERIC_OUTCOMES:
        oc(o)
    clock = desc.get("clock")
    s_ctx = []
    for si, sname in enumerate(desc["section_order"]):
        sd = desc["sections"][sname]
        ai = -1
        if clock and clock["name"] in sd["state"]:
            ai = sd["state"].index(clock["name"])
        s_ctx.append({"name": sname, "NAME": _c_ident(sname), "index": si, "guard": guards.index(sd["guard"]),
                      "phase": phases.index(sd["phase"]), "ns": len(sd["state"]), "angle_index": ai,
                      "state": sd["state"]})
    nx_max = max(p["nx"] for p in ph_ctx)
    # what the real-time stepper calls: a real-time-only build sizes its call buffers by these
    rt_names = {f"{name}_e_{ph}_{k}" for ph in phases for k in ("pre", "f", "fg", "guards", "enabled", "rates", "times")}
    rt_names |= {f"{name}_e_reset_{g}" for g in guards}
    rt_names |= {f"{name}_e_guard_{g}_jac" for g in guards}     # starts_across's test of a guard at rest
    rt_fns = [f for f in fns if f.name() in rt_names]
    return {
        "name": name, "NAME": name.upper(), "version": ENGINE_VERSION,
        "np": len(desc["parameters"]), "params": [p["name"] for p in desc["parameters"]],
        "defaults": [repr(float(p["default"])) if math.isfinite(float(p["default"])) else "INFINITY"   # C99 math.h
                     for p in desc["parameters"]],
        "inf_ok": [bool((p.get("range") or {}).get("infinite")) for p in desc["parameters"]],
        "phases": ph_ctx, "guards": g_ctx, "sections": s_ctx,
        "has_enabled": any(p["has_enabled"] for p in ph_ctx),
        "has_fire": any(gd.get("at_entry") == "fire" for gd in desc["guards"].values()),
        "outcomes": [{"name": o, "NAME": _c_ident(o), "index": k} for k, o in enumerate(outcomes)],
        "nx_max": nx_max, "nxa_max": max(p["nxa"] for p in ph_ctx),
        "ng_max": max([p["ng"] for p in ph_ctx] + [1]),
        "ns_max": max([s["ns"] for s in s_ctx] + [1]),
        "nt_max": max([p["n_contact"] for p in ph_ctx] + [2]),
        "nq_max": max(p["nq"] for p in ph_ctx),
        "npc_max": max(p["npc"] for p in ph_ctx),
        "period": repr(float(clock["period"])) if clock else "0.0",
        "sz_arg": max([f.sz_arg() for f in fns] + [2]), "sz_res": max([f.sz_res() for f in fns] + [2]),
        "sz_iw": max(f.sz_iw() for f in fns) + 1, "sz_w": max(f.sz_w() for f in fns) + 1,
        "sz_arg_rt": max([f.sz_arg() for f in rt_fns] + [2]), "sz_res_rt": max([f.sz_res() for f in rt_fns] + [2]),
        "sz_iw_rt": max(f.sz_iw() for f in rt_fns) + 1, "sz_w_rt": max(f.sz_w() for f in rt_fns) + 1,
        "fn_names": [f.name() for f in fns],
        "real_math": REAL_MATH,
    }


def render_engine(name: str, funcs: dict, desc: dict) -> dict:
    """{relative path: bytes} of the engine files of one model."""
    fns = engine_functions(name, funcs, desc)
    files = {}
    cname = f"{name}_engine_functions"
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg = ca.CodeGenerator(cname + ".c", {"with_header": True})
            for f in fns:
                cg.add(f)
            cg.generate()
            files[cname + ".c"] = real_type_math(inputs_required(mark_unused_parameters(
                Path(cname + ".c").read_text()))).encode()
            files[cname + ".h"] = Path(cname + ".h").read_bytes()
        finally:
            os.chdir(cwd)
    ctx = engine_context(name, desc, fns)
    files[f"{name}_engine.h"] = TEMPLATES.get_template("engine.h.j2").render(**ctx).encode()
    files[f"{name}_engine.c"] = TEMPLATES.get_template("engine.c.j2").render(**ctx).encode()
    return files
