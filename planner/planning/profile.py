"""Measured walls: a terrain parameter (the ParkourBot's wall width, the DTAR's tube width) against
height, read as data from a table, and plans that climb it continuously.

Files (numbers and names only, nothing is evaluated):

CSV, a header naming the coordinate and the parameter, `#` lines for the resolution:

    # resolution = 0.01
    height,d
    0.00,0.540
    0.25,0.512

TOML arrays:

    parameter = "d"
    coordinate = "y"          # progress along y (height, default) or x
    resolution = 0.01         # [m] the spacing of the measurement
    [profile]
    at = [0.0, 0.25, 0.5]
    value = [0.54, 0.512, 0.48]

Between the points the parameter is interpolated linearly; below the first point and above the
last one it keeps its end value. The points must increase strictly, be at least `resolution`
apart, and be finite.

**Plans.** The graph has a few terrain values; the profile has many. `plan_profile` discretises
the profile into segments, each with the graph terrain nearest the interpolated value (a segment
ends where the nearest terrain changes), plans through them height-aware
(planner.planning.plan.plan_sequence: controller switches at heights the plan chooses), and
verifies the plan by closed-loop simulation on the interpolated profile itself: at every leap the
terrain parameter is the profile's value at the climber's height, the controller the plan's.
"""
from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np

from ..sim.model import ModelError, parse_value
from .graph import fmt, node_id
from .plan import Runner, _sim_result, _verified, _search_sequence, _check_gait, NoPlan, Plan
from .terrain import Segment, TerrainSequence, tomllib

TOP_KEYS = {"parameter", "coordinate", "resolution", "profile", "model", "description"}


@dataclass
class Profile:
    parameter: str
    coordinate: str
    at: np.ndarray
    values: np.ndarray
    resolution: float
    path: str = ""

    def value_at(self, h):
        return float(np.interp(h, self.at, self.values))

    @property
    def start(self):
        return float(self.at[0])

    @property
    def end(self):
        return float(self.at[-1])

    def to_dict(self):
        return {"parameter": self.parameter, "coordinate": self.coordinate, "points": len(self.at),
                "from": self.start, "to": self.end, "resolution": self.resolution,
                "min": float(self.values.min()), "max": float(self.values.max()), "path": self.path}


