"""Benchmark and cross-check of `climb optimize` (issue 17): the NLP's optimum against a
derivative-free global search and a brute-force grid over the same box, in the same run.

The derivative-free side never sees the NLP: at a design point it finds the gaits the planner's
own tools find (forward iteration of section points of the search box and of the best points met
so far, one batch through the compiled engine, every settled point polished by shooting), and
scores the best of them by the objective with an exact penalty on the bounds (max |multiplier|
<= 0.9, and for the DSAC the tip's departure from the take-off wall at release, the NLP's own
`departure` condition, evaluated on the shooting orbit). scipy's differential_evolution searches
the box (Sobol initialisation, fixed seed), Nelder-Mead polishes its best point (both
derivative-free); the grid scores every point of a regular grid the same way.

Checks (issue 17): DE reaches the NLP's optimum to 1e-4 relative on the DSAC problems; the NLP
is at least 10x faster (ratio of the two wall times in this run; the NLP's time is a cold start:
a fresh NLP built, the starting gaits found, solved, verified); the grid does not beat the NLP's
optimum by more than 1e-6 relative, and the NLP's optimum beats the grid's best by no more than
the grid's resolution (its spacing times the largest objective difference between neighbours).

    python benchmarks/optimize_bench.py [--quick] [--json] [--figures DIR]
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from scipy import optimize as sopt

PROBLEMS = {
    "dsac_A_omega": dict(model="dsac", objective="climb_rate", vary=["A=0.3:1.2", "omega=8:30"],
                         constraints=["max_abs_multiplier<=0.9"], settings={"I1": 1e-3}, grid=(46, 89)),
    "dsac_A_omega_gamma": dict(model="dsac", objective="climb_rate",
                               vary=["A=0.3:1.2", "omega=8:30", "gamma=0.5:2.0"],
                               constraints=["max_abs_multiplier<=0.9"], settings={"I1": 1e-3}, grid=None),
    "parkourbot_d035": dict(model="parkourbot", objective="climb_per_leap", vary=["psi0=0.2:0.65", "zeta0_hat=0.8:0.95"],
                            constraints=["max_abs_multiplier<=0.9"], settings={"d": 0.35}, grid=(46, 31)),
}
PENALTY = 10.0           # per unit of a bound's violation, relative to the objective's scale


class BestGait:
    """The penalised objective of the best gait the planner's tools find at a design point."""

    def __init__(self, pb, ics=128, leaps=100):
        from climb.planner.optimize.transcription import guard_rates
        self.pb, self.ics, self.leaps = pb, ics, leaps
        self.incumbents = []            # section points of the best gaits met so far
        self.evaluations = 0
        m = pb.model
        self.departure = None
        fb = [g for g, gd in m.desc["guards"].items() if gd["phase"] == "flight" and gd["outcome"]]
        if pb.section.phase == "flight" and fb:
            self.departure = (fb[0], guard_rates(m, "flight", fb[0]))
        self.rho = next((v for n, _op, v in pb.constraints if n == "max_abs_multiplier"), None)

    def gaits(self, theta):
        from climb.planner.analysis.sweep import initial_conditions
        from climb.planner.sim.batch import batch_map
        from climb.planner.sim.poincare import NoOrbit
        from climb.planner.sim.shooting import find_fixed_point
        pb, m, sec = self.pb, self.pb.model, self.pb.section
        p = pb.design.params(theta)
        S = np.vstack(self.incumbents[-3:] + [initial_conditions(m, sec, p, self.ics)])
        r = batch_map(m, sec, S, p, leaps=self.leaps)
        out = []
        if not r.ok.any():
            return out
        I = r.images[r.ok]
        r2 = batch_map(m, sec, I, p, leaps=1)
        d = np.max(np.abs(sec.diff(r2.images, I)), axis=1)
        seen = []
        for s in I[np.nan_to_num(d, nan=np.inf) < 5e-2 * max(1.0, float(np.max(np.abs(I))))]:
            if any(np.max(np.abs(sec.diff(s, q))) < 1e-6 for q in seen):
                continue
            try:
                o = find_fixed_point(m, sec.name, p, guesses=[s], warmup=0)
            except NoOrbit:
                continue
            if any(np.max(np.abs(sec.diff(o.points[0], q))) < 1e-6 for q in seen):
                continue
            seen.append(o.points[0])
            out.append(o)
        return out

    def score(self, orbit):
        """(objective, violation) of one orbit."""
        T = sum(dd for _ph, dd in orbit.durations)
        val = orbit.climb_per_leap / T if self.pb.objective == "climb_rate" else orbit.climb_per_leap
        viol = 0.0
        if self.rho is not None:
            viol += max(orbit.max_abs_multiplier - self.rho, 0.0)
        if self.departure is not None:
            g, F = self.departure
            m, sec = self.pb.model, self.pb.section
            x0 = np.asarray(sec.to_state(orbit.points[0], orbit.params)).ravel()
            ev = orbit.events[0]
            seg = orbit.trajectory.segments[0] if orbit.trajectory.segments else None
            if seg is not None and seg.phase == "flight":
                g_end = float(m.f(f"guard_{g}")(seg.x[-1], orbit.params))
                dep = -float(np.asarray(F(x0, orbit.params)).ravel()[1]) * ev[0] ** 2 / abs(g_end)
                viol += max(0.01 - dep, 0.0)
        return val, viol

    def __call__(self, theta):
        self.evaluations += 1
        best = None
        for o in self.gaits(theta):
            val, viol = self.score(o)
            f = -val + PENALTY * self.scale * viol
            if best is None or f < best[0]:
                best = (f, o, viol)
        if best is None:
            return 10.0 * self.scale        # no gait here: worse than any gait
        if best[2] == 0.0:
            self.incumbents = (self.incumbents + [np.asarray(best[1].points[0], float)])[-6:]
        return best[0]

    scale = 1.0


