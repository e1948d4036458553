"""N leaps of a hybrid model from a section point (`climb simulate`), reported as one dict:
the events, the section points, the trajectory, and how far the section points are from an
independent error-controlled integration (planner.sim.accuracy.verify_simulation)."""
from __future__ import annotations

import numpy as np

from .accuracy import DEFAULT_ATOL, DEFAULT_RTOL, verify_simulation
from .contact_modes import stance_modes
from .model import Model, ModelError
from .poincare import NoOrbit, Section, poincare_map
from .shooting import default_guesses
from .touches import touch_clearances


def simulate_leaps(model: Model, section: str, p, leaps: int, start=None, controls=None, friction=None,
                   step=None, step_leap=1, strict_entry=True, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL):
    """(report, trajectory, Section): `leaps` section maps from `start` (default: the first point
    of the section's search box that completes a map). `step`: a ground step dy [m] from leap
    `step_leap` on; `friction`: leaving that cone ends the run (then not verified)."""
    sec = Section(model, section)
    if start is None:
        starts = default_guesses(model, sec, p)
        if not starts:
            raise NoOrbit(f"no point of the {sec.name} section's search box completes a single map of "
                          f"{model.name} at these parameters; give a starting point with --guess")
        start = starts[0]
    s0 = np.array(start, dtype=float)
    if len(s0) != len(sec.state_names):
        raise ModelError(f"--guess needs {len(sec.state_names)} values ({', '.join(sec.state_names)})")
    changes = None
    if step is not None:
        if "dy" not in model.param_names:
            raise ModelError(f"model {model.name} has no ground step parameter dy")
        changes = [(step_leap, {"dy": step})]
    res = poincare_map(model, sec, s0, p, leaps=leaps, controls=controls, record=True, friction=friction,
                       strict_entry=strict_entry, changes=changes)
    tr = res.trajectory
    crossings = [e for e in tr.events if e.guard in sec.members]
    for e in crossings:
        sec.check_fixed(e.x_plus, e.p)
    pts = [[float(v) for v in sec.from_state(e.x_plus, e.p).full().ravel()] for e in crossings]
    report = {"model": model.name, "section": sec.name, "state_names": sec.state_names,
              "start": [float(v) for v in s0], "leaps_requested": leaps, "leaps_completed": len(crossings),
              "outcome": tr.outcome, "message": tr.message,
              "events": [{"t": float(e.t), "guard": e.guard, "phase": e.phase, "next": e.next_phase}
                         for e in tr.events],
              "section_points": pts, "t_end": float(tr.t_end),
              # per leap: the contact modes of its stance and the largest loaded |lambda_t / lambda_n|
              "stances": stance_modes(model, tr, sec),
              # per other point that may touch a surface ([touches]): its smallest gap over the run
              "touches": touch_clearances(model, tr),
              "trajectory": [{"phase": seg.phase, "state_names": model.phase_state(seg.phase),
                              "t": [float(v) for v in seg.t], "x": [[float(v) for v in row] for row in seg.x]}
                             for seg in tr.segments]}
    if friction is None:
        report["accuracy"] = verify_simulation(model, sec, s0, p, pts, tr.outcome, leaps, controls=controls,
                                               changes=changes, strict_entry=strict_entry, rtol=rtol, atol=atol)
    else:
        report["accuracy"] = {"method": "not verified: friction-cone events are not part of the reference integration"}
    return report, tr, sec
