"""Entry points for planning beyond Chapter 6 (the CLI's graph and plan options call these).

- `augment_graph`: a built graph gains expected leaps, failure probabilities and metastable nodes
  under a noise model (planner.planning.metastable) and success probabilities over a parameter
  uncertainty set (planner.planning.robust).
- `plan_beyond`: a plan with a risk budget or the risk cost (planner.planning.risk), the most
  robust plan (`cost="robust"`), or a plan up a measured profile (planner.planning.profile);
  None where the Chapter 6 planner (planner.planning.plan) is the one to run.
"""
from __future__ import annotations

from ..sim.model import ModelError
from .metastable import graph_metastability, parse_noise
from .profile import is_profile, load_profile, plan_profile, profile_success
from .risk import verified_risk_plan
from .robust import parse_uncertain, plan_robust, plan_success, robust_edges


def augment_graph(tg, noise=None, noise_samples=20, seed=0, mc_runs=0, dwell=3, uncertain=None, samples=100,
                  scheduler=None, workers=None):
    """Metastability under `noise` (items state=SIGMA, NAME=SIGMA) and robustness over `uncertain`
    (items NAME=VALUE±PCT%); both parsed before anything is computed. Returns what was added."""
    nz = parse_noise(noise, tg.model, tg.chart) if noise else None
    unc = parse_uncertain(uncertain, tg.model, exclude=(tg.controller, tg.terrain)) if uncertain else None
    if int(noise_samples) < 1:
        raise ModelError(f"--noise-samples must be at least 1, got {noise_samples}")
    if int(dwell) < 1:
        raise ModelError(f"--dwell must be at least 1 leap, got {dwell}")
    out = {}
    if nz is not None:
        out["metastability"] = graph_metastability(tg, nz, samples=int(noise_samples), seed=int(seed),
                                                   mc_runs=int(mc_runs), dwell=int(dwell))
    if unc is not None:
        out["robust"] = robust_edges(tg, unc, samples=int(samples), seed=int(seed), scheduler=scheduler,
                                     workers=workers or 1)
    return out


def plan_beyond(tg, start, goal=None, via=(), cost="switches", risk_budget=None, terrain_file=None, runs=1000,
                seed=0, transients="simulated", uncertain=None, samples=100):
    """The plan the options ask for, or None for the Chapter 6 planner (module doc)."""
    if terrain_file is not None and is_profile(terrain_file):
        if risk_budget is not None or cost == "robust":
            raise ModelError("a measured profile is planned height-aware: without --risk-budget or --cost robust")
        prof = load_profile(terrain_file, tg.terrain)
        unc = parse_uncertain(uncertain, tg.model, exclude=(tg.controller, tg.terrain)) if uncertain else None
        pl = plan_profile(tg, prof, start, goal, via, cost, transients=transients)
        if unc is not None and pl.found:
            pl.simulation["robust"] = profile_success(tg, prof, pl, unc, int(samples), int(seed))
        return pl
    if terrain_file is not None:
        if risk_budget is not None or cost == "robust":
            raise ModelError("--risk-budget and --cost robust plan on the graph alone (no --terrain-sequence)")
        return None
    if goal is None:
        raise ModelError("--to is needed without --terrain-sequence")
    has_risk = any("failure_probability" in e for _u, _v, e in tg.G.edges(data=True))
    if cost == "robust":
        unc = parse_uncertain(uncertain, tg.model, exclude=(tg.controller, tg.terrain)) if uncertain else None
        if unc is None:
            raise ModelError("--cost robust needs --uncertain NAME=VALUE±PCT%")
        return plan_robust(tg, start, goal, via, samples=int(samples), seed=int(seed), unc=unc)
    if risk_budget is not None or (cost == "risk" and has_risk):
        if not has_risk:
            raise ModelError("--risk-budget needs a graph with failure probabilities: give --noise")
        pl = verified_risk_plan(tg, start, goal, via, cost, risk_budget, runs=int(runs), seed=int(seed))
        return _with_robust(tg, pl, uncertain, samples, seed)
    return None


def _with_robust(tg, pl, uncertain, samples, seed):
    """A graph-only plan's success over the uncertainty set (its schedule once per sampled robot)."""
    if uncertain and pl.found and all(s.get("at_height") is None for s in pl.switches):
        unc = parse_uncertain(uncertain, tg.model, exclude=(tg.controller, tg.terrain))
        pl.simulation["robust"] = plan_success(tg, pl.path, unc, int(samples), int(seed))
    return pl


def plan_success_of(tg, pl, uncertain, samples=100, seed=0):
    """A Chapter 6 plan's success over the uncertainty set (added to its simulation)."""
    return _with_robust(tg, pl, uncertain, samples, seed)


def sequence_success(tg, seq, pl, uncertain, samples=100, seed=0):
    """A height-aware plan's success over an uncertainty set (items NAME=VALUE±PCT%): its closed loop
    through the terrain sequence once per sampled robot, with the binomial interval."""
    from .plan import simulate_sequence
    from .risk import binomial
    from .robust import sample_set
    unc = parse_uncertain(uncertain, tg.model, exclude=(tg.controller, tg.terrain))
    values = sample_set(unc, samples, seed)
    heights = [s["at_height"] for s in pl.switches]
    ok = 0
    for row in values:
        sim, bad = simulate_sequence(tg, seq, pl.path, heights, robot=dict(zip(unc, row)))
        ok += bad is None and sim["outcome"] == "completed"
    return {**binomial(ok, samples), "uncertain": {k: {"value": v, "plus_minus": f} for k, (v, f) in unc.items()}}
