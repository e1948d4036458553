"""Emit generated/<model>/ from a spec: CasADi functions, C, equations.md, model.json, manifest."""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tempfile
from pathlib import Path

import casadi as ca
import jinja2
import sympy as sp

from . import mechanics, nondim
from .drawing import build_drawing, check_mirrors
from .periodic import check_periodic_coordinates
from .functions import Builder
from .mechanics import S
from .spec import Spec, load_spec, spec_path
from .stages import StageClock

GENERATED = Path(__file__).resolve().parent.parent / "generated"
GENERATOR_VERSION = "1"
_TEMPLATES = jinja2.Environment(loader=jinja2.FileSystemLoader(str(Path(__file__).parent / "templates")),
                                keep_trailing_newline=True, undefined=jinja2.StrictUndefined)


def _symbol_latex(name: str) -> str:
    """theta_dot -> \\dot{\\theta}, zeta_dot_hat -> \\dot{\\hat{\\zeta}}, b1 -> b_{1};
    theta_dot__plus (an unknown of a run-time solve, modelgen.linsolve) -> \\dot{\\theta}^{+}."""
    if "__" in name:
        return _symbol_latex(name.split("__", 1)[0]) + "^{+}"
    deco = []
    parts = name.split("_")
    while len(parts) > 1 and parts[-1] in ("dot", "ddot", "hat"):
        deco.append(parts.pop())
    core = sp.latex(sp.Symbol("_".join(parts)))
    for d in ("hat", "dot", "ddot"):
        if d in deco:
            core = f"\\{d}{{{core}}}"
    return core


def _latex(e):
    e = sp.sympify(e, strict=True)
    names = {s: _symbol_latex(s.name) for s in e.free_symbols if isinstance(s, sp.Symbol)}
    return sp.latex(e, order="lex", symbol_names=names)


def _num(v):
    """Stable text for a float: the shortest repr that round-trips."""
    return float(repr(float(v)))


def derive_model(spec: Spec, clock: StageClock | None = None):
    clock = clock or StageClock(spec.name)
    with clock("equations of motion"):
        phases = {name: mechanics.derive_phase(spec, name) for name in spec.phases}
    with clock("resets"):
        resets = mechanics.derive_resets(spec, phases)
    with clock("nondimensional groups and equations"):
        nd = nondim.analyse(spec)
        nd_phases = {name: nondim.phase_equations(spec, ph, nd) for name, ph in phases.items()}
    with clock("CasADi functions"):
        builder = Builder(spec, phases, resets, nd, nd_phases)
        section_phase = builder.build_all()
    return phases, resets, nd, nd_phases, builder, section_phase


