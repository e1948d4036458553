"""The model's drawing along a simulated run, in world coordinates (data for pictures, no pixels).

A model's [drawing] section (modelgen.drawing) gives, per phase, the drawn points as a CasADi
function of the state; here they are evaluated along a Trajectory. The mirror flip is undone as
planner.figures.trajectory._base_series does: after every reset whose flip the drawing mirrors,
the frames are drawn mirrored (x -> -x), so x shows the real side-to-side motion between the
walls. A plan's leaps each start in their section's own frame: a shift along the progress
coordinate (the height) puts each where the plan's verification said it climbed to.

The view (`View`) is chosen from the data: the axis across the motion spans the environment
(walls or ground) and every drawn point; the axis along the motion (height for climbers,
distance for the hopper) follows the robot when the whole run does not fit.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sim.model import ModelError

BIG = 1e3     # how far (in view widths) walls and grounds extend beyond the view


@dataclass
class Piece:
    """One phase run of a trajectory, placed in the world."""
    phase: str
    t: np.ndarray          # world times of the samples
    x: np.ndarray          # states (samples x state)
    p: np.ndarray
    sign: float            # +1, or -1 after an odd number of mirror flips
    shift: np.ndarray      # (dx, dy) added after mirroring


@dataclass
class Frame:
    t: float
    phase: str
    points: np.ndarray     # (n_points, 2) in model.json's drawing.points order
    contacts: dict         # marked contact active in this phase -> (2,) point
    forces: dict           # contact -> (2,) force of the environment on the robot [N]
    progress: float        # the base coordinate along the motion (height y, or distance x) [m]
    p: np.ndarray


@dataclass
class View:
    across: tuple          # (low, high) of the axis across the motion
    length: float          # window length along the motion
    centres: np.ndarray    # window centre along the motion, per frame
    along: str             # "y" (climbing) or "x" (running)

    def limits(self, k):
        """(xlim, ylim) of frame k."""
        c = self.centres[k]
        lo_hi = (c - self.length / 2, c + self.length / 2)
        return (self.across, lo_hi) if self.along == "y" else (lo_hi, self.across)


class Drawing:
    """A model's drawing description (model.json "drawing") with its functions."""

    def __init__(self, model):
        desc = model.desc.get("drawing")
        if desc is None:
            raise ModelError(f"model {model.name} has no [drawing] section in its spec, so climb cannot draw it "
                             "(docs/spec-format.md, [drawing])")
        self.model, self.desc = model, desc
        self.names = list(desc["points"])
        self.index = {n: i for i, n in enumerate(self.names)}
        flips = set(desc["mirror_flips"])
        self.mirror_guards = {g for g, r in model.desc["resets"].items() if r.get("flip") in flips}
        self._geometry = model.f("drawing_geometry")
        self._cache = {}

    def geometry(self, p):
        key = np.asarray(p, float).tobytes()
        if key not in self._cache:
            self._cache[key] = np.array(self._geometry(p)).ravel()
        return self._cache[key]

    def walls(self, p):
        g = self.geometry(p)
        return [(float(g[w["index"]]), w["solid"]) for w in self.desc["walls"]]

    def grounds(self, p):
        g = self.geometry(p)
        return [(float(g[w["index"]]), w["solid"]) for w in self.desc["grounds"]]

    def size(self, item, p):
        return float(self.geometry(p)[item["size"]])

    def along(self):
        """The direction of progress: up between walls, along x over a ground."""
        return "x" if self.desc["grounds"] and not self.desc["walls"] else "y"


def pieces_of(drawing, traj, t_offset=0.0, sign=1.0, shift=(0.0, 0.0)):
    """The trajectory's segments as Pieces, and the mirror sign after its last event."""
    out = []
    shift = np.asarray(shift, float)
    events = traj.events
    for k, seg in enumerate(traj.segments):
        if len(seg.t):
            out.append(Piece(seg.phase, np.asarray(seg.t, float) + t_offset, np.atleast_2d(np.asarray(seg.x, float)),
                             np.asarray(seg.p, float), sign, shift))
        if k < len(events) and events[k].guard in drawing.mirror_guards:
            sign = -sign
    return out, sign


