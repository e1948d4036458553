"""Charts of Poincare sections for cell mapping (planner.planning.cellmap): the coordinates a grid
lives in, and the lift of chart points back onto the section.

A section of dimension 1-3 without a solved coordinate is its own chart. A section with the
model's clock whose points lie on its guard's surface is charted by its other coordinates (one,
two or three of them) and the clock is solved from the guard = 0, taking the root that crosses the
way the guard fires, nearest a reference value (`ref`): the DSAC's release section (theta,
theta_dot, tau) in (theta, theta_dot), and its friction section release_sliding (theta, theta_dot,
y_dot, tau) in (theta, theta_dot, y_dot).

Which guard a sliding section's points lie on. With a finite friction coefficient every release
is a release while sliding (the tangential force the stick would need leaves the cone before
lambda_n reaches 0, docs/friction.md): the section's points lie on the slip modes' release guard,
the slip direction's sign that of the contact's tangential velocity v_t there (the slip phase's
`<phase>_sticks` guard reads v_t). With an infinite coefficient (the no-slip pin) the spec's own
guard (the sticking lambda_n) is the surface. So the guard is chosen per parameter vector; both are
part of every result (describe).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
from scipy.optimize import elementwise

from ..sim.model import Model, ModelError
from ..sim.poincare import Section

_GUARD_MAPS: dict = {}     # (model functions, section, guard branch[, rows]) -> the guard of section points


def sliding_guards(model: Model, section: Section):
    """{+1: (release guard, v_t guard), -1: ...} of the section's guard family in the slip modes of a
    contact with friction, and that contact's friction parameter; ({}, None) without friction."""
    out, friction = {}, None
    for g in sorted(section.members):
        ph = model.desc["guards"][g]["phase"]
        pd = model.desc["phases"].get(ph, {})
        sliding = pd.get("sliding") or {}
        if len(sliding) != 1 or g == section.guard:
            continue
        (contact, sign), = sliding.items()
        vt = f"{ph}_sticks"
        if vt not in model.desc["guards"]:
            continue
        fr = [c.get("friction") for c in pd.get("contacts", ()) if c.get("name") == contact]
        if not fr or not fr[0]:
            continue
        out[int(sign)] = (g, vt)
        friction = fr[0]
    if set(out) != {1, -1}:
        return {}, None
    return out, friction


