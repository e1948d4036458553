"""Helpers shared by the gallery's entries: continuation of a branch with its dictionary, and how bifurcations are written."""
from __future__ import annotations
import numpy as np


DEG = np.pi / 180


def _continue(model, section, p, name, lo, hi, guesses, period=1, switch=True):
    from ...analysis.continuation import branches_to_dict, continue_branch
    from ...analysis.problems import model_problem
    pb, z0, lam0 = model_problem(model, section, p, name, period=period, guesses=guesses)
    branches, bifs = continue_branch(pb, z0, lam0, lo, hi, switch=switch)
    return pb, branches, bifs, branches_to_dict(model.name, name, branches, bifs,
                                                 state_names=pb.section.state_names)


def _fmt_bifs(bifs, name):
    out = []
    for b in bifs:
        crit = f" {b.criticality}" if b.criticality else ""
        out.append(f"{crit} {b.type.replace('_', ' ')} of period {b.period} at {name} = {b.value:.6f}".strip())
    return "; ".join(out) if out else "none"
