"""Periodic coordinates: declared in the spec, verified on the derived functions.

A base coordinate declared `periodic = true` (an angle) says that theta and theta + 2 pi are
the same configuration, so section points that differ by 2 pi in it are the same point
(planner.sim.poincare.Section.diff): a leg that turns over once per leap is a period-1 gait, and
orbit diagrams and period detection do not see a drift of 2 pi as a new point. That is only
true when the equations see the angle through sin and cos alone, so it is not taken on trust:
every derived function of every phase whose state holds the coordinate (right-hand side, mass
matrix, contact forces, motor, guards, resets, section extractions) is evaluated at sample
states and at the same states with the angle 2 pi larger, and must give the same values (the
outputs that are themselves periodic coordinates modulo 2 pi). A spring on theta, a guard on
theta itself or a reset that is not equivariant is a one-line SpecError naming the function.
"""
from __future__ import annotations

import math

import numpy as np

from .spec import Spec, SpecError

SAMPLES = 16
TOL = 1e-9


def _wrap_outputs(v, idx):
    v = np.array(v, dtype=float)
    for i in idx:
        v[i] = math.remainder(v[i], 2 * math.pi)
    return v


def _functions_of_phase(desc, functions, phase):
    """(function name, indices of its outputs that are periodic coordinates) to check: every
    function of the phase's state (right-hand side, bias, mass matrix, kinematics, energy,
    contact forces, motor, ...), its guards and their Jacobians, its resets (their outputs in the
    target phase's state) and the extractions of its sections."""
    periodic = {c["name"] for c in desc["coordinates"] if c.get("period")}
    longer = [ph for ph in desc["phases"] if ph != phase and ph.startswith(phase + "_")]
    out = []
    # the drawn points last: a failure names the dynamics' own function first
    for f in sorted(functions, key=lambda name: (name.endswith("_drawing"), name)):
        if not (f.startswith(phase + "_") and functions[f].n_in() == 2 and functions[f].name_in(0) == "x"):
            continue
        if any(f.startswith(other + "_") for other in longer):   # another phase's (stance_slip_pos_*)
            continue
        if f == f"{phase}_base":          # the base coordinates themselves (then their rates)
            wrap = [i for i, c in enumerate(desc["coordinates"]) if c.get("period")]
        elif f == f"{phase}_kinematics":  # per body x, y, vx, vy, angle, angular rate: the angles
            wrap = list(range(4, functions[f].nnz_out(0), 6))
        else:
            wrap = []
        out.append((f, wrap))
    for g, gd in desc["guards"].items():
        if gd["phase"] == phase:
            out += [(f"guard_{g}", []), (f"guard_{g}_jac", [])]
            if f"guard_{g}_enabled" in functions:
                out.append((f"guard_{g}_enabled", []))
            if g in desc["resets"] and gd["next"] is not None:
                target = desc["phases"][gd["next"]]["state"]
                out.append((f"reset_{g}", [i for i, n in enumerate(target) if n in periodic]))
                out.append((f"reset_{g}_jac", []))
    for s, sd in desc["sections"].items():
        if sd["phase"] == phase:
            out.append((f"section_{s}_from_state", [i for i, n in enumerate(sd["state"]) if n in periodic]))
    return out


def _compare(spec, cname, fname, phase, a, b, wrap_idx):
    """Raise when b differs from a; return how many finite values were compared."""
    compared = 0
    for va, vb in zip(a, b):
        va = _wrap_outputs(np.array(va).ravel(), wrap_idx)
        vb = _wrap_outputs(np.array(vb).ravel(), wrap_idx)
        both = np.isfinite(va) & np.isfinite(vb)
        if np.any(np.isfinite(va) != np.isfinite(vb)):
            raise SpecError(f"{spec.path.name}: coordinates.{cname}.periodic: {fname} is finite at "
                            f"{cname} and not at {cname} + 2 pi (phase {phase})")
        d = np.abs(va[both] - vb[both])
        compared += int(d.size)
        if d.size and np.max(d - TOL * (1 + np.abs(va[both]))) > 0:
            raise SpecError(
                f"{spec.path.name}: coordinates.{cname}.periodic: {fname} changes by {float(np.max(d)):.3g} "
                f"when {cname} grows by 2 pi (phase {phase}); {cname} and {cname} + 2 pi must be the same "
                f"configuration, so {cname} may enter only through sin and cos")
    return compared


def _enough(spec, cname, fname, finite_samples):
    # a function that is NaN at (nearly) every sample state has not been checked at all
    if finite_samples < SAMPLES // 4:
        raise SpecError(f"{spec.path.name}: coordinates.{cname}.periodic: {fname} is finite at only "
                        f"{finite_samples} of {SAMPLES} sample states, too few to check the declaration")