def _description(spec, phases, nd, builder, section_phase, defaults_groups):
    params = [{"name": p.name, "unit": p.unit, "default": p.default, "description": p.description,
               "table": p.table, "range": dict(p.range)} for p in spec.parameters]
    groups = [{"name": g.name, "expr": str(g.expr), "solves": g.solves, "description": g.description,
               "default": _num(v)} for g, v in zip(spec.groups, defaults_groups)]
    desc = {
        "name": spec.name, "title": spec.title, "thesis": spec.thesis, "description": spec.description,
        "parameters": params, "groups": groups,
        "base_parameters": [str(b) for b in nd.base_params],
        "buckingham": {"parameters": len(spec.parameters), "rank": nd.rank, "groups": nd.count},
        "scales": {k: str(v) for k, v in spec.scales.items()},
        "clock": None if not spec.clock else {"name": spec.clock["name"], "rate": str(spec.clock["rate"]),
                                              "period": float(sp.N(spec.clock["period"]))},
        "prescribed": {k: {"expr": str(v[0]), "unit": v[1], "description": v[2]} for k, v in spec.prescribed.items()},
        "coordinates": [{"name": c.name, "unit": c.unit, **({"period": 2 * math.pi} if c.periodic else {})}
                        for c in spec.coordinates],
        "phases": {}, "guards": {}, "resets": {}, "sections": {}, "functions": {},
        "section_order": list(spec.sections), "phase_order": list(spec.phases),
    }
    for name, ph in phases.items():
        sp_ph = spec.phases[name]
        desc["phases"][name] = {
            "state": ph.state, "n_coordinates": ph.n,
            "coordinates": [c.name for c in sp_ph.coordinates], "anchors": [a.name for a in sp_ph.anchors],
            "contacts": [{"name": c.name, "kind": c.kind,
                          "normal": [v if isinstance(v, float) else str(v) for v in c.normal]} for c in ph.contacts],
            "prescribed": list(spec.prescribed), "description": sp_ph.description,
            "clock_index": ph.state.index(spec.clock["name"]) if spec.clock else None,
            "timeout_outcome": sp_ph.timeout_outcome,
            "max_duration": None if sp_ph.max_duration is None else str(sp_ph.max_duration),
        }
        if sp_ph.mode_of is not None:
            # a derived contact mode (modelgen.friction): the spec phase it belongs to, and its sliding
            desc["phases"][name]["mode_of"] = sp_ph.mode_of
            desc["phases"][name]["sliding"] = dict(sp_ph.sliding)
        for c in ph.contacts:
            if c.friction is not None:
                desc["phases"][name]["contacts"][[k.name for k in ph.contacts].index(c.name)]["friction"] = str(c.friction)
    for gname, gd in spec.guards.items():
        desc["guards"][gname] = {"phase": gd.phase, "direction": gd.direction, "next": gd.next, "reset": gd.reset,
                                 "outcome": gd.outcome, "expr": str(gd.expr), "description": gd.description,
                                 "at_entry": gd.at_entry}
        if gd.enabled:
            desc["guards"][gname]["enabled_when"] = [str(e) for e in gd.enabled]
        if gd.family is not None:
            # the spec guard it copies into a derived contact mode: sections and stops count the family
            desc["guards"][gname]["family"] = gd.family
    if getattr(spec, "touches", None):
        # other points that may touch surfaces (modelgen.touches): the reading's parameter and per
        # point and surface the guard of each phase, whose value is the gap (planner.sim.touches)
        desc["touches"] = {"check": spec.touches["check"], "pairs": spec.touches["pairs"]}
    for gname, gd in spec.guards.items():
        if gd.outcome is None:
            rs = spec.resets[gd.reset]
            desc["resets"][gname] = {"name": rs.name, "kind": rs.kind, "flip": rs.flip, "source": gd.phase,
                                     "target": gd.next}
            if rs.sliding:
                desc["resets"][gname]["sliding"] = rs.sliding
            if rs.process is not None and rs.process[2] != 0:
                # an impact with Poisson's restitution: it bounces (planner: "bounce" in mode sequences)
                desc["resets"][gname]["restitution"] = str(rs.process[2])
    for sname, sec in spec.sections.items():
        desc["sections"][sname] = {"guard": sec.guard, "phase": section_phase[sname], "state": sec.state,
                                   "clock_value": None if sec.clock_value is None else float(sp.N(sec.clock_value)),
                                   "description": sec.description,
                                   # the coordinates it sets (not in its state): a crossing must have them
                                   "fixed": sorted(sec.fixed)}
    fric = sorted({s.name for c in spec.contacts.values() if c.friction is not None
                   for s in sp.sympify(c.friction, strict=True).free_symbols})
    if fric:
        # parameters of the friction coefficients: where one is finite, sections that fix the sliding
        # velocity at a release give way to their sliding sibling (same guard, more state)
        desc["friction_parameters"] = fric
        for sname, sec in spec.sections.items():
            sib = [o for o, so in spec.sections.items() if o != sname and so.guard == sec.guard
                   and set(sec.state) < set(so.state) and set(so.fixed) < set(sec.fixed)]
            if sib:
                desc["sections"][sname]["sliding_section"] = sib[0]
    for fname, f in builder.functions.items():
        desc["functions"][fname] = {"c_name": f.name(), "inputs": f.name_in(), "outputs": f.name_out(),
                                    "doc": builder.docs[fname]}
    return desc


