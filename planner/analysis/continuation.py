"""Pseudo-arclength continuation of periodic orbits of section maps, with bifurcation
detection, location and branch switching.

The unknowns are y = (z, lambda): z the shooting unknowns of a period-k orbit (section point
and phase durations, planner.sim.shooting.Shooting) and lambda the continued parameter or group.
A step is Keller's: predictor y + ds t along the unit tangent t (the null vector of
[dr/dz | dr/dlambda]), corrector Newton on r(z, lambda) = 0, t . (y - y_pred) = 0. dr/dz is
the exact shooting Jacobian (CasADi AD through the Runge-Kutta flows and saltation); dr/dlambda
is CasADi forward AD through the same flows, guards, resets and section maps
(ParamSensitivity; tests check it against a central difference of the residual).

Test functions along the branch, from the exact monodromy's multipliers mu_i:
  period doubling  prod (1 + mu_i)            (a real multiplier through -1)
  fold             prod (mu_i - 1)            (a real multiplier through +1)
  Neimark-Sacker   prod_{i<j} (mu_i mu_j - 1) (a complex pair through the unit circle;
                                               a real pair with mu_i mu_j = 1 is rejected)
A sign change between two points is located by Brent's method on the step length from the
earlier point (each trial a full corrector solve), so folds in lambda are located as well.
A border collision (the event sequence of the shooting system stops being the one the
event-located simulation gives: a stance shrinking to zero length, a guard reached
tangentially or another guard reached first) is located the same way on "the orbit verifies".

Branch switching at a period doubling: the period-2k shooting system at the located point
has a two-dimensional null space (the lifted period-k tangent and the flip direction); the
period-2k branch leaves along the part orthogonal to the period-k tangent, followed in both
directions. The doubling is supercritical when the period-2k orbits exist on the side where
the period-k orbit has lost stability, subcritical otherwise.

Problems are objects with evaluate/verify/doubled (planner.analysis.problems: ShootingProblem
for a generated model, MapProblem for an explicit map, which the tests use for analytic
examples).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from ..sim.model import ModelError
from ..sim.poincare import NoOrbit
from ..sim.shooting import find_fixed_point, generic_quantities
from .problems import ShootingProblem

BIFURCATION_TYPES = ("period_doubling", "fold", "neimark_sacker", "border_collision")


@dataclass
class BranchPoint:
    value: float
    z: np.ndarray
    tangent: np.ndarray
    multipliers: np.ndarray
    orbit: object = None               # planner.sim.shooting.Orbit for model problems
    monodromy: np.ndarray = field(repr=False, default=None)

    @property
    def max_abs_multiplier(self):
        return float(np.max(np.abs(self.multipliers))) if len(self.multipliers) else 0.0

    @property
    def stable(self):
        return self.max_abs_multiplier < 1.0


@dataclass
class Bifurcation:
    type: str
    value: float
    period: int
    criticality: str | None
    detail: str
    point: BranchPoint = field(repr=False, default=None)


@dataclass
class Branch:
    period: int
    points: list
    bifurcations: list
    end: str                           # why the branch stopped
    problem: object = field(repr=False, default=None)


def _multipliers(mono):
    mu = np.linalg.eigvals(np.atleast_2d(mono))
    return mu[np.argsort(-np.abs(mu))]


def test_functions(mu):
    """(period doubling, fold, Neimark-Sacker) test functions of a multiplier set."""
    mu = np.asarray(mu, dtype=complex)
    pd = float(np.real(np.prod(1.0 + mu)))
    fold = float(np.real(np.prod(mu - 1.0)))
    ns = 1.0
    for i in range(len(mu)):
        for j in range(i + 1, len(mu)):
            ns *= mu[i] * mu[j] - 1.0
    return pd, fold, float(np.real(ns))


# -- the continuation -----------------------------------------------------------------------------
class Continuation:
    """Pseudo-arclength continuation of one problem over lambda in [lo, hi]."""

    def __init__(self, problem, lo, hi, ds=None, ds_min=None, ds_max=None, max_points=400, tol=1e-10,
                 locate_tol=1e-9, progress=None):
        self.pb = problem
        self.lo, self.hi = float(min(lo, hi)), float(max(lo, hi))
        width = self.hi - self.lo
        self.ds_max = ds_max or width / 25
        self.ds = ds or self.ds_max / 2
        self.ds_min = ds_min or width * 1e-7
        self.max_points = max_points
        self.tol = tol
        self.locate_tol = locate_tol
        self.progress = progress

    # one corrector solve -----------------------------------------------------------------
    def correct(self, y0, t0, ds, max_iterations=12):
        """Point on the branch in the hyperplane t0 . (y - y0 - ds t0) = 0, or None.

        Newton with the exact dr/dz at every iterate; dr/dlambda is taken once, at the
        predictor (a chord in that one column, which changes little over a step)."""
        pb = self.pb
        y = y0 + ds * t0
        yp = y.copy()
        rl = None
        for it in range(max_iterations + 1):
            z, lam = y[:-1], y[-1]
            try:
                r, J, mono = pb.residual(z, lam)
                if rl is None:
                    rl = pb.dlambda(z, lam)
            except (ModelError, ValueError, np.linalg.LinAlgError):
                return None
            F = np.r_[r, float(t0 @ (y - yp))]
            if not np.all(np.isfinite(F)):
                return None
            A = np.vstack([np.c_[J, rl], t0])
            if np.max(np.abs(F)) <= self.tol:
                return self._point(y, A, t0, mono)
            if it == max_iterations:
                return None
            try:
                dy = np.linalg.solve(A, -F)
            except np.linalg.LinAlgError:
                return None
            y = y + dy
            if not np.all(np.isfinite(y)):
                return None
        return None

    def _point(self, y, A, t_prev, mono):
        # tangent: [J | r_lambda] t = 0 with t_prev . t = 1 (keeps the orientation)
        rhs = np.zeros(len(y))
        rhs[-1] = 1.0
        try:
            t = np.linalg.solve(A, rhs)
        except np.linalg.LinAlgError:
            t = t_prev.copy()
        t /= np.linalg.norm(t)
        return BranchPoint(float(y[-1]), self.pb.normalise(y[:-1]), t, _multipliers(mono), monodromy=mono)

    def _verified(self, pt):
        """(point with its orbit, None) or (None, reason)."""
        try:
            pt.orbit = self.pb.verify(pt.z, pt.value, pt.monodromy)
        except NoOrbit as exc:
            return None, str(exc)
        return pt, None

    def _trial(self, prev, ds):
        pt = self.correct(np.r_[prev.z, prev.value], prev.tangent, ds)
        if pt is None:
            return None, "the corrector did not converge"
        return self._verified(pt)

    # locating ---------------------------------------------------------------------------------
    def _locate(self, prev, ds, func):
        """Brent on the step length in (0, ds) for func(point) = 0."""
        cache = {}

        def h(s):
            pt, why = self._trial(prev, s) if s > 0 else (prev, None)
            if pt is None:
                raise NoOrbit(why)
            cache[s] = pt
            return func(pt)
        try:
            s = optimize.brentq(h, 0.0, ds, xtol=self.locate_tol * max(1.0, ds), rtol=1e-13, maxiter=60)
        except (NoOrbit, ValueError):
            return None
        return cache.get(s) or self._trial(prev, s)[0]

    def _locate_border(self, prev, ds):
        """Bisection on the step length for the last step at which the orbit still verifies."""
        a, b = 0.0, ds
        good, reason = prev, None
        # to 1e-7 in the parameter (the border is where the event-located simulation stops
        # agreeing, which its own event tolerances fix only to about that)
        lam_rate = max(abs(prev.tangent[-1]), 1e-3)
        while (b - a) * lam_rate > 1e-7 * max(1.0, abs(prev.value)) and b - a > 1e-12:
            m = 0.5 * (a + b)
            pt, why = self._trial(prev, m)
            if pt is None:
                b, reason = m, why
            else:
                a, good = m, pt
        return good, reason

    # the loop ----------------------------------------------------------------------------------
    def run(self, start: BranchPoint, period, skip_first=False, detect=True):
        """Follow the branch from `start` in the direction of start.tangent until it leaves
        [lo, hi], is lost, or max_points."""
        pts = [start]
        bifs = []
        ds = self.ds
        end = "max_points"
        tf_prev = test_functions(start.multipliers)
        while len(pts) < self.max_points:
            prev = pts[-1]
            if (prev.value <= self.lo and prev.tangent[-1] < 0) or (prev.value >= self.hi and prev.tangent[-1] > 0):
                end = "left the range"      # a start on the range's end, heading out of it
                break
            pt, why = self._trial(prev, ds)
            if pt is None and why == "the corrector did not converge":
                if ds > self.ds_min:
                    ds *= 0.5
                    continue
                end = f"lost at {self.pb.name} = {prev.value:.8g}: {why}"
                break
            if pt is None:
                # the event sequence changed somewhere in this step: a border collision
                good, reason = self._locate_border(prev, ds)
                if good is not prev:
                    if detect:
                        self._detect_between(prev, good, float(prev.tangent @ (np.r_[good.z, good.value]
                                                                              - np.r_[prev.z, prev.value])),
                                             tf_prev, test_functions(good.multipliers), bifs, period)
                    pts.append(good)
                bifs.append(Bifurcation("border_collision", good.value, period, None, reason or why, good))
                end = f"border collision at {self.pb.name} = {good.value:.8g}: {reason or why}"
                break
            if self.progress is not None:
                self.progress.step()
            tf = test_functions(pt.multipliers)
            first = skip_first and len(pts) == 1
            if detect and not first:
                self._detect_between(prev, pt, ds, tf_prev, tf, bifs, period)
            tf_prev = tf
            pts.append(pt)
            if not (self.lo <= pt.value <= self.hi):
                end = "left the range"
                break
            ds = min(ds * 1.4, self.ds_max)
        return Branch(period, pts, bifs, end, self.pb)

    def _detect_between(self, prev, pt, ds, tf_a, tf_b, bifs, period):
        kinds = ("period_doubling", "fold", "neimark_sacker")
        for i, kind in enumerate(kinds):
            if not (np.sign(tf_a[i]) != np.sign(tf_b[i]) and tf_a[i] != 0):
                continue
            at = self._locate(prev, ds, lambda q, i=i: test_functions(q.multipliers)[i])
            if at is None:
                at = pt
            mu = at.multipliers
            if kind == "neimark_sacker":
                cplx = [m for m in mu if abs(m.imag) > 1e-6 and abs(abs(m) - 1) < 1e-4]
                if not cplx:
                    continue          # a neutral saddle (real mu_i mu_j = 1), not a bifurcation
                detail = f"complex pair on the unit circle, arg {abs(np.angle(cplx[0])):.6g} rad"
            elif kind == "period_doubling":
                m = mu[np.argmin(np.abs(mu + 1))]
                detail = f"multiplier {m.real:.8f} (others: {_fmt(mu, m)})"
            else:
                m = mu[np.argmin(np.abs(mu - 1))]
                turn = abs(at.tangent[-1]) < 1e-3
                detail = f"multiplier {m.real:.8f}" + ("; the branch turns back in the parameter" if turn else "")
            bifs.append(Bifurcation(kind, at.value, period, None, detail, at))


def _fmt(mu, skip):
    rest = [m for m in mu if m is not skip and abs(m - skip) > 0]
    return ", ".join(f"{m.real:.4g}{m.imag:+.4g}j" if abs(m.imag) > 1e-12 else f"{m.real:.4g}" for m in rest)


# -- branch switching -----------------------------------------------------------------------------
def switch_at_doubling(cont: Continuation, bif: Bifurcation, ds0=None):
    """Start points (both directions) of the period-2k branch born at a located period doubling."""
    pb1 = cont.pb
    pb2 = pb1.doubled()
    at = bif.point
    z2 = pb2.lift(at.z)
    r, J, rl, _mono = pb2.evaluate(z2, at.value)
    A = np.c_[J, rl]
    _u, sv, Vt = np.linalg.svd(A)
    null = Vt[-2:].T                                  # two-dimensional at a doubling
    t1 = np.r_[pb1.lift(at.tangent[:-1]), at.tangent[-1]]
    t1 /= np.linalg.norm(t1)
    # the part of the null space orthogonal to the lifted period-k tangent
    c = null.T @ t1
    v = null @ np.array([-c[1], c[0]])
    v /= np.linalg.norm(v)
    ds0 = ds0 or max(cont.ds_min * 10, 1e-3 * (cont.hi - cont.lo))
    cont2 = Continuation(pb2, cont.lo, cont.hi, ds=cont.ds, ds_min=cont.ds_min, ds_max=cont.ds_max,
                         max_points=cont.max_points, tol=cont.tol, locate_tol=cont.locate_tol,
                         progress=cont.progress)
    starts = []
    y0 = np.r_[z2, at.value]
    for sign in (+1.0, -1.0):
        tv = sign * v
        pt = None
        for scale in (1.0, 3.0, 10.0, 0.3):
            pt = cont2.correct(y0, tv, ds0 * scale)
            if pt is None:
                continue
            # a genuine period-2k orbit: its point is not a period-k point
            s = pb2.point(pt.z)
            sk = pb1.iterate_point(pt.z[:len(at.z)] if isinstance(pb1, ShootingProblem) else pt.z, pt.value,
                                   pb1.period)
            if pb2.gap(s, sk) > 1e-8 * max(1.0, np.linalg.norm(s)):
                break
            pt = None
        if pt is None:
            continue
        pt, _why = cont2._verified(pt)
        if pt is not None:
            # orient the tangent away from the bifurcation point
            d = np.r_[pt.z, pt.value] - y0
            if pt.tangent @ d < 0:
                pt.tangent = -pt.tangent
            starts.append(pt)
    cont2.mirrored = False
    if len(starts) == 2:
        # the two directions of a doubling's period-2k branch are the same orbits with their
        # points in the other order (s -> P^k(s)); then one is followed, not both
        a, b = starts
        sa, sb = pb2.point(a.z), pb2.point(b.z)
        img = pb1.iterate_point(b.z[:len(at.z)] if isinstance(pb1, ShootingProblem) else b.z, b.value, pb1.period)
        if np.all(np.isfinite(img)) and pb2.gap(img, sa) < 0.1 * pb2.gap(sa, sb):
            starts = [a]
            cont2.mirrored = True
    return cont2, starts


def criticality(branch1: Branch, bif: Bifurcation, branches2):
    """super/subcritical from the side of the doubling on which the period-2k orbits lie:
    supercritical when they exist where the period-k orbit's critical multiplier is below -1."""
    at = bif.value
    side_unstable = None
    for q in sorted(branch1.points, key=lambda q: abs(q.value - at)):
        if abs(q.value - at) <= 1e-9 * max(1.0, abs(at)):
            continue
        real = [m.real for m in q.multipliers if abs(m.imag) < 1e-9]
        if not real:
            continue
        crit = min(real, key=lambda m: abs(m + 1))
        side_unstable = np.sign(q.value - at) * (1.0 if crit < -1 else -1.0)
        break
    sides = [np.sign(b.points[0].value - at) for b in branches2 if b.points]
    if side_unstable is None or not sides or sides[0] == 0:
        return None
    return "supercritical" if sides[0] == side_unstable else "subcritical"


