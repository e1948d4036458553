"""Smallest clearances of the other points that may touch a surface (issue 16 item 3).

A model whose spec has a `[touches]` table (modelgen.touches) has, per point and surface, a
guard in every phase whose value is the point's gap to the surface (signed distance, positive
on the free side). Over a recorded trajectory the smallest gap of each pair is the least of its
guard on the samples and of the cubic Hermite interpolant's interior minima between them (the
guard's rates from the emitted Jacobians: the same dense model the simulator's graze check uses),
so a swing past a wall between two samples is measured, not sampled.

The reading (model.json touches.check, a parameter): 0 reports the gaps only (the thesis's
"only the contacts touch"), 1 ends the run at the first touch with `<point>_touched_<surface>`.
"""
from __future__ import annotations

import numpy as np

from .hybrid import hermite_extrema
from .integrate import phase_flow

READINGS = {0: "contacts_only", 1: "any_touch_ends_run"}


def touch_reading(model, p) -> str | None:
    td = model.desc.get("touches")
    if not td:
        return None
    v = float(np.asarray(p, dtype=float)[model.param_index(td["check"])])
    return READINGS[1] if v > 0.5 else READINGS[0]


def _segment_minimum(flow, seg, rows):
    """Per guard row of the phase flow: (least gap, time) over the segment's samples and the
    Hermite interpolant between consecutive samples."""
    X = np.asarray(seg.x, dtype=float)
    t = np.asarray(seg.t, dtype=float)
    G = np.array([np.array(flow.guard_values(x, seg.p)).ravel()[rows] for x in X])
    R = np.array([np.array(flow.guard_rates(x, seg.p)).ravel()[rows] for x in X])
    out = []
    for j in range(len(rows)):
        k = int(np.argmin(G[:, j]))
        best, t_best = float(G[k, j]), float(t[k])
        # a minimum between samples lies next to the least sample or at another local dip:
        # every interval whose end rates change sign from falling to rising is checked
        for i in range(len(t) - 1):
            if not (R[i, j] < 0.0 <= R[i + 1, j] or R[i, j] <= 0.0 < R[i + 1, j]):
                continue
            for s, v in hermite_extrema(t[i + 1] - t[i], G[i, j], G[i + 1, j], R[i, j], R[i + 1, j]):
                if v < best:
                    best, t_best = float(v), float(t[i] + s)
        out.append((best, t_best))
    return out


def touch_clearances(model, trajectory) -> dict | None:
    """The JSON-ready clearances of a recorded trajectory (None for a model without [touches]):
    {"reading", "check_parameter", "pairs": [{"point", "surface", "min_gap" (m), "t" (s), "phase",
    "touches" (min_gap <= 0)}], "min_gap": {point: least over its surfaces}}."""
    td = model.desc.get("touches")
    if not td or not trajectory.segments:
        return None
    pairs = [{"point": pr["point"], "surface": pr["surface"], "min_gap": float("inf"), "t": None, "phase": None}
             for pr in td["pairs"]]
    for seg in trajectory.segments:
        if len(seg.t) == 0:
            continue
        flow = phase_flow(model, seg.phase)
        rows = [flow.guards.index(pr["guards"][seg.phase]) for pr in td["pairs"]]
        for out, (gap, t) in zip(pairs, _segment_minimum(flow, seg, rows)):
            if gap < out["min_gap"]:
                out.update(min_gap=gap, t=t, phase=seg.phase)
    for out in pairs:
        out["touches"] = bool(out["min_gap"] <= 0.0)
    least: dict = {}
    for out in pairs:
        least[out["point"]] = min(least.get(out["point"], float("inf")), out["min_gap"])
    return {"reading": touch_reading(model, trajectory.segments[0].p), "check_parameter": td["check"],
            "pairs": pairs, "min_gap": least}
