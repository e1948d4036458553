"""Figures of optimal design and control (planner.optimize): Pareto fronts, an optimum's
multipliers and design, and a quantity's landscape over a two-parameter box with the optimum."""
from __future__ import annotations

from . import style  # noqa: F401  (shared rcParams, Agg backend)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _label(o):
    return f"{o['quantity'].replace('_', ' ')} [{o['unit']}]" if o["unit"] != "1" else o["quantity"].replace("_", " ")


def plot_pareto(d, path, title=None, fronts=None):
    """d: the JSON of `climb optimize --pareto` (or several, `fronts`: [(label, d)]): the second
    quantity against the first, each verified point marked, the design at every point annotated."""
    fronts = fronts or [(None, d)]
    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    for k, (label, f) in enumerate(fronts):
        a, b = (o["quantity"] for o in f["objectives"])
        pts = sorted(f["points"], key=lambda q: q[b])
        x = np.array([q[b] for q in pts])
        y = np.array([q[a] for q in pts])
        ax.plot(x, y, "-o", ms=4, color=f"C{k}", label=label)
        if len(fronts) == 1:
            for q in pts:
                ax.annotate(", ".join(f"{n}={v:.3g}" for n, v in q["optimum"].items()), (q[b], q[a]),
                            textcoords="offset points", xytext=(4, -9), fontsize=6, color="0.35")
    ax.set_xlabel(_label(d["objectives"][1]))
    ax.set_ylabel(_label(d["objectives"][0]))
    ax.set_title(title or f"{d['model']}: Pareto front ({d['objectives'][0]['sense']} "
                          f"{d['objectives'][0]['quantity']}, {d['objectives'][1]['sense']} {d['objectives'][1]['quantity']})")
    if any(lbl for lbl, _f in fronts):
        ax.legend()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_optimum(d, path):
    """d: the JSON of `climb optimize`: the exact multipliers on the complex plane with the unit
    circle (and the bound's circle), and the optimum's place in the box."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8.0, 3.6))
    t = np.linspace(0, 2 * np.pi, 400)
    ax1.plot(np.cos(t), np.sin(t), "k-", lw=0.8)
    for c in d["constraints"]:
        if c["quantity"] == "max_abs_multiplier":
            ax1.plot(c["bound"] * np.cos(t), c["bound"] * np.sin(t), "r--", lw=0.8, label=f"|mu| = {c['bound']:g}")
    mu = np.array(d["gait"]["multipliers"])
    ax1.plot(mu[:, 0], mu[:, 1], "o", color="C0", label="multipliers")
    ax1.set_aspect("equal")
    ax1.set_xlabel("Re")
    ax1.set_ylabel("Im")
    ax1.legend(fontsize=7)
    names = list(d["optimum"])
    frac = [(d["optimum"][n] - d["box"][n][0]) / (d["box"][n][1] - d["box"][n][0]) for n in names]
    ax2.barh(range(len(names)), frac, color="C1")
    ax2.set_yticks(range(len(names)), [f"{n} = {d['optimum'][n]:.4g}" for n in names])
    ax2.set_xlim(0, 1)
    ax2.set_xlabel("place in the box (0: LO, 1: HI)")
    ob = d["objectives"] if "objectives" in d else [d["objective"]]
    fig.suptitle(f"{d['model']}: {ob[0]['sense']} {ob[0]['quantity']} = {ob[0]['value']:.5g} {ob[0]['unit']}")
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_landscape(grid, path, optimum=None, title=None, bound=None):
    """grid: {"x": name, "y": name, "xs", "ys", "value" (rows y, columns x; NaN where no gait
    satisfies the bounds), "quantity", "unit"}; the optimum (x, y) marked."""
    fig, ax = plt.subplots(figsize=(6.0, 4.4))
    X, Y = np.meshgrid(grid["xs"], grid["ys"])
    V = np.asarray(grid["value"], dtype=float)
    cs = ax.pcolormesh(X, Y, np.ma.masked_invalid(V), shading="nearest", cmap="viridis")
    fig.colorbar(cs, ax=ax, label=f"{grid['quantity'].replace('_', ' ')} [{grid['unit']}]")
    if optimum is not None:
        ax.plot(*optimum, "r*", ms=14, label="NLP optimum")
        ax.legend(loc="lower right")
    ax.set_xlabel(grid["x"])
    ax.set_ylabel(grid["y"])
    ax.set_title(title or f"{grid['quantity']} of the best gait on the grid" + (f" ({bound})" if bound else ""))
    fig.savefig(path)
    plt.close(fig)
    return path
