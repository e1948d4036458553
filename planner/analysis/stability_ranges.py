"""Where the branches of `climb continue` are stable, and where they climb (issue 16: "the
smallest friction coefficient of a stable gait"): plain functions over the dict of
continuation.branches_to_dict.

A stable run of a branch is bounded by the bifurcation the continuation located between its
last stable point and the next unstable one, or else by the end of the computed branch (the
range's end, a border collision, a lost corrector). Runs of the same period that meet across a
border collision (a branch continued across a change of its contact modes) are one range. Where
the climb per leap changes sign inside a stable range the zero is interpolated linearly between
the two computed points that bracket it (accurate to the branch's point spacing; it says so)."""
from __future__ import annotations


def _bound(bifs, period, a, b):
    """The bifurcation of `period` located between the consecutive points at parameter values a
    (stable) and b: the nearest to the interval between them, within twice their spacing (a fold
    lies beyond both, where the branch turned back). Border collisions end branches; they are
    not a change of stability inside one."""
    lo, hi = min(a, b), max(a, b)
    near = [(max(lo - f["value"], f["value"] - hi, 0.0), f) for f in bifs
            if f["period"] == period and f["type"] != "border_collision"]
    near = [(dist, f) for dist, f in near if dist <= 2 * (hi - lo)]
    return min(near, key=lambda x: x[0])[1] if near else None


def _branch_end(branch, first, at_start):
    """What ends the computed branch at its first (`first`) or last point, on the side of its first
    point (`at_start`) or of its last: the first branch of a continuation runs both ways from its start
    ("decreasing P: ...; increasing: ..."), a later one from where it was started (a doubling, a
    border collision) to its end. A branch of one point has both ends there, one on each side."""
    end = branch["end"]
    if end.startswith("decreasing ") and "; increasing: " in end:
        down, up = end.split("; increasing: ", 1)
        return "end of the computed branch (" + (down.split(": ", 1)[-1] if at_start else up) + ")"
    return "start of the computed branch" if first and at_start else f"end of the computed branch ({end})"


def _runs(branch, bifs):
    """[((value, bound), (value, bound)), points] per run of consecutive stable points."""
    pts = branch["points"]
    runs, k = [], 0
    while k < len(pts):
        if not pts[k]["stable"]:
            k += 1
            continue
        j = k
        while j + 1 < len(pts) and pts[j + 1]["stable"]:
            j += 1
        ends = []
        for inner, outer in ((k, k - 1), (j, j + 1)):
            f = _bound(bifs, branch["period"], pts[inner]["value"], pts[outer]["value"]) \
                if 0 <= outer < len(pts) else None
            if f is not None:
                ends.append((f["value"], f["type"]))
            elif 0 <= outer < len(pts):
                ends.append((pts[inner]["value"], "last stable point before an unstable one"))
            else:
                ends.append((pts[inner]["value"], _branch_end(branch, inner == 0, outer < inner)))
        runs.append((ends, pts[k:j + 1]))
        k = j + 1
    return runs


def _climb_zeros(points):
    """Parameter values where the climb per leap changes sign between consecutive points."""
    zeros = []
    for a, b in zip(points, points[1:]):
        ca, cb = a.get("climb_per_leap"), b.get("climb_per_leap")
        if ca is None or cb is None or (ca > 0) == (cb > 0):
            continue
        v = a["value"] + (b["value"] - a["value"]) * ca / (ca - cb)
        zeros.append({"value": v, "climbs_towards": "increasing" if cb > ca else "decreasing",
                      "bracket": sorted([a["value"], b["value"]])})
    return zeros


def _meet(bifs, period, end, start, tol=1e-4):
    """Whether a range ending at `end` and a run starting at `start` are one: they overlap, or a
    border collision of `period` lies in the gap between them (gap and match within tol, relative)."""
    scale = tol * max(1.0, abs(end), abs(start))
    if start <= end:
        return True
    return start - end <= scale and any(f["period"] == period and f["type"] == "border_collision"
                                        and end - scale <= f["value"] <= start + scale for f in bifs)


def stable_ranges(diagram: dict) -> list:
    """Per period: the parameter intervals of stable orbits, each end with what bounds it, and
    the interpolated zeros of the climb per leap inside them. Sorted by period, then value."""
    bifs = diagram.get("bifurcations", [])
    runs = []
    for b in diagram.get("branches", []):
        for ends, pts in _runs(b, bifs):
            lo, hi = sorted(ends, key=lambda e: e[0])
            runs.append({"period": b["period"], "from": lo[0], "from_bound": lo[1], "to": hi[0],
                         "to_bound": hi[1], "points": pts})
    runs.sort(key=lambda r: (r["period"], r["from"]))
    ranges = []
    for r in runs:
        last = ranges[-1] if ranges else None
        if last and last["period"] == r["period"] and _meet(bifs, r["period"], last["to"], r["from"]):
            if r["to"] > last["to"]:
                last["to"], last["to_bound"] = r["to"], r["to_bound"]
            last["points"] = last["points"] + r["points"]
        else:
            ranges.append(dict(r))
    result = []
    for r in ranges:
        pts = sorted(r.pop("points"), key=lambda q: q["value"])
        result.append({**r, "stable_points": len(pts),
                       "climbing_points": sum((q.get("climb_per_leap") or 0) > 0 for q in pts),
                       "climb_changes_sign": _climb_zeros(pts)})
    return result


def _words(bound: str) -> str:
    return bound.replace("_", " ") if " " not in bound else bound


def describe(parameter: str, ranges: list) -> list:
    """Text lines for `climb continue`."""
    lines = []
    for r in ranges:
        s = (f"stable period-{r['period']} orbits for {parameter} in [{r['from']:.8g}, {r['to']:.8g}] "
             f"(from: {_words(r['from_bound'])}; to: {_words(r['to_bound'])}); "
             f"{r['climbing_points']} of {r['stable_points']} computed points climb")
        for z in r["climb_changes_sign"]:
            s += (f"; the climb per leap changes sign at {parameter} = {z['value']:.4g} (linear between the "
                  f"points at {z['bracket'][0]:.6g} and {z['bracket'][1]:.6g}; it climbs towards "
                  f"{z['climbs_towards']} {parameter})")
        lines.append(s)
    return lines
