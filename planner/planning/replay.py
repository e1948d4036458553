"""A verified plan, replayed leap by leap with its trajectories recorded (for pictures).

A plan's verification (planner.planning.plan) runs the climb leap by leap on the true map and
keeps only the section points and heights. `replay_record` writes what it takes to run those
leaps again into the plan's JSON (`climb plan --json`, key "replay"): the section, the contact
reading, every node's parameters, the start point and the log of the leaps. `replay_plan` reads
it back and simulates each leap again with its samples recorded, in the same order and with the
same parameters, and checks that every leap lands where the verification said (section point
and height): a plan file made with other generated functions is refused, not drawn wrong.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sim.model import Model, ModelError
from ..sim.poincare import Section, poincare_map
from .cellmap import base_coordinate

REPLAY_VERSION = 1
#: how far a replayed leap may land from the logged one (section point and height, relative)
REPLAY_TOL = 1e-6


def replay_record(tg, plan, seq=None) -> dict:
    """The "replay" block of a verified plan's JSON (plan.run holds the verification's log)."""
    nodes = {n.id: n for n in tg.nodes}
    log = plan.run.get("log", [])
    used = [plan.path[0]] + [nid for nid in dict.fromkeys(e["node"] for e in log) if nid != plan.path[0]]
    terrain = None
    if seq is not None:
        terrain = {"parameter": seq.parameter,
                   "segments": [{"from": s.start, "to": s.end, "value": s.value} for s in seq.segments]}
    return {"version": REPLAY_VERSION, "section": tg.chart.section.name, "strict_entry": bool(tg.strict_entry),
            "parameters": list(tg.model.param_names),
            "nodes": {nid: [float(v) for v in nodes[nid].params] for nid in used},
            "start": {"node": plan.path[0], "point": [float(v) for v in nodes[plan.path[0]].attractor["points"][0]],
                      "height": float(seq.start) if seq is not None else 0.0},
            "coordinate": seq.coordinate if seq is not None else "y",
            "terrain": terrain,
            "leaps": [{"node": e["node"], "height": float(e["height"]), "point": [float(v) for v in e["point"]]}
                      for e in log]}


@dataclass
class ReplayLeap:
    """One leap: its trajectory (the section's own frame) and where it lies in the world."""
    node: str
    trajectory: object
    p: np.ndarray
    height_before: float
    height_after: float
    shift: float          # added to the progress coordinate of every drawn point of this leap


@dataclass
class Replay:
    coordinate: str
    leaps: list = field(default_factory=list)
    environment: list = field(default_factory=list)   # (low, high, p): terrain pieces along the coordinate


def _bad(msg):
    return ModelError(f"plan file: {msg}")


def replay_plan(model: Model, data: dict, max_leaps=None, progress=None) -> Replay:
    """Re-simulate the leaps of a plan JSON (a dict) with recorded trajectories.

    max_leaps: replay only the first leaps; progress: called once per leap."""
    if not isinstance(data, dict):
        raise _bad("expected a JSON object (the output of climb plan ... --json)")
    if data.get("model") not in (None, model.name):
        raise _bad(f"it is a plan for {data.get('model')}, not {model.name}")
    if not data.get("found", True):
        raise _bad(f"it holds no plan ({data.get('reason', 'not found')})")
    rec = data.get("replay")
    if not isinstance(rec, dict):
        raise _bad("no 'replay' record: make it with climb plan MODEL ... --json > plan.json")
    try:
        if rec.get("version") != REPLAY_VERSION:
            raise _bad(f"replay record version {rec.get('version')!r}, this climb reads {REPLAY_VERSION}")
        if list(rec["parameters"]) != model.param_names:
            raise _bad(f"its parameters ({', '.join(rec['parameters'])}) are not those of model {model.name}")
        section = Section(model, rec["section"])
        nodes = {k: np.asarray(v, dtype=float) for k, v in rec["nodes"].items()}
        # finite, or inf where the range admits it (a friction coefficient's no-slip pin)
        if any(v.shape != (len(model.param_names),) or not model.params_valid(v) for v in nodes.values()):
            raise _bad("a node's parameters are not finite numbers (or inf where allowed), one per model parameter")
        coord = rec["coordinate"]
        s = np.asarray(rec["start"]["point"], dtype=float)
        h = float(rec["start"]["height"])
        log = list(rec["leaps"])
        strict = bool(rec["strict_entry"])
        terrain = rec.get("terrain")
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ModelError):
            raise
        raise _bad(f"malformed replay record ({type(exc).__name__}: {exc})") from None
    if coord not in [c["name"] for c in model.desc["coordinates"]]:
        raise _bad(f"progress coordinate '{coord}' is not a coordinate of {model.name}")
    if max_leaps is not None:
        log = log[:max_leaps]
    out = Replay(coord)
    for i, entry in enumerate(log, 1):
        nid = entry.get("node")
        if nid not in nodes:
            raise _bad(f"leap {i} runs node {nid!r}, which the record does not list")
        p = nodes[nid]
        x0 = np.array(section.to_state(s, p)).ravel()
        h0 = base_coordinate(model, section.phase, x0, p, coord)
        r = poincare_map(model, section, s, p, leaps=1, record=True, strict_entry=strict)
        if not r.ok:
            raise _bad(f"leap {i} ({nid}) ends with {r.outcome} on replay; the verification completed it "
                       "(were the generated files changed since the plan was made?)")
        last = r.trajectory.events[-1]
        h1 = h + base_coordinate(model, last.next_phase, last.x_plus, last.p, coord) - h0
        want_s, want_h = np.asarray(entry["point"], dtype=float), float(entry["height"])
        off = np.max(np.abs(section.diff(r.s, want_s)) / (1.0 + np.abs(want_s)))
        if off > REPLAY_TOL or abs(h1 - want_h) > REPLAY_TOL * (1.0 + abs(want_h)):
            raise _bad(f"leap {i} ({nid}) lands {off:.2g} (section point) and {abs(h1 - want_h):.2g} m "
                       "(height) away from the plan's verification; was the plan made with other generated files?")
        out.leaps.append(ReplayLeap(nid, r.trajectory, p, h, h1, h - h0))
        s, h = r.s, h1
        if progress is not None:
            progress()
    out.environment = _environment(model, out, terrain, nodes)
    return out


def _environment(model, rp, terrain, nodes):
    """Terrain pieces (low, high, p): the file's segments when the plan has a terrain sequence,
    else the stretches climbed with one set of parameters."""
    if not rp.leaps:
        return []
    if terrain:
        base = rp.leaps[0].p
        pieces = []
        for sg in terrain["segments"]:
            try:
                p = model.with_params({terrain["parameter"]: float(sg["value"])}, base=base)
            except (KeyError, TypeError, ValueError) as exc:
                raise _bad(f"terrain segment {sg!r}: {exc}") from None
            pieces.append((float(sg["from"]), float(sg["to"]), p))
        return pieces
    pieces = []
    for lp in rp.leaps:
        lo, hi = sorted((lp.height_before, lp.height_after))
        if pieces and np.array_equal(pieces[-1][2], lp.p):
            pieces[-1] = (min(pieces[-1][0], lo), max(pieces[-1][1], hi), lp.p)
        else:
            pieces.append((lo, hi, lp.p))
    return pieces
