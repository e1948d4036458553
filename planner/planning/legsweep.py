"""Dead-beat leg placement and the leg sweep for the ParkourBot (Seyfarth, Geyer and Herr 2003;
thesis Sec 7.1.5, Fig 7.2: jumping in place while the wall width goes 54 -> 48 -> 60 cm).

The spec's touch-down angle is psi0 - sweep * y_dot (the leg turns at sweep * g rad/s through the
flight and passes psi0 at the apex); sweep = 0 is the fixed angle of Ch 5-6.

- **Dead-beat**: at the apex of each flight the controller picks the angle the leg will touch
  down with, so that the apex of the *next* flight is at the target height (jumping in place:
  the height of the first apex). The apex height of a flight is the height of any of its points
  plus v^2 / 2g (v the vertical speed there), so two section maps per candidate angle give it:
  the leap that ends with the candidate's touch-down and one more leap with any angle (its
  touch-down lies on the next flight's parabola). The angle is the root nearest the previous one
  over a scan of candidates, refined by brentq; where the target cannot be reached the angle
  closest to it is taken and the leap is marked saturated.
- **The sweep**: one (psi0, sweep) setting fitted to the dead-beat angles against the fall speed
  at touch-down (least squares over the dead-beat run), Seyfarth's observation that a constant
  swing rate approximates the dead-beat leg.

A leap changes the controller in flight: it starts from the section point embedded with the
previous leap's leg angle (the one it touched down with) and the new wall width.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..sim.model import Model, ModelError
from ..sim.poincare import Section
from ..sim.shooting import find_fixed_point
from .leaps import map_rows


def _row(model: Model, p, **settings):
    p = np.array(p, float)
    for k, v in settings.items():
        p[model.param_names.index(k)] = v
    return p


def _start_row(model, prev, leap_row):
    """The embedding of a leap's start: the previous leap's leg (angle, sweep, length), this leap's wall."""
    out = np.array(leap_row, float)
    for k in ("psi0", "sweep", "zeta0_hat"):
        out[model.param_names.index(k)] = prev[model.param_names.index(k)]
    return out


def apex_after(model, section, s, prev, leap_rows, g):
    """Apex height of the flight after the next stance (relative to the start's height), for each
    candidate leap row (the row's leg touches down at the end of this leap). NaN where a leap fails."""
    n = len(leap_rows)
    S = np.repeat(np.asarray(s, float)[None], n, 0)
    P0 = np.array([_start_row(model, prev, r) for r in leap_rows])
    a = map_rows(model, section, S, P0, leap_rows)
    ok = a.ok
    out = np.full(n, np.nan)
    if not np.any(ok):
        return out, a
    P1 = np.asarray(leap_rows)[ok]
    b = map_rows(model, section, a.images[ok], P1, P1)
    vy = b.images[:, section.state_names.index("y_dot")]
    out[np.nonzero(ok)[0]] = a.rise[ok] + b.rise + vy ** 2 / (2 * g)
    return out, a


@dataclass
class Run:
    heights: list = field(default_factory=list)     # body height at each touch-down [m]
    apexes: list = field(default_factory=list)      # apex height of each flight [m]
    angles: list = field(default_factory=list)      # touch-down angle of each leap [rad]
    fall_speeds: list = field(default_factory=list)  # -y_dot at each touch-down [m/s]
    widths: list = field(default_factory=list)
    points: list = field(default_factory=list)
    saturated: list = field(default_factory=list)
    outcome: str = "completed"

    def to_dict(self):
        return {"leaps": len(self.angles), "outcome": self.outcome, "heights": self.heights, "apexes": self.apexes,
                "angles": self.angles, "widths": self.widths, "saturated_leaps": int(sum(self.saturated))}


def _width_at(schedule, leap):
    d = schedule[0][1]
    for k, v in schedule:
        if leap >= k:
            d = v
    return d