def _state_sample(functions, phase, p, n, rng):
    """A state of the phase at the model's own scales (<phase>_state_scale), not in SI units."""
    sc = functions.get(f"{phase}_state_scale")
    scale = np.abs(np.array(sc(p)).ravel()) if sc is not None else np.ones(n)
    if scale.size < n:
        scale = np.r_[scale, np.ones(n - scale.size)]
    return rng.uniform(-1.0, 1.0, n) * scale[:n]


def _sample_params(spec, p0, rng):
    """Parameters around the defaults (zero defaults moved off zero), inside their ranges."""
    p = p0 * rng.uniform(0.8, 1.2, len(p0)) + (p0 == 0) * rng.uniform(0.0, 0.1, len(p0))
    for i, prm in enumerate(spec.parameters):
        lo, hi = prm.range.get("low"), prm.range.get("high")
        if lo is not None and p[i] < lo:
            p[i] = p0[i]
        if hi is not None and p[i] > hi:
            p[i] = p0[i]
    return p


def check_periodic_coordinates(spec: Spec, functions: dict, desc: dict) -> None:
    periodic = [c.name for c in spec.coordinates if c.periodic]
    if not periodic:
        return
    rng = np.random.default_rng(20261217)
    # an infinite default (a friction coefficient: no slip) is checked at a finite value, where the
    # derived slip modes are defined
    p0 = np.array([p.default if np.isfinite(p.default) else 1.0 for p in spec.parameters], float)
    for cname in periodic:
        checked = 0
        for phase, pd in desc["phases"].items():
            if cname not in pd["state"]:
                continue
            k = pd["state"].index(cname)
            for fname, wrap_idx in _functions_of_phase(desc, functions, phase):
                f = functions.get(fname)
                if f is None:
                    continue
                finite = 0
                for _ in range(SAMPLES):
                    p = _sample_params(spec, p0, rng)
                    x = _state_sample(functions, phase, p, f.size1_in(0), rng)
                    x2 = x.copy()
                    x2[k] += 2 * math.pi
                    finite += _compare(spec, cname, fname, phase, f.call([x, p]), f.call([x2, p]), wrap_idx) > 0
                _enough(spec, cname, fname, finite)
                checked += 1
            # the nondimensional right-hand side (angles keep their scale of 1 there)
            f = functions.get(f"{phase}_rhs_nd")
            scale_f = functions.get(f"{phase}_state_scale")
            to_groups = functions.get("params_to_groups")
            if f is not None and scale_f is not None and to_groups is not None:
                finite = 0
                for _ in range(SAMPLES):
                    p = _sample_params(spec, p0, rng)
                    scale = np.array(scale_f(p)).ravel()
                    if not scale[k] > 0:
                        break
                    xhat = _state_sample(functions, phase, p, f.size1_in(0), rng) / np.where(scale > 0, scale, 1)
                    x2 = xhat.copy()
                    x2[k] += 2 * math.pi / scale[k]
                    gr = np.array(to_groups(p)).ravel()
                    finite += _compare(spec, cname, f"{phase}_rhs_nd", phase, f.call([xhat, gr]), f.call([x2, gr]),
                                       []) > 0
                else:
                    _enough(spec, cname, f"{phase}_rhs_nd", finite)
        # the embeddings of sections: a section point a turn on is the state a turn on
        for sname, sd in desc["sections"].items():
            if cname not in sd["state"]:
                continue
            f = functions[f"section_{sname}_to_state"]
            state = desc["phases"][sd["phase"]]["state"]
            wrap_idx = [i for i, n in enumerate(state) if n in periodic]
            k = sd["state"].index(cname)
            box = functions.get(f"section_{sname}_search_box")
            finite = 0
            for _ in range(SAMPLES):
                p = _sample_params(spec, p0, rng)
                if box is not None:
                    lo, hi = (np.array(v).ravel() for v in box(p))
                    s = lo + (hi - lo) * rng.uniform(0.0, 1.0, lo.size)
                else:
                    s = rng.uniform(-1.0, 1.0, f.size1_in(0))
                s2 = s.copy()
                s2[k] += 2 * math.pi
                finite += _compare(spec, cname, f"section_{sname}_to_state", sd["phase"], f.call([s, p]),
                                   f.call([s2, p]), wrap_idx) > 0
            _enough(spec, cname, f"section_{sname}_to_state", finite)
        if not checked:
            raise SpecError(f"{spec.path.name}: coordinates.{cname}.periodic: no phase has {cname} in its state")