class Chart:
    """The coordinates a grid lives in: a section of dimension 1-3 itself, or 1-3 coordinates of
    a section with the clock whose points lie on its guard's surface (the clock solved)."""

    def __init__(self, model: Model, section: str, keep=None, solve=None, ref=None):
        self.model = model
        self.section = Section(model, section)
        names = self.section.state_names
        if keep is None and len(names) in (3, 4) and self.section.angle_index is not None:
            # a section with the clock: chart by the others, the clock from the guard
            keep = [n for i, n in enumerate(names) if i != self.section.angle_index]
        if keep is None:
            if len(names) > 3:
                raise ModelError(f"section {section} of {model.name} has {len(names)} coordinates "
                                 f"({', '.join(names)}): name the ones to keep (--chart)")
            keep = list(names)
        keep = list(keep)
        for n in keep:
            if n not in names:
                raise ModelError(f"section {section} has no coordinate '{n}' (valid: {', '.join(names)})")
        rest = [n for n in names if n not in keep]
        if len(rest) > 1 or len(keep) not in (1, 2, 3):
            raise ModelError(f"a chart keeps 1 to 3 coordinates of section {section} and solves at most one "
                             f"({len(names)} coordinates: {', '.join(names)})")
        if rest and solve is not None and solve != rest[0]:
            raise ModelError(f"the chart solves '{rest[0]}', not '{solve}'")
        self.keep = keep
        self.solve = rest[0] if rest else None
        self.keep_index = [names.index(n) for n in keep]
        self.solve_index = names.index(self.solve) if self.solve else None
        self.sliding, self.friction = ({}, None)
        if self.solve is not None:
            if self.section.angle_index != self.solve_index:
                raise ModelError(f"the solved coordinate {self.solve} must be the model's clock")
            self.ref = math.pi if ref is None else float(ref)
            self.direction = model.desc["guards"][self.section.guard]["direction"]
            self.sliding, self.friction = sliding_guards(model, self.section)
            for sign, (g, _vt) in self.sliding.items():
                if model.desc["guards"][g]["direction"] != self.direction:
                    raise ModelError(f"guard {g} fires the other way than {self.section.guard}")
        else:
            self.ref = None

    @property
    def ndim(self):
        return len(self.keep)

    def describe(self):
        d = {"name": self.section.name, "chart": self.keep}
        if self.solve:
            d.update({"solved": self.solve, "from_guard": self.section.guard, "reference": self.ref})
            if self.sliding:
                d["sliding_guards"] = {"friction": self.friction, "positive": self.sliding[1][0],
                                       "negative": self.sliding[-1][0], "tangential_velocity": self.sliding[1][1]}
        return d

    def project(self, S):
        S = np.atleast_2d(np.asarray(S, float))
        return S[:, self.keep_index]

    @property
    def periodic(self):
        """(chart column, period) of the kept coordinates the spec declares periodic."""
        return [(j, P) for j, i in enumerate(self.keep_index) for (k, P) in self.section.periodic if k == i]

    def into(self, C, grid):
        """Chart points with their periodic coordinates moved by whole periods into
        [grid.lo, grid.lo + period): a leg a turn on lies in the cell of the same configuration."""
        C = np.array(np.atleast_2d(C), dtype=float)
        for j, P in self.periodic:
            C[:, j] = grid.lo[j] + np.mod(C[:, j] - grid.lo[j], P)
        return C

    def diff(self, A, B):
        """A - B in chart coordinates, periodic ones to the nearest difference."""
        d = np.array(np.asarray(A, float) - np.asarray(B, float))
        for j, P in self.periodic:
            d[..., j] = (d[..., j] + P / 2) % P - P / 2
        return d

    def slides(self, p) -> bool:
        """Whether the section's points at parameters p lie on the slip modes' release guard (a
        finite friction coefficient) rather than on the spec's guard."""
        if not self.sliding:
            return False
        return math.isfinite(float(np.asarray(p, float)[self.model.param_index(self.friction)]))

    def guard_name(self, p):
        """The guard whose zero set holds the section's points at p (text, for reports)."""
        if self.slides(p):
            return f"{self.sliding[1][0]} / {self.sliding[-1][0]} by the sign of {self.sliding[1][1]}"
        return self.section.guard

    def _guard_function(self, branch):
        key = (id(self.model.functions), self.section.name, branch)
        f = _GUARD_MAPS.get(key)
        if f is None:
            s = ca.SX.sym("s", len(self.section.state_names))
            ps = ca.SX.sym("p", len(self.model.param_names))
            x = self.section.to_state(s, ps)
            if branch == "slip":
                (gp, vt), gn = self.sliding[1], self.sliding[-1][0]
                v = self.model.f(f"guard_{vt}")(x, ps)
                g = ca.if_else(v >= 0, self.model.f(f"guard_{gp}")(x, ps), self.model.f(f"guard_{gn}")(x, ps))
            else:
                g = self.model.f(f"guard_{self.section.guard}")(x, ps)
            f = _GUARD_MAPS[key] = ca.Function("section_guard", [s, ps], [g])
        return key, f

    def guard_at(self, S, p):
        """Guard values at section points (rows of S), one parameter vector p: one CasADi call
        of guard(to_state(s, p), p), mapped over the rows with p passed once."""
        S = np.atleast_2d(np.asarray(S, float))
        if len(S) == 0:
            return np.zeros(0)
        p = np.asarray(p, float)
        key, f = self._guard_function("slip" if self.slides(p) else "spec")
        if len(S) < 4096:
            return np.array(f(S.T, np.repeat(p[:, None], len(S), axis=1))).ravel()
        # many rows (the bracketing samples of a whole grid): a map that takes p once, built once per size
        fm = _GUARD_MAPS.get(key + (len(S),))
        if fm is None:
            fm = _GUARD_MAPS[key + (len(S),)] = f.map(f"section_guard_{len(S)}", "serial", len(S), [1], [])
        return np.array(fm(S.T, p)).ravel()

    def lift(self, C, p, samples=96):
        """Section points of chart points (rows); NaN rows where the guard has no root.

        The solved coordinate: the guard sampled at `samples` + 1 values over one period around
        the reference, the sign change that crosses the way the guard fires nearest the
        reference, refined to 1e-13 by a bracketing root finder (Chandrupatla's method,
        scipy.optimize.elementwise.find_root), all rows at once."""
        C = np.atleast_2d(np.asarray(C, float))
        ns = len(self.section.state_names)
        S = np.full((len(C), ns), np.nan)
        S[:, self.keep_index] = C
        if self.solve is None:
            return S
        p = np.asarray(p, float)
        period = self.section.period
        taus = self.ref - period / 2 + period * np.arange(samples + 1) / samples
        pts = np.repeat(S, len(taus), axis=0)
        pts[:, self.solve_index] = np.tile(taus, len(C))
        G = self.guard_at(pts, p).reshape(len(C), len(taus))
        # the bracket of each row: a sign change the way the guard fires, nearest the reference
        cross = (np.sign(G[:, 1:]) * np.sign(G[:, :-1]) < 0) & (self.direction * (G[:, 1:] - G[:, :-1]) > 0)
        dist = np.abs(0.5 * (taus[1:] + taus[:-1]) - self.ref)
        score = np.where(cross, dist[None, :], np.inf)
        k = np.argmin(score, axis=1)
        rows = np.nonzero(np.isfinite(score[np.arange(len(C)), k]))[0]
        if len(rows):
            k = k[rows]
            base = S[rows]

            def g(t, i):
                pts_i = base[i.astype(int)].copy()
                pts_i[..., self.solve_index] = t
                return self.guard_at(pts_i.reshape(-1, ns), p).reshape(np.shape(t))

            res = elementwise.find_root(g, (taus[k], taus[k + 1]), args=(np.arange(len(rows), dtype=float),),
                                        tolerances={"xatol": 1e-13, "xrtol": 4 * np.finfo(float).eps})
            S[rows, self.solve_index] = np.where(res.success, res.x, np.nan)
        return _wrap_rows(self.section, S)

    def default_region(self, p):
        box = self.model.functions.get(f"section_{self.section.name}_search_box")
        if box is None:
            raise ModelError(f"section {self.section.name} has no search box: give --region")
        lo, hi = (np.array(v).ravel() for v in box(p))
        return lo[self.keep_index], hi[self.keep_index]


def _wrap_rows(section, S):
    out = S.copy()
    ok = np.all(np.isfinite(S), axis=1)
    if np.any(ok):          # (an empty selection would not broadcast: a chart point set may be empty)
        out[ok] = np.array([section.wrap(s) for s in S[ok]])
    return out
