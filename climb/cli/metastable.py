"""`climb graph` / `climb plan` options for planning beyond Chapter 6 (issue 18): noise and
metastability, risk budgets, robust plans over an uncertainty set, transients, the in-flight
switch, measured profiles. The logic is in planner.planning.beyond; this module only declares the
options and hands them over."""
from __future__ import annotations


def _fraction(text):
    import argparse
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability, got '{text}'") from None
    if not 0 < v < 1:
        raise argparse.ArgumentTypeError(f"must be a probability between 0 and 1, got {text}")
    return v


def _count(text):
    import argparse
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be at least 0, got {v}")
    return v


def add_graph_options(s):
    """Options of both graph and plan (they build the graph)."""
    s.add_argument("--noise", action="append", metavar="state=SIGMA|NAME=SIGMA",
                   help="Gaussian noise per leap on the section state (SI, one value or one per chart coordinate) "
                        "or on a parameter (e.g. d=0.005): nodes get expected leaps before failure, edges failure "
                        "probabilities, metastable nodes join the graph")
    s.add_argument("--noise-samples", type=_count, default=20, metavar="K", help="sampled maps a cell (default 20)")
    s.add_argument("--mc", type=_count, default=0, metavar="RUNS",
                   help="graph: Monte-Carlo runs per node to check the expected leaps; plan: runs that verify it "
                        "(default 1000 with --risk-budget)")
    s.add_argument("--dwell", type=_count, default=3, metavar="LEAPS", help="leaps a plan stays in a metastable node")
    s.add_argument("--seed", type=_count, default=0)
    s.add_argument("--uncertain", action="append", metavar="NAME=VALUE±PCT%",
                   help="a parameter uncertainty set (uniform; +- also): edges and plans get success probabilities")
    s.add_argument("--samples", type=_count, default=100, metavar="N", help="robots sampled from --uncertain")
    s.add_argument("--switch", choices=("section", "flight"), default="section",
                   help="a controlled switch re-embeds the section point (section) or takes effect in flight, "
                        "from the old leg's embedding (flight)")
    s.add_argument("--converge-tol", type=float, default=0.5, metavar="CELLS",
                   help="distance to the target attractor at which a switch's transient has converged")


def add_plan_options(s):
    s.add_argument("--risk-budget", type=_fraction, metavar="P",
                   help="the plan's failure probability may be up to P: routes may dwell in metastable nodes")
    s.add_argument("--transients", choices=("simulated", "rate"), default="simulated",
                   help="height-aware plans use each switch's simulated transient (default) or its leaps at the "
                        "target's climb rate")


def check_terrain_file(path):
    """Read a terrain sequence or a measured profile once, so that a bad file fails first."""
    from climb.planner.planning.profile import is_profile, load_profile
    from climb.planner.planning.terrain import load_terrain
    (load_profile if is_profile(path) else load_terrain)(path)


def build_options(args):
    """Keyword arguments of build_graph from the options."""
    return {"switch": args.switch, "converge_tol": args.converge_tol}


def augment(tg, args, plan=False):
    from climb.planner.planning.beyond import augment_graph
    return augment_graph(tg, noise=args.noise, noise_samples=args.noise_samples, seed=args.seed,
                         mc_runs=0 if plan else args.mc, dwell=args.dwell, uncertain=args.uncertain,
                         samples=args.samples, scheduler=args.scheduler, workers=args.workers)


def plan(tg, args, start, via, goal):
    """The plan these options ask for, or None (the Chapter 6 planner then runs)."""
    from climb.planner.planning.beyond import plan_beyond
    return plan_beyond(tg, start, goal, via, cost=args.cost, risk_budget=args.risk_budget,
                       terrain_file=args.terrain_sequence, runs=args.mc or 1000, seed=args.seed,
                       transients=args.transients, uncertain=args.uncertain, samples=args.samples)


def after_plan(tg, args, pl, seq):
    """A Chapter 6 plan's success over --uncertain (a plan of this module's has its own)."""
    if not args.uncertain or not pl.found or "robust" in pl.simulation:
        return
    from climb.planner.planning.beyond import plan_success_of, sequence_success
    if seq is not None:
        pl.simulation["robust"] = sequence_success(tg, seq, pl, args.uncertain, args.samples, args.seed)
    else:
        plan_success_of(tg, pl, args.uncertain, args.samples, args.seed)


def print_node(n):
    m = n.get("metastability")
    if not m:
        return ""
    e = m["expected_leaps"]
    text = f"; {e if e == 'inf' else f'{e:.1f}'} leaps before failure ({m['kind']})"
    mc = m.get("monte_carlo")
    if mc:
        text += f", Monte Carlo {mc['mean_leaps']:.1f} +- {mc['interval95']:.1f}"
    return text


def print_edge(e):
    out = ""
    if "transient_rise" in e:
        out += f", {e['transient_rise']:+.3f} m meanwhile"
    if "failure_probability" in e:
        out += f", fails {e['failure_probability']:.3g}" + (" (metastable)" if e.get("metastable") else "")
    if "success_probability" in e:
        out += f", robust {e['success_probability']:.3g}"
    return out


def print_plan(d):
    sim = d.get("simulation", {})
    lines = []
    if "monte_carlo" in sim:
        mc = sim["monte_carlo"]
        lines.append(f"  Monte Carlo: {mc['successes']}/{mc['runs']} runs succeed ({mc['rate']:.3f}, Clopper-Pearson 95 % "
                     f"{mc['clopper_pearson95'][0]:.3f}-{mc['clopper_pearson95'][1]:.3f}); the chains predict "
                     f"{1 - sim['predicted_failure']:.3f}")
    if "robust" in sim:
        r = sim["robust"]
        lines.append(f"  success over the uncertainty set: {r['successes']}/{r['runs']} robots ({r['rate']:.3f}, "
                     f"Clopper-Pearson 95 % {r['clopper_pearson95'][0]:.3f}-{r['clopper_pearson95'][1]:.3f})")
    return lines
