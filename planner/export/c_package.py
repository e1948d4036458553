"""`climb export-c MODEL --out DIR`: a self-contained C package of a model's compiled engine.

It lives in planner (not modelgen) because it needs no sympy and everything from the
planner: the golden vectors are computed by the CasADi Simulator (planner.sim.hybrid), the
AD monodromy (planner.sim.poincare.monodromy) and the fixed-step flows (planner.sim.integrate),
an implementation independent of the C engine; the sources are the files `climb derive`
already emitted into generated/<model>/.

The package: the engine sources, <model>_poincare.c (the example program), <model>_test.c
with <model>_golden.h (the golden vectors, each kind with its tolerance, and the real-time
stepper's contract), run_tests.sh (the golden test and the example program on good and bad
input), a Makefile (host: all, test, sanitize, float, check-single, bench; Cortex-M4F:
TARGET=cortex-m4f, qemu-test; report) and a CMakeLists.txt with a toolchain file
(cmake/cortex-m4f.cmake), the bare-metal start and linker script (target/cortex-m4f/),
<model>_loop.c (the README's controller loop on the target) and <model>_cost.c (instructions
and stack on the target under QEMU), and a README with the measured sizes, stack, cost on the
target and the float build's accuracy (planner.export.report runs `make report` at export).
"""
from __future__ import annotations

import math
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import jinja2
import numpy as np

from ..sim.model import Model, ModelError
from ..sim.poincare import NoOrbit, Section, monodromy, poincare_map
from ..sim.shooting import default_guesses, find_fixed_point
from .report import fmt, host_rows, run_report, target_rows

TEMPLATES = jinja2.Environment(
    loader=jinja2.FileSystemLoader(str(Path(__file__).resolve().parents[2] / "modelgen" / "templates")),
    keep_trailing_newline=True, undefined=jinja2.StrictUndefined)
TEMPLATES.filters["n"] = fmt

TOL = {"map": 1e-8, "time": 1e-8, "mono": 1e-6, "flow": 1e-7,
       # float builds (rtol 1e-5, atol 1e-6): bounds set from the errors measured at export (see README)
       "map_float": 5e-3, "time_float": 1e-3, "mono_float": 5e-2, "flow_float": 5e-3}


def _c(v):
    """A double literal that round-trips (NaN never reaches the golden file; +inf only as a
    parameter whose range admits it, a friction coefficient: C99's INFINITY)."""
    v = float(v)
    if v == math.inf:
        return "INFINITY"
    if not math.isfinite(v):
        raise ValueError("non-finite golden value")
    r = repr(v)
    return r if ("." in r or "e" in r) else r + ".0"


def _pad(vals, n):
    vals = [float(v) for v in vals]
    return [_c(v) for v in vals] + ["0.0"] * (n - len(vals))


