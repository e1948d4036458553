"""`optimize`: the fastest (or most efficient, most stable, ...) verified gait in a box of
parameters and groups, the entry point of `climb optimize`.

The problem is read from text as the command line gives it (`--vary NAME=LO:HI`,
`--constraint 'QUANTITY<=VALUE'`), checked (unknown names, malformed ranges and bounds, a
sense a peak quantity cannot take: ModelError with the valid names), then: starting gaits over
the box (planner.optimize.starts), the multiple-shooting NLP of each start's event sequence
(planner.optimize.transcription) solved by IPOPT, its mesh refined when the optimum's steps grew
coarse, the best optimum verified (planner.optimize.verify) and reported with the constraints
that bind, their Lagrange multipliers and what the objective would gain per unit of each.
NoFeasibleGait (exit 3) when no start or no solve gives a gait that satisfies the bounds.
"""
from __future__ import annotations

import math
import re
import time

import numpy as np

from ..sim.model import ModelError, load_model, parse_value
from ..sim.poincare import NoOrbit, Section
from ..sim.shooting import orbit_to_dict
from . import motor as motor_profiles
from .quantities import QUANTITIES, orbit_quantities
from .starts import find_starts
from .transcription import SIGN_MARGIN, STABILITY_MARGIN, TRANSVERSALITY, Design, GaitNLP, Guess
from .verify import NotVerified, verify_optimum

MAX_STEP_RATIO = 1.5       # re-mesh when the optimum's steps are this much coarser than the target
TIGHTENINGS = 3            # re-solves with a tighter bound on a sampled quantity the verification found exceeded


class NoFeasibleGait(NoOrbit):
    """No gait in the box satisfies the constraints (the message says what was tried)."""


def _valid_names(model):
    return model.param_names + [g for g in model.group_names if g not in model.param_names]


def parse_vary(model, text):
    """'NAME=LO:HI' -> (name, lo, hi); angles also as 30deg."""
    name, eq, rng = str(text).partition("=")
    name = name.strip()
    if not eq or not name:
        raise ModelError(f"--vary expects NAME=LO:HI, got '{text}'")
    if name not in model.param_names and name not in model.group_names:
        raise ModelError(f"unknown parameter '{name}' for model {model.name} (valid: {', '.join(_valid_names(model))})")
    parts = rng.split(":")
    if len(parts) != 2:
        raise ModelError(f"--vary {name}: expects LO:HI, got '{rng}'")
    try:
        lo, hi = (parse_value(name, v) for v in parts)
    except ModelError:
        raise ModelError(f"--vary {name}: LO and HI must be finite numbers (angles also as 30deg), got '{rng}'") from None
    if not lo < hi:
        raise ModelError(f"--vary {name}: LO must be below HI, got '{rng}'")
    return name, lo, hi


_CONSTRAINT = re.compile(r"^\s*([A-Za-z_]\w*)\s*(<=|>=)\s*(\S+)\s*$")


def parse_constraint(text):
    """'QUANTITY<=VALUE' or 'QUANTITY>=VALUE' -> (quantity, op, value)."""
    m = _CONSTRAINT.match(str(text))
    if not m:
        raise ModelError(f"--constraint expects QUANTITY<=VALUE or QUANTITY>=VALUE, got '{text}' "
                         f"(quantities: {', '.join(QUANTITIES)})")
    name, op, val = m.groups()
    if name not in QUANTITIES:
        raise ModelError(f"--constraint: unknown quantity '{name}' (valid: {', '.join(QUANTITIES)})")
    try:
        v = float(val)
    except ValueError:
        raise ModelError(f"--constraint {name}: '{val}' is not a number") from None
    if not math.isfinite(v):
        raise ModelError(f"--constraint {name}: the bound must be finite, got {val}")
    kind = QUANTITIES[name].kind
    if kind in ("peak", "stability") and op != "<=":
        raise ModelError(f"--constraint {name}: a largest value over the gait is bounded above only (use <=)")
    if kind == "floor" and op != ">=":
        raise ModelError(f"--constraint {name}: a smallest value over the gait is bounded below only (use >=)")
    if kind == "stability" and not v > 0:
        raise ModelError(f"--constraint {name}: the bound must be positive, got {val}")
    return name, op, v


def check_objective(name, sense):
    if name not in QUANTITIES:
        raise ModelError(f"unknown objective '{name}' (valid: {', '.join(QUANTITIES)})")
    kind = QUANTITIES[name].kind
    if kind in ("peak", "stability") and sense > 0:
        raise ModelError(f"objective {name} is a largest value over the gait: it can only be minimised (--minimize)")
    if kind == "floor" and sense < 0:
        raise ModelError(f"objective {name} is a smallest value over the gait: it can only be maximised (--maximize)")


