"""`climb export-c`: the exported C package builds, passes its golden tests (written by the
Python side, not by the engine) and maps the DSAC's fixed point (found by the Python side)
onto itself; bad input gives one JSON line and a non-zero exit. The sanitizer and CMake
builds and the other models run with --full (and in .ci/run for every model)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from conftest import model

PY = sys.executable
DSAC_SET = ["--set", "I1=1e-3", "--set", "omega=10"]


def _cmake():
    return shutil.which("cmake") or (str(Path(PY).parent / "cmake") if (Path(PY).parent / "cmake").exists() else None)


@lru_cache(maxsize=None)
def exported(name, tmp_root):
    out = Path(tmp_root) / name
    args = [PY, "-m", "climb.cli", "export-c", name, "--out", str(out), "--json"]
    if name == "dsac":
        args += DSAC_SET
    r = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    r = subprocess.run(["make", "-s", "-C", str(out), "all"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return out, summary


@pytest.fixture(scope="module")
def tmp_root(export_root):
    return export_root


def test_dsac_export_passes_make_test(tmp_root):
    out, summary = exported("dsac", tmp_root)
    assert summary["golden_maps"] >= 4
    r = subprocess.run(["make", "-s", "-C", str(out), "test"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "all checks passed" in r.stdout and "run_tests: all passed" in r.stdout
    readme = (out / "README.md").read_text()
    assert "Worst-case stack depth" in readme and "bytes" in readme and "dsac_engine.o" in readme
    # the README's controller-loop example compiles against the exported header
    snippet = readme.split("```c\n", 1)[1].split("```", 1)[0]
    (out / "readme_example.c").write_text(snippet)
    cc = shutil.which("cc") or shutil.which("gcc")
    r = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", "readme_example.c",
                        "-o", "readme_example.o"], cwd=out, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_dsac_bench_times_the_golden_work_and_refuses_a_wrong_answer(tmp_root):
    """`make bench` prints one JSON object whose timed map and control periods are the golden
    cases; a golden image it does not reproduce is an error, not a time."""
    out, _summary = exported("dsac", tmp_root)
    r = subprocess.run(["make", "-s", "-C", str(out), "dsac_bench"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(out / "dsac_bench"), "0.2"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout
    res = json.loads(r.stdout)
    assert res["map_section"] == "release" and res["map_us"] > 0 and res["maps_timed"] >= 3
    assert res["rt_advance_us"] > 0 and res["realtime_margin"] == pytest.approx(
        res["control_period_s"] / (res["rt_advance_us"] * 1e-6), rel=1e-3)
    # a copy of the package whose first completed golden image is off by 1e-3
    bad = Path(tmp_root) / "dsac_bad_golden"
    shutil.copytree(out, bad, dirs_exist_ok=True)
    lines = (bad / "dsac_golden.h").read_text().splitlines()
    first = next(i for i, ln in enumerate(lines) if '"completed"' in ln)
    image = lines[first + 2]                      # the entry's third line: { image... }, n_events, ...
    v = image.split("{ ", 1)[1].split(",", 1)[0]
    lines[first + 2] = image.replace(v, repr(float(v) + 1e-3), 1)
    (bad / "dsac_golden.h").write_text("\n".join(lines) + "\n")
    r = subprocess.run(["make", "-s", "-B", "-C", str(bad), "dsac_bench"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(bad / "dsac_bench"), "0.05"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "error" in json.loads(r.stdout)


def test_dsac_poincare_maps_the_fixed_point_onto_itself(tmp_root):
    from climb.planner.sim.poincare import Section, poincare_map
    from climb.planner.sim.shooting import find_fixed_point
    out, _ = exported("dsac", tmp_root)
    m = model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10})
    o = find_fixed_point(m, "release", p, guesses=[[0.4708, -2.4174, 3.4994]])
    s = np.array(o.points[0])
    pt = ",".join(repr(float(v)) for v in s)
    r = subprocess.run([str(out / "dsac_poincare"), *DSAC_SET, "--section", "release", "--point", pt, "--monodromy"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout
    assert len(r.stdout.strip().splitlines()) == 1
    res = json.loads(r.stdout)
    assert res["outcome"] == "completed"
    assert np.max(np.abs(np.array(res["image"]) - s)) < 1e-8
    # event times and multipliers against the CasADi path
    ref = poincare_map(m, Section(m, "release"), s, p, engine="casadi")
    assert np.max(np.abs(np.array(res["event_times"]) - [e.t for e in ref.trajectory.events])) < 1e-9
    mu = np.sort_complex(np.linalg.eigvals(np.array(res["monodromy"])))
    assert np.max(np.abs(mu - np.sort_complex(o.multipliers))) < 1e-7


@pytest.mark.parametrize("args, pattern", [
    (["--set", "nosuch=1", "--point", "0.47,-2.4,3.5"], "unknown parameter 'nosuch'"),
    (["--set", "g=nan", "--point", "0.47,-2.4,3.5"], "finite"),
    (["--point", "0.47,nan,3.5"], "finite"),
    (["--point", "0.47,-2.4"], "3 values, got 2"),
    (["--section", "nope", "--point", "0.47,-2.4,3.5"], "unknown section 'nope'"),
])
def test_bad_input_is_one_json_error_line(tmp_root, args, pattern):
    out, _ = exported("dsac", tmp_root)
    r = subprocess.run([str(out / "dsac_poincare"), *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1 and pattern in json.loads(lines[0])["error"]


def test_outcome_of_a_map_that_never_reaches_the_wall(tmp_root):
    """Walls 2 m apart: the gait's leap never reaches the far one; the outcome, not an error; exit 1."""
    from climb.planner.sim.poincare import Section, poincare_map
    out, _ = exported("dsac", tmp_root)
    r = subprocess.run([str(out / "dsac_poincare"), *DSAC_SET, "--set", "d_wall=1", "--point", "0.4708,-2.4174,3.4994"],
                       capture_output=True, text=True, timeout=60)
    res = json.loads(r.stdout)
    m = model("dsac")
    ref = poincare_map(m, Section(m, "release"), [0.4708, -2.4174, 3.4994],
                       m.with_params({"I1": 1e-3, "omega": 10, "d_wall": 1.0}), engine="casadi")
    assert ref.outcome == "never_reached_wall"
    assert r.returncode == 1 and res["outcome"] == ref.outcome and res["image"] == [None] * 3


