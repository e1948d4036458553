"""Verification of an NLP optimum before it is reported.

The NLP's gait is a solution of its own discretisation; what is reported is the gait the
planner's tools agree on at the optimum's parameters: re-found by shooting on the section from
the NLP's section point (planner.sim.shooting via planner.sim.accuracy, whose independent
error-controlled re-integration gives the accuracy block of `climb fixed-point`), with the same
event sequence, simulated for 50 leaps by the event-located simulator, its stability from the
exact multipliers, and every quantity recomputed on the event-located trajectory and checked
against the bounds.
"""
from __future__ import annotations

import numpy as np

from ..sim.accuracy import AccuracyError, find_verified_fixed_point
from ..sim.poincare import NoOrbit, poincare_map
from .quantities import QUANTITIES, orbit_quantities

SIMULATED_LEAPS = 50
# a sampled (peak or floor) quantity is checked on the dense event-located trajectory, the NLP
# bounded it on its own Runge-Kutta grid: between two samples it may exceed the bound a little
SAMPLED_TOLERANCE = 1e-3
SMOOTH_TOLERANCE = 1e-6


class NotVerified(AccuracyError):
    """An NLP optimum that the independent checks do not confirm; the message says which."""

    def __init__(self, msg, bound_violated=None):
        super().__init__(msg)
        self.bound_violated = bound_violated     # (constraint index, verified value) for a bound


def verify_optimum(model, section, period, p, s, sequence, constraints, nlp_values=None,
                   leaps=SIMULATED_LEAPS, rtol=1e-8, atol=1e-10):
    """(orbit, quantities, report) of the optimum at parameters p from NLP section point s;
    raises NotVerified when a check fails."""
    try:
        orbit = find_verified_fixed_point(model, section.name, p, period=period, guesses=[s], rtol=rtol, atol=atol)
    except NoOrbit as exc:
        raise NotVerified(f"shooting from the NLP's section point finds no orbit: {exc}") from None
    scale = np.maximum(np.abs(s), 1e-3 * max(1.0, float(np.max(np.abs(s)))))
    gap = float(np.max(np.abs(section.diff(orbit.points[0], s)) / scale))
    if gap > 1e-5:
        raise NotVerified(f"shooting from the NLP's section point converges to another orbit (relative gap {gap:.2g})")
    events = [g for _t, g in orbit.events]
    if events != [g for _ph, g, _l in sequence]:
        raise NotVerified("the shooting orbit crosses other guards than the NLP's event sequence "
                          f"({', '.join(events)} against {', '.join(g for _ph, g, _l in sequence)})")
    q = orbit_quantities(model, orbit)
    # 50 leaps of the event-located simulation from the optimum's section point
    pts, outcome, sk = [], "completed", orbit.points[0]
    for _ in range(leaps):
        r = poincare_map(model, section, sk, p, leaps=1)
        if not r.ok:
            outcome = r.outcome
            break
        sk = r.s
        pts.append(sk)
    drift = None
    if pts:
        drift = float(max(min(np.max(np.abs(section.diff(x, o))) for o in orbit.points) for x in pts))
    if orbit.stable and outcome != "completed":
        raise NotVerified(f"the stable optimum's {leaps}-leap simulation ends with {outcome}")
    if orbit.stable and drift is not None and drift > 1e-6 * max(1.0, float(np.max(np.abs(s)))):
        raise NotVerified(f"the stable optimum's {leaps}-leap simulation drifts {drift:.2g} from the orbit")
    checks = []
    for k, (name, op, bound) in enumerate(constraints):
        v = q.get(name)
        kind = QUANTITIES[name].kind
        tol = SAMPLED_TOLERANCE if kind in ("peak", "floor") else SMOOTH_TOLERANCE
        slack = tol * max(abs(bound), 1e-12 if kind == "smooth" else abs(bound))
        ok = v is not None and (v <= bound + slack if op == "<=" else v >= bound - slack)
        checks.append({"quantity": name, "op": op, "bound": bound, "value": v, "satisfied": bool(ok)})
        if not ok:
            raise NotVerified(f"the verified gait has {name} = {v} against the bound {op} {bound:g}",
                              bound_violated=None if v is None else (k, v))
    report = {
        "shooting": {"relative_gap_to_nlp_point": gap, "same_event_sequence": True},
        "simulation": {"leaps": len(pts), "outcome": outcome, "max_distance_to_orbit": drift},
        "multipliers_exact": [[float(np.real(mu)), float(np.imag(mu))] for mu in orbit.multipliers],
        "constraints": checks,
    }
    if nlp_values:
        report["nlp_vs_verified"] = {k: {"nlp": v, "verified": q.get(k)} for k, v in nlp_values.items()}
    return orbit, q, report
