"""The answers of docs/optimization.md, recomputed: every optimum by planner.optimize (verified),
with its figure under docs/figures/ (or --out DIR). Prints one line per answer; --json the results.

    python benchmarks/optimize_answers.py [--out DIR] [--json] [--only NAME,...]
"""
from __future__ import annotations

import argparse
import json
import sys
import time

DSAC = dict(settings={"I1": 1e-3}, constraints=["max_abs_multiplier<=0.9"])
BOX = ["A=0.3:1.2", "omega=8:30"]
WALLS = (0.35, 0.5167, 0.6833, 0.85)          # Sec 6.4


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/figures")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--only")
    args = ap.parse_args(argv)
    from climb.planner.figures import optimize as F
    from climb.planner.optimize.pareto import pareto_front
    from climb.planner.optimize.solve import optimize
    only = set(args.only.split(",")) if args.only else None
    out = {}
    log = sys.stderr if args.json else sys.stdout

    def want(name):
        return only is None or name in only

    def run(name, *a, **kw):
        from climb.planner.sim.poincare import NoOrbit
        t = time.perf_counter()
        try:
            r = optimize(*a, **kw)
        except NoOrbit as exc:         # no feasible gait in the box (exit 3), or not verified (5)
            out[name] = {"error": str(exc), "wall_seconds": time.perf_counter() - t}
            print(f"{name}: {exc}", file=log, flush=True)
            return None
        r["wall_seconds"] = time.perf_counter() - t
        out[name] = r
        print(f"{name}: {r['objective']['quantity']} = {r['objective']['value']:.6g} at "
              + ", ".join(f"{n}={v:.5g}" for n, v in r["optimum"].items())
              + f"; max|mu| {r['gait']['max_abs_multiplier']:.5f}; binds "
              + "; ".join(a.get("detail", f"{a['quantity']} {a.get('op', '')} {a.get('bound', '')}")
                          for a in r["active_constraints"]) + f" ({r['wall_seconds']:.1f} s)", file=log, flush=True)
        return r

    if want("dsac"):
        r = run("dsac", "dsac", "climb_rate", 1, BOX, **DSAC)
        F.plot_optimum(r, f"{args.out}/optimize_dsac_optimum.png")
    if want("dsac_gamma"):
        run("dsac_gamma", "dsac", "climb_rate", 1, BOX + ["gamma=0.5:2.0"], **DSAC)
    if want("fourier"):
        prof = []
        for motor in ("sinusoid", "fourier:2", "fourier:3"):
            prof.append((motor, run(f"dsac_fourier_{motor}", "dsac_fourier", "climb_rate", 1, BOX, motor=motor, **DSAC)))
        F.plot_motor_profiles(prof, f"{args.out}/optimize_dsac_motor_profiles.png",
                              title="DSAC, DC motor (tau_stall 1.2 N m, no-load 40 rad/s), max|mu| <= 0.9")
    if want("pareto"):
        t = time.perf_counter()
        d = pareto_front("dsac", "climb_rate", "max_abs_multiplier", points=12, vary=BOX, settings=DSAC["settings"],
                         constraints=["max_abs_multiplier<=1.0"])
        d["wall_seconds"] = time.perf_counter() - t
        out["pareto"] = d
        F.plot_pareto(d, f"{args.out}/optimize_dsac_pareto.png",
                      title="DSAC (Table 3.1, I1 = 1e-3): fastest stable climb against max |multiplier|")
        print("pareto: " + "; ".join(f"{q['climb_rate']:.4g} m/s at max|mu| {q['max_abs_multiplier']:.4g} "
                                     f"({q['seconds']:.1f} s)" for q in d["points"]), file=log, flush=True)
    if want("parkourbot"):
        rows = []
        for dw in WALLS:
            r = run(f"parkourbot_d{dw}", "parkourbot", "climb_per_leap", 1, ["psi0=0.2:0.65", "zeta0_hat=0.8:0.95"],
                    constraints=["max_abs_multiplier<=0.9"], settings={"d": dw})
            rows.append((dw, r))
        F.plot_by_parameter(rows, f"{args.out}/optimize_parkourbot_walls.png", "wall width d [m]", "climb_per_leap",
                            title="ParkourBot: best climb per leap per wall width (max |multiplier| <= 0.9)")
        for dw in WALLS:
            # the thesis's caveat (Sec 6.4): at steep leg angles the real leg slips
            run(f"parkourbot_d{dw}_friction", "parkourbot", "climb_per_leap", 1, ["psi0=0.2:0.65", "zeta0_hat=0.8:0.95"],
                constraints=["max_abs_multiplier<=0.9", "friction_needed<=0.5"], settings={"d": dw})
    if args.json:
        json.dump(out, sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