class Scene:
    """A drawn run: pieces in world time and space, and the environment along the motion."""

    def __init__(self, model, pieces, environment=None, terrain=None, title=""):
        if not pieces:
            raise ModelError(f"nothing to draw: the run of {model.name} has no samples")
        self.model, self.drawing = model, Drawing(model)
        self.pieces = pieces
        self.t0, self.t1 = float(pieces[0].t[0]), float(pieces[-1].t[-1])
        self.along = self.drawing.along()
        # environment pieces (low, high, p) along the motion; one unbounded piece by default
        self.environment = environment or [(-np.inf, np.inf, pieces[0].p)]
        self.terrain = terrain          # the terrain parameter's name, for labels
        self.title = title
        self.leap_time = None           # mean leap duration, when known (the camera's smoothing)
        self._starts = np.array([pc.t[0] for pc in pieces])
        names = [c["name"] for c in model.desc["coordinates"]]
        self._progress_index = names.index(self.along) if self.along in names else None
        self.has_progress = self._progress_index is not None

    @property
    def duration(self):
        return self.t1 - self.t0

    def terrain_value(self, p):
        """The terrain parameter's (or group's) value in parameter vector p."""
        m, name = self.model, self.terrain
        if name in m.param_names:
            return float(p[m.param_index(name)])
        return float(m.groups(p)[m.group_names.index(name)])

    # -- evaluation -------------------------------------------------------------------------------
    def _evaluate(self, pc, X):
        """Frames data of states X (rows) of piece pc: world points, contacts, forces, progress."""
        model, dr = self.model, self.drawing
        n = len(X)
        raw = np.array(model.f(f"{pc.phase}_drawing").map(n)(X.T, pc.p)).T.reshape(n, -1, 2)
        flip = np.array([pc.sign, 1.0])
        raw = raw * flip + pc.shift
        npts = len(dr.names)
        active = dr.desc["phases"][pc.phase]["contacts"]
        forces = [{} for _ in range(n)]
        cf = model.functions.get(f"{pc.phase}_contact_force")
        if cf is not None and active:
            order = [c["name"] for c in model.desc["phases"][pc.phase]["contacts"]]
            lam = np.array(cf.map(n)(X.T, pc.p)[0]).T.reshape(n, -1, 2)
            for name in active:
                j = order.index(name)
                wall = -lam[:, j, :] * flip          # the force on the robot is -lambda (Eq 2.5)
                for i in range(n):
                    forces[i][name] = wall[i]
        if self._progress_index is not None:
            base = np.array(model.f(f"{pc.phase}_base").map(n)(X.T, pc.p)).T[:, self._progress_index]
            prog = base * (pc.sign if self.along == "x" else 1.0) + pc.shift[0 if self.along == "x" else 1]
        else:
            prog = np.zeros(n)
        contacts = [{name: raw[i, npts + j] for j, name in enumerate(active)} for i in range(n)]
        return raw[:, :npts], contacts, forces, prog

    def frames(self, times):
        """Frames at the given world times (state interpolated linearly between samples)."""
        times = np.clip(np.asarray(times, float), self.t0, self.t1)
        which = np.clip(np.searchsorted(self._starts, times, side="right") - 1, 0, len(self.pieces) - 1)
        out = [None] * len(times)
        for k in np.unique(which):
            pc = self.pieces[k]
            idx = np.nonzero(which == k)[0]
            tt = np.clip(times[idx], pc.t[0], pc.t[-1])
            if len(pc.t) == 1:
                X = np.repeat(pc.x, len(idx), axis=0)
            else:
                X = np.column_stack([np.interp(tt, pc.t, pc.x[:, j]) for j in range(pc.x.shape[1])])
            pts, cts, fs, prog = self._evaluate(pc, X)
            for i, j in enumerate(idx):
                out[j] = Frame(float(times[j]), pc.phase, pts[i], cts[i], fs[i], float(prog[i]), pc.p)
        return out

    def trail(self):
        """(times, world positions) of the trail point at every sample of the run."""
        j = self.drawing.index[self.drawing.desc["trail"]]
        ts, xy = [], []
        for pc in self.pieces:
            pts, _c, _f, _p = self._evaluate(pc, pc.x)
            ts.append(pc.t)
            xy.append(pts[:, j])
        return np.concatenate(ts), np.concatenate(xy)

    def frame_times(self, n):
        return np.linspace(self.t0, self.t1, max(int(n), 1)) if n > 1 else np.array([self.t0])

    # -- the view ---------------------------------------------------------------------------------
    def reach(self, frames):
        """Per frame (low, high) of the drawing along both axes, discs included: arrays (n, 2, 2)."""
        dr = self.drawing
        out = np.empty((len(frames), 2, 2))
        for i, fr in enumerate(frames):
            pts = np.vstack([fr.points] + [c[None] for c in fr.contacts.values()])
            r = max([dr.size(d, fr.p) for d in dr.desc["discs"]] + [0.0])
            out[i, :, 0] = pts.min(axis=0) - r
            out[i, :, 1] = pts.max(axis=0) + r
        return out

    def view(self, frames, follow_window=1, aspect=None, sizing=None):
        """The window of every frame: across the motion fixed (environment and drawing), along it
        a fixed window when the whole run fits, else one that follows the drawing (smoothed over
        follow_window frames). sizing: the frames that set the window's size (default `frames`;
        a few snapshots alone would not show how far the robot swings)."""
        reach = self.reach(frames)
        all_reach = reach if sizing is None else np.concatenate([reach, self.reach(sizing)])
        a = 1 if self.along == "y" else 0          # index of the axis along the motion
        c = 1 - a
        lo, hi = all_reach[:, c, 0].min(), all_reach[:, c, 1].max()
        env = []
        for _lo, _hi, p in self.environment:
            env += [x for x, _s in (self.drawing.walls(p) if a == 1 else self.drawing.grounds(p))]
        if env:
            gap = max(max(env) - min(env), hi - lo, 1e-12)
            lo, hi = min(lo, min(env) - 0.12 * gap), max(hi, max(env) + 0.12 * gap)
        pad = 0.06 * (hi - lo) if hi > lo else 1.0
        across = (lo - pad, hi + pad)
        width = across[1] - across[0]
        aspect = aspect or (1.35 if a == 1 else 1.6)
        extent = np.max(all_reach[:, a, 1] - all_reach[:, a, 0])
        length = max(aspect * width, 1.2 * extent + 2 * pad)
        run_lo, run_hi = all_reach[:, a, 0].min(), all_reach[:, a, 1].max()
        if run_hi - run_lo <= length - 2 * pad:
            centres = np.full(len(frames), 0.5 * (run_lo + run_hi))
        else:
            mid = 0.5 * (reach[:, a, 0] + reach[:, a, 1])
            w = max(int(follow_window), 1)
            if w > 1 and len(mid) > 1:
                kernel = np.ones(w) / w
                padded = np.pad(mid, (w // 2, w - 1 - w // 2), mode="edge")
                mid = np.convolve(padded, kernel, mode="valid")
            # every drawn point stays inside the window
            low_ok = reach[:, a, 1] - length / 2 + pad
            high_ok = reach[:, a, 0] + length / 2 - pad
            centres = np.clip(mid, low_ok, np.maximum(high_ok, low_ok))
        return View(across, float(length), centres, self.along)


@dataclass
class RunInfo:
    """What a drawn run was: for the CLI's report."""
    leaps: int
    outcome: str
    start: str
    extra: dict = field(default_factory=dict)