def dead_beat_run(model, p, s0, schedule, leaps, target=None, psi_range=(0.05, 1.3), scan=49, band=0.2,
                  keep_lateral=True):
    """Dead-beat jumping from section point s0 (embedded with p): schedule is [(leap, d), ...]
    (the wall width from that leap on); target: the apex height to hold (default: the first
    flight's). Every leap's touch-down angle is the controller's choice, within `band` rad of the
    previous one (a leg that cannot swing arbitrarily far in one flight: where the target needs
    more, the leap is saturated and the next one catches up). Of several angles that meet the target
    it takes the one whose next lateral speed is nearest the first one's (keep_lateral; else nearest
    the present one): a height-only dead-beat leaves the lateral speed to itself."""
    section = Section(model, "touchdown")
    g = float(p[model.param_names.index("g")])
    prev = np.asarray(p, float)      # s0's embedding: p's own leg (a sweep gait's point keeps its angle)
    s = np.asarray(s0, float)
    run = Run()
    h = 0.0
    psi_prev = float(p[model.param_names.index("psi0")] - p[model.param_names.index("sweep")] * s[1])
    x_ref = float(s[section.state_names.index("x_dot")]) if keep_lateral else None
    for k in range(leaps):
        d = _width_at(schedule, k)
        cands = np.linspace(max(psi_range[0], psi_prev - band), min(psi_range[1], psi_prev + band), scan)
        rows = np.array([_row(model, prev, psi0=c, sweep=0.0, d=d) for c in cands])
        apex, first = apex_after(model, section, s, prev, rows, g)
        if target is None:
            # the first flight's apex: the leap that ends with the present angle, its parabola's top
            row0 = _row(model, prev, d=d)
            b = map_rows(model, section, s[None], _start_row(model, prev, row0), row0[None])
            if not b.ok[0]:
                run.outcome = b.outcomes[0]
                return run
            vy = b.images[0, section.state_names.index("y_dot")]
            target = h + float(b.rise[0] + vy ** 2 / (2 * g))
        f = apex + h - target
        ok = np.isfinite(f)
        if not np.any(ok):
            run.outcome = first.outcomes[0] if first.outcomes else "failed"
            return run
        root, sat = _pick_root(model, section, s, prev, d, g, h, target, cands, f, psi_prev, x_ref)
        row = _row(model, prev, psi0=root, sweep=0.0, d=d)
        r = map_rows(model, section, s[None], _start_row(model, prev, row), row[None])
        if not r.ok[0]:
            run.outcome = r.outcomes[0]
            return run
        vy = r.images[0, section.state_names.index("y_dot")]
        run.angles.append(float(root))
        run.fall_speeds.append(float(-vy))
        run.apexes.append(float(h + r.rise[0] + vy ** 2 / (2 * g)))
        h += float(r.rise[0])
        run.heights.append(h)
        run.widths.append(float(d))
        run.saturated.append(bool(sat))
        s, prev, psi_prev = r.images[0], row, root
        run.points.append(s.tolist())
    return run


def _pick_root(model, section, s, prev, d, g, h, target, cands, f, psi_prev, x_ref=None):
    """The candidate angle whose next apex meets the target: of the sign changes (refined by
    brentq) the one that changes the lateral speed least (the zero dynamics of a height-only
    dead-beat: the lateral speed is left to the stance), else the closest candidate (saturated)."""
    ok = np.isfinite(f)
    sc = np.nonzero(ok[:-1] & ok[1:] & (np.sign(f[:-1]) * np.sign(f[1:]) <= 0))[0]
    if not len(sc):
        i = int(np.nanargmin(np.abs(f)))
        return float(cands[i]), True

    def fn(c):
        v, _ = apex_after(model, section, s, prev, _row(model, prev, psi0=c, sweep=0.0, d=d)[None], g)
        return float(v[0] + h - target)
    roots = [float(cands[i]) if f[i] == 0 else float(brentq(fn, cands[i], cands[i + 1], xtol=1e-10)) for i in sc]
    ix = section.state_names.index("x_dot")
    rows = np.array([_row(model, prev, psi0=c, sweep=0.0, d=d) for c in roots])
    r = map_rows(model, section, np.repeat(np.asarray(s)[None], len(roots), 0),
                 np.array([_start_row(model, prev, q) for q in rows]), rows, heights=False)
    change = np.where(r.ok, np.abs(r.images[:, ix] - (s[ix] if x_ref is None else x_ref)), np.inf)
    return roots[int(np.argmin(change))], False


