"""The whole `climb` parser: every command, its options (the shared ones from .options) and
the function that runs it. Usage errors are one line: `climb: error: MESSAGE (see PROG --help)`."""
from __future__ import annotations

import argparse
import sys

from . import analysis, animate, audit, dtar, export, metastable, models, optimize, orbits, planning, run
from .errors import EXIT_BAD_INPUT, one_line
from .options import (add_graph_options, add_json, add_leaps, add_orbit_options, add_param, add_period, add_plot,
                      add_models, add_range, add_set, add_thesis_contact, add_tolerances, nonnegative_float, positive_float,
                      positive_int)


class _Parser(argparse.ArgumentParser):
    """Usage errors are one line too (argparse would print the whole usage first), with one
    prefix, and point at the help of the command they are about."""

    def parse_args(self, args=None, namespace=None):
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            # argparse collects a command's unknown options here, in the top-level parser
            commands = getattr(self, "commands", None)
            command = commands.choices.get(getattr(ns, "command", None)) if commands else None
            self._fail(f"unrecognized arguments: {' '.join(extras)}", command.prog if command else self.prog)
        return ns

    def error(self, message):
        self._fail(message, self.prog)

    @staticmethod
    def _fail(message, prog):
        sys.stderr.write(f"climb: error: {one_line(message)} (see {prog} --help)\n")
        sys.exit(EXIT_BAD_INPUT)