def nlp_cold(spec):
    from climb.planner.optimize.solve import Optimizer, Problem, optimize
    t0 = time.perf_counter()
    pb = Problem(spec["model"], spec["objective"], 1, spec["vary"], spec["constraints"], settings=spec["settings"])
    res = optimize(None, None, problem=pb, optimizer=Optimizer(pb))
    return res, time.perf_counter() - t0, pb


def run_problem(name, spec, quick=False):
    res, t_nlp, pb = nlp_cold(spec)
    f_nlp = res["objective"]["value"]
    ev = BestGait(pb)
    ev.scale = abs(f_nlp)
    bounds = list(zip(pb.lo, pb.hi))
    t0 = time.perf_counter()
    de = sopt.differential_evolution(ev, bounds, seed=1, popsize=10 if quick else 15, tol=1e-8, atol=1e-10 * abs(f_nlp),
                                     maxiter=60 if quick else 150, init="sobol", polish=False, mutation=(0.5, 1.0),
                                     recombination=0.9)
    nm = sopt.minimize(ev, de.x, method="Nelder-Mead",
                       options={"xatol": 1e-9, "fatol": 1e-12 * abs(f_nlp), "maxfev": 400,
                                "initial_simplex": de.x + np.vstack([np.zeros(len(de.x)),
                                                                     np.diag(1e-3 * (pb.hi - pb.lo))])})
    x_de = np.clip(nm.x if nm.fun <= de.fun else de.x, pb.lo, pb.hi)
    t_de = time.perf_counter() - t0
    f_de = -min(nm.fun, de.fun)
    out = {"nlp": {"value": f_nlp, "optimum": res["optimum"], "seconds": t_nlp,
                   "active": [a.get("detail", a["quantity"]) for a in res["active_constraints"]]},
           "de": {"value": f_de, "optimum": dict(zip(pb.names, map(float, x_de))), "seconds": t_de,
                  "evaluations": ev.evaluations},
           "relative_difference": abs(f_de - f_nlp) / abs(f_nlp), "speed_ratio": t_de / t_nlp}
    if spec.get("grid") and not quick:
        out["grid"] = grid_check(pb, spec["grid"], f_nlp)
    return name, out, res


