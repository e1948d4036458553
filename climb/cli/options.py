"""Options that several commands share, each defined once, and the argparse value types."""
from __future__ import annotations

import argparse

SET_HELP = "SI value; angles also as 30deg"


# -- value types (argparse turns their ArgumentTypeError into a usage error) -----------------------
def positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


def nonnegative_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return v


def positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not (v > 0 and v != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


# -- shared options ------------------------------------------------------------------------------------
def add_json(p):
    p.add_argument("--json", action="store_true")


def add_set(p, help=SET_HELP):
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help=help)


def add_section(p, help=None):
    p.add_argument("--section", help=help)


def add_guess(p):
    p.add_argument("--guess", action="append", metavar="V1,V2,...", help="starting section state (repeatable)")


def add_thesis_contact(p, help="a stance may begin with the normal force pulling (the thesis's reading); "
                               "default: that is the outcome zero_length_stance"):
    p.add_argument("--thesis-contact", action="store_true", help=help)


def add_period(p):
    p.add_argument("--period", type=positive_int, default=1)


def add_leaps(p, default):
    p.add_argument("--leaps", type=positive_int, default=default)


def add_param(p, verb):
    p.add_argument("--param", required=True, help=f"parameter or nondimensional group to {verb}")


def add_range(p, metavar, name="--range", required=True):
    p.add_argument(name, required=required, metavar=metavar)


def add_plot(p, metavar="FILE.png", help=None):
    p.add_argument("--plot", metavar=metavar, help=help)


def add_tolerances(p, rtol_help, atol_help=None):
    p.add_argument("--rtol", type=positive_float, default=1e-8, help=rtol_help)
    p.add_argument("--atol", type=positive_float, default=1e-10, help=atol_help)


def add_workers(p):
    p.add_argument("--workers", type=positive_int,
                   help="local processes, one node a task (default: one process that batches every node "
                        "through the compiled engine, which uses both cores; the CPU count without it)")


def add_orbit_options(p):
    """The options of the commands that run a model from a section point."""
    p.add_argument("model")
    add_set(p)
    add_section(p)
    add_guess(p)
    add_thesis_contact(p)
    add_json(p)


def add_graph_options(p, required):
    """The options that build a transition graph (climb graph; climb plan without --graph)."""
    p.add_argument("--controller", required=required, metavar="NAME=V1,V2,...")
    p.add_argument("--terrain", required=required, metavar="NAME=V1,V2,...")
    add_set(p)
    add_section(p, help="Poincare section (default: the model's first)")
    p.add_argument("--chart", metavar="C1,C2", help="coordinates kept of a 3-D section (the clock is solved)")
    p.add_argument("--chart-ref", type=float, metavar="TAU", help="solve the clock nearest this value (default pi)")
    p.add_argument("--grid", metavar="NxM", help="cells per chart coordinate (default 30 each)")
    p.add_argument("--region", metavar="LO:HI,LO:HI", help="grid region per chart coordinate")
    p.add_argument("--maps", type=positive_int, default=10, help="section maps per cell")
    p.add_argument("--erosion", type=int, default=1, choices=range(0, 20), metavar="CELLS")
    p.add_argument("--check", choices=("cells", "simulation"), default="cells")
    p.add_argument("--passive", choices=("mapped", "direct"), default="mapped",
                   help="passive edge: the attractor mapped once in the new terrain (Fig 6.7, default) "
                        "or the attractor itself in the new basin")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler (default: local processes)")
    add_workers(p)
    p.add_argument("--cache", metavar="DIR", help="keep finished basins here; a rerun resumes")
    add_thesis_contact(p, help="a stance may begin with the normal force pulling (the thesis's reading)")
    add_json(p)


def add_models(p):
    p.add_argument("--models", action="append", metavar="DIR",
                   help="a folder of derived models (climb derive SPEC --out DIR; repeatable; also $CLIMB_MODELS)")
