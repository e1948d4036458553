"""Starting orbits for the NLP: gaits found over the design box before any optimisation.

IPOPT finds a local optimum of the gait family it starts on, so the optimum is sought from
several starts: the design point the user's parameters give (clipped into the box) and a
scrambled Sobol sample of the box. At each, the attractors are found by forward iteration of
section points of the section's search box (one batch through the compiled engine when it is
available), their period-k points polished by shooting (planner.sim.shooting); where nothing
attracts, shooting from the default guesses at the first point. Each start is an Orbit at a
known design, ranked by how far it is from satisfying the constraints and then by objective.
"""
from __future__ import annotations

import numpy as np

from ..analysis.sweep import initial_conditions
from ..sim.batch import batch_map
from ..sim.poincare import NoOrbit
from ..sim.shooting import _sequence_of, find_fixed_point
from .transcription import Guess

TRANSIENT_LEAPS = 120
SECTION_SAMPLES = 12


def design_sample(lo, hi, n, seed=5):
    """n points of a scrambled Sobol sample of the box [lo, hi] (deterministic)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if n <= 0:
        return np.zeros((0, len(lo)))
    if len(lo) == 1:
        return lo + (hi - lo) * ((np.arange(n) + 0.5) / n)[:, None]
    import warnings

    from scipy.stats import qmc
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return qmc.scale(qmc.Sobol(len(lo), scramble=True, seed=seed).random(n), lo, hi)


def attractor_points(model, section, P, period, ics=SECTION_SAMPLES, leaps=TRANSIENT_LEAPS):
    """For each parameter row of P: the section points where forward iteration settles on a
    period-`period` orbit (one representative per distinct orbit)."""
    S = np.vstack([initial_conditions(model, section, p, ics) for p in P])
    rows = np.repeat(np.arange(len(P)), ics)
    PP = P[rows]
    r = batch_map(model, section, S, PP, leaps=leaps)
    ok = r.ok
    out = [[] for _ in P]
    if not ok.any():
        return out
    r2 = batch_map(model, section, r.images[ok], PP[ok], leaps=period)
    d = np.max(np.abs(section.diff(r2.images, r.images[ok])), axis=1)
    for i, s, dist, good in zip(rows[ok], r.images[ok], d, r2.ok):
        if not good or not dist < 1e-5 * max(1.0, float(np.max(np.abs(s)))):
            continue
        if all(np.max(np.abs(section.diff(s, q))) > 1e-4 for q in out[i]):
            out[i].append(s)
    return out


def find_starts(model, section, design, lo, hi, period, theta0, samples=6, rank=None):
    """Guesses (planner.optimize.transcription.Guess) with their orbits, best first by `rank`
    (orbit -> sortable key), and the number of design points tried."""
    thetas = np.vstack([theta0[None, :], design_sample(lo, hi, samples)])
    P = np.array([design.params(t) for t in thetas])
    found = attractor_points(model, section, P, period)
    starts = []
    for k, (theta, p, pts) in enumerate(zip(thetas, P, found)):
        tried = list(pts)
        if not tried and k == 0:
            tried = [None]            # shooting from the default guesses at the user's point
        for s in tried:
            try:
                o = find_fixed_point(model, section.name, p, period=period,
                                     guesses=None if s is None else [s], warmup=0 if s is not None else 30)
            except NoOrbit:
                continue
            seq, durs = _sequence_of(o.trajectory, section)
            starts.append((Guess(np.asarray(o.points[0], float), np.asarray(durs, float), theta, seq), o))
    if rank is not None:
        starts.sort(key=lambda go: rank(go[1]))
    return starts, len(thetas)