class Problem:
    """A checked optimisation problem: model, section, design box, objective and bounds."""

    def __init__(self, model, objective, sense=1, vary=(), constraints=(), period=1, section=None,
                 settings=None, motor=None):
        m = load_model(model) if isinstance(model, str) else model
        self.model = m
        if not isinstance(period, int) or period < 1:
            raise ModelError(f"--period must be a positive integer, got {period}")
        self.period, self.sense = period, (1 if sense > 0 else -1)
        check_objective(objective, self.sense)
        self.objective = objective
        self.base = m.with_params(settings or {})
        secs = list(m.desc.get("section_order") or m.desc["sections"])
        if not secs:
            raise ModelError(f"model {m.name} has no Poincare section")
        if section is not None and section not in secs:
            raise ModelError(f"model {m.name} has no section '{section}' (valid: {', '.join(secs)})")
        self.section = Section(m, section or secs[0])
        varies = [parse_vary(m, v) if isinstance(v, str) else tuple(v) for v in vary]
        self.motor = motor_profiles.parse_motor(m, motor)
        varies += [v for v in self.motor.varies(m, self.base) if v[0] not in [w[0] for w in varies]]
        names = [v[0] for v in varies]
        if len(set(names)) != len(names):
            raise ModelError(f"--vary names a parameter twice ({', '.join(n for n in names if names.count(n) > 1)})")
        if not varies:
            raise ModelError(f"nothing to vary: give --vary NAME=LO:HI (valid: {', '.join(_valid_names(m))})")
        self.names = names
        self.lo = np.array([v[1] for v in varies], float)
        self.hi = np.array([v[2] for v in varies], float)
        self.constraints = [parse_constraint(c) if isinstance(c, str) else tuple(c) for c in constraints]
        self.constraints += self.motor.constraints()
        self.design = Design(m, self.base, names)
        # every corner of the box must be admissible (a range check at the corners of the groups too)
        for corner in _corners(self.lo, self.hi):
            p = self.design.params(corner)
            m.check_ranges(p, via={n: n for n in names})
        self.theta0 = np.clip(self.design.values(self.base), self.lo, self.hi)

    def bounds(self):
        return [v for _n, _op, v in self.constraints]

    def violation(self, q):
        """How far an orbit's quantities are from the bounds (0: satisfied), relative."""
        out = 0.0
        for name, op, v in self.constraints:
            x = q.get(name)
            if x is None:
                return math.inf
            d = (x - v) if op == "<=" else (v - x)
            out += max(d, 0.0) / max(abs(v), 1e-12)
        return out


def _corners(lo, hi):
    n = len(lo)
    if n > 10:
        return [lo, hi]
    return [np.where([(k >> i) & 1 for i in range(n)], hi, lo) for k in range(2 ** n)]


class Optimizer:
    """The NLPs of one problem (one per event sequence and mesh), kept for warm re-solves."""

    def __init__(self, problem, expand=False):
        self.pb = problem
        self.expand = expand
        self._nlps = {}
        self.solves = []

    def nlp(self, guess, objective=None, constraints=None, intervals=None):
        pb = self.pb
        objective = objective or (pb.objective, pb.sense)
        constraints = pb.constraints if constraints is None else constraints
        key = (tuple((ph, g) for ph, g, _l in guess.sequence), objective, tuple((n, op) for n, op, _v in constraints),
               None if intervals is None else tuple(intervals))
        nlp = self._nlps.get(key)
        if nlp is None:
            nlp = GaitNLP(pb.model, pb.section, pb.period, pb.design, (pb.lo, pb.hi), guess, objective, constraints,
                          intervals=intervals, ipopt={"expand": True} if self.expand else None)
            self._nlps[key] = nlp
            if intervals is None:
                self._nlps[key[:3] + (tuple(nlp.intervals),)] = nlp
        return nlp

    def solve_from(self, guess, objective=None, constraints=None, warm=None):
        """Solve from a guess (or warm: a previous solve's dict); the mesh refined when the
        optimum's steps grew coarse. Returns the solve record."""
        pb = self.pb
        constraints = pb.constraints if constraints is None else constraints
        bounds = [v for _n, _op, v in constraints]
        t0 = time.perf_counter()
        if warm is not None:
            nlp = warm["nlp"]
            res = nlp.solve(bounds, warm["res"]["z"], warm["res"]["lam_g"], warm["res"]["lam_x"])
        else:
            nlp = self.nlp(guess, objective, constraints)
            res = nlp.solve(bounds, nlp.start_vector(guess))
        for _ in range(3):
            if not res["success"] or nlp.step_ratio(res["z"]) <= MAX_STEP_RATIO:
                break
            theta, s, T, _rest = nlp.unpack(res["z"])
            g2 = Guess(s, T, theta, guess.sequence if guess is not None else nlp.sequence)
            nlp2 = GaitNLP(pb.model, pb.section, pb.period, pb.design, (pb.lo, pb.hi), g2, nlp.objective, constraints,
                           intervals=nlp.default_intervals(g2, pb.design.params(theta)),
                           ipopt={"expand": True} if self.expand else None)
            nlp, res = nlp2, nlp2.solve(bounds, nlp2.start_vector(g2))
        rec = {"nlp": nlp, "res": res, "seconds": time.perf_counter() - t0, "bounds": list(bounds),
               "objective": nlp.objective_value(res) if res["success"] else None}
        self.solves.append(rec)
        return rec