# -- the one entry point ---------------------------------------------------------------------------
def continue_branch(problem, z0, lam0, lo, hi, direction=0, switch=True, progress=None, max_points=400,
                    ds_max=None):
    """Continue the branch through (z0, lam0) over [lo, hi] in both directions (direction 0) or one
    (+1 / -1), switch at period doublings; returns (branches, bifurcations)."""
    cont = Continuation(problem, lo, hi, progress=progress, max_points=max_points, ds_max=ds_max)
    r, J, rl, mono = problem.evaluate(np.asarray(z0, float), lam0)
    A = np.c_[J, rl]
    t = np.linalg.svd(A)[2][-1]
    t = t if t[-1] >= 0 else -t
    start = BranchPoint(float(lam0), problem.normalise(z0), t / np.linalg.norm(t), _multipliers(mono))
    start, why = cont._verified(start)
    if start is None:
        raise NoOrbit(f"the starting orbit does not verify: {why}")
    halves = []
    for sgn in ((1, -1) if direction == 0 else (direction,)):
        s = BranchPoint(start.value, start.z, sgn * start.tangent, start.multipliers, start.orbit)
        halves.append(cont.run(s, problem.period if hasattr(problem, "period") else 1))
    main = _join(halves)
    branches = [main]
    bifs = list(main.bifurcations)
    if switch:
        for b in [b for b in main.bifurcations if b.type == "period_doubling"]:
            cont2, starts = switch_at_doubling(cont, b)
            kids = []
            for st in starts:
                kids.append(cont2.run(st, cont2.pb.period, skip_first=True))
            kids = [k for k in kids if len(k.points) > 1]
            b.criticality = criticality(main, b, kids)
            if not kids:
                b.detail += "; no period-2k branch found from it"
            elif cont2.mirrored:
                b.detail += (f"; the period-{2 * b.period} branch leaves along the flip eigenvector, its other "
                             "direction is the same orbits with their points swapped")
            for k in kids:
                branches.append(k)
                for nb in k.bifurcations:
                    # the two directions of a period-2k branch are the same orbits (their points in
                    # the other order): a bifurcation of one is one of the other
                    if not any(o.type == nb.type and o.period == nb.period
                               and abs(o.value - nb.value) <= 1e-6 * max(1.0, abs(nb.value)) for o in bifs):
                        bifs.append(nb)
    bifs.sort(key=lambda b: (b.period, b.value))
    return branches, bifs


