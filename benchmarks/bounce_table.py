"""The DSAC gaits with restitution at the walls (docs/friction.md "Bounces at the DSAC's walls"):
I1 = 1e-3, omega = 10 and 15, mu_wall = inf and 0.8, e_wall from 0 up (v_bounce 1 cm/s): each
fixed point on release_sliding continued in e_wall from the plastic gait (the previous point is the
next guess), its largest multiplier, climb per leap, bounces per leap and the leap's contact modes.
Run: .venv/bin/python benchmarks/bounce_table.py (a few minutes)."""
import math

import numpy as np

from climb.planner.sim.model import load_model
from climb.planner.sim.shooting import NoOrbit, contact_modes, find_fixed_point

m = load_model("dsac")
print("| omega | mu_wall | e_wall | max abs multiplier | climb per leap (mm) | bounces a leap | modes |")
print("|---|---|---|---|---|---|---|")
for omega in (10.0, 15.0):
    for mu in (math.inf, 0.8):
        guess = [0.47, -0.24 * omega, 0.0, 3.5]
        for e in (0.0, 0.05, 0.1, 0.2, 0.3, 0.5):
            p = m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": mu, "e_wall": e})
            try:
                o = find_fixed_point(m, "release_sliding", p, guesses=[guess])
            except NoOrbit as exc:
                print(f"| {omega:g} | {mu:g} | {e:g} | no period-1 orbit from the previous point ({exc}) | | | |")
                break
            guess = np.asarray(o.points[0])
            modes = contact_modes(m, o)
            print(f"| {omega:g} | {mu:g} | {e:g} | {o.max_abs_multiplier:.4f} ({'stable' if o.stable else 'unstable'}) | "
                  f"{o.climb_per_leap * 1e3:+.3f} | {modes.count('bounce')} | {' -> '.join(modes + ['release'])} |",
                  flush=True)
