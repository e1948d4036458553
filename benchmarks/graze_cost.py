"""What run_phase's graze check (issue 16 item 4: a guard that crosses zero and comes back inside
one step) costs a DSAC map, measured in one run: the compiled engine built twice from the same
generated sources, with the check (the default) and with -DDSAC_GRAZE_CHECK=0, on the section
points of `climb bench` (the no-slip release map at I1 = 1e-3, omega = 10, and the mu_wall = 0.8
release_sliding map). Prints per map: instructions (callgrind, when valgrind is installed: exact
and independent of the machine's load), the time (best of interleaved rounds of both builds, the
engine's own flags) and the right-hand sides; the images of the two builds must agree.
Run: .venv/bin/python benchmarks/graze_cost.py (about a minute)."""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from climb.planner.sim.engine import CFLAGS, NATIVE_FLAGS, _compiler
from climb.planner.sim.model import load_model
from climb.planner.sim.poincare import Section, poincare_map
from climb.planner.sim.shooting import find_fixed_point

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <time.h>
#include "dsac_engine.h"
static const double P[2][DSAC_NP] = {{ %(p0)s }, { %(p1)s }};
static const double S[2][4] = {{ %(s0)s }, { %(s1)s }};
static const int SEC[2] = { DSAC_SECTION_RELEASE, DSAC_SECTION_RELEASE_SLIDING };
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char** argv) {
    static dsac_workspace ws;
    dsac_options opt;
    int which = atoi(argv[1]), n = atoi(argv[2]), rounds = atoi(argv[3]), i, r, rc = 0;
    double out[4], best = 1e30;
    unsigned long long c[3];
    dsac_default_options(&opt);
    for (r = 0; r < rounds; r++) {
        double t0 = now();
        for (i = 0; i < n; i++) rc |= dsac_map(&ws, &opt, SEC[which], S[which], P[which], P[which], 1, 1, out, NULL);
        t0 = (now() - t0) / n;
        if (t0 < best) best = t0;
    }
    dsac_counters(&ws, c);
    printf("%%d %%.6g %%llu %%.17g %%.17g %%.17g\n", rc, best * 1e6, c[0], out[0], out[1], out[2]);
    return 0;
}
"""


def points():
    m = load_model("dsac")
    p0 = m.with_params({"I1": 1e-3, "omega": 10.0})
    s0 = np.array(find_fixed_point(m, "release", p0).points[0])
    p1 = m.with_params({"I1": 1e-3, "omega": 10.0, "mu_wall": 0.8})
    att = poincare_map(m, Section(m, "release_sliding"), np.array([0.47, -2.4, 0.0, 3.5]), p1, leaps=100).s
    s1 = np.array(find_fixed_point(m, "release_sliding", p1, guesses=[att]).points[0])
    return m, (p0, s0), (p1, s1)


def c_list(v):
    return ", ".join("INFINITY" if np.isinf(x) else repr(float(x)) for x in v)


def build(cc, tmp, src, flags, check, tag):
    exe = tmp / f"drv_{tag}_{check}"
    cmd = [cc, *flags, f"-DDSAC_GRAZE_CHECK={check}", f"-I{src}", str(tmp / "drv.c"),
           str(src / "dsac_engine.c"), str(src / "dsac_engine_functions.c"), "-lm", "-o", str(exe)]
    subprocess.run(cmd, check=True)
    return exe


def run(exe, which, n, rounds):
    out = subprocess.run([str(exe), str(which), str(n), str(rounds)], capture_output=True, text=True, check=True)
    f = out.stdout.split()
    return int(f[0]), float(f[1]), int(f[2]), [float(v) for v in f[3:]]


def instructions(exe, which):
    """Instructions of one map: the count of 201 maps less that of 1, over 200."""
    counts = []
    for n in (1, 201):
        out = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", str(exe),
                              str(which), str(n), "1"], capture_output=True, text=True, check=True)
        line = next(ln for ln in out.stderr.splitlines() if "refs:" in ln)
        counts.append(int(line.split("refs:")[1].replace(",", "")))
    return (counts[1] - counts[0]) / 200


def main():
    cc = _compiler()
    if cc is None:
        sys.exit("graze_cost: no C compiler")
    m, (p0, s0), (p1, s1) = points()
    src = m.path
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (tmp / "drv.c").write_text(DRIVER % {"p0": c_list(p0), "p1": c_list(p1), "s0": c_list(list(s0) + [0]),
                                              "s1": c_list(s1)})
        base = [f for f in CFLAGS if f not in ("-shared", "-fPIC")]
        exes = {c: build(cc, tmp, src, base + NATIVE_FLAGS, c, "native") for c in (1, 0)}
        print("| map | graze check | instructions | time (us, best) | right-hand sides |")
        print("|-----|-------------|--------------|-----------------|------------------|")
        for which, name in ((0, "release (no slip)"), (1, "release_sliding (mu_wall = 0.8)")):
            best = {1: np.inf, 0: np.inf}
            res = {}
            for _ in range(5):                        # interleaved: both builds see the same load
                for c in (1, 0):
                    rc, us, nrhs, img = run(exes[c], which, 2000, 5)
                    assert rc == 0, f"map failed (outcome {rc})"
                    best[c] = min(best[c], us)
                    res[c] = (nrhs, img)
            agree = max(abs(a - b) for a, b in zip(res[1][1], res[0][1]))
            ins = {c: None for c in (1, 0)}
            if shutil.which("valgrind"):
                # valgrind decodes AVX2 and FMA but not AVX-512: count on an x86-64-v3 build
                flags = base + ["-march=x86-64-v3", "-ffp-contract=fast"]
                try:
                    vex = {c: build(cc, tmp, src, flags, c, "v3") for c in (1, 0)}
                except subprocess.CalledProcessError:
                    vex = {c: build(cc, tmp, src, base, c, "portable") for c in (1, 0)}
                ins = {c: instructions(vex[c], which) for c in (1, 0)}
            for c in (1, 0):
                i_txt = f"{ins[c]:,.0f}" if ins[c] is not None else "-"
                print(f"| {name} | {'on' if c else 'off'} | {i_txt} | {best[c]:.1f} | {res[c][0]} |")
            if ins[1] is not None:
                print(f"| {name} | cost of the check | {ins[1] - ins[0]:,.0f} ({(ins[1] / ins[0] - 1) * 100:.1f} %) "
                      f"| {(best[1] / best[0] - 1) * 100:+.1f} % | {res[1][0] - res[0][0]} |")
            print(f"<!-- {name}: images with and without the check differ by {agree:.1e} -->")


if __name__ == "__main__":
    main()
