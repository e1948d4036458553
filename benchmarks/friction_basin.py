"""The basin of the DSAC's mu_wall = 0.8 gait (I1 = 1e-3, omega = 10) on the 3-D chart of the
friction section release_sliding (theta, theta_dot, y_dot; tau from the slip modes' release guard),
docs/planning.md "Friction": its size by cell mapping, every cell's centre run 200 true maps (brute
force), and the cell map again with the engine's first and largest steps divided by 10.
Run: .venv/bin/python benchmarks/friction_basin.py [N] (N cells a side, default 10; under a minute)."""
import sys

import numpy as np
from scipy import ndimage

from climb.planner.planning.cellmap import Chart, Grid, basins
from climb.planner.sim.batch import batch_map
from climb.planner.sim.engine import step_sizes
from climb.planner.sim.model import load_model

n = int(sys.argv[1]) if len(sys.argv) > 1 else 10
m = load_model("dsac")
p = m.with_params({"I1": 1e-3, "omega": 10.0, "mu_wall": 0.8})
chart = Chart(m, "release_sliding")
grid = Grid([0.3, -4.5, -0.05], [0.8, -1.5, 0.2], (n, n, n))
b = basins(chart, p, grid, maps=10)
a = b.attractors[0]
inside = (b.label == 0).reshape(grid.shape)
print(f"grid {n}^3 over theta 0.3..0.8, theta_dot -4.5..-1.5, y_dot -0.05..0.2; attractors {len(b.attractors)}, "
      f"spurious {len(b.spurious)}; gait {np.round(a.points[0], 5).tolist()}, max|mu| {a.max_abs_multiplier:.4f}")
print(f"basin: {inside.sum()} of {grid.size} cells ({inside.mean():.1%}); sink: {b.cellmap.sink_outcomes}")
S = chart.lift(grid.centres(), p)
res = batch_map(m, "release_sliding", S, np.repeat(p[None, :], len(S), 0), leaps=200)
done = np.array([o == "completed" for o in res.outcomes])
dist = np.full(len(S), np.inf)
dist[done] = np.max(np.abs(chart.section.diff(res.images[done], a.points[0])), axis=1)
conv = (dist < 1e-5).reshape(grid.shape)
nb = np.ones((3, 3, 3))
edge = (ndimage.minimum_filter(inside.astype(int), footprint=nb, mode="nearest")
        != ndimage.maximum_filter(inside.astype(int), footprint=nb, mode="nearest"))
bad = conv != inside
print(f"brute force (200 maps from every centre): {np.sum(~bad)} agree, {bad.sum()} differ "
      f"({np.sum(bad & edge)} of them next to the basin's edge; {np.sum(bad & inside)} in the basin that do not converge, "
      f"{np.sum(bad & ~inside)} outside that do)")
with step_sizes(first_step=1 / 120, max_step=1 / 120):
    fine = basins(chart, p, grid, maps=10)
print(f"steps / 10: pointers equal {np.array_equal(b.cellmap.pointer, fine.cellmap.pointer)}, basin "
      f"{int(np.sum(fine.label == 0))} cells, sink {fine.cellmap.sink_outcomes}")
