"""Periodic coordinates: declared in the spec, verified on the derived functions.

A base coordinate declared `periodic = true` (an angle) says that theta and theta + 2 pi are
the same configuration, so section points that differ by 2 pi in it are the same point
(planner.poincare.Section.diff): a leg that turns over once per leap is a period-1 gait, and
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


def _functions_of_phase(desc, phase):
    """(function name, indices of its outputs that are periodic coordinates) to check."""
    periodic = {c["name"] for c in desc["coordinates"] if c.get("period")}
    out = [(f"{phase}_rhs", []), (f"{phase}_mass_matrix", []), (f"{phase}_contact_force", []),
           (f"{phase}_motor", [])]
    for g, gd in desc["guards"].items():
        if gd["phase"] == phase:
            out.append((f"guard_{g}", []))
            if g in desc["resets"] and gd["next"] is not None:
                target = desc["phases"][gd["next"]]["state"]
                out.append((f"reset_{g}", [i for i, n in enumerate(target) if n in periodic]))
    for s, sd in desc["sections"].items():
        if sd["phase"] == phase:
            out.append((f"section_{s}_from_state", [i for i, n in enumerate(sd["state"]) if n in periodic]))
    return out


def check_periodic_coordinates(spec: Spec, functions: dict, desc: dict) -> None:
    periodic = [c.name for c in spec.coordinates if c.periodic]
    if not periodic:
        return
    rng = np.random.default_rng(20261217)
    p0 = np.array([p.default for p in spec.parameters], float)
    for cname in periodic:
        checked = 0
        for phase, pd in desc["phases"].items():
            if cname not in pd["state"]:
                continue
            k = pd["state"].index(cname)
            for fname, wrap_idx in _functions_of_phase(desc, phase):
                f = functions.get(fname)
                if f is None:
                    continue
                for _ in range(SAMPLES):
                    x = rng.uniform(-1.0, 1.0, f.size1_in(0))
                    p = p0 * rng.uniform(0.8, 1.2, len(p0)) + (p0 == 0) * rng.uniform(0.0, 0.1, len(p0))
                    x2 = x.copy()
                    x2[k] += 2 * math.pi
                    a, b = f.call([x, p]), f.call([x2, p])
                    for va, vb in zip(a, b):
                        va = _wrap_outputs(np.array(va).ravel(), wrap_idx)
                        vb = _wrap_outputs(np.array(vb).ravel(), wrap_idx)
                        both = np.isfinite(va) & np.isfinite(vb)
                        if np.any(np.isfinite(va) != np.isfinite(vb)):
                            raise SpecError(f"{spec.path.name}: coordinates.{cname}.periodic: {fname} is finite at "
                                            f"{cname} and not at {cname} + 2 pi (phase {phase})")
                        d = np.abs(va[both] - vb[both])
                        if d.size and np.max(d - TOL * (1 + np.abs(va[both]))) > 0:
                            raise SpecError(
                                f"{spec.path.name}: coordinates.{cname}.periodic: {fname} changes by "
                                f"{float(np.max(d)):.3g} when {cname} grows by 2 pi (phase {phase}); a periodic "
                                f"coordinate may enter the equations only through sin and cos")
                checked += 1
        if not checked:
            raise SpecError(f"{spec.path.name}: coordinates.{cname}.periodic: no phase has {cname} in its state")