def _finite(where, what, v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        try:
            x = parse_value(what, v) if isinstance(v, str) else None    # "30deg"
        except ModelError:
            x = None
        if x is None:
            raise ModelError(f"{where}: {what} value {v!r} is not a number") from None
    if isinstance(v, bool) or not math.isfinite(x):
        raise ModelError(f"{where}: {what} value {v!r} is not a finite number")
    return x


def load_profile(path, parameter=None) -> Profile:
    """A measured profile from a .csv or .toml file; every problem is one ModelError line."""
    path = str(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise ModelError(f"profile file {path}: {exc.strerror or exc}") from None
    if path.lower().endswith(".csv"):
        return _check(*_read_csv(raw, path), path, parameter)
    try:
        data = tomllib.loads(raw.decode())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ModelError(f"profile file {path} is not valid TOML: {exc}") from None
    return profile_from_toml(data, path, parameter)


def is_profile(path):
    """Whether a terrain file is a measured profile (a CSV table or a TOML [profile])."""
    path = str(path)
    if path.lower().endswith(".csv"):
        return True
    try:
        with open(path, "rb") as fh:
            return "profile" in tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError):
        return False


def _read_csv(raw, where):
    try:
        text = raw.decode()
    except UnicodeDecodeError:
        raise ModelError(f"{where}: not a text file") from None
    resolution, lines = None, []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#"):
            body = s[1:].strip()
            if body.lower().startswith("resolution"):
                val = body.split("=", 1)[1] if "=" in body else body.split(":", 1)[-1]
                resolution = _finite(where, "resolution", val.strip())
            continue
        if s:
            lines.append(s)
    rows = list(csv.reader(io.StringIO("\n".join(lines))))
    if len(rows) < 3:
        raise ModelError(f"{where}: needs a header (coordinate,parameter) and at least two rows")
    head = [h.strip() for h in rows[0]]
    if len(head) != 2:
        raise ModelError(f"{where}: the header must name two columns (height or x, and the parameter), got {head}")
    coord = {"height": "y", "y": "y", "x": "x", "distance": "x"}.get(head[0].lower())
    if coord is None:
        raise ModelError(f"{where}: the first column must be height (or y, x, distance), got '{head[0]}'")
    at, vals = [], []
    for i, r in enumerate(rows[1:], 2):
        if len(r) != 2:
            raise ModelError(f"{where}: row {i} has {len(r)} values, expected 2")
        at.append(_finite(f"{where}: row {i}", head[0], r[0].strip()))
        vals.append(_finite(f"{where}: row {i}", head[1], r[1].strip()))
    return head[1], coord, at, vals, resolution


def profile_from_toml(data, where="profile", parameter=None) -> Profile:
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise ModelError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (valid: {', '.join(sorted(TOP_KEYS))})")
    par = data.get("parameter")
    if not isinstance(par, str) or not par:
        raise ModelError(f"{where}: 'parameter' (the terrain parameter's name) is missing")
    prof = data.get("profile")
    if not isinstance(prof, dict) or set(prof) - {"at", "value"} or not {"at", "value"} <= set(prof):
        raise ModelError(f"{where}: [profile] needs the arrays 'at' and 'value' (and nothing else)")
    at, vals = prof["at"], prof["value"]
    if not isinstance(at, list) or not isinstance(vals, list):
        raise ModelError(f"{where}: 'at' and 'value' must be arrays")
    at = [_finite(where, "at", v) for v in at]
    vals = [_finite(where, "value", v) for v in vals]
    res = data.get("resolution")
    return _check(par, data.get("coordinate", "y"), at, vals,
                  None if res is None else _finite(where, "resolution", res), where, parameter)


def _check(par, coord, at, vals, resolution, where, parameter):
    if parameter is not None and par != parameter:
        raise ModelError(f"{where}: the profile's parameter is '{par}', the graph's terrain is '{parameter}'")
    if coord not in ("x", "y"):
        raise ModelError(f"{where}: 'coordinate' must be \"y\" (height) or \"x\" (distance), got {coord!r}")
    if resolution is None or not resolution > 0:
        raise ModelError(f"{where}: the resolution of the measurement is missing or not > 0")
    if len(at) != len(vals):
        raise ModelError(f"{where}: {len(at)} positions but {len(vals)} values")
    if len(at) < 2:
        raise ModelError(f"{where}: a profile needs at least two points")
    at, vals = np.asarray(at, float), np.asarray(vals, float)
    gaps = np.diff(at)
    if np.any(gaps <= 0):
        i = int(np.argmax(gaps <= 0)) + 1
        raise ModelError(f"{where}: positions must increase (point {i + 1} at {at[i]:g} is not above {at[i - 1]:g})")
    if np.any(gaps < resolution * (1 - 1e-9)):
        raise ModelError(f"{where}: points closer than the resolution {resolution:g} (smallest gap {gaps.min():g})")
    return Profile(par, coord, at, vals, float(resolution), where)


def discretize(profile: Profile, terrains, step=None) -> TerrainSequence:
    """Segments of the profile with the graph terrain nearest the interpolated value, sampled at
    the profile's resolution (or `step`); a segment ends where the nearest terrain changes."""
    terrains = np.asarray(sorted(terrains), float)
    h = np.round(np.arange(profile.start, profile.end, step or profile.resolution), 9)
    h = np.append(h[h < profile.end], profile.end)
    near = terrains[np.argmin(np.abs(np.interp(h, profile.at, profile.values)[:, None] - terrains[None]), axis=1)]
    segs, a = [], 0
    for i in range(1, len(h)):
        if near[i] != near[a] or i == len(h) - 1:
            end = h[i] if near[i] != near[a] else h[-1]
            segs.append(Segment(float(h[a]), float(end), float(near[a])))
            a = i
    if segs[-1].end < profile.end:
        segs.append(Segment(segs[-1].end, profile.end, float(near[-1])))
    return TerrainSequence(profile.parameter, profile.coordinate, segs, profile.path)


def simulate_profile(tg, profile: Profile, path, heights, max_leaps=5000, stall=200, robot=None):
    """Closed loop on the interpolated profile: the terrain parameter is the profile's value at the
    climber's height every leap, each controller switch fires at its planned height. robot: other
    parameter values ({name: value}) of the robot that climbs (planner.planning.robust's samples)."""
    nodes = {n.id: n for n in tg.nodes}
    run = Runner(tg, profile.coordinate)
    cur = nodes[path[0]]
    s = np.asarray(cur.attractor["points"][0], float)
    h = profile.start
    controls = [(heights[i], path[i], path[i + 1]) for i in range(len(path) - 1)
                if tg.G.edges[path[i], path[i + 1]]["kind"] == "controlled"]
    ci, controller, edge = 0, cur.controller, f"start node {path[0]}"
    log, best_h, best_leap = [], h, 0
    base = tg.model.with_params({**tg.settings, **(robot or {})})
    for leap in range(1, max_leaps + 1):
        while ci < len(controls) and h >= controls[ci][0] - 1e-12:
            controller = nodes[controls[ci][2]].controller
            edge = (controls[ci][1], controls[ci][2])
            ci += 1
        value = profile.value_at(h)
        p = tg.model.with_params({tg.controller: controller, tg.terrain: value}, base=base)
        s1, dh, outcome, _tr = run.leap(s, p)
        if outcome != "completed":
            return _sim_result(leap, outcome, h - profile.start, log), edge
        s, h = s1, h + dh
        near = tg.terrains[int(np.argmin(np.abs(np.asarray(tg.terrains) - value)))]
        log.append({"leap": leap, "node": node_id(tg.controller, controller, tg.terrain, near), "controller": controller,
                    "terrain": value, "height": h, "point": s.tolist()})
        if h >= profile.end:
            return _sim_result(leap, "completed", h - profile.start, log), None
        if h > best_h + 1e-9:
            best_h, best_leap = h, leap
        elif leap - best_leap > stall:
            return _sim_result(leap, "stalled", h - profile.start, log), edge
    return _sim_result(max_leaps, "leap_limit", h - profile.start, log), edge


def plan_profile(tg, profile: Profile, start, goal=None, via=(), cost="switches", attempts=5, transients="rate"):
    """A height-aware plan up a measured profile, verified on the interpolated profile (module doc)."""
    if profile.parameter != tg.terrain:
        raise ModelError(f"the profile varies {profile.parameter}, the graph's terrain is {tg.terrain}")
    seq = discretize(profile, tg.terrains)
    if abs(start.terrain - seq.segments[0].value) > 1e-9 * max(1.0, abs(start.terrain)):
        raise ModelError(f"the start node {start.id} is not the profile's first terrain: {tg.terrain} = "
                         f"{fmt(profile.values[0])} is nearest {fmt(seq.segments[0].value)}")
    try:
        _check_gait(start, "start")
        for n in via:
            _check_gait(n, "via")
    except NoPlan as exc:
        return Plan(False, str(exc), [], [], None, False, {}, [])
    pl = _verified(tg, attempts, lambda: _search_sequence(tg, seq, start, goal, via, cost, transients),
                   lambda path, heights: simulate_profile(tg, profile, path, heights))
    pl.simulation["profile"] = profile.to_dict()
    pl.run["heights"] = [s["at_height"] for s in pl.switches]
    pl.simulation["segments"] = [{"from": s.start, "to": s.end, "value": s.value} for s in seq.segments]
    return pl


def profile_success(tg, profile: Profile, pl, unc, samples=100, seed=0):
    """A profile plan's success over the sampled robots of an uncertainty set (planner.planning.robust):
    the closed loop on the interpolated profile once per robot."""
    from .robust import sample_set
    from .risk import binomial
    values = sample_set(unc, samples, seed)
    heights = [s["at_height"] for s in pl.switches]
    ok = 0
    for row in values:
        sim, bad = simulate_profile(tg, profile, pl.path, heights, robot=dict(zip(unc, row)))
        ok += bad is None and sim["outcome"] == "completed"
    return binomial(ok, samples)


def dtar_climb(profile: Profile, settings=None):
    """The DTAR up a measured tube (the profile's parameter: its tube width d_wall): the Chapter 4
    conditions (modelgen.dtar.analyse: rotation, jamming, the gait's geometry) at every point of
    the interpolated profile at its resolution, the climb rate of Eq 4.13 there, and the time to
    climb it, or the height where the gait stops and why."""
    from climb.modelgen.dtar import analyse
    if profile.parameter != "d_wall":
        raise ModelError(f"a DTAR tube profile varies d_wall, this one {profile.parameter}")
    h = np.round(np.arange(profile.start, profile.end, profile.resolution), 9)
    h = np.append(h[h < profile.end], profile.end)
    rates, t = [], 0.0
    for k, hk in enumerate(h):
        a = analyse({**(settings or {}), "d_wall": profile.value_at(hk)})
        if not a["gait_holds"] or not a["climb_rate"]:
            return {"climbs": False, "reached": float(hk), "time": t, "reason": a["reason"],
                    "d_wall": profile.value_at(hk), "rates": rates, "profile": profile.to_dict()}
        rates.append(float(a["climb_rate"]))
        if k:
            t += (hk - h[k - 1]) * 0.5 * (1 / rates[-1] + 1 / rates[-2])
    return {"climbs": True, "reached": float(h[-1]), "time": t, "reason": None, "rates": rates,
            "mean_rate": (h[-1] - h[0]) / t if t > 0 else None, "profile": profile.to_dict()}