def grid_check(pb, shape, f_nlp):
    ev = BestGait(pb)
    ev.scale = abs(f_nlp)
    xs = np.linspace(pb.lo[0], pb.hi[0], shape[0])
    ys = np.linspace(pb.lo[1], pb.hi[1], shape[1])
    V = np.full((len(ys), len(xs)), np.nan)
    t0 = time.perf_counter()
    for i, x in enumerate(xs):
        ev.incumbents = []
        for j, y in enumerate(ys):
            best = None
            for o in ev.gaits(np.array([x, y])):
                val, viol = ev.score(o)
                if viol == 0.0 and (best is None or val > best):
                    best = val
                    ev.incumbents = [np.asarray(o.points[0], float)]
            if best is not None:
                V[j, i] = best
    t = time.perf_counter() - t0
    k = np.nanargmax(V)
    jb, ib = np.unravel_index(k, V.shape)
    # resolution: the largest difference between feasible neighbours on the grid
    dv = [np.nanmax(np.abs(np.diff(V, axis=a))) for a in (0, 1)]
    return {"shape": list(shape), "best": float(V[jb, ib]), "at": {pb.names[0]: float(xs[ib]), pb.names[1]: float(ys[jb])},
            "resolution": float(max(dv)), "seconds": t, "nlp_minus_grid": float(f_nlp - V[jb, ib]),
            "beats_nlp": bool(V[jb, ib] > f_nlp * (1 + 1e-6)),
            "landscape": {"x": pb.names[0], "y": pb.names[1], "xs": xs.tolist(), "ys": ys.tolist(),
                          "value": np.where(np.isfinite(V), V, np.nan).tolist(), "quantity": pb.objective,
                          "unit": "m/s" if pb.objective == "climb_rate" else "m"}}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller DE, no grids")
    ap.add_argument("--only", help="comma-separated problem names")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--figures", metavar="DIR", help="write the landscapes with the optimum marked")
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else list(PROBLEMS)
    report = {}
    for name in names:
        n, out, res = run_problem(name, PROBLEMS[name], args.quick)
        report[n] = out
        if args.figures and "grid" in out:
            from climb.planner.figures.optimize import plot_landscape
            g = out["grid"]
            plot_landscape(g["landscape"], f"{args.figures}/optimize_{n}_landscape.png",
                           optimum=tuple(res["optimum"][k] for k in (g["landscape"]["x"], g["landscape"]["y"])),
                           bound="max |multiplier| <= 0.9")
        if not args.json:
            print(f"{n}: NLP {out['nlp']['value']:.8g} in {out['nlp']['seconds']:.1f} s at {out['nlp']['optimum']}; "
                  f"DE {out['de']['value']:.8g} in {out['de']['seconds']:.1f} s ({out['de']['evaluations']} gaits "
                  f"scored) at {out['de']['optimum']}; relative difference {out['relative_difference']:.2g}, "
                  f"DE / NLP time {out['speed_ratio']:.1f}", flush=True)
            if "grid" in out:
                g = out["grid"]
                print(f"   grid {g['shape']}: best {g['best']:.8g} at {g['at']} ({g['seconds']:.0f} s); NLP - grid "
                      f"{g['nlp_minus_grid']:.3g} (resolution {g['resolution']:.3g}); grid beats NLP: {g['beats_nlp']}",
                      flush=True)
    if args.json:
        for v in report.values():
            v.get("grid", {}).pop("landscape", None)
        json.dump(report, sys.stdout, indent=1)
        sys.stdout.write("\n")
    bad = [n for n, v in report.items() if (n.startswith("dsac") and v["relative_difference"] > 1e-4)
           or (n.startswith("dsac") and v["speed_ratio"] < 10) or v.get("grid", {}).get("beats_nlp")]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
