"""Figures of the nonlinear analysis: branches with their bifurcations, orbit diagrams,
Lyapunov exponents and spectra (matplotlib, Agg)."""
from __future__ import annotations

from . import style  # noqa: F401  (shared rcParams, Agg backend)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

MARKERS = {"period_doubling": ("o", "tab:red"), "fold": ("s", "tab:blue"),
           "neimark_sacker": ("D", "tab:green"), "border_collision": ("x", "k")}


def _runs(values, flags):
    """Split a polyline where a flag changes (stable solid, unstable dashed)."""
    out, start = [], 0
    for i in range(1, len(values) + 1):
        if i == len(values) or flags[i] != flags[start]:
            out.append((slice(start, min(i + 1, len(values))), flags[start]))
            start = i
    return out


def plot_branches(d, path, coordinate=0, title=None):
    """d: the JSON form of `climb continue`. Top: a section coordinate of each branch;
    bottom: max |multiplier|; stable solid, unstable dashed; bifurcations marked."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
    names = d.get("state_names") or []
    colours, labelled = {}, set()
    for b in d["branches"]:
        pts = b["points"]
        if not pts:
            continue
        v = np.array([q["value"] for q in pts])
        c = np.array([q["section_point"][coordinate] for q in pts])
        m = np.array([q["max_abs_multiplier"] for q in pts])
        st = [q["stable"] for q in pts]
        col = colours.setdefault(b["period"], f"C{len(colours)}")
        label = None if b["period"] in labelled else f"period {b['period']}"
        labelled.add(b["period"])
        for sl, stable in _runs(v, st):
            ax1.plot(v[sl], c[sl], "-" if stable else "--", color=col, lw=1.4, label=label)
            ax2.plot(v[sl], m[sl], "-" if stable else "--", color=col, lw=1.4)
            label = None
    for bf in d["bifurcations"]:
        mk, col = MARKERS[bf["type"]]
        ax2.plot([bf["value"]], [1.0], mk, color=col, mfc="none", ms=7,
                 label=f"{bf['type'].replace('_', ' ')} ({bf['value']:.4f})")
    ax2.axhline(1.0, color="0.5", lw=0.8)
    ax1.set_ylabel(names[coordinate] if names else f"section coordinate {coordinate}")
    ax2.set_ylabel("max |multiplier|")
    ax2.set_xlabel(d["parameter"])
    h, lab = ax1.get_legend_handles_labels()
    ax1.legend(h, lab, fontsize=7, loc="best")
    if d["bifurcations"]:
        ax2.legend(fontsize=7, loc="best")
    ax1.set_title(title or f"{d['model']}: branches in {d['parameter']} (solid stable, dashed unstable)")
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_sweep(d, path, coordinate=0, title=None):
    """d: the JSON form of `climb sweep`. Top: the orbit diagram (recorded section points of
    every attractor, coloured by period); bottom: largest Lyapunov exponent per leap, filled where
    it is exact (a periodic attractor), open where it is Benettin's estimate."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True,
                                   gridspec_kw={"height_ratios": [2, 1]})
    names = d.get("state_names") or []
    seen, methods = set(), set()
    for q in d["points"]:
        for a in q["attractors"]:
            per = a["period"]
            key = per if per is not None and per <= 8 else "none"
            col = {1: "C0", 2: "C3", 4: "C2", 8: "C4"}.get(key, "0.3")
            lab = None
            if key not in seen:
                seen.add(key)
                lab = f"period {per}" if key != "none" else "no period <= 32"
            ys = [pt[coordinate] for pt in a["points"]]
            ax1.plot([q["value"]] * len(ys), ys, ".", ms=1.5 if key == "none" else 3, color=col, label=lab)
            if a["lyapunov"] is not None:
                # filled: exact (the periodic orbit's monodromy); open: Benettin's estimate
                exact = (a.get("lyapunov_method") or "").startswith("exact")
                ax2.plot([q["value"]], [a["lyapunov"]], "o", ms=3, color=col, mfc=col if exact else "none",
                         label=None if ("exact" if exact else "benettin") in methods else
                         ("exact (monodromy of the periodic orbit)" if exact else "Benettin estimate"))
                methods.add("exact" if exact else "benettin")
    ax2.axhline(0.0, color="0.5", lw=0.8)
    if methods:
        ax2.legend(fontsize=6, loc="best")
    ax1.set_ylabel(names[coordinate] if names else f"section coordinate {coordinate}")
    ax2.set_ylabel("largest Lyapunov\nexponent [1/leap]")
    ax2.set_xlabel(d["parameter"])
    if seen:
        ax1.legend(fontsize=7, loc="best", markerscale=3)
    ax1.set_title(title or f"{d['model']}: orbit diagram in {d['parameter']} (forward iteration)")
    fig.savefig(path)
    plt.close(fig)
    return path
