"""The exported engine as firmware (issue 19), against sources independent of it:

* single precision: `nm` on every model's float objects (host, and Cortex-M4F where
  arm-none-eabi-gcc is installed) finds no double libm function and no soft-double helper,
  where the double objects of the same sources do call them (the check can fail);
* the golden tests (vectors from the Python side) in qemu-system-arm on the mps2-an386, float
  and double, for every model, and the example loop on the real-time-only engine;
* the report's instruction counts (QEMU -icount, calibrated on a loop of known length) against
  the issue's floors for DSAC and ParkourBot at 1 ms, 4 substeps, float;
* the real-time stepper through ctypes over a sweep of substeps, event budgets and control
  periods (0 to 2 events a period) against the scipy reference simulator of test_hybrid:
  events per period, the state, the time, the outcomes, the right-hand sides against the
  README's formula 1 + 12 S + 16 m + 3.
Without arm-none-eabi-gcc and qemu-system-arm the target tests are skipped (the reason says how
to install them); .ci/run installs them.
"""
from __future__ import annotations

import ctypes as C
import json
import re
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from conftest import MODELS, ROOT
from test_export import _cmake, exported
from test_hybrid import RefSim, gait

HAVE_TARGET = bool(shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm"))
needs_target = pytest.mark.skipif(
    not HAVE_TARGET, reason="arm-none-eabi-gcc or qemu-system-arm missing "
    "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")
DOUBLE_LIBM = {"sin", "cos", "sincos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp",
               "expm1", "log", "log10", "log1p", "sqrt", "cbrt", "pow", "hypot", "fabs", "fmod", "fmin", "fmax",
               "floor", "ceil", "round", "trunc", "copysign", "erf", "erfc"}


def rt_max_rhs(substeps, max_events):
    """The README's worst case of one rt_advance call, restated here."""
    return 1 + 12 * substeps + 16 * max_events + 3


def undefined_symbols(nm, objects):
    r = subprocess.run([nm, "-u", *map(str, objects)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return {ln.split()[-1] for ln in r.stdout.splitlines() if ln.strip() and not ln.endswith(":")}


def double_symbols(symbols):
    return sorted(s for s in symbols if s in DOUBLE_LIBM or s.startswith("__aeabi_d")
                  or re.fullmatch(r"__aeabi_[fiul]2d|__extendsfdf2|__truncdfsf2|__(add|sub|mul|div)df3", s))


def built_objects(out, target, real):
    b = out / "build" / f"{target}-{real}"
    objs = [b / f"{out.name}_engine.o", b / f"{out.name}_engine_functions.o", b / "rt" / f"{out.name}_engine.o"]
    r = subprocess.run(["make", "-s", f"TARGET={target}", f"REAL={real}", *map(lambda o: str(o.relative_to(out)), objs)],
                       cwd=out, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return objs


@pytest.mark.parametrize("name", MODELS)
def test_float_objects_call_no_double_function(name, export_root):
    """-Dcasadi_real=float compiles every libm call to its float version and every literal to a
    float (CLIMB_F, CLIMB_R): nm on the float objects (the full and the real-time-only engine)
    lists float functions only, on the host and on the Cortex-M4F (no __aeabi_d* helper), while
    the double objects of the same sources list the double ones."""
    out, _ = exported(name, export_root)
    targets = [("host", "nm")] + ([("cortex-m4f", "arm-none-eabi-nm")] if shutil.which("arm-none-eabi-gcc") else [])
    for target, nm in targets:
        single = undefined_symbols(nm, built_objects(out, target, "float"))
        double = undefined_symbols(nm, built_objects(out, target, "double"))
        assert double_symbols(single) == [], (target, double_symbols(single))
        assert {"sqrtf", "sinf", "cosf", "sincosf"} & single, (target, sorted(single))
        assert double_symbols(double), (target, "the double build calls no double function: the check sees nothing")
        if target == "cortex-m4f":
            assert any(s.startswith("__aeabi_d") for s in double)
    r = subprocess.run(["make", "-s", "check-single"], cwd=out, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0 and "no double function" in r.stdout, r.stdout + r.stderr


@needs_target
@pytest.mark.parametrize("name", MODELS)
def test_golden_tests_pass_on_the_cortex_m4f_in_qemu(name, export_root):
    """make qemu-test: the golden test (maps, monodromy, real-time flows, the rt contract) and
    the example loop on the real-time-only engine, in float and in double; a failing golden
    check fails the make (the status of the emulated program)."""
    out, _ = exported(name, export_root)
    r = subprocess.run(["make", "-s", "qemu-test"], cwd=out, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert r.stdout.count("all checks passed") == 2 and r.stdout.count("rt_advance contract:") == 2
    loops = [json.loads(ln) for ln in r.stdout.splitlines() if ln.startswith('{"model"')]
    assert [lp["real"] for lp in loops] == ["float", "double"]
    report = json.loads((out / "report.json").read_text())
    for lp in loops:
        full_ws = report["cortex-m4f"][lp["real"]]["cost"]["workspace_bytes"]
        # the real-time-only workspace has no event log and no variational arrays
        assert 0 < lp["workspace_bytes"] < full_ws / 2, (lp, full_ws)
        assert lp["periods"] > 0 and lp["outcome"] not in ("invalid_input", "too_many_events")


@needs_target
@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_report_meets_the_real_time_floors_on_the_cortex_m4f(name, export_root):
    """The export's report (make report: QEMU -icount) at 1 ms, 4 substeps, float: a period
    without an event <= 60,000 instructions, with one <= 120,000; the counts are exact (a loop of
    2 instructions an iteration: 3000 and 1000 iterations differ by exactly 4000); the double
    build costs more; the README states the numbers."""
    out, summary = exported(name, export_root)
    report = summary["report"]
    assert report is not None and "cortex-m4f" in report, summary["notes"]
    costs = {real: report["cortex-m4f"][real]["cost"] for real in ("float", "double")}
    for real, c in costs.items():
        cal = c["calibration"]
        assert cal["spin_3000"] - cal["spin_1000"] == 4000 and 2000 <= cal["spin_1000"] <= 2020, cal
        assert c["counts"] == "instructions" and c["rt_period_us"] == 1000 and c["rt_substeps"] == 4
        assert c["rt_events_0"]["periods"] > 100 and c["rt_events_1"]["periods"] >= 1, c
        assert c["rt_rhs_bound"] == rt_max_rhs(4, c["rt_max_events"]) and c["rt_rhs_most"] <= c["rt_rhs_bound"]
        assert 0 < c["map"] and c["map_stack_bytes"] > c["rt_stack_bytes"] > 64
    f = costs["float"]
    print(f"{name} float: no event {f['rt_events_0']['most']}, one event {f['rt_events_1']['most']}, map {f['map']}")
    assert f["rt_events_0"]["most"] <= 60_000 and f["rt_events_1"]["most"] <= 120_000, f
    assert costs["double"]["rt_events_0"]["most"] > 5 * f["rt_events_0"]["most"]
    readme = (out / "README.md").read_text()
    assert f"{f['rt_events_0']['most']:,}" in readme and f"{f['rt_events_1']['most']:,}" in readme
    assert f"{report['cortex-m4f']['float']['loop']['workspace_bytes']:,} B" in readme


@needs_target
def test_cmake_toolchain_builds_and_ctest_runs_qemu(export_root):
    """cmake/cortex-m4f.cmake: the library, the real-time-only library, the golden test and the
    loop cross-compiled by CMake; ctest runs the golden test and the loop in QEMU."""
    cmake = _cmake()
    assert cmake, "cmake is needed for the CMake build (pip install cmake)"
    out, _ = exported("dsac", export_root)
    build = out / "build-m4f"
    for cmd in ([cmake, "-S", str(out), "-B", str(build), f"-DCMAKE_TOOLCHAIN_FILE={out / 'cmake' / 'cortex-m4f.cmake'}"],
                [cmake, "--build", str(build)]):
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    head = (build / "dsac_test.elf").read_bytes()[:20]
    assert head[:4] == b"\x7fELF" and int.from_bytes(head[18:20], "little") == 40    # e_machine: EM_ARM
    ctest = str(Path(cmake).parent / "ctest") if (Path(cmake).parent / "ctest").exists() else "ctest"
    r = subprocess.run([ctest, "--output-on-failure"], cwd=build, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0 and "0 tests failed out of 2" in r.stdout, r.stdout[-3000:]


# -- the real-time stepper through ctypes, against the scipy reference -----------------------------
@lru_cache(maxsize=None)
def rt_library(name):
    from climb.planner.sim.engine import load_engine
    from conftest import model
    eng = load_engine(model(name))
    assert eng is not None, "the compiled engine did not build"
    header = (ROOT / "generated" / name / f"{name}_engine.h").read_text()
    nxa = int(re.search(rf"#define {name.upper()}_NXA_MAX (\d+)", header).group(1))

    class RtState(C.Structure):
        _fields_ = [("phase", C.c_int), ("outcome", C.c_int), ("disarm", C.c_int), ("t", C.c_double),
                    ("t_carry", C.c_double), ("x", C.c_double * nxa), ("p", C.c_double * len(eng.model.param_names)),
                    ("last_guard", C.c_int), ("n_events", C.c_int), ("periods", C.c_ulonglong)]

    lib = eng.lib
    getattr(lib, f"{name}_rt_init").argtypes = [C.POINTER(RtState), C.c_int, C.POINTER(C.c_double),
                                               C.POINTER(C.c_double)]
    getattr(lib, f"{name}_rt_advance").argtypes = [C.POINTER(RtState), C.c_void_p, C.c_double, C.c_int, C.c_int,
                                                  C.c_void_p]
    return eng, RtState


@lru_cache(maxsize=None)
def reference(name, leaps=2):
    """The scipy reference over `leaps` leaps of the gait: event times and a function of t giving
    (phase, state) between events."""
    m, p, sec, _s, x0 = gait(name)
    events, outcome, sols = RefSim(m).simulate(x0, sec.phase, p, sec.guard, leaps)
    assert outcome == "completed"

    def state(t):
        for ph, _pp, sol in sols:
            if sol.t[0] <= t <= sol.t[-1]:
                return ph, np.asarray(sol.sol(t), float)
        raise ValueError(t)
    return m, p, sec, x0, np.array([e.t for e in events]), state


@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_rt_advance_over_substeps_budgets_and_periods_against_scipy(name):
    """Every call of a sweep (periods of 1 ms, 10 ms, a quarter and a half of two leaps: 0 to 2
    events a period; steps from the model's accurate step h (half its shortest time scale, as
    the golden flows) down to a third of it; max_events 0, 1, 2): at most 1 + 12 S + 16 m + 3
    right-hand sides, exactly 1 + 12 n + 4 e for a completed call (n steps, e resets); a
    completed call is at t + dt with the reference's events of the period applied and the
    reference's state to 1e-6; a period with more events than m stops at the reference's
    (m + 1)-th event as too_many_events, never behind real time (max_events = 0 included), and
    then nothing moves."""
    from climb.planner.sim.integrate import phase_flow
    eng, RtState = rt_library(name)
    m, p, sec, x0, ev_t, state = reference(name)
    lib, opt, ws = eng.lib, eng.options(), eng.workspace()
    rt_init, rt_advance = getattr(lib, f"{name}_rt_init"), getattr(lib, f"{name}_rt_advance")
    outcomes, phases = eng.outcomes, eng.phases
    h_max = min(phase_flow(m, ph).time_step(p) for ph in phases) / 2
    T_end = float(ev_t[-1]) * 0.999
    seen_events, stops, checked_states = set(), 0, 0
    for dt in (1e-3, 10e-3, T_end / 4, T_end / 2):
        n0 = int(np.ceil(dt / h_max))
        for S in (n0, 2 * n0, 3 * n0 + 1):
            for budget in (0, 1, 2):
                st = RtState()
                assert rt_init(C.byref(st), phases.index(sec.phase), (C.c_double * len(x0))(*x0),
                               (C.c_double * len(p))(*p)) == 0
                while st.outcome == 0 and st.t + dt <= T_end:
                    t0 = st.t
                    rc = rt_advance(C.byref(st), ws, dt, S, budget, C.byref(opt))
                    rhs, steps, _rej = eng.counters(ws).values()
                    assert rc == st.outcome and rhs <= rt_max_rhs(S, budget), (dt, S, budget, rhs)
                    due = ev_t[(ev_t > t0) & (ev_t <= t0 + dt)]
                    if np.any(np.abs(due - t0) < 1e-9) or np.any(np.abs(due - t0 - dt) < 1e-9):
                        continue                     # an event on a period's edge: either side is right
                    if len(due) <= budget:
                        assert outcomes[rc] == "completed", (dt, S, budget, t0, outcomes[rc], due)
                        assert abs(st.t - (t0 + dt)) <= 4e-16 * (t0 + dt) and st.n_events == len(due)
                        assert steps <= S + st.n_events and rhs == 1 + 12 * steps + 4 * st.n_events
                        seen_events.add(len(due))
                        ph, ref = state(st.t)
                        nx = len(m.desc["phases"][ph]["state"])
                        assert phases[st.phase] == ph
                        err = np.max(np.abs(np.array(st.x[:nx]) - ref[:nx])) / max(1.0, np.max(np.abs(ref[:nx])))
                        assert err < 1e-6, (dt, S, st.t, err)
                        checked_states += 1
                    else:
                        assert outcomes[rc] == "too_many_events", (dt, S, budget, t0, outcomes[rc], due)
                        assert st.n_events == budget + 1 and st.last_guard >= 0
                        # stopped at the reference's (m + 1)-th event of the period, not before
                        assert abs(st.t - due[budget]) < 1e-7, (st.t, due, dt, S)
                        stops += 1
                        assert rt_advance(C.byref(st), ws, dt, S, budget, C.byref(opt)) == rc
                        assert eng.counters(ws)["rhs"] == 0 and abs(st.t - due[budget]) < 1e-7
    print(f"{name}: h {h_max:.3g} s, events a completed period {sorted(seen_events)}, {stops} stops out of "
          f"events, {checked_states} states against scipy")
    assert {0, 1, 2} <= seen_events and stops >= 12 and checked_states > 500


@pytest.mark.parametrize("bad", ["dt0", "dt<0", "dt nan", "dt inf", "substeps 0", "max_events -1"])
def test_rt_advance_bad_input_sets_the_outcome(bad):
    """Bad input is an outcome, not only a return code: st.outcome becomes invalid_input, the
    state stays, and the next call does nothing (a loop `while (st.outcome == completed)` ends)."""
    eng, RtState = rt_library("dsac")
    m, p, sec, x0, _ev, _state = reference("dsac")
    lib, opt, ws = eng.lib, eng.options(), eng.workspace()
    st = RtState()
    getattr(lib, "dsac_rt_init")(C.byref(st), eng.phases.index(sec.phase), (C.c_double * len(x0))(*x0),
                                 (C.c_double * len(p))(*p))
    dt, S, budget = {"dt0": (0.0, 4, 2), "dt<0": (-1e-3, 4, 2), "dt nan": (float("nan"), 4, 2),
                     "dt inf": (float("inf"), 4, 2), "substeps 0": (1e-3, 0, 2),
                     "max_events -1": (1e-3, 4, -1)}[bad]
    rc = getattr(lib, "dsac_rt_advance")(C.byref(st), ws, dt, S, budget, C.byref(opt))
    assert eng.outcomes[rc] == eng.outcomes[st.outcome] == "invalid_input"
    assert st.t == 0.0 and np.array_equal(np.array(st.x[:len(x0)]), x0) and st.periods == 0
    rc = getattr(lib, "dsac_rt_advance")(C.byref(st), ws, 1e-3, 4, 2, C.byref(opt))
    assert eng.outcomes[rc] == "invalid_input" and eng.counters(ws)["rhs"] == 0


def test_rt_time_is_a_compensated_sum():
    """st.t adds the periods with Kahan's compensation: from t = 2^40 s (an ulp of 2.4e-4 s) a
    thousand periods of 1e-4 s add 0.1 s to within an ulp; plain additions would add nothing."""
    eng, RtState = rt_library("dsac")
    m, p, sec, x0, _ev, _state = reference("dsac")
    lib, opt, ws = eng.lib, eng.options(), eng.workspace()
    st = RtState()
    getattr(lib, "dsac_rt_init")(C.byref(st), eng.phases.index(sec.phase), (C.c_double * len(x0))(*x0),
                                 (C.c_double * len(p))(*p))
    st.t = 2.0 ** 40
    assert (2.0 ** 40 + 1e-4) == 2.0 ** 40          # what an uncompensated sum would do
    for _ in range(1000):
        assert getattr(lib, "dsac_rt_advance")(C.byref(st), ws, 1e-4, 1, 2, C.byref(opt)) == 0
    assert st.periods == 1000 and abs(st.t - (2.0 ** 40 + 0.1)) <= np.spacing(2.0 ** 40)


def test_rt_counters_are_per_call_and_64_bit():
    """The counters start from zero at every call (so a 1 kHz loop never overflows them) and are
    unsigned 64-bit: after 3000 periods the right-hand sides of the last call are one call's."""
    eng, RtState = rt_library("dsac")
    m, p, sec, x0, _ev, _state = reference("dsac")
    lib, opt, ws = eng.lib, eng.options(), eng.workspace()
    st = RtState()
    getattr(lib, "dsac_rt_init")(C.byref(st), eng.phases.index(sec.phase), (C.c_double * len(x0))(*x0),
                                 (C.c_double * len(p))(*p))
    counts = []
    for _ in range(3000):
        if getattr(lib, "dsac_rt_advance")(C.byref(st), ws, 1e-4, 1, 2, C.byref(opt)) != 0:
            break
        counts.append(eng.counters(ws)["rhs"])
    assert st.periods == len(counts) > 1000
    assert max(counts) <= rt_max_rhs(1, 2) and min(counts) == 13        # 1 + 12: a step without events
    header = (ROOT / "generated" / "dsac" / "dsac_engine.h").read_text()
    assert "unsigned long long n_steps, n_rejected, n_rhs;" in header and "unsigned long long periods;" in header
