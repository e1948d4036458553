"""Figures of docs/planning.md's "Beyond Chapter 6" sections (issue 18), with the numbers they quote.

    .venv/bin/python -m climb.planner.figures.beyond [--out docs/figures]

- parkourbot_expected_leaps.png: every node's expected leaps before failure under state noise
  (cell chain, its interval, Monte Carlo), the Sec 6.4 graph;
- parkourbot_risk_graph.png: that graph with its metastable nodes and a plan through one of them
  within a risk budget;
- parkourbot_profile_run.png: a plan up the measured wall (planner/terrains/parkourbot_measured_wall.csv),
  simulated on the interpolated profile, with the profile beside it.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from .style import plt


def plot_expected_leaps(tg, path):
    """Expected leaps before failure of every node (log scale; infinite ones at the top)."""
    ids = [n.id for n in tg.nodes]
    vals, lo, hi, mcs = [], [], [], []
    for n in tg.nodes:
        d = n.result["metastability"]
        v = d["expected_leaps"]
        vals.append(np.inf if v == "inf" else v)
        iv = d.get("interval95") or [None, None]
        lo.append(iv[0] if iv[0] is not None else np.nan)
        hi.append(iv[1] if iv[1] is not None else np.nan)
        mc = d.get("monte_carlo")
        mcs.append(np.nan if mc is None else mc["mean_leaps"])
    top = 10 ** np.ceil(np.log10(max([v for v in vals if np.isfinite(v)] + [10]) * 3))
    x = np.arange(len(ids))
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    shown = np.where(np.isfinite(vals), vals, top)
    colors = ["C2" if n.attractor is not None else "C1" if n.result["metastability"]["kind"] == "metastable" else "C3"
              for n in tg.nodes]
    ax.bar(x, shown, color=colors, alpha=0.8)
    ax.errorbar(x, shown, yerr=[np.clip(np.nan_to_num(shown - np.asarray(lo, float)), 0, None),
                                np.clip(np.nan_to_num(np.asarray(hi, float) - shown), 0, None)],
                fmt="none", ecolor="0.2", lw=0.8)
    ax.plot(x, mcs, "kD", ms=4, label="Monte Carlo (capped at its leap limit)")
    for i, v in enumerate(vals):
        if not np.isfinite(v):
            ax.text(i, top, "inf", ha="center", va="bottom", fontsize=7)
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels(ids, fontsize=6, rotation=40, ha="right")
    ax.set_ylabel("expected leaps before failure")
    noise = tg.stats["metastability"]["noise"]
    sig = ", ".join(f"{k} {v:g}" for k, v in noise["state"].items())
    ax.set_title(f"{tg.model.name}: green stable, orange metastable, red fails at once; noise sigma {sig} m/s",
                 fontsize=8)
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)


def plot_profile_run(tg, plan, profile, path):
    """A plan up a measured profile: the climb against leaps, and the profile against height."""
    log = plan.run.get("log", [])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(7.2, 3.6), gridspec_kw={"width_ratios": [3, 1]}, sharey=True)
    leaps = np.array([0] + [r["leap"] for r in log])
    hs = np.array([profile.start] + [r["height"] for r in log])
    ctl = [None] + [r["controller"] for r in log]
    vals = sorted(set(c for c in ctl if c is not None))
    for k in range(1, len(leaps)):
        a1.plot(leaps[k - 1:k + 1], hs[k - 1:k + 1], "-", color=f"C{vals.index(ctl[k])}", lw=1.6)
    for c in vals:
        a1.plot([], [], "-", color=f"C{vals.index(c)}", label=f"{tg.controller} = {c:g}")
    for s in plan.switches:
        if s["kind"] == "controlled":
            a1.axhline(s["at_height"], color="0.4", ls=":", lw=0.8)
    a1.set_xlabel("leap")
    a1.set_ylabel("height [m]")
    a1.legend(fontsize=7, frameon=False)
    a1.set_title(f"planned climb simulated on the interpolated profile ({plan.simulation.get('leaps', 0)} leaps)",
                 fontsize=8)
    hh = np.linspace(profile.start, profile.end, 400)
    a2.plot([profile.value_at(h) for h in hh], hh, "-", color="0.3")
    a2.plot(profile.values, profile.at, ".", ms=2, color="0.3")
    for seg in plan.simulation.get("segments", []):
        a2.plot([seg["value"]] * 2, [seg["from"], seg["to"]], "-", color="C3", lw=2)
    a2.set_xlabel(f"{profile.parameter} [m]")
    a2.set_title("measured (dots), graph terrain (red)", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args(argv)
    from ..planning.graph import build_graph
    from ..planning.metastable import graph_metastability, parse_noise
    from ..planning.plan import parse_node
    from ..planning.profile import load_profile, plan_profile
    from ..planning.risk import verified_risk_plan
    from ..sim.model import load_model
    from .planning import plot_graph
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    m = load_model("parkourbot")
    tg = build_graph(m, "touchdown", ("psi0", [0.2, 0.35, 0.5, 0.65]), ("d", [0.35, 0.5167, 0.6833, 0.85]),
                     {"zeta0_hat": 0.85}, grid_shape=(30, 30), maps=10, check="simulation", progress=False)
    st = graph_metastability(tg, parse_noise(["state=0.01"], m, tg.chart), samples=20, seed=0, mc_runs=400,
                             mc_max_leaps=500)
    numbers = {"metastability": {n.id: {k: n.result["metastability"].get(k) for k in
                                        ("kind", "expected_leaps", "interval95", "escape_eigenvalue")} |
                                 {"monte_carlo": n.result["metastability"].get("monte_carlo")} for n in tg.nodes},
               "metastable_edges": len(st["metastable_edges"])}
    figs = [plot_expected_leaps(tg, out / "parkourbot_expected_leaps.png")]
    a, b = parse_node(tg, "psi0=0.65,d=0.85"), parse_node(tg, "psi0=0.35,d=0.5167")
    pl = verified_risk_plan(tg, a, b, risk_budget=0.3, runs=1000, seed=0)
    numbers["risk_plan"] = pl.to_dict(m.name)
    numbers["no_budget_plan"] = verified_risk_plan(tg, a, b, runs=1000, seed=0).to_dict(m.name)
    figs.append(plot_graph(tg, str(out / "parkourbot_risk_graph.png"), pl.path))
    prof = load_profile(Path(__file__).resolve().parents[1] / "terrains" / "parkourbot_measured_wall.csv", "d")
    pp = plan_profile(tg, prof, parse_node(tg, "psi0=0.35,d=0.5167"), transients="simulated")
    numbers["profile_plan"] = pp.to_dict(m.name)
    figs.append(plot_profile_run(tg, pp, prof, out / "parkourbot_profile_run.png"))
    print(json.dumps({"figures": figs, **numbers}, indent=1, default=float))


if __name__ == "__main__":
    main()