def active_constraints(problem, rec, verified):
    """The bounds that bind at a solve, with their multipliers and the objective's gain per unit."""
    nlp, res = rec["nlp"], rec["res"]
    sense, fscale = nlp.objective[1], nlp.fscale
    out = []
    for k, (name, op, v) in enumerate(nlp.constraints):
        val = verified.get(name)
        gain = float(sense * fscale * res["lam_p"][k])
        if QUANTITIES[name].kind == "stability":
            close = val is not None and val >= v * (1 - 1e-4)
        elif QUANTITIES[name].kind == "smooth":
            close = val is not None and abs(val - v) <= 1e-6 * max(abs(v), 1e-12)
        else:
            close = val is not None and abs(val - v) <= 1e-3 * max(abs(v), 1e-12)
        out.append({"kind": "constraint", "quantity": name, "op": op, "bound": v, "value": val,
                    "active": bool(close or abs(gain) > 1e-9 * max(abs(rec["objective"] or 0.0), 1e-12)),
                    "objective_per_unit": gain})
    theta = nlp.unpack(res["z"])[0]
    nd = len(theta)
    sc = nlp.wscale[:nd]
    for i, n in enumerate(problem.names):
        span = problem.hi[i] - problem.lo[i]
        for side, b in (("lower", problem.lo[i]), ("upper", problem.hi[i])):
            if abs(theta[i] - b) <= 1e-6 * span:
                out.append({"kind": "box", "quantity": n, "op": ">=" if side == "lower" else "<=", "bound": float(b),
                            "value": float(theta[i]), "active": True,
                            "objective_per_unit": float(sense * fscale * res["lam_x"][i] / sc[i])})
    # the event sequence's own limits: a guard that reaches zero inside a phase or at its entry
    for tag in nlp.tags:
        if tag.kind not in ("sign", "entry_sign", "step_sign", "departure", "transversality"):
            continue
        g = res["g"][tag.rows]
        lam = res["lam_g"][tag.rows]
        floor = {"step_sign": 1e-9, "departure": 2 * TRANSVERSALITY, "transversality": 2 * TRANSVERSALITY}
        if np.min(np.abs(g)) <= floor.get(tag.kind, 2 * SIGN_MARGIN) or np.max(np.abs(lam)) > 1e-6:
            out.append({"kind": "event_sequence", "quantity": tag.name, "detail": tag.detail, "active": True,
                        "multiplier": float(np.sum(lam))})
    return out


def _design_dict(problem, theta):
    return {n: float(v) for n, v in zip(problem.names, theta)}


def optimize(model, objective, sense=1, vary=(), constraints=(), period=1, section=None, settings=None,
             motor=None, starts=6, max_solves=3, rtol=1e-8, atol=1e-10, expand=False, problem=None,
             optimizer=None):
    """The verified optimum as a JSON-ready dict (see docs/optimization.md for its keys)."""
    t_start = time.perf_counter()
    pb = problem or Problem(model, objective, sense, vary, constraints, period, section, settings, motor)
    opt = optimizer or Optimizer(pb, expand=expand)
    m = pb.model

    def rank(orbit):
        q = orbit_quantities(m, orbit)
        val = q.get(pb.objective)
        return (pb.violation(q), -pb.sense * (val if val is not None else -pb.sense * math.inf))
    found, tried = find_starts(m, pb.section, pb.design, pb.lo, pb.hi, pb.period, pb.theta0, samples=starts, rank=rank)
    if not found:
        raise NoFeasibleGait(f"no period-{pb.period} gait of {m.name} on section {pb.section.name} at any of "
                             f"{tried} points of the box ({_box_text(pb)})")
    t_starts = time.perf_counter() - t_start
    recs = [opt.solve_from(g) for g, _o in found[:max_solves]]
    result = best_verified(pb, recs, rtol, atol)
    if result is None:
        statuses = sorted({r["res"]["status"] for r in recs})
        raise NoFeasibleGait(f"no gait of {m.name} in the box ({_box_text(pb)}) satisfies "
                             f"{', '.join(f'{n} {op} {v:g}' for n, op, v in pb.constraints) or 'the event sequence'}"
                             f": IPOPT from {len(recs)} start(s) ended with {', '.join(statuses)}")
    result["nlp"].update({"starts_found": len(found), "design_points_tried": tried, "solves": len(recs),
                          "seconds_starts": t_starts, "seconds_total": time.perf_counter() - t_start})
    return result


