"""The DSAC gaits with Coulomb friction at the tip (docs/friction.md): omega = 10 and 15, I1 = 1e-3,
mu_wall in {0.3, ..., 10}: the attractor from one start (where it has none, shooting from the
best points of the search box), its fixed point on release_sliding, the mode
sequence of one leap. Run: .venv/bin/python benchmarks/friction_table.py (about a minute)."""
import numpy as np
from climb.planner.sim.model import load_model
from climb.planner.sim.poincare import Section, poincare_map
from climb.planner.sim.shooting import NoOrbit, find_fixed_point, find_fixed_points
m = load_model("dsac"); sec = Section(m, "release_sliding")
for omega in (10.0, 15.0):
    for mu in (0.3, 0.5, 0.8, 1.0, 1.5, 3.0, 10.0):
        p = m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": mu})
        r = poincare_map(m, sec, np.array([0.47, -0.24 * omega, 0.0, 3.5]), p, leaps=300)
        if not r.ok:
            # not only this start: shooting from the best points of the section's search box
            try:
                others = find_fixed_points(m, "release_sliding", p)
                found = ", ".join(f"{o.max_abs_multiplier:.4f} / {o.climb_per_leap * 1e3:+.3f} mm" for o in others)
            except NoOrbit as exc:
                found = f"none ({exc})"
            print(f"| {omega:g} | {mu:g} | no gait: {r.message}; from the search box: {found} |"); continue
        o = find_fixed_point(m, "release_sliding", p, guesses=[r.s])
        if o is None:
            print(f"| {omega:g} | {mu:g} | attractor not period 1 |"); continue
        rr = poincare_map(m, sec, o.points[0], p, leaps=1, engine="casadi")
        modes = " -> ".join(e.guard for e in rr.trajectory.events)
        print(f"| {omega:g} | {mu:g} | {o.max_abs_multiplier:.4f} | {o.climb_per_leap*1e3:+.3f} | {modes} |")
