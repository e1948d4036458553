"""Figures of Chapter 6: the basin mosaic (Fig 6.8, 6.11), the transition graph on the
(controller, terrain) grid (Fig 6.9, 6.12, 6.15) and a planned run simulated (Fig 6.10, 6.13, 6.16)."""
from __future__ import annotations

import os

from . import style  # noqa: F401  (shared rcParams, Agg backend)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import FancyArrowPatch, Patch  # noqa: E402

from ..planning.graph import fmt  # noqa: E402

BASIN_COLORS = ListedColormap(["#ffffff", "#c6dbef", "#2171b5"])   # sink, basin, eroded basin


def _unit(model, name):
    for pd in model.desc["parameters"]:
        if pd["name"] == name:
            return pd["unit"]
    return ""


def _val(tg, name, v):
    """A parameter value as printed on figures: angles also in degrees."""
    return f"{fmt(v)} ({np.degrees(v):.4g}°)" if _unit(tg.model, name) == "rad" else fmt(v)


def plot_basins(tg, path, nodes=None):
    """One panel per node (rows: terrain, columns: controller): basin, eroded basin, attractor."""
    ctrl, terr = tg.controllers, tg.terrains
    fig, axes = plt.subplots(len(terr), len(ctrl), figsize=(1.9 * len(ctrl) + 0.6, 1.7 * len(terr) + 0.6),
                             squeeze=False, sharex=True, sharey=True)
    g = tg.grid
    by = {(n.controller, n.terrain): n for n in tg.nodes}
    for i, t in enumerate(reversed(terr)):
        for j, c in enumerate(ctrl):
            ax = axes[i, j]
            n = by[(c, t)]
            img = n.basin(eroded=False).astype(int) + n.basin().astype(int)
            a = n.attractor
            if g.ndim == 3:
                # a 3-D chart (the friction section): the layer of the third coordinate holding the
                # attractor's first point (the middle layer without a gait)
                layer = g.shape[2] // 2
                if a is not None:
                    layer = int(np.clip((a["chart_points"][0][2] - g.lo[2]) // g.cell[2], 0, g.shape[2] - 1))
                img = img[:, :, layer]
                z = g.lo[2] + (layer + 0.5) * g.cell[2]
                ax.text(0.02, 0.97, f"{tg.chart.keep[2]} = {z:.3g}", transform=ax.transAxes, ha="left", va="top",
                        fontsize=6, color="0.25")
            if g.ndim >= 2:
                ax.imshow(img.T, origin="lower", extent=[g.lo[0], g.hi[0], g.lo[1], g.hi[1]], aspect="auto",
                          cmap=BASIN_COLORS, vmin=0, vmax=2, interpolation="nearest")
            else:
                ax.imshow(img[None, :], origin="lower", extent=[g.lo[0], g.hi[0], 0, 1], aspect="auto",
                          cmap=BASIN_COLORS, vmin=0, vmax=2, interpolation="nearest")
                ax.set_yticks([])
            if a is not None:
                cp = np.asarray(a["chart_points"])
                ys = cp[:, 1] if g.ndim >= 2 else np.full(len(cp), 0.5)
                ax.plot(cp[:, 0], ys, "o", color="#d62728", ms=4, mec="k", mew=0.5)
            else:
                ax.text(0.5, 0.5, "no gait", transform=ax.transAxes, ha="center", va="center", fontsize=7,
                        color="0.4")
            ax.grid(False)
            if i == 0:
                ax.set_title(f"{tg.controller} = {_val(tg, tg.controller, c)}", fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{tg.terrain} = {_val(tg, tg.terrain, t)}\n" + (tg.chart.keep[1] if g.ndim >= 2 else ""), fontsize=8)
            if i == len(terr) - 1:
                ax.set_xlabel(tg.chart.keep[0], fontsize=8)
    handles = [Patch(color=BASIN_COLORS(1), label="basin"), Patch(color=BASIN_COLORS(2), label=f"eroded (r = {tg.erosion})"),
               Line2D([], [], marker="o", ls="", color="#d62728", mec="k", label="attractor")]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(f"{tg.model.desc['title']}: basins on section {tg.chart.section.name} "
                 f"({'x'.join(map(str, g.shape))} cells, {tg.maps} maps a cell"
                 + (f";\nin the layer of {tg.chart.keep[2]} through each attractor" if g.ndim == 3 else "") + ")", fontsize=9)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_graph(tg, path, plan_path=None):
    """Nodes on the (controller, terrain) grid; controlled edges solid, passive dashed; a plan in red."""
    ctrl, terr = tg.controllers, tg.terrains
    pos = {n.id: (ctrl.index(n.controller), terr.index(n.terrain)) for n in tg.nodes}
    fig, ax = plt.subplots(figsize=(1.3 * len(ctrl) + 1.8, 1.1 * len(terr) + 1.4))
    on_plan = set(zip(plan_path, plan_path[1:])) if plan_path else set()
    for u, v, e in tg.G.edges(data=True):
        if (u, v) in on_plan:
            continue
        _arrow(ax, pos[u], pos[v], e["kind"], "#7f7f7f", 0.8)
    for u, v in on_plan:
        _arrow(ax, pos[u], pos[v], tg.G.edges[u, v]["kind"], "#d62728", 2.0)
    for n in tg.nodes:
        x, y = pos[n.id]
        ok = n.attractor is not None
        ax.plot(x, y, "o", ms=11, mfc="#2171b5" if ok else "white", mec="k", zorder=3)
        if ok and n.attractor["climb_per_leap"] < -1e-6:      # (a runner on level ground: 0)
            ax.plot(x, y, "v", ms=5, color="white", zorder=4)
    if plan_path:
        for k, nid in enumerate(plan_path):
            x, y = pos[nid]
            ax.annotate("start" if k == 0 else "goal" if k == len(plan_path) - 1 else "",
                        (x, y), xytext=(8, 8), textcoords="offset points", fontsize=7, color="#d62728")
    ax.set_xticks(range(len(ctrl)), [_val(tg, tg.controller, c).replace(" (", "\n(") for c in ctrl])
    ax.set_yticks(range(len(terr)), [_val(tg, tg.terrain, t) for t in terr])
    cu, tu = _unit(tg.model, tg.controller), _unit(tg.model, tg.terrain)
    ax.set_xlabel(f"controller {tg.controller}" + (f" [{cu}]" if cu else ""))
    ax.set_ylabel(f"terrain {tg.terrain}" + (f" [{tu}]" if tu else ""))
    ax.set_xlim(-0.6, len(ctrl) - 0.4)
    ax.set_ylim(-0.6, len(terr) - 0.4)
    ax.grid(False)
    handles = [Line2D([], [], color="0.5", label="controlled"), Line2D([], [], color="0.5", ls="--", label="passive"),
               Line2D([], [], marker="o", ls="", mfc="#2171b5", mec="k", label="gait"),
               Line2D([], [], marker="o", ls="", mfc="white", mec="k", label="no gait"),
               Line2D([], [], marker="v", ls="", mfc="#2171b5", mec="#2171b5", color="#2171b5", label="descends")]
    if plan_path:
        handles.append(Line2D([], [], color="#d62728", lw=2, label="plan"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    ax.set_title(f"{tg.model.desc['title']}: transition graph ({tg.G.number_of_edges()} edges)", fontsize=9)
    fig.savefig(path)
    plt.close(fig)
    return path


def _arrow(ax, a, b, kind, color, lw):
    rad = 0.25 if kind == "controlled" else 0.2
    ax.add_patch(FancyArrowPatch(a, b, connectionstyle=f"arc3,rad={rad}", arrowstyle="-|>", mutation_scale=8,
                                 color=color, lw=lw, ls="-" if kind == "controlled" else "--",
                                 shrinkA=7, shrinkB=7, zorder=2))


def plot_run(tg, plan, path, seq=None):
    """The verified run: progress against leaps, terrain segments shaded, switches marked."""
    log = plan.run.get("log", [])
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    coord = seq.coordinate if seq is not None else "y"
    start = seq.start if seq is not None else 0.0
    if seq is not None:
        shades = ["#f0f0f0", "#d9d9d9"]
        for k, s in enumerate(seq.segments):
            ax.axhspan(s.start, s.end, color=shades[k % 2], zorder=0)
            ax.text(1.0, 0.5 * (s.start + s.end), f" {seq.parameter} = {fmt(s.value)}", va="center", ha="left",
                    fontsize=7, transform=ax.get_yaxis_transform())
    if log:
        leaps = np.array([0] + [r["leap"] for r in log])
        hs = np.array([start] + [r["height"] if seq is not None else r["height"] for r in log])
        nodes = [plan.path[0]] + [r["node"] for r in log]
        ids = list(dict.fromkeys(nodes))
        cmap = plt.get_cmap("tab10")
        for k in range(1, len(leaps)):
            ax.plot(leaps[k - 1:k + 1], hs[k - 1:k + 1], "-", color=cmap(ids.index(nodes[k]) % 10), lw=1.6)
        for nid in ids:
            ax.plot([], [], "-", color=cmap(ids.index(nid) % 10), label=nid)
        for k in range(1, len(nodes)):
            if nodes[k] != nodes[k - 1]:
                ax.axvline(leaps[k - 1], color="0.3", lw=0.6, ls=":")
    ax.set_xlabel("leap")
    ax.set_ylabel(f"{'height' if coord == 'y' else 'distance'} {coord} [m]")
    ax.legend(fontsize=7, loc="upper left", frameon=False)
    status = "verified" if plan.verified else "FAILED"
    ax.set_title(f"{tg.model.desc['title']}: planned run simulated ({status}, "
                 f"{plan.simulation.get('leaps', 0)} leaps)", fontsize=9)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_graph_figures(tg, folder, plan_path=None):
    """The basin mosaic and the graph (a plan's path marked) as FOLDER/<model>_basins.png and
    FOLDER/<model>_graph.png; returns the two paths."""
    os.makedirs(folder, exist_ok=True)
    return [plot_basins(tg, os.path.join(folder, f"{tg.model.name}_basins.png")),
            plot_graph(tg, os.path.join(folder, f"{tg.model.name}_graph.png"), plan_path)]