def build_parser():
    ap = _Parser(prog="climb", description="Dynamics toolchain for dynamic climbing robots.")
    ap.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = ap.commands = ap.add_subparsers(dest="command", required=True)

    # -- models, their derivation and parameters (climb.modelgen) --
    s = sub.add_parser("models", help="list the models and their specs")
    add_json(s)
    s.set_defaults(func=models.cmd_models)

    s = sub.add_parser("derive", help="derive models from their specs into generated/")
    s.add_argument("model", nargs="?", help="a built-in model name, or a spec file (.toml)")
    s.add_argument("--all", action="store_true")
    s.add_argument("--check", action="store_true", help="exit 1 if generated/ is not what the specs give")
    s.add_argument("--out", metavar="DIR", help="output root: DIR/<model>/ (default generated/), for a built-in model or a spec file")
    add_json(s)
    s.set_defaults(func=models.cmd_derive)

    s = sub.add_parser("params", help="dimensional parameters and nondimensional groups of a model")
    s.add_argument("model")
    add_set(s)
    add_json(s)
    s.set_defaults(func=models.cmd_params)

    # -- the main job (climb.mainjob) --
    s = sub.add_parser("run", help="the main job on the built-in default model")
    s.add_argument("--out", default="climb-out", help="folder for the figures")
    s.set_defaults(func=run.cmd_run)

    # -- orbits and simulation (planner.sim) --
    s = sub.add_parser("fixed-point", help="periodic orbit of a Poincare map by shooting, with exact multipliers")
    add_orbit_options(s)
    add_period(s)
    # trust (issue 11): accuracy of the reported orbit
    add_tolerances(s, "relative tolerance the orbit is verified to (independent solve_ivp map; default 1e-8)",
                   "absolute tolerance of the verification (default 1e-10)")
    s.add_argument("--all", action="store_true", help="every distinct orbit found (from every guess), each verified")
    s.set_defaults(func=orbits.cmd_fixed_point)

    s = sub.add_parser("simulate", help="event-located hybrid simulation over N leaps")
    add_orbit_options(s)
    add_leaps(s, 10)
    s.add_argument("--friction", type=nonnegative_float, help="friction coefficient: leaving the cone ends the run")
    s.add_argument("--step", type=float, help="ground step dy [m] (models with dy)")
    s.add_argument("--step-leap", type=positive_int, default=1, help="leap from which --step applies")
    add_plot(s)
    # trust (issue 11): accuracy of the reported section points
    add_tolerances(s, "tolerance the section points are checked to")
    s.set_defaults(func=orbits.cmd_simulate)

    # -- the DTAR (Chapter 4: climb.modelgen.dtar, planner.dtar) --
    s = sub.add_parser("dtar", help="DTAR climbing conditions, climb rate and parameter maps")
    add_set(s, help=None)
    s.add_argument("--map", metavar="P1,P2")
    s.add_argument("--out", metavar="FILE.png")
    add_json(s)
    s.set_defaults(func=dtar.cmd_dtar)

    # -- the audit of a paper against the derived model (climb.modelgen.audit) --
    s = sub.add_parser("audit", help="check a paper's printed equations and tables against the derived model")
    s.add_argument("model")
    s.add_argument("--published", metavar="FILE.toml", help="transcribed equations (default: the thesis)")
    s.add_argument("--out", metavar="REPORT.md")
    add_json(s)
    s.set_defaults(func=audit.cmd_audit)

    # -- compiled engine (issue 8: planner.export) and benchmarks (climb.bench) --
    s = sub.add_parser("export-c", help="a self-contained C package of a model's compiled engine "
                       "(Makefile, CMake, example program, golden tests)")
    s.add_argument("model")
    s.add_argument("--out", required=True, help="directory to write the package into")
    add_set(s, help="parameters of the golden vectors (SI; angles also 30deg)")
    add_json(s)
    s.set_defaults(func=export.cmd_export_c)

    s = sub.add_parser("bench", help="benchmarks against a plain scipy implementation, same run")
    s.add_argument("--repeats", type=positive_int, default=20)
    add_json(s)
    s.set_defaults(func=export.cmd_bench)

    # -- nonlinear analysis (issue 10: planner.analysis, planner.figures.gallery) --
    s = sub.add_parser("continue", help="pseudo-arclength continuation of periodic orbits, bifurcations, "
                                        "branch switching at period doublings")
    add_orbit_options(s)
    add_param(s, "continue")
    add_range(s, "A:B")
    add_period(s)
    s.add_argument("--no-switch", action="store_true", help="do not follow the period-2k branches")
    s.add_argument("--param2", help="continue the located doublings and folds in this second parameter")
    add_range(s, "C:D", name="--range2", required=False)
    s.add_argument("--at", action="append", metavar="VALUE",
                   help="with --param2: where the curve crosses --param = VALUE (repeatable)")
    add_plot(s)
    s.set_defaults(func=analysis.cmd_continue)

    s = sub.add_parser("sweep", help="orbit diagram by forward iteration: attractors, periods, climb, "
                                     "Lyapunov exponents")
    add_orbit_options(s)
    add_param(s, "sweep")
    add_range(s, "A:B:STEP")
    s.add_argument("--ics", type=positive_int, default=20, help="initial conditions per value "
                   "(the --guess points first, the rest a Sobol sample of the section's search box)")
    add_leaps(s, 300)
    s.add_argument("--discard", type=int, default=200, help="transient leaps not recorded")
    s.add_argument("--lyapunov-leaps", type=int, default=100, help="leaps of Benettin's estimate on an attractor "
                   "of no detected period (a periodic one's exponents are exact, from its orbit's monodromy); "
                   "0: no exponents")
    add_plot(s)
    s.set_defaults(func=analysis.cmd_sweep)

    s = sub.add_parser("reproduce", help="recompute the thesis's bifurcation figures into a gallery (gallery.md + PNGs)")
    s.add_argument("--fast", action="store_true", help="smaller sweeps: minutes on 2 cores")
    s.add_argument("--out", default="docs", metavar="DIR", help="writes DIR/gallery.md and DIR/gallery/*.png")
    s.add_argument("--only", metavar="ENTRY,...", help="a partial gallery of these entries only (use with --out)")
    add_json(s)
    s.set_defaults(func=analysis.cmd_reproduce)

    # -- basins, transition graphs and plans (issue 9: planner.planning) --
    s = sub.add_parser("graph", help="basins and the transition graph over controller x terrain (Ch 6)")
    s.add_argument("model")
    add_graph_options(s, True)
    metastable.add_graph_options(s)
    s.add_argument("--out", metavar="FILE.json|FILE.graphml")
    add_plot(s, "DIR", help="basin mosaic and graph figures")
    s.set_defaults(func=planning.cmd_graph)

    s = sub.add_parser("plan", help="a plan on a transition graph, verified by simulation (Ch 6)")
    s.add_argument("model")
    s.add_argument("--graph", metavar="FILE.json", help="a graph written by climb graph --out")
    add_graph_options(s, False)
    metastable.add_graph_options(s)
    s.add_argument("--from", required=True, metavar="NAME=V,NAME=V")
    s.add_argument("--via", action="append", metavar="NAME=V,NAME=V")
    s.add_argument("--to", metavar="NAME=V,NAME=V")
    s.add_argument("--terrain-sequence", metavar="FILE.toml|PROFILE.csv")
    s.add_argument("--cost", default="switches", choices=("switches", "leaps", "time", "energy", "risk", "robust"))
    metastable.add_plan_options(s)
    s.add_argument("--search", default="dijkstra", choices=("dijkstra", "astar"))
    add_plot(s, help="the simulated run (graph figures beside it)")
    s.set_defaults(func=planning.cmd_plan)

    # -- pictures of the mechanism (issue 19: planner.figures.animation) --
    s = sub.add_parser("animate", help="animate the mechanism (GIF, MP4, HTML) and draw stroboscopic snapshots")
    s.add_argument("model", help="a model of generated/ (or of --generated DIR)")
    add_set(s)
    runs = s.add_mutually_exclusive_group()
    runs.add_argument("--leaps", type=positive_int, metavar="N", help="leaps of the gait to draw (default 4)")
    runs.add_argument("--plan", metavar="PLAN.json", help="a plan of climb plan ... --json, replayed leap by leap")
    s.add_argument("--fps", type=positive_float, default=25.0, help="frames per second (default 25)")
    s.add_argument("--duration", type=positive_float, metavar="S",
                   help="seconds of playback (default: real time, at least 3 s and at most 20 s)")
    s.add_argument("--out", metavar="FILE", help="the animation: .gif, .mp4 (needs ffmpeg) or .html")
    s.add_argument("--snapshots", metavar="FILE.png", help="stroboscopic frames side by side (.png, .pdf, .svg)")
    s.add_argument("--panels", type=positive_int, default=8, help="snapshot panels (default 8)")
    s.add_argument("--dpi", type=positive_int, default=100, help="resolution of the animation (default 100)")
    add_thesis_contact(s, help="a stance may begin with the normal force pulling (default: only when the "
                               "unilateral contact has no period-1 gait)")
    s.add_argument("--generated", metavar="DIR", help="where climb derive SPEC --out DIR wrote the model")
    add_json(s)
    s.set_defaults(func=animate.cmd_animate)
    # -- optimal design and control (issue 17: planner.optimize) --
    optimize.add_parser(sub)
    for name in ("params", "fixed-point", "simulate", "export-c", "continue", "sweep", "graph", "plan"):
        add_models(sub.choices[name])
    return ap
