"""Known terrain sequences: a TOML file of terrain segments along the climb, read as data.

    parameter = "d_wall"       # the terrain parameter (a model parameter or group)
    coordinate = "y"           # progress measured along y (height, default) or x (distance)

    [[segment]]
    from = 0.0                 # [m]
    to = 1.2
    value = 0.5167             # the terrain parameter's value (SI; angles also "30deg")

    [[segment]]
    from = 1.2
    to = 2.0
    value = 0.35

Segments are listed bottom to top, each starting where the previous one ends. Only numbers and
names are read: nothing in the file is evaluated.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..sim.model import ModelError, parse_value

try:
    import tomllib
except ImportError:  # python < 3.11
    import tomli as tomllib

TOP_KEYS = {"parameter", "coordinate", "segment", "model", "description"}
SEGMENT_KEYS = {"from", "to", "value", "name"}


@dataclass
class Segment:
    start: float
    end: float
    value: float
    name: str = ""

    @property
    def length(self):
        return self.end - self.start


@dataclass
class TerrainSequence:
    parameter: str
    coordinate: str
    segments: list
    path: str = ""

    def segment_at(self, h):
        """Index of the segment that contains progress h (the last one past its top)."""
        for k, s in enumerate(self.segments):
            if h < s.end:
                return k
        return len(self.segments) - 1

    @property
    def start(self):
        return self.segments[0].start

    @property
    def end(self):
        return self.segments[-1].end


def _number(where, key, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ModelError(f"{where}: '{key}' must be a number, got {type(v).__name__}")
    try:
        x = parse_value(key, v)
    except ModelError:
        raise ModelError(f"{where}: '{key}' = {v!r} is not a number") from None
    if not math.isfinite(x):
        raise ModelError(f"{where}: '{key}' must be finite")
    return x


def load_terrain(path, parameter=None) -> TerrainSequence:
    """Read and validate a terrain-sequence file; every problem is one ModelError line."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise ModelError(f"terrain file {path}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"terrain file {path} is not valid TOML: {exc}") from None
    return parse_terrain(data, str(path), parameter)


def parse_terrain(data: dict, where="terrain", parameter=None) -> TerrainSequence:
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise ModelError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (valid: {', '.join(sorted(TOP_KEYS))})")
    par = data.get("parameter", parameter)
    if not isinstance(par, str) or not par:
        raise ModelError(f"{where}: 'parameter' (the terrain parameter's name) is missing")
    if parameter is not None and par != parameter:
        raise ModelError(f"{where}: the file's terrain parameter is '{par}', the graph's is '{parameter}'")
    coord = data.get("coordinate", "y")
    if coord not in ("x", "y"):
        raise ModelError(f"{where}: 'coordinate' must be \"y\" (height) or \"x\" (distance), got {coord!r}")
    segs = data.get("segment")
    if not isinstance(segs, list) or not segs:
        raise ModelError(f"{where}: no [[segment]] tables")
    out = []
    for i, s in enumerate(segs, 1):
        w = f"{where}: segment {i}"
        if not isinstance(s, dict):
            raise ModelError(f"{w} is not a table")
        bad = set(s) - SEGMENT_KEYS
        if bad:
            raise ModelError(f"{w}: unknown key(s) {', '.join(sorted(bad))} (valid: {', '.join(sorted(SEGMENT_KEYS))})")
        for k in ("from", "to", "value"):
            if k not in s:
                raise ModelError(f"{w}: '{k}' is missing")
        a, b = _number(w, "from", s["from"]), _number(w, "to", s["to"])
        v = _number(w, "value", s["value"])
        name = s.get("name", "")
        if not isinstance(name, str):
            raise ModelError(f"{w}: 'name' must be a string")
        if not b > a:
            raise ModelError(f"{w}: 'to' ({b:g}) must be above 'from' ({a:g})")
        out.append(Segment(a, b, v, name))
    for i in range(1, len(out)):
        prev, cur = out[i - 1], out[i]
        if cur.start < prev.start:
            raise ModelError(f"{where}: segments are not in order (segment {i + 1} starts at {cur.start:g}, "
                             f"below segment {i} at {prev.start:g}); list them bottom to top")
        if cur.start < prev.end:
            raise ModelError(f"{where}: segments {i} and {i + 1} overlap ({prev.start:g}-{prev.end:g} and "
                             f"{cur.start:g}-{cur.end:g})")
        if cur.start > prev.end:
            raise ModelError(f"{where}: gap between segments {i} and {i + 1} ({prev.end:g} to {cur.start:g}): "
                             "the terrain there is unknown")
    return TerrainSequence(par, coord, out, where)
