"""Two-parameter continuation of a located period doubling or fold.

The curve of a codimension-one bifurcation in (lambda, mu) is continued as the branch of the
augmented problem  r(z, lambda; mu) = 0,  psi(z, lambda; mu) = 0  in the unknowns (z, lambda)
with mu the continuation parameter (pseudo-arclength, planner.analysis.continuation), where psi is the
bifurcation's test function (prod (1 + mu_i) for a doubling, prod (mu_i - 1) for a fold) of
the exact monodromy. The psi row of the Jacobian is a forward difference over (z, lambda);
the rest is the shooting system's exact Jacobian.

`crossing(curve, value)` locates where the curve's lambda passes a value (Brent on the step
length, each trial a corrector solve): "for which amplitude does the DSAC double by omega =
15" is the mu of the crossing at lambda = 15.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize

from .continuation import BranchPoint, Continuation, _multipliers, branches_to_dict, continue_branch, test_functions
from .problems import model_problem
from .stability_ranges import stable_ranges
from ..sim.model import ModelError, param_value
from ..sim.poincare import NoOrbit
from ..sim.progress import Progress

_TEST_INDEX = {"period_doubling": 0, "fold": 1}


class CurveProblem:
    """(z, lambda) of a bifurcation of `base` (a ShootingProblem in lambda) as mu varies."""

    def __init__(self, base, kind, mu_name, at=None):
        """at(mu) -> the base problem at mu (default: a ShootingProblem with mu_name set)."""
        if kind not in _TEST_INDEX:
            raise ModelError(f"two-parameter continuation follows a period doubling or a fold, not {kind}")
        if at is None:
            m = base.model
            if mu_name not in m.param_names and mu_name not in m.group_names:
                valid = m.param_names + [g for g in m.group_names if g not in m.param_names]
                raise ModelError(f"unknown parameter '{mu_name}' for model {m.name} (valid: {', '.join(valid)})")
            if mu_name == base.name:
                raise ModelError("--param2 must differ from --param")
            p0 = base.p.copy()

            def at(mu):
                base.p = m.with_params({mu_name: float(mu)}, base=p0)
                return base
        self.base, self.kind, self.name, self._at = base, kind, mu_name, at
        self.period = base.period

    def _psi(self, mono):
        return test_functions(_multipliers(mono))[_TEST_INDEX[self.kind]]

    def residual(self, w, mu):
        pb = self._at(mu)
        z, lam = w[:-1], w[-1]
        r, J, mono = pb.residual(z, lam)
        rl = pb.dlambda(z, lam)
        psi = self._psi(mono)
        grad = np.zeros(len(w))
        for j in range(len(w)):
            h = 1e-7 * max(1.0, abs(w[j]))
            wp = np.array(w, dtype=float)
            wp[j] += h
            grad[j] = (self._psi(pb.residual(wp[:-1], wp[-1])[2]) - psi) / h
        F = np.r_[r, psi]
        JJ = np.vstack([np.c_[J, rl], grad])
        return F, JJ, mono

    def dlambda(self, w, mu):
        h = 1e-6 * max(1.0, abs(mu))

        def F(m):
            pb = self._at(m)
            r, _J, mono = pb.residual(w[:-1], w[-1])
            return np.r_[r, self._psi(mono)]
        d = (F(mu + h) - F(mu - h)) / (2 * h)
        self._at(mu)
        return d

    def evaluate(self, w, mu):
        F, J, mono = self.residual(w, mu)
        return F, J, self.dlambda(w, mu), mono

    def verify(self, w, mu, mono):
        return self._at(mu).verify(w[:-1], w[-1], mono)

    def normalise(self, w):
        return np.r_[self.base.normalise(w[:-1]), w[-1]]

    def point(self, w):
        return self.base.point(w[:-1])


@dataclass
class Curve:
    kind: str
    parameters: tuple           # (lambda name, mu name)
    points: list                # BranchPoint: value = mu, z[-1] = lambda
    end: str


def continue_curve(base, bif, mu_name, lo, hi, progress=None, max_points=200, ds_max=None, mu0=None, at=None):
    """The curve of a located bifurcation `bif` (planner.analysis.continuation.Bifurcation of base's branch)
    in (base.name, mu_name), mu in [lo, hi], both directions from mu0 (default: mu's value in the
    model problem's parameters). `at` as in CurveProblem (for explicit maps)."""
    if mu0 is None:
        m = base.model
        mu0 = float(base.p[m.param_index(mu_name)]) if mu_name in m.param_names else \
            float(m.groups(base.p)[m.group_names.index(mu_name)])
    cp = CurveProblem(base, bif.type, mu_name, at)
    w0 = np.r_[bif.point.z, bif.value]
    # the step bounds the arclength in (z, lambda, mu): lambda may move much faster than mu
    cont = Continuation(cp, lo, hi, progress=progress, max_points=max_points, tol=1e-9,
                        ds_max=ds_max or max(abs(hi - lo) / 25, 0.5))
    F, J, dl, mono = cp.evaluate(w0, mu0)
    t = np.linalg.svd(np.c_[J, dl])[2][-1]
    start = BranchPoint(mu0, w0, t / np.linalg.norm(t), _multipliers(mono), monodromy=mono)
    start, why = cont._verified(start)
    if start is None:
        raise NoOrbit(f"the bifurcation point does not verify: {why}")
    halves = []
    for sgn in (1, -1):
        s = BranchPoint(start.value, start.z, sgn * start.tangent, start.multipliers, start.orbit, start.monodromy)
        halves.append(cont.run(s, base.period, detect=False))
    cp._at(mu0)                         # leave the base problem where it was
    pts = list(reversed(halves[1].points[1:])) + halves[0].points
    return Curve(bif.type, (base.name, mu_name), pts, f"{halves[1].end}; {halves[0].end}"), cont


def crossing(curve: Curve, cont: Continuation, value):
    """(mu, lambda) where the curve's lambda equals `value`, located to 1e-9; None if it does not."""
    pts = curve.points
    for a, b in zip(pts[:-1], pts[1:]):
        fa, fb = a.z[-1] - value, b.z[-1] - value
        if fa == 0:
            return a.value, a.z[-1]
        if np.sign(fa) == np.sign(fb):
            continue
        # both halves run away from the start: step from the point nearer the start
        d = np.r_[b.z, b.value] - np.r_[a.z, a.value]
        t = d / np.linalg.norm(d)
        prev = BranchPoint(a.value, a.z, t, a.multipliers, a.orbit, a.monodromy)

        def h(s):
            q = cont.correct(np.r_[prev.z, prev.value], prev.tangent, s) if s > 0 else prev
            if q is None:
                raise NoOrbit("corrector failed")
            return q.z[-1] - value
        try:
            s = optimize.brentq(h, 0.0, float(np.linalg.norm(d)), xtol=1e-10, rtol=1e-13)
        except (NoOrbit, ValueError):
            w = fa / (fa - fb)
            return a.value + w * (b.value - a.value), value
        q = cont.correct(np.r_[prev.z, prev.value], prev.tangent, s)
        return q.value, q.z[-1]
    return None


def curve_to_dict(curve: Curve, crossings=None):
    lam, mu = curve.parameters
    return {"type": curve.kind, "parameters": [lam, mu], "end": curve.end,
            "points": [{mu: q.value, lam: float(q.z[-1]),
                        "section_point": [float(v) for v in (q.orbit.points[0] if q.orbit is not None else q.z[:-1])],
                        "multipliers": [[float(m.real), float(m.imag)] for m in q.multipliers]}
                       for q in curve.points],
            "crossings": crossings or []}


def _modes_free(model, seq):
    """A shooting sequence without its contact modes: phases by the spec phase they belong to,
    guards by their family, and the switches between the contact modes of one phase left out."""
    def spec_phase(ph):
        return model.desc["phases"][ph].get("mode_of") or ph
    out = []
    for phase, guard, leap in seq:
        gd = model.desc["guards"][guard]
        switch = gd.get("family") is None and gd["next"] is not None and gd["next"] != phase \
            and spec_phase(gd["next"]) == spec_phase(phase)
        if not switch:
            out.append((spec_phase(phase), model.family(guard), leap))
    return out


def across_mode_changes(model, pb, p, param, lo, hi, branches, bifs, strict_entry, bar=None, limit=6):
    """Follow a branch on through its border collisions where only the contact modes change (a slip
    that begins to stick, a stick phase that appears: modelgen.friction): the orbit beyond the
    border, found by shooting from the border's orbit, is continued on in the same direction with its
    own mode sequence; the border stays a reported bifurcation (the map is non-smooth there)."""
    todo = [(b, branches[0]) for b in bifs if b.type == "border_collision" and b.period == pb.period]
    done = 0
    while todo and done < limit:
        bif, branch = todo.pop(0)
        values = [q.value for q in branch.points]
        if not values:
            continue
        sgn = 1.0 if bif.value >= max(values) - 1e-12 else -1.0 if bif.value <= min(values) + 1e-12 else 0.0
        if sgn == 0.0:
            continue
        lam = bif.value + sgn * 1e-5 * max(1.0, abs(bif.value))
        if not lo <= lam <= hi:
            continue
        guess = bif.point.orbit.points[0] if bif.point is not None and bif.point.orbit is not None else None
        try:
            pb2, z0, lam0 = model_problem(model, pb.section, model.with_params({param: lam}, base=p), param,
                                          period=pb.period, guesses=None if guess is None else [guess],
                                          strict_entry=strict_entry)
        except (NoOrbit, ModelError):
            continue
        if pb2.sequence == pb.sequence or _modes_free(model, pb2.sequence) != _modes_free(model, pb.sequence):
            continue                                   # not a change of contact modes only
        new_branches, new_bifs = continue_branch(pb2, z0, lam0, lo, hi, direction=int(sgn), switch=False, progress=bar)
        done += 1
        bif.detail += f"; continued across it: the contact modes change ({', '.join(g for _p, g, _l in pb2.sequence)})"
        branches.extend(new_branches)
        for nb in new_bifs:
            bifs.append(nb)
            if nb.type == "border_collision" and nb.period == pb.period:
                todo.append((nb, new_branches[0]))
        pb = pb2
    bifs.sort(key=lambda b: (b.period, b.value))


def continuation_diagram(model, section: str, p, param: str, interval, period=1, guesses=None, controls=None,
                         strict_entry=True, switch=True, param2=None, interval2=None, at=(), log=None) -> dict:
    """`climb continue`: the period-`period` branch in `param` over `interval` (A, B) with its
    bifurcations (the period-2k branches followed unless switch is False or param2 is given),
    then, with param2, the curve of every located doubling and fold in (param, param2) over
    interval2, crossed at param = each value of `at`. Starts at the model's value of `param`,
    or at the interval's nearer end (said through `log`). The dict of branches_to_dict, plus
    "curves" with param2."""
    lo, hi = sorted(interval)
    v0 = param_value(model, p, param)
    if not lo <= v0 <= hi:
        v0 = lo if v0 < lo else hi          # the nearer end (also for mu_wall = inf)
        p = model.with_params({param: v0}, base=p)
        if log:
            log(f"starting at {param} = {v0:g} (the range's nearer end)")
    if param2:
        param_value(model, p, param2)
        lo2, hi2 = sorted(interval2)
    pb, z0, lam0 = model_problem(model, section, p, param, period=period, guesses=guesses, controls=controls,
                                 strict_entry=strict_entry)
    with Progress(0, f"continuing in {param}") as bar:
        branches, bifs = continue_branch(pb, z0, lam0, lo, hi, switch=switch and not param2, progress=bar)
        across_mode_changes(model, pb, p, param, lo, hi, branches, bifs, strict_entry, bar)
    d = branches_to_dict(model.name, param, branches, bifs, state_names=pb.section.state_names)
    d["stable_ranges"] = stable_ranges(d)
    if param2:
        located = [b for b in bifs if b.type in ("period_doubling", "fold") and b.period == period]
        if not located:
            raise NoOrbit(f"no period doubling or fold of the period-{period} branch in "
                          f"{param} [{lo:g}, {hi:g}] to continue in {param2}")
        d["curves"] = []
        for b in located:
            with Progress(0, f"continuing the {b.type.replace('_', ' ')} in {param2}") as bar:
                curve, cont = continue_curve(pb, b, param2, lo2, hi2, progress=bar)
            cross = []
            for v in at:
                c = crossing(curve, cont, v)
                cross.append({param: v, param2: None if c is None else c[0]})
            d["curves"].append(curve_to_dict(curve, cross))
    return d
