"""Other points against the walls on the DSAC gaits of docs/friction.md's table (issue 16 item 3):
omega = 10 and 15, I1 = 1e-3, mu_wall in {0.3, ..., 10} and inf; per gait (the fixed point that
benchmarks/friction_table.py finds) the smallest gap of the hinge and of the body's centre of mass
over one period, and what the strict reading touch_check = 1 makes of it: the outcome of one map
from the fixed point. Run: .venv/bin/python benchmarks/touch_table.py (about a minute)."""
import math

import numpy as np
from climb.planner.sim.model import load_model
from climb.planner.sim.poincare import Section, poincare_map
from climb.planner.sim.shooting import find_fixed_point
from climb.planner.sim.touches import touch_clearances

m = load_model("dsac"); sec = Section(m, "release_sliding")
print("| omega | mu_wall | hinge gap (mm) | body gap (mm) | touch_check = 1 |")
print("|---|---|---|---|---|")
for omega in (10.0, 15.0):
    for mu in (0.3, 0.5, 0.8, 1.0, 1.5, 3.0, 10.0, math.inf):
        p = m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": mu})
        r = poincare_map(m, sec, np.array([0.47, -0.24 * omega, 0.0, 3.5]), p, leaps=300)
        if not r.ok:
            print(f"| {omega:g} | {mu:g} | no gait: {r.message} | | |"); continue
        o = find_fixed_point(m, "release_sliding", p, guesses=[r.s])
        if o is None:
            print(f"| {omega:g} | {mu:g} | attractor not period 1 | | |"); continue
        rr = poincare_map(m, sec, o.points[0], p, leaps=1, record=True, engine="casadi")
        td = touch_clearances(m, rr.trajectory)
        pairs = {(q["point"], q["surface"]): q for q in td["pairs"]}
        def where(pt):
            q = min((pairs[(pt, s)] for s in ("takeoff_wall", "far_wall")), key=lambda q: q["min_gap"])
            return f"{1e3 * q['min_gap']:+.2f} ({q['surface']}, {q['phase']})"
        strict = poincare_map(m, sec, o.points[0], m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": mu,
                                                                   "touch_check": 1}), leaps=1)
        print(f"| {omega:g} | {mu:g} | {where('hinge')} | {where('body')} | "
              f"{'completes' if strict.ok else strict.outcome} |")