def _equations_md(spec, phases, resets, nd, nd_phases, defaults_groups):
    refs = spec.raw.get("references", {})
    env = {"name": spec.name, "title": spec.title, "thesis": spec.thesis, "sha": spec.sha256, "refs": refs}
    env["prescribed"] = [{"latex": f"{_latex(S(k))} = {_latex(v[0])}", "description": v[2]} for k, v in spec.prescribed.items()]
    env["parameters"] = [{"name": p.name, "unit": p.unit, "default": p.default, "description": p.description}
                         for p in spec.parameters]
    out = []
    for name, ph in phases.items():
        M = [(i + 1, j + 1, _latex(ph.M[i, j])) for i in range(ph.n) for j in range(i, ph.n)]
        h = [(i + 1, _latex(ph.h[i])) for i in range(ph.n)]
        cts = []
        for c in ph.contacts:
            if c.kind in ("pin", "slide"):
                cts.append({"name": c.name, "kind": c.kind, "A": _latex(c.A), "bias": _latex(c.bias),
                            "sliding": c.sliding, "mu": _latex(c.friction) if c.friction is not None else None})
            else:
                cts.append({"name": c.name, "kind": c.kind,
                            # over the budget: -J^-T Q_leg is written as the solve it is at run time
                            "leg": _latex(c.leg_lambda) if c.leg_system is None else
                            f"\\left({_latex(c.leg_system.A)}\\right)^{{-1}} {_latex(c.leg_system.b)}"})
        emb = [(_latex(S(k)), _latex(v)) for k, v in spec.phases[name].embedding.items()]
        out.append({"name": name, "description": spec.phases[name].description, "state": ph.state, "M": M, "h": h,
                    "contacts": cts, "torque": [(k, _latex(v)) for k, v in ph.torque.items()],
                    "T": _latex(ph.T), "V": _latex(ph.V), "embedding": emb,
                    "ref": refs.get(f"phase_{name}", "")})
    env["phases"] = out
    env["guards"] = [{"name": g.name, "phase": g.phase, "direction": g.direction,
                      "expr": _latex(g.expr) + "".join(f"$ where ${_latex(e)} > 0" if i == 0 else f"$, ${_latex(e)} > 0"
                                                       for i, e in enumerate(g.enabled)),
                      "then": (f"`{g.next}` via reset `{g.reset}`" if g.outcome is None else f"outcome `{g.outcome}`")}
                     for g in spec.guards.values()]
    rl = []
    for gname, rm in resets.items():
        src = phases[rm.source]
        dst = phases[rm.target]
        impact = None
        if rm.impact_qd is not None:
            impact = [(_latex(q), _latex(v)) for q, v in zip(src.qd, rm.impact_qd)]
        systems = [{"what": ls.what, "x": _latex(sp.Matrix(ls.unknowns)), "A": _latex(ls.A), "b": _latex(ls.b)}
                   for ls in rm.solves]
        rl.append({"name": gname, "kind": rm.kind, "source": rm.source, "target": rm.target, "impact": impact,
                   "systems": systems,
                   "map": [(_symbol_latex(n), _latex(v)) for n, v in zip(dst.state, rm.state_map)],
                   "ref": refs.get(f"reset_{gname}", "")})
    env["resets"] = rl
    env["sections"] = [{"name": s.name, "guard": s.guard, "state": s.state, "description": s.description}
                       for s in spec.sections.values()]
    env["scales"] = {k: _latex(v) for k, v in spec.scales.items()}
    env["nparams"], env["rank"], env["count"] = len(spec.parameters), nd.rank, nd.count
    env["groups"] = [{"latex": _latex(S(g.name)), "expr": _latex(g.expr), "value": f"{v:.6g}", "solves": g.solves}
                     for g, v in zip(spec.groups, defaults_groups)]
    ndl = []
    for name, ndp in nd_phases.items():
        n = ndp.M.rows
        ndl.append({"name": name,
                    "M": [(i + 1, j + 1, _latex(ndp.M[i, j])) for i in range(n) for j in range(i, n)],
                    "h": [(i + 1, _latex(ndp.h[i])) for i in range(n)]})
    env["nd_phases"] = ndl
    return _TEMPLATES.get_template("equations.md.j2").render(**env)


_FUNC_DEF = re.compile(r"^[A-Za-z_][\w \*]*?\b(\w+)\(([^()]*)\) \{$", re.M)


def mark_unused_parameters(code: str) -> str:
    """Add (void)name; for parameters a generated C function never reads.

    CasADi's generated C leaves some work-array and memory arguments unused, which
    -Wextra -Werror rejects; naming them as used keeps the code warning-free
    without pragmas.
    """
    out, pos = [], 0
    for m in _FUNC_DEF.finditer(code):
        params = [a.strip() for a in m.group(2).split(",") if a.strip() and a.strip() != "void"]
        names = [re.split(r"[\s\*]+", a)[-1] for a in params]
        start = m.end()
        depth, i = 1, start
        while depth and i < len(code):
            depth += {"{": 1, "}": -1}.get(code[i], 0)
            i += 1
        body = code[start:i]
        unused = [n for n in names if not re.search(r"\b%s\b" % re.escape(n), body)]
        out.append(code[pos:start])
        if unused:
            out.append("\n" + "".join(f"  (void){n};\n" for n in unused).rstrip("\n"))
        pos = start
    out.append(code[pos:])
    return "".join(out)