def _golden_maps(m: Model, p, notes):
    """Golden maps of every section: the fixed point (when one is found), the best points of the
    search box, a 3-leap run and points whose map ends in a named outcome."""
    maps = []
    from scipy.stats import qmc
    for si, sname in enumerate(m.desc["section_order"]):
        sec = Section(m, sname)
        ns = len(sec.state_names)
        pts = []
        guesses = default_guesses(m, sec, p, samples=32, keep=2)
        try:
            o = find_fixed_point(m, sname, p, guesses=guesses or None)
            pts.append((np.array(o.points[0]), 1, f"section {sname}: the period-1 fixed point"))
        except NoOrbit as exc:
            notes.append(f"section {sname}: no fixed point at these parameters ({exc})")
        for g in guesses[:2]:
            pts.append((np.array(g), 1, f"section {sname}: a point of the search box"))
        if pts:
            pts.append((pts[0][0], 3, f"section {sname}: three leaps"))
        box = m.functions.get(f"section_{sname}_search_box")
        off = []
        if box is not None:
            lo, hi = (np.array(v).ravel() for v in box(p))
            mid, half = (lo + hi) / 2, (hi - lo)
            sample = qmc.Sobol(ns, scramble=True, seed=5).random(32) if ns > 1 else \
                ((np.arange(32) + 0.5) / 32)[:, None]
            seen = set()
            for u in sample:
                s = mid - half + 2 * half * u
                try:
                    r = poincare_map(m, sec, s, p, engine="casadi")
                except ModelError:
                    # no state on the section there (e.g. the SLIP apex above its energy level)
                    if "invalid_input" not in seen:
                        seen.add("invalid_input")
                        off.append((s, f"section {sname}: a point off the section"))
                    continue
                if not r.ok and r.outcome not in seen and len(seen) < 2:
                    seen.add(r.outcome)
                    pts.append((s, 1, f"section {sname}: ends as {r.outcome}"))
        for s, note in off:
            maps.append({"section": si, "leaps": 1, "outcome": "invalid_input", "s": s, "p": p, "note": note,
                         "fixed": False, "image": np.zeros(ns), "event_t": [], "has_monodromy": 0,
                         "monodromy": np.zeros(ns * ns), "sname": sname})
        for s, leaps, note in pts:
            r = poincare_map(m, sec, s, p, leaps=leaps, engine="casadi")
            g = {"section": si, "leaps": leaps, "outcome": r.outcome, "s": s, "p": p, "note": note,
                 "fixed": "fixed point" in note,
                 "image": r.s if r.ok else np.zeros(ns), "event_t": [e.t for e in r.trajectory.events],
                 "has_monodromy": 0, "monodromy": np.zeros(ns * ns), "sname": sname}
            if r.ok:
                M = monodromy(m, sec, r.trajectory, s, p)
                g["has_monodromy"], g["monodromy"] = 1, M.ravel(order="F")
            maps.append(g)
    return maps


