"""Figures of the DTAR's Chapter 4 analysis: the two-parameter gait map (minimum eccentric
speed, climbing rate) and the jammed-climb simulation of Sec 4.4."""

from __future__ import annotations

from typing import Optional

import numpy as np

import math

from climb.modelgen.dtar import MEASURED_V_SEC_4_4_1, PARAMETERS, theta_m

from ..dtar.maps import parameter_map

_AXIS_SCALE = {"m": (1e3, "mm"), "kg": (1e3, "g")}


def _axis(name):
    unit = PARAMETERS[name][0]
    s, u = _AXIS_SCALE.get(unit, (1.0, unit))
    sym = {"d_wall": "$d_\\mathrm{wall}$", "l_e": "$l_e$", "mu": "$\\mu$",
           "omega": "$\\omega$", "alpha": "$\\alpha$"}.get(name, f"${name}$")
    return s, f"{sym} [{u}]"


def plot_map(result: Optional[dict] = None, path: str = "dtar_map.png",
             params: Optional[dict] = None, xname: str = "d_wall", yname: str = "h",
             xrange=None, yrange=None, n: int = 41,
             dpi: int = 200) -> str:
    """Write a two-panel PNG (minimum omega, climbing rate) of a parameter map.

    Pass a :func:`parameter_map` result, or the arguments to compute one.  The
    region where the gait holds at the given omega is hatched; the region where
    the geometry excludes the gait (wedged / theta_m undefined / no clearance) is
    grey; the Table 4.1 point is marked.  Returns ``path``.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if result is None:
        result = parameter_map(params, xname, yname, xrange, yrange, n)
    xname, yname = result["xname"], result["yname"]
    sx, xl = _axis(xname)
    sy, yl = _axis(yname)
    X, Y = np.meshgrid(result["x"] * sx, result["y"] * sy)
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.3), constrained_layout=True)
    panels = [("omega_min", "minimum $\\omega$ [rad/s]  (max of Eq. 4.7, LP jamming)",
               "viridis", 1.0),
              ("climb_rate", "climbing rate $V$ (Eq. 4.13) [m/s]", "magma", 1.0)]
    base = result["params"]
    for ax, (key, title, cmap, s) in zip(axes, panels):
        Z = np.ma.masked_invalid(result[key] * s)
        ax.set_facecolor("0.82")
        if Z.count() > 1:
            cs = ax.pcolormesh(X, Y, Z, cmap=cmap, shading="auto")
            cb = fig.colorbar(cs, ax=ax)
            cb.set_label(title)
        holds = result["gait_holds"].astype(float)
        if holds.any() and not holds.all():
            ax.contourf(X, Y, holds, levels=[0.5, 1.5], colors="none",
                        hatches=["//"])
            ax.contour(X, Y, holds, levels=[0.5], colors="w", linewidths=1.2)
        elif holds.all():
            ax.contourf(X, Y, holds, levels=[0.5, 1.5], colors="none", hatches=["//"])
        bx, by = base.get(xname), base.get(yname)
        if bx is not None and by is not None:
            ax.plot([bx * sx], [by * sy], marker="*", ms=13, mfc="c", mec="k")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(title.split("  ")[0], fontsize=10)
    fig.suptitle(f"DTAR gait map: hatched = gait holds at $\\omega$ = "
                 f"{result['omega']:g} rad/s; grey = geometry excludes the Fig. 4.2 "
                 f"gait (wedged / no $\\theta_m$); star = Table 4.1", fontsize=9.5)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_simulation(results, path: str = "dtar_simulation.png", dpi: int = 200,
                    v_eq413: Optional[float] = None) -> str:
    """Fig.-4.5-like figure: y(t) of the placements, tilt angle traces, and body
    snapshots in the tube.  ``results``: dict placement -> simulate() result
    (e.g. from :func:`simulate_placements`) or a list of results."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    if not isinstance(results, dict):
        results = {f"z_ecc={r['z_ecc'] * 1e3:.1f} mm": r for r in results}
    labels = {"below": "below bottom O-ring", "between": "between O-rings",
              "above": "above top O-ring"}
    colors = ["tab:red", "tab:orange", "tab:green", "tab:blue", "tab:purple"]
    fig = plt.figure(figsize=(11, 6.2), constrained_layout=True)
    gs = fig.add_gridspec(2, 4, width_ratios=[2.2, 1, 1, 1])
    ax_y = fig.add_subplot(gs[0, 0])
    ax_a = fig.add_subplot(gs[1, 0], sharex=ax_y)
    for j, (name, r) in enumerate(results.items()):
        col = colors[j % len(colors)]
        lab = f"{labels.get(name, name)}: {r['climb_rate']:+.3f} m/s"
        ax_y.plot(r["t"] * 1e3, r["y"] * 1e3, color=col, lw=1.4, label=lab)
        ax_a.plot(r["t"] * 1e3, np.degrees(r["angle"]), color=col, lw=0.8)
    first = next(iter(results.values()))
    if v_eq413 is None:
        from climb.modelgen.dtar import climb_rate
        v_eq413 = climb_rate(first["params"])
    t0 = first["t_transient"]
    tt = np.array([t0, first["t"][-1]])
    if v_eq413 is not None:
        y0 = np.interp(t0, first["t"], results.get("above", first)["y"])
        ax_y.plot(tt * 1e3, (y0 + v_eq413 * (tt - t0)) * 1e3, "k--", lw=1,
                  label=f"Eq. 4.13: {v_eq413:.3f} m/s")
    y0 = np.interp(t0, first["t"], results.get("above", first)["y"])
    ax_y.plot(tt * 1e3, (y0 + MEASURED_V_SEC_4_4_1 * (tt - t0)) * 1e3, "k:", lw=1,
              label=f"measured (Sec. 4.4.1): {MEASURED_V_SEC_4_4_1} m/s")
    ax_y.axhline(0.0, color="g", lw=0.8)
    ax_y.axvline(t0 * 1e3, color="0.6", lw=0.6, ls="-.")
    ax_y.set_ylabel("centre height $y$ [mm]")
    ax_y.legend(fontsize=7.5, loc="best")
    ax_y.set_title("vertical position (green: start height)", fontsize=9)
    tm = theta_m(first["params"])
    if tm is not None:
        for sgn in (1, -1):
            ax_a.axhline(sgn * math.degrees(tm), color="k", lw=0.6, ls="--")
    ax_a.set_ylabel("tilt [deg]  (dashed: $\\pm\\theta_m$)")
    ax_a.set_xlabel("time [ms]")
    # snapshots
    p = first["params"]
    d, w, h = p["d_wall"], p["w"], p["h"]
    span = max(r["y"].max() - r["y"].min() for r in results.values()) + 2 * h
    for j, (name, r) in enumerate(list(results.items())[:3]):
        ax = fig.add_subplot(gs[:, 1 + j])
        col = colors[j % len(colors)]
        n = len(r["t"])
        idx = np.linspace(0, n - 1, 7).astype(int)
        ymin, ymax = r["y"].min(), r["y"].max()
        for a, i in enumerate(idx):
            c, s = math.cos(r["angle"][i]), math.sin(r["angle"][i])
            pts = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
            P = [((r["x"][i] + c * bx - s * by) * 1e3, (r["y"][i] + s * bx + c * by) * 1e3)
                 for bx, by in pts]
            ax.add_patch(Polygon(P, closed=True, fc=col, ec="k",
                                 alpha=0.15 + 0.8 * a / (len(idx) - 1), lw=0.6))
            ze = r["z_ecc"]
            ax.plot((r["x"][i] - s * ze) * 1e3, (r["y"][i] + c * ze) * 1e3, "k.", ms=3)
        ax.axvline(-d / 2 * 1e3, color="k", lw=2)
        ax.axvline(d / 2 * 1e3, color="k", lw=2)
        ax.axhline(0.0, color="g", lw=0.8)
        ax.set_xlim(-d / 2 * 1e3 - 1.5, d / 2 * 1e3 + 1.5)
        mid = 0.5 * (ymin + ymax)
        ax.set_ylim((mid - span / 2) * 1e3, (mid + span / 2) * 1e3)
        ax.set_aspect("equal")
        ax.set_title(labels.get(name, name).replace(" O-", "\nO-"), fontsize=8.5)
        ax.set_xlabel("x [mm]")
        if j == 0:
            ax.set_ylabel("y [mm]")
    fig.suptitle("DTAR planar contact simulation (velocity-level Coulomb LCP, PGS); right: "
                 f"7 snapshots over 0-{first['t'][-1] * 1e3:.0f} ms, darker = later, "
                 "dot = eccentric mass", fontsize=9.5)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