def fit_sweep(run: Run):
    """(psi0 at the apex, sweep [rad s/m]) of the line psi = psi0 + sweep * fall speed through a dead-beat
    run's touch-down angles (least squares), and its RMS residual [rad]."""
    v = np.asarray(run.fall_speeds)
    a = np.asarray(run.angles)
    if len(v) < 2 or np.ptp(v) == 0:
        raise ModelError("the dead-beat run needs touch-downs at two fall speeds to fit a sweep")
    A = np.stack([np.ones_like(v), v], axis=1)
    coef, *_ = np.linalg.lstsq(A, a, rcond=None)
    return float(coef[0]), float(coef[1]), float(np.sqrt(np.mean((A @ coef - a) ** 2)))


def fixed_setting_run(model, p, s0, schedule, leaps):
    """Leaps with one fixed leg setting (psi0, sweep in p) through the wall-width schedule."""
    section = Section(model, "touchdown")
    g = float(p[model.param_names.index("g")])
    run = Run()
    s, prev, h = np.asarray(s0, float), np.asarray(p, float), 0.0
    for k in range(leaps):
        row = _row(model, p, d=_width_at(schedule, k))
        r = map_rows(model, section, s[None], _start_row(model, prev, row), row[None])
        if not r.ok[0]:
            run.outcome = r.outcomes[0]
            return run
        vy = r.images[0, section.state_names.index("y_dot")]
        psi_td = row[model.param_names.index("psi0")] - row[model.param_names.index("sweep")] * vy
        run.angles.append(float(psi_td))
        run.fall_speeds.append(float(-vy))
        run.apexes.append(float(h + r.rise[0] + vy ** 2 / (2 * g)))
        h += float(r.rise[0])
        run.heights.append(h)
        run.widths.append(float(row[model.param_names.index("d")]))
        run.saturated.append(False)
        s, prev = r.images[0], row
        run.points.append(s.tolist())
    return run


def absorbed_widths(model, p, s0, widths, leaps=80, settle=20, tol=1e-3):
    """For each wall width: does one leg setting (p), starting from s0 (its gait at p's width), go on
    jumping after the width changes to it? Returns rows {d, outcome, climb_per_leap (mean over the
    last `settle` leaps), max_abs_multiplier of its gait at d, in_place (|climb| <= tol)}."""
    out = []
    for d in widths:
        run = fixed_setting_run(model, p, s0, [(0, float(d))], leaps)
        row = {"d": float(d), "outcome": run.outcome, "climb_per_leap": None, "max_abs_multiplier": None,
               "in_place": False}
        if run.outcome == "completed":
            hs = np.asarray(run.heights)
            row["climb_per_leap"] = float((hs[-1] - hs[-1 - settle]) / settle)
            try:
                o = find_fixed_point(model, "touchdown", _row(model, p, d=float(d)), guesses=[run.points[-1]], warmup=0)
                row["max_abs_multiplier"] = o.max_abs_multiplier
                row["stable"] = bool(o.stable)
            except ModelError as exc:
                row["stable"] = False
                row["note"] = str(exc)
            row["in_place"] = bool(row.get("stable")) and abs(row["climb_per_leap"]) <= tol
        out.append(row)
    return out


def gait(model, p, guess=None):
    """The period-1 gait of a leg setting (shooting), or None."""
    try:
        return find_fixed_point(model, "touchdown", p, guesses=[guess if guess is not None else [-0.4555, -0.1347]])
    except ModelError:
        return None


def in_place_angle(model, p, lo=0.02, hi=0.9, scan=18):
    """The leg angle at the apex (psi0) of p's other settings whose period-1 gait neither climbs nor
    descends and is the most stable of those found: (psi0, its gait), or (None, None)."""
    grid = np.linspace(lo, hi, scan)
    climbs = []
    for psi in grid:
        o = gait(model, _row(model, p, psi0=psi))
        climbs.append(np.nan if o is None else o.climb_per_leap)
    climbs = np.asarray(climbs)
    best = (None, None)
    for i in range(scan - 1):
        if np.isfinite(climbs[i]) and np.isfinite(climbs[i + 1]) and climbs[i] * climbs[i + 1] <= 0:
            def f(psi):
                o = gait(model, _row(model, p, psi0=psi))
                if o is None:
                    raise ModelError("no gait")
                return o.climb_per_leap
            try:
                psi = brentq(f, grid[i], grid[i + 1], xtol=1e-8)
            except (ModelError, ValueError):
                continue
            o = gait(model, _row(model, p, psi0=psi))
            if o is not None and (best[1] is None or o.max_abs_multiplier < best[1].max_abs_multiplier):
                best = (float(psi), o)
    return best
