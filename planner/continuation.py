"""Natural-parameter continuation of periodic orbits.

A gait whose basin is small (the DSAC at the Table 3.1 defaults lies next to the
zero-length-stance boundary) is hard to find from a blind search, but easy to
follow from a parameter value where it is found: step the parameter towards the
target and use the previous orbit (extrapolated by a secant) as the next guess.
"""
from __future__ import annotations

import numpy as np

from .poincare import NoOrbit, find_fixed_point


def continue_orbit(model, section, p, name, start, stop=None, steps=10, period=1, controls=None):
    """Orbits from parameter `name` = start to stop (default: its value in p).

    Returns the list of (value, Orbit); raises NoOrbit when the branch is lost,
    naming the last value reached.
    """
    target = float(p[model.param_index(name)]) if stop is None else float(stop)
    values = np.linspace(float(start), target, steps + 1)
    branch = []
    guess = None
    for v in values:
        pv = model.with_params({name: v}, base=p)
        guesses = None
        if len(branch) >= 2:
            (v0, o0), (v1, o1) = branch[-2], branch[-1]
            w = (v - v1) / (v1 - v0) if v1 != v0 else 0.0
            guesses = [o1.points[0] + w * (o1.points[0] - o0.points[0]), o1.points[0]]
        elif branch:
            guesses = [branch[-1][1].points[0]]
        try:
            orbit = find_fixed_point(model, section, pv, period=period, guesses=guesses, controls=controls,
                                     warmup=10 if guesses else 30)
        except NoOrbit as exc:
            where = f"{name} = {v:.6g}" + (f" (last orbit at {branch[-1][0]:.6g})" if branch else "")
            raise NoOrbit(f"continuation lost the orbit at {where}: {exc}") from None
        branch.append((float(v), orbit))
        guess = orbit.points[0]
    del guess
    return branch