def _box_text(pb):
    return ", ".join(f"{n} in [{a:g}, {b:g}]" for n, a, b in zip(pb.names, pb.lo, pb.hi))


def best_verified(pb, recs, rtol=1e-8, atol=1e-10):
    """The best successful solve that passes verification, as the result dict (None if none)."""
    ok = [r for r in recs if r["res"]["success"]]
    ok.sort(key=lambda r: -pb.sense * r["objective"])
    reasons = []
    for rec in ok:
        try:
            return verified_result(pb, rec, rtol, atol)
        except NotVerified as exc:
            reasons.append(str(exc))
    if ok and reasons:
        raise NotVerified(f"the NLP's optimum could not be verified: {reasons[0]}")
    return None


def verified_result(pb, rec, rtol=1e-8, atol=1e-10, tightenings=TIGHTENINGS):
    """result_of, with the NLP's bound on a sampled (peak or floor) quantity tightened and the
    NLP re-solved warm when the dense event-located trajectory exceeds what the NLP's own samples
    held (a peak between two of its Runge-Kutta steps)."""
    for attempt in range(tightenings + 1):
        try:
            return result_of(pb, rec, rtol, atol)
        except NotVerified as exc:
            hit = exc.bound_violated
            if hit is None or attempt == tightenings or QUANTITIES[pb.constraints[hit[0]][0]].kind not in ("peak", "floor"):
                raise
            k, v = hit
            bounds = list(rec["bounds"])
            user = pb.constraints[k][2]
            bounds[k] = bounds[k] - (v - user) * (1.0 + 1e-2)
            nlp, res = rec["nlp"], rec["res"]
            r2 = nlp.solve(bounds, res["z"], res["lam_g"], res["lam_x"])
            if not r2["success"]:
                raise
            rec = dict(rec, res=r2, bounds=bounds, objective=nlp.objective_value(r2))


def result_of(pb, rec, rtol=1e-8, atol=1e-10):
    """Verify one solve and build its report (raises NotVerified)."""
    nlp, res = rec["nlp"], rec["res"]
    theta, s, T, rest = nlp.unpack(res["z"])
    p = pb.design.params(theta)
    nlp_values = {k: float(v) for k, v in zip(nlp.expr, rest[1:])}
    mono = np.asarray(rest[0])
    nlp_values["max_abs_multiplier"] = float(np.max(np.abs(np.linalg.eigvals(mono))))
    orbit, q, report = verify_optimum(pb.model, pb.section, pb.period, p, s, nlp.sequence, pb.constraints,
                                      nlp_values, rtol=rtol, atol=atol)
    gait = orbit_to_dict(pb.model, orbit)
    gait.update({k: v for k, v in q.items() if k not in gait})
    obj = QUANTITIES[pb.objective]
    return {
        "model": pb.model.name, "section": pb.section.name, "period": pb.period,
        "objective": {"quantity": pb.objective, "sense": "maximize" if pb.sense > 0 else "minimize",
                      "value": q.get(pb.objective), "unit": obj.unit, "nlp_value": rec["objective"]},
        "optimum": _design_dict(pb, theta),
        "box": {n: [float(a), float(b)] for n, a, b in zip(pb.names, pb.lo, pb.hi)},
        "motor": pb.motor.describe(),
        "constraints": [{"quantity": n, "op": op, "bound": v, "nlp_bound": b}
                        for (n, op, v), b in zip(pb.constraints, rec["bounds"])],
        "active_constraints": [a for a in active_constraints(pb, rec, q) if a["active"]],
        "gait": gait,
        "verification": report,
        "nlp": {"status": res["status"], "iterations": res["iterations"], "intervals": list(nlp.intervals),
                "variables": int(nlp.w.shape[0]), "constraints": int(nlp.g.shape[0]),
                "stability_margin": STABILITY_MARGIN, "seconds_solve": rec["seconds"]},
    }