def test_dsac_export_passes_make_sanitize(tmp_root):
    """The golden test and the bad-input runs under -fsanitize=address,undefined."""
    out, _ = exported("dsac", tmp_root)
    r = subprocess.run(["make", "-s", "-C", str(out), "sanitize"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "run_tests: all passed" in r.stdout


def test_exports_build_in_float_and_with_cmake(tmp_root, full):
    """The float build of the DSAC; with --full every model's sanitizer, float and CMake + ctest
    builds (.ci/run runs those for every model as well)."""
    for name in (["dsac", "parkourbot", "slip_hopper", "dtar"] if full else ["dsac"]):
        out, _ = exported(name, tmp_root)
        targets = ["sanitize", "float"] if (full and name != "dsac") else ["float"]
        r = subprocess.run(["make", "-s", "-C", str(out), *targets], capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
        if not full:
            continue
        cmake = _cmake()
        assert cmake, "cmake is needed for the CMake build (pip install cmake)"
        build = out / "build"
        for cmd in ([cmake, "-S", str(out), "-B", str(build)], [cmake, "--build", str(build)]):
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
            assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
        ctest = str(Path(cmake).parent / "ctest") if (Path(cmake).parent / "ctest").exists() else "ctest"
        r = subprocess.run([ctest, "--output-on-failure"], cwd=build, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stdout[-3000:]


def test_dsac_export_with_bounces_passes_its_golden_tests_in_double_and_float(tmp_root):
    """e_wall = 0.1 (issue 16): the golden maps bounce off the far wall and return to it, and the
    exported maps, monodromies and real-time stepper reproduce the Python side's events in
    double and in float (v_bounce's 1 cm/s keeps every hop resolvable in float)."""
    out = Path(tmp_root) / "dsac_bounce"
    r = subprocess.run([PY, "-m", "climb.cli", "export-c", "dsac", "--out", str(out), "--json", *DSAC_SET,
                        "--set", "e_wall=0.1"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    # the first golden map (the fixed point) has 4 events: the far wall's bounce, the return's
    # bounce, the plastic return, the release (2 without restitution)
    golden = (out / "dsac_golden.h").read_text()
    first = golden.split('"completed"', 1)[1].split("}", 3)[3]
    assert int(first.split(",")[1]) == 4
    r = subprocess.run(["make", "-s", "-C", str(out), "test", "float"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert r.stdout.count("all checks passed") == 2 and "run_tests: all passed" in r.stdout