def _join(halves):
    """One branch from the two halves run from the same start (a: lambda increasing first)."""
    if len(halves) == 1:
        return halves[0]
    a, b = halves
    pts = list(reversed(b.points[1:])) + a.points          # ordered along the branch
    return Branch(a.period, pts, b.bifurcations + a.bifurcations,
                  f"decreasing {a.problem.name}: {b.end}; increasing: {a.end}", a.problem)


def continue_orbit(model, section, p, name, start, stop=None, steps=10, period=1, controls=None):
    """Natural-parameter form kept for callers that want orbits at given values: orbits from
    parameter `name` = start to stop (default: its value in p), found by pseudo-arclength
    continuation and a final Newton at each value. Returns the list of (value, Orbit); raises
    NoOrbit when the branch is lost, naming the last value reached."""
    target = float(p[model.param_index(name)]) if stop is None else float(stop)
    values = np.linspace(float(start), target, steps + 1)
    branch = []
    for v in values:
        pv = model.with_params({name: v}, base=p)
        guesses = None
        if len(branch) >= 2:
            (v0, o0), (v1, o1) = branch[-2], branch[-1]
            w = (v - v1) / (v1 - v0) if v1 != v0 else 0.0
            guesses = [o1.points[0] + w * (o1.points[0] - o0.points[0]), o1.points[0]]
        elif branch:
            guesses = [branch[-1][1].points[0]]
        try:
            orbit = find_fixed_point(model, section, pv, period=period, guesses=guesses, controls=controls,
                                     warmup=10 if guesses else 30)
        except NoOrbit as exc:
            where = f"{name} = {v:.6g}" + (f" (last orbit at {branch[-1][0]:.6g})" if branch else "")
            raise NoOrbit(f"continuation lost the orbit at {where}: {exc}") from None
        branch.append((float(v), orbit))
    return branch


