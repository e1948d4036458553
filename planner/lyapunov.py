"""Lyapunov exponents of a map from the product of its exact Jacobians (Benettin's method:
the tangent map applied to an orthonormal frame, re-orthonormalised by QR every iterate;
the exponents are the mean logs of R's diagonal, per iterate of the map).

For a section map the Jacobian of each leap is planner.poincare.monodromy along the
event-located trajectory (flow sensitivities with the saltation at every impact), so the
exponents are correct across the resets. Units: per leap (iterate of the section map),
as in the thesis's Eq 2.8; divide by the mean leap time for per second.
"""
from __future__ import annotations

import numpy as np

from .model import ModelError


def lyapunov_spectrum(step, x0, iterations, discard=0, frame=None):
    """All exponents of x -> step(x)[0], where step(x) = (next x, Jacobian at x).

    Returns (exponents sorted descending, final x). Raises ModelError if the orbit is lost.
    """
    x = np.array(x0, dtype=float)
    for _ in range(discard):
        x, _J = step(x)
    n = len(x)
    Q = np.eye(n) if frame is None else np.array(frame, dtype=float)
    sums = np.zeros(Q.shape[1])
    for _ in range(iterations):
        x_next, J = step(x)
        Q, R = np.linalg.qr(np.asarray(J, dtype=float) @ Q)
        d = np.abs(np.diag(R))
        # a zero direction (a section whose images lie on a lower-dimensional surface) has no
        # finite exponent: it is reported as -inf, the others are unaffected
        with np.errstate(divide="ignore"):
            sums += np.log(d)
        x = x_next
    return np.sort(sums / iterations)[::-1], x


def section_step(model, section, p, controls=None, sim=None):
    """step(s) -> (P(s), DP(s)) of a model's section map (one leap), exact Jacobian."""
    from .hybrid import Simulator
    from .poincare import monodromy, poincare_map
    sim = sim or Simulator(model)

    def step(s):
        r = poincare_map(model, section, s, p, controls=controls, sim=sim)
        if not r.ok:
            raise ModelError(f"the orbit is lost while computing Lyapunov exponents: {r.message}")
        return r.s, monodromy(model, section, r.trajectory, s, p)
    return step


def largest_exponent(model, section, s0, p, iterations=200, discard=0, sim=None):
    """The largest Lyapunov exponent (per leap) of the section map from s0."""
    exps, _x = lyapunov_spectrum(section_step(model, section, p, sim=sim), s0, iterations, discard)
    return float(exps[0])