def _golden_flows(m: Model, p, maps):
    """Real-time stepping goldens: the state after k control periods, from planner's flows."""
    from ..sim.integrate import phase_flow
    phases = m.desc["phase_order"]
    ts_min = min(phase_flow(m, ph).time_step(p) for ph in phases)
    first = next((g for g in maps if g["outcome"] == "completed" and g["leaps"] == 1), None)
    if first is not None:
        sec = Section(m, first["sname"])
        x0 = np.array(sec.to_state(first["s"], p)).ravel()
        r = poincare_map(m, sec, first["s"], p, engine="casadi")
        events = [e for e in r.trajectory.events]
        D = events[-1].t
        start_phase = sec.phase
        note = f"{start_phase} from the {first['sname']} point of the first golden map, over one map"
    else:
        start_phase = phases[0]
        scale = np.array(m.functions[f"{start_phase}_state_scale"](p)).ravel()
        n = len(scale)
        x0 = scale * np.r_[np.full(n // 2, 0.3), np.zeros(n - n // 2)]
        events = []
        D = 20 * phase_flow(m, start_phase).time_step(p) * 12
        note = f"{start_phase} from 0.3 of the state scale, over 20 time scales"
    periods = 40
    dt = D / periods
    substeps = max(1, math.ceil(dt / (ts_min / 2)))
    checks = []
    for k in (9, 19, 29, 39):
        T = k * dt
        prev = [e for e in events if e.t < T]
        if any(abs(e.t - T) < 1e-6 * D for e in events):
            continue
        if prev:
            ph, xs, t0 = prev[-1].next_phase, prev[-1].x_plus, prev[-1].t
        else:
            ph, xs, t0 = start_phase, x0, 0.0
        fl = phase_flow(m, ph)
        xa = np.r_[xs, 0.0] if fl.has_work else np.asarray(xs, float)
        x = fl.flow(xa, p, T - t0)[:fl.nx]
        checks.append((k, phases.index(ph), x))
    nxm = max(len(m.desc["phases"][ph]["state"]) for ph in phases)
    return [{"phase": phases.index(start_phase), "x0": _pad(x0, nxm), "p": [_c(v) for v in p], "dt": _c(dt),
             "substeps": substeps, "n_checks": len(checks), "note": note,
             "check_period": [c[0] for c in checks] + [0] * (8 - len(checks)),
             "check_phase": [c[1] for c in checks] + [0] * (8 - len(checks)),
             "check_x": [_pad(c[2], nxm) for c in checks] + [["0.0"] * nxm] * (8 - len(checks))}]


def _cli_cases(m: Model, maps, settings_args):
    cases = []
    sections = m.desc["section_order"]
    if not sections:
        return [{"note": "no sections: the program says so", "status": 2, "pattern": '"error"', "args": "--point 0"}]
    done = next((g for g in maps if g["outcome"] == "completed" and g["leaps"] == 1), None)
    s0 = done["s_raw"] if done else np.zeros(len(m.desc["sections"][sections[0]]["state"]))
    sn = done["sname"] if done else sections[0]
    pt = ",".join(repr(float(v)) for v in s0)
    base = f"{settings_args} --section {sn}".strip()
    if done:
        cases.append({"note": "a completed map", "status": 0, "pattern": '"outcome": "completed"',
                      "args": f"{base} --point {pt}"})
        cases.append({"note": "with the monodromy", "status": 0, "pattern": '"monodromy": [[',
                      "args": f"{base} --point {pt} --monodromy"})
        cases.append({"note": "the thesis's contact reading", "status": 0, "pattern": '"outcome": "completed"',
                      "args": f"{base} --point {pt} --thesis-contact"})
        if done.get("fixed"):
            cases.append({"note": "five leaps from the fixed point", "status": 0, "pattern": '"outcome": "completed"',
                          "args": f"{base} --point {pt} --leaps 5"})
    for g in maps:
        if g["outcome"] != "completed" and g["leaps"] == 1:
            gp = ",".join(repr(float(v)) for v in g["s_raw"])
            cases.append({"note": f"a map that ends as {g['outcome']}", "status": 1,
                          "pattern": f'"outcome": "{g["outcome"]}"',
                          "args": f"{settings_args} --section {g['sname']} --point {gp}".strip()})
    p0 = m.param_names[0]
    bad = [("an unknown parameter", f"--set no_such_parameter=1 {base} --point {pt}", "unknown parameter"),
           ("a NaN parameter", f"--set {p0}=nan {base} --point {pt}", "finite"),
           ("a parameter that is not a number", f"--set {p0}=abc {base} --point {pt}", "finite"),
           ("a NaN in the point", f"{base} --point {','.join(['nan'] * len(s0))}", "finite"),
           ("a point with too few values", f"{base} --point {','.join(['0'] * (len(s0) - 1)) or ','}", "error"),
           ("a point with too many values", f"{base} --point {','.join(['0'] * (len(s0) + 5))}", "error"),
           ("an unknown section", f"--section no_such_section --point {pt}", "unknown section"),
           ("no point", base, "--point is required"),
           ("a bad leap count", f"{base} --point {pt} --leaps 0", "--leaps"),
           ("an unknown argument", f"{base} --point {pt} --frobnicate 1", "unknown argument"),
           ("a negative friction coefficient", f"{base} --point {pt} --friction -1", "--friction")]
    for note, args, pat in bad:
        cases.append({"note": note, "status": 2, "pattern": pat, "args": args})
    return cases


def _float_accuracy(out: Path, name: str):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "t"
        r = subprocess.run([cc, "-std=c99", "-O2", "-Dcasadi_real=float", "-o", str(exe), f"{name}_test.c",
                            f"{name}_engine.c", f"{name}_engine_functions.c", "-lm"],
                           capture_output=True, text=True, cwd=out)
        if r.returncode != 0:
            return None
        r = subprocess.run([str(exe), "--report"], capture_output=True, text=True, timeout=600)
        line = next((ln for ln in r.stdout.splitlines() if ln.startswith("largest errors")), None)
        return line


def export_c(m: Model, out, settings=None) -> dict:
    """Write the package into `out`; returns a summary (files, cases, size, stack, float accuracy)."""
    out = Path(out)
    name = m.name
    src = [m.path / f"{name}_engine.c", m.path / f"{name}_engine.h", m.path / f"{name}_engine_functions.c",
           m.path / f"{name}_engine_functions.h"]
    missing = [str(f) for f in src if not f.exists()]
    if missing:
        raise ModelError(f"model {name} has no engine sources ({missing[0]}); rerun climb derive")
    p = m.with_params(settings or {})
    out.mkdir(parents=True, exist_ok=True)
    for f in src:
        shutil.copyfile(f, out / f.name)
    notes = []
    maps = _golden_maps(m, p, notes)
    flows = _golden_flows(m, p, maps)
    ns_max = max([len(s["state"]) for s in m.desc["sections"].values()] + [1])
    max_ev = max([len(g["event_t"]) for g in maps] + [1])
    for g in maps:
        g["s_raw"] = np.asarray(g["s"], float)
        g["s"] = _pad(g["s"], ns_max)
        g["p"] = [_c(v) for v in g["p"]]
        g["image"] = _pad(g["image"], ns_max)
        g["n_events"] = len(g["event_t"])
        g["event_t"] = _pad(g["event_t"], max_ev)
        g["monodromy"] = _pad(g["monodromy"], ns_max * ns_max)
    settings_args = " ".join(f"--set {k}={repr(float(v))}" for k, v in zip(m.param_names, p)
                             if float(v) != float(m.default_params()[m.param_index(k)]))
    ctx = {"name": name, "NAME": name.upper(), "sections": m.desc["section_order"], "maps": maps, "flows": flows,
           "tol": {k: _c(v) for k, v in TOL.items()}, "max_events": max_ev,
           "cli": _cli_cases(m, maps, settings_args)}
    rendered = {f"{name}_poincare.c": "export_poincare.c.j2", f"{name}_test.c": "export_test.c.j2",
                f"{name}_bench.c": "export_bench.c.j2", f"{name}_loop.c": "export_loop.c.j2",
                f"{name}_cost.c": "export_cost.c.j2",
                f"{name}_golden.h": "export_golden.h.j2", "Makefile": "export_Makefile.j2",
                "CMakeLists.txt": "export_CMakeLists.txt.j2", "run_tests.sh": "export_run_tests.sh.j2",
                "report.sh": "export_report.sh.j2", "stack_chain.awk": "export_stack_chain.awk.j2",
                "linked_size.awk": "export_linked_size.awk.j2",
                "cmake/cortex-m4f.cmake": "export_toolchain.cmake.j2",
                "target/cortex-m4f/startup.c": "export_startup.c.j2",
                "target/cortex-m4f/mps2_an386.ld": "export_mps2_an386.ld.j2"}
    for fname, tpl in rendered.items():
        (out / fname).parent.mkdir(parents=True, exist_ok=True)
        (out / fname).write_text(TEMPLATES.get_template(tpl).render(**ctx))
    for script in ("run_tests.sh", "report.sh"):
        (out / script).chmod(0o755)
    report = run_report(out, notes)
    size_rows, stack = host_rows(report, name)
    float_line = _float_accuracy(out, name)
    readme = TEMPLATES.get_template("export_README.md.j2").render(
        **ctx, title=m.desc["title"], phase0=m.desc["phase_order"][0], params=list(zip(m.param_names, p)), notes=notes,
        size_rows=size_rows, stack=stack, target=target_rows(report, name),
        float_line=float_line, n_maps=len(maps), n_cli=len(ctx["cli"]),
        section_info=[(s, m.desc["sections"][s]["state"]) for s in m.desc["section_order"]],
        outcomes=_outcomes(out / f"{name}_engine.h", name))
    (out / "README.md").write_text(readme)
    return {"model": name, "out": str(out), "files": sorted(f.name for f in out.iterdir()),
            "golden_maps": len(maps), "cli_cases": len(ctx["cli"]), "notes": notes,
            "stack_bytes": {e: b[0] for e, b in stack.items()} or None, "float_accuracy": float_line,
            "report": report}


def _outcomes(header: Path, name: str):
    text = header.read_text()
    block = text[text.index(f"enum {name}_outcome"):]
    block = block[:block.index("};")]
    return re.findall(rf"{name.upper()}_(\w+) = \d+", block)