def branches_to_dict(model_name, parameter, branches, bifs, state_names=None):
    """The JSON form of `climb continue`."""
    def pt_dict(q):
        d = {"value": q.value, "section_point": [float(v) for v in np.atleast_1d(_point_of(q))],
             "multipliers": [[float(m.real), float(m.imag)] for m in q.multipliers],
             "max_abs_multiplier": q.max_abs_multiplier, "stable": bool(q.stable)}
        o = q.orbit
        if o is not None:
            d.update({"climb_per_leap": o.climb_per_leap, "work": o.work, "efficiency": o.efficiency,
                      "mean_speed": o.climb_per_leap / (o.flight_time + o.stance_time)
                      if (o.flight_time + o.stance_time) > 0 else None, **generic_quantities(o)})
        return d
    return {
        "model": model_name, "parameter": parameter,
        **({"state_names": state_names} if state_names else {}),
        "branches": [{"period": b.period, "end": b.end, "points": [pt_dict(q) for q in b.points]}
                     for b in branches],
        "bifurcations": [{"type": b.type, "value": b.value, "period": b.period, "criticality": b.criticality,
                          "detail": b.detail} for b in bifs],
    }


def _point_of(q):
    if q.orbit is not None and getattr(q.orbit, "points", None):
        return q.orbit.points[0]
    return q.z