def render_model(spec: Spec, clock: StageClock | None = None) -> dict:
    """All files of generated/<model>/ as {relative path: bytes}; `clock` times the stages."""
    clock = clock or StageClock(spec.name)
    phases, resets, nd, nd_phases, builder, section_phase = derive_model(spec, clock)
    drawing = build_drawing(builder)
    p0 = [p.default for p in spec.parameters]
    gvals = [float(v) for v in builder.functions["params_to_groups"](p0).full().ravel()]
    files = {}
    desc = _description(spec, phases, nd, builder, section_phase, gvals)
    if drawing is not None:
        desc["drawing"] = drawing
    if any(c.periodic for c in spec.coordinates):
        with clock("periodic coordinates check"):
            check_periodic_coordinates(spec, builder.functions, desc)
    check_mirrors(spec)
    files["model.json"] = (json.dumps(desc, indent=1, sort_keys=True) + "\n").encode()
    with clock("equations.md"):
        files["equations.md"] = _equations_md(spec, phases, resets, nd, nd_phases, gvals).encode()
    with clock("C code of the functions"):
        _functions_code(spec, builder, files)
    hdr = _TEMPLATES.get_template("model.h.j2").render(
        name=spec.name, NAME=spec.name.upper(), guard=f"{spec.name.upper()}_MODEL_H",
        parameters=[{"name": p.name, "unit": p.unit, "description": p.description, "c_default": repr(p.default) if math.isfinite(p.default) else "INFINITY"}
                    for p in spec.parameters],
        phases=[{"name": n, "state": ph.state} for n, ph in phases.items()])
    files[f"{spec.name}_model.h"] = hdr.encode()
    # the compiled hybrid engine (issue 8): its own CasADi functions and the C99 stepper/map
    from .engine import render_engine
    with clock("compiled engine"):
        files.update(render_engine(spec.name, builder.functions, desc))
    manifest = {
        "model": spec.name, "spec": f"modelgen/specs/{spec.path.name}", "spec_sha256": spec.sha256,
        "generator": {"modelgen": GENERATOR_VERSION, "sympy": sp.__version__, "casadi": ca.__version__,
                      "jinja2": jinja2.__version__},
        "parameters": {p.name: {"unit": p.unit, "default": p.default} for p in spec.parameters},
        "files": {k: hashlib.sha256(v).hexdigest() for k, v in sorted(files.items())},
        "function_order": sorted(builder.functions),
    }
    files["manifest.json"] = (json.dumps(manifest, indent=1, sort_keys=True) + "\n").encode()
    return files


def _functions_code(spec, builder, files):
    """functions.casadi and <model>_functions.{c,h} into `files`."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "functions.casadi")
        ser = ca.FileSerializer(path)
        for fname in sorted(builder.functions):
            ser.pack(builder.functions[fname])
        del ser
        files["functions.casadi"] = Path(path).read_bytes()
        cname = f"{spec.name}_functions"
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg = ca.CodeGenerator(cname + ".c", {"with_header": True})
            for fname in sorted(builder.functions):
                cg.add(builder.functions[fname])
            cg.generate()
            files[cname + ".c"] = mark_unused_parameters(Path(cname + ".c").read_text()).encode()
            files[cname + ".h"] = Path(cname + ".h").read_bytes()
        finally:
            os.chdir(cwd)


def write_model(model: str, out_root: Path = GENERATED, check: bool = False, log=None):
    """Regenerate one built-in model. With check=True nothing is written; returns the stale paths.
    `log`: a stream for the time of each derivation stage (climb derive: stderr)."""
    return write_spec(spec_path(model), out_root, check, log)


def write_spec(path, out_root: Path = GENERATED, check: bool = False, log=None):
    """Derive the spec at `path` into out_root/<model name>/; returns the stale (or written) paths."""
    clock = StageClock(Path(path).stem, log)
    with clock("reading the spec"):
        spec = load_spec(path)
    clock.model = spec.name
    files = render_model(spec, clock)
    out = Path(out_root) / spec.name
    stale = []
    for rel, data in sorted(files.items()):
        target = out / rel
        if not target.exists() or target.read_bytes() != data:
            stale.append(str(target))
            if not check:
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
    if out.exists():
        for extra in sorted(out.iterdir()):
            if extra.name not in files and extra.is_file():
                stale.append(str(extra))
                if not check:
                    extra.unlink()
    return stale
