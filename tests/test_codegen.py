"""Code generation: generated/ is what the specs give, byte for byte; every generated C file
compiles warning-free in strict C99 without heap use, and a C harness linked with it agrees
with the CasADi functions; the emitted functions agree with the sympy derivation."""
from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import sys

import casadi as ca
import jinja2
import numpy as np
import pytest
import sympy as sp

from conftest import MODELS, ROOT, derived, ev, model, rng, spec

GEN = ROOT / "generated"
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]


@pytest.fixture(scope="session")
def derive_check_cli():
    """`climb derive --all --check` started in the background (2 cores: it runs while this
    process renders the models itself)."""
    proc = subprocess.Popen([sys.executable, "-m", "climb.cli", "derive", "--all", "--check"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    yield proc
    if proc.poll() is None:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="session")
def rendered(derive_check_cli):
    from climb.modelgen.emit import render_model
    return {name: render_model(spec(name)) for name in MODELS}


@pytest.fixture(scope="session")
def gcc():
    exe = shutil.which("gcc")
    assert exe, "gcc is required for the code-generation tests"
    return exe


# -- reproducibility ---------------------------------------------------------------------
def test_cli_derive_all_check_passes_on_committed_tree(derive_check_cli, rendered):
    out, err = derive_check_cli.communicate(timeout=300)
    assert derive_check_cli.returncode == 0, err
    assert "Traceback" not in err
    for name in MODELS:
        assert re.search(rf"^{name}: 0 file\(s\) stale", err, re.M), err


@pytest.mark.parametrize("name", MODELS)
def test_render_equals_committed_files(rendered, name):
    files = rendered[name]
    on_disk = {p.name: p.read_bytes() for p in (GEN / name).iterdir() if p.is_file()}
    assert set(files) == set(on_disk) == {"functions.casadi", f"{name}_functions.c", f"{name}_functions.h",
                                          f"{name}_model.h", "equations.md", "model.json", "manifest.json",
                                          # the compiled hybrid engine (tests/test_engine.py)
                                          f"{name}_engine.c", f"{name}_engine.h",
                                          f"{name}_engine_functions.c", f"{name}_engine_functions.h"}
    for rel, data in files.items():
        assert data == on_disk[rel], rel


def test_second_render_in_one_process_is_identical_and_write_model_check_is_clean(rendered):
    """write_model(check=True) derives each model again in this process (timing-free: it only
    has to finish) and compares with generated/; the first render equals generated/ too
    (test above), so the two renders are byte-identical."""
    from climb.modelgen.emit import render_model, write_model
    for name in MODELS:
        assert write_model(name, check=True) == [], name
    again = render_model(spec("dtar"))  # and directly, for the cheapest model
    assert again == rendered["dtar"]


def test_write_model_writes_into_a_fresh_tree(tmp_path, rendered):
    from climb.modelgen.emit import write_model
    stale = write_model("dtar", out_root=tmp_path)
    assert sorted(stale) == sorted(str(tmp_path / "dtar" / f) for f in rendered["dtar"])
    for rel, data in rendered["dtar"].items():
        assert (tmp_path / "dtar" / rel).read_bytes() == data
    (tmp_path / "dtar" / "leftover.txt").write_text("x")
    assert write_model("dtar", out_root=tmp_path, check=True) == [str(tmp_path / "dtar" / "leftover.txt")]


@pytest.mark.parametrize("name", MODELS)
def test_manifest_hashes_versions_and_no_timestamps(rendered, name):
    files = rendered[name]
    man = json.loads(files["manifest.json"])
    assert man["generator"]["sympy"] == sp.__version__ == "1.14.0"
    assert man["generator"]["casadi"] == ca.__version__ == "3.7.2"
    assert man["generator"]["jinja2"] == jinja2.__version__
    assert man["spec_sha256"] == hashlib.sha256((ROOT / "modelgen" / "specs" / f"{name}.toml").read_bytes()).hexdigest()
    for rel, h in man["files"].items():
        assert hashlib.sha256(files[rel]).hexdigest() == h
    assert set(man["files"]) == set(files) - {"manifest.json"}
    assert man["function_order"] == sorted(model(name).functions)
    stamp = re.compile(rb"\b20\d\d-[01]\d-[0-3]\d\b|\b\d\d:\d\d:\d\d\b")
    for rel, data in files.items():
        if rel != "functions.casadi":
            assert not stamp.search(data), rel


def test_mark_unused_parameters_adds_void_casts_only_for_unused():
    from climb.modelgen.emit import mark_unused_parameters
    code = "static int f(const double* a, double* b, int mem) {\n  b[0] = a[0];\n  return 0;\n}\n"
    out = mark_unused_parameters(code)
    assert "(void)mem;" in out and "(void)a;" not in out and "(void)b;" not in out
    assert mark_unused_parameters(out) == out or out.count("(void)mem;") == 1


# -- C ------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def objects(gcc, tmp_path_factory):
    """Each generated C file compiled on its own with the strict flags."""
    out = tmp_path_factory.mktemp("obj")
    objs = {}
    for name in MODELS:
        src = GEN / name / f"{name}_functions.c"
        obj = out / f"{name}.o"
        r = subprocess.run([gcc, *CFLAGS, "-c", str(src), "-o", str(obj)], capture_output=True, text=True)
        objs[name] = (r.returncode, r.stderr, obj)
    return objs


@pytest.mark.parametrize("name", MODELS)
def test_generated_c_compiles_strict_c99(objects, name):
    rc, err, obj = objects[name]
    assert rc == 0 and err.strip() == "", err
    assert obj.exists()


HEAP = re.compile(r"\b(malloc|calloc|realloc|free)\s*\(")


@pytest.mark.parametrize("name", MODELS)
def test_generated_c_uses_no_heap(name):
    for f in (f"{name}_functions.c", f"{name}_functions.h", f"{name}_model.h"):
        text = (GEN / name / f).read_text()
        assert not HEAP.search(text), (f, HEAP.search(text).group(0))


def harness_functions(name):
    """rhs of every phase, every guard and reset (the first of each at least), contact forces."""
    m = model(name)
    keys = [f"{ph}_rhs" for ph in m.desc["phases"]]
    keys += [k for k in m.functions if k.startswith("guard_") and not k.endswith(("_jac", "_enabled"))][:2]
    keys += [k for k in m.functions if k.startswith("reset_") and not k.endswith("_jac")][:2]
    keys += [k for k in m.functions if k.endswith("_contact_force")]
    keys += [k for k in m.functions if k.endswith("_rhs_nd")][:1]
    return keys


def random_inputs(m, key, r):
    f = m.functions[key]
    sizes = [f.size1_in(i) for i in range(f.n_in())]
    ins = []
    if f.name_in(0) in ("x", "xhat"):
        phase = key[:-len("_rhs_nd")] if key.endswith("_rhs_nd") else key.split("_")[0]
        if key.startswith(("guard_", "reset_")):
            g = key.split("_", 1)[1]
            phase = m.desc["guards"][g]["phase"]
        state = m.desc["phases"][phase]["state"]
        d = m.default_params()
        d[~np.isfinite(d)] = 1.0      # a friction coefficient's inf: the slip modes need a finite one
        p = d * r.uniform(0.8, 1.25, len(m.param_names))
        scale = ev(m.functions[f"{phase}_state_scale"], p)
        x = r.uniform(-1, 1, len(state)) * (1 if f.name_in(0) == "xhat" else scale)
        for i, s in enumerate(state):
            if s == "zeta":
                x[i] = r.uniform(0.3, 1.0) * (1 if f.name_in(0) == "xhat" else scale[i])
            if s == "tau":
                x[i] = r.uniform(0, 2 * np.pi)
        second = m.groups(p) if f.name_in(1) == "groups" else p
        ins = [x, second]
    assert [len(v) for v in ins] == sizes, key
    return ins


C_MAIN = """#include <stdio.h>
#include "{name}_functions.h"

static int read_vec(FILE* f, casadi_real* v, int n) {{
  int i;
  for (i = 0; i < n; ++i) if (fscanf(f, "%lf", &v[i]) != 1) return 1;
  return 0;
}}

int main(int argc, char** argv) {{
  FILE* in;
  int k, i;
  if (argc < 2) return 3;
  in = fopen(argv[1], "r");
  if (!in) return 4;
  printf("harness %s\\n", "{name}");
{blocks}
  fclose(in);
  return 0;
}}
"""

C_BLOCK = """  {{
    casadi_real in0[{n0}], in1[{n1}];
{res_decl}
    const casadi_real* arg[{c}_SZ_ARG];
    casadi_real* res[{c}_SZ_RES];
    casadi_int iw[{c}_SZ_IW > 0 ? {c}_SZ_IW : 1];
    casadi_real w[{c}_SZ_W > 0 ? {c}_SZ_W : 1];
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    if ({c}_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 5;
    if (sz_arg > {c}_SZ_ARG || sz_res > {c}_SZ_RES || sz_iw > {c}_SZ_IW || sz_w > {c}_SZ_W) return 6;
    for (k = 0; k < {npts}; ++k) {{
      if (read_vec(in, in0, {n0}) || read_vec(in, in1, {n1})) return 7;
      arg[0] = in0; arg[1] = in1;
{res_set}
      if ({c}(arg, res, iw, w, 0)) return 8;
      printf("{key}");
{res_print}
      printf("\\n");
    }}
  }}
"""


@pytest.mark.parametrize("name", MODELS)
def test_c_harness_agrees_with_casadi(objects, gcc, tmp_path, name, full):
    rc, err, obj = objects[name]
    assert rc == 0, err
    m = model(name)
    npts = 50 if full else 20
    r = rng(30)
    keys = harness_functions(name)
    blocks, lines, expected = [], [], []
    for key in keys:
        f = m.functions[key]
        c = m.desc["functions"][key]["c_name"]
        assert c == f.name()
        nnz = [f.nnz_out(i) for i in range(f.n_out())]
        res_decl = "\n".join(f"    casadi_real r{i}[{max(n, 1)}];" for i, n in enumerate(nnz))
        res_set = "\n".join(f"      res[{i}] = r{i};" for i in range(len(nnz)))
        res_print = "\n".join(f"      for (i = 0; i < {n}; ++i) printf(\" %.17g\", r{j}[i]);"
                              for j, n in enumerate(nnz))
        blocks.append(C_BLOCK.format(c=c, key=key, n0=f.nnz_in(0), n1=f.nnz_in(1), npts=npts,
                                     res_decl=res_decl, res_set=res_set, res_print=res_print))
        for _ in range(npts):
            x, p = random_inputs(m, key, r)
            lines.append(" ".join(repr(float(v)) for v in np.concatenate([x, p])))
            outs = f(x, p)
            outs = outs if isinstance(outs, (list, tuple)) else [outs]
            expected.append((key, np.concatenate([np.array(ca.DM(o).nonzeros(), dtype=float) for o in outs])))
    (tmp_path / "points.txt").write_text("\n".join(lines) + "\n")
    main = tmp_path / "main.c"
    main.write_text(C_MAIN.format(name=name, NAME=name.upper(), blocks="".join(blocks)))
    exe = tmp_path / "harness"
    r_cc = subprocess.run([gcc, *CFLAGS, f"-I{GEN / name}", str(main), str(obj), "-lm", "-o", str(exe)],
                          capture_output=True, text=True)
    assert r_cc.returncode == 0 and not r_cc.stderr.strip(), r_cc.stderr
    run = subprocess.run([str(exe), str(tmp_path / "points.txt")], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, (run.returncode, run.stderr)
    out = run.stdout.splitlines()
    assert out[0] == f"harness {name}"
    rows = out[1:]
    assert len(rows) == len(expected)
    for row, (key, want) in zip(rows, expected):
        parts = row.split()
        assert parts[0] == key
        got = np.array([float(v) for v in parts[1:]])
        assert got.shape == want.shape, key
        assert np.all(np.abs(got - want) <= 1e-12 * np.maximum(1.0, np.abs(want))), (key, got, want)


@pytest.mark.parametrize("name", MODELS)
def test_model_header_compiles_strict_c99(gcc, tmp_path, name):
    """<model>_model.h is usable from C: included next to <model>_functions.h, its macros
    and defaults compile with the strict flags."""
    N = name.upper()
    src = tmp_path / "use_header.c"
    src.write_text(f'#include "{name}_functions.h"\n#include "{name}_model.h"\n'
                   f"int main(void) {{ return (int)({name}_default_params[0] * 0.0) + {N}_N_PARAMS - {N}_N_PARAMS; }}\n")
    r = subprocess.run([gcc, *CFLAGS, f"-I{GEN / name}", "-c", str(src), "-o", str(tmp_path / "u.o")],
                       capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr


@pytest.mark.parametrize("name", MODELS)
def test_model_header_layouts_match_model_json(name):
    """<model>_model.h: parameter indices and defaults and state indices as in model.json."""
    m = model(name)
    text = (GEN / name / f"{name}_model.h").read_text()
    N = name.upper()
    macros = re.findall(r"^#define (\w+)", text, re.M)
    dup = sorted({k for k in macros if macros.count(k) > 1})
    assert not dup, f"{name}_model.h defines {', '.join(dup)} more than once (case-folded names collide)"
    assert re.search(rf"#define {N}_N_PARAMS {len(m.param_names)}\b", text)
    for i, pn in enumerate(m.param_names):
        assert re.search(rf"#define {N}_P_{pn} {i}\b", text), pn
    defaults = re.findall(r"^\s+([-+0-9.eE]+|INFINITY),? /\* (\w+) \*/", text, re.M)
    assert [d[1] for d in defaults] == m.param_names
    assert np.array_equal([np.inf if d[0] == "INFINITY" else float(d[0]) for d in defaults], m.default_params())
    for ph, d in m.desc["phases"].items():
        assert re.search(rf"#define {N}_{ph.upper()}_NX {len(d['state'])}\b", text)
        for i, s in enumerate(d["state"]):
            assert re.search(rf"#define {N}_{ph.upper()}_X_{s} {i}\b", text), (ph, s)


# -- emitted functions vs the sympy derivation -------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_emitted_mass_matrix_and_bias_equal_sympy_phase_model(name):
    m = model(name)
    phases, _ = derived(name)
    r = rng(31)
    for phname, ph in phases.items():
        st = m.desc["phases"][phname]["state"]
        for _ in range(5):
            p = m.default_params() * r.uniform(0.8, 1.25, len(m.param_names))
            x, _p = random_inputs(m, f"{phname}_rhs", r)
            vals = {sp.Symbol(k, real=True): v for k, v in zip(m.param_names, p)}
            vals.update({sp.Symbol(k, real=True): v for k, v in zip(st, x)})
            num = lambda e: float(sp.sympify(e).xreplace(ph.prescribed_subs).xreplace(vals))
            M = np.array([[num(ph.M[i, j]) for j in range(ph.n)] for i in range(ph.n)])
            h = np.array([num(ph.h[i]) for i in range(ph.n)])
            assert np.allclose(np.array(m.functions[f"{phname}_mass_matrix"](x, p)), M, rtol=1e-12, atol=1e-14)
            assert np.allclose(ev(m.functions[f"{phname}_bias"], x, p), h, rtol=1e-11,
                               atol=1e-12 * max(1.0, np.abs(h).max()))
            E = num(ph.T + ph.V)
            assert ev(m.functions[f"{phname}_energy"], x, p)[0] == pytest.approx(E, rel=1e-12, abs=1e-14)
