"""Figures of trajectories and orbits (matplotlib, Agg)."""
from __future__ import annotations

from . import style  # noqa: F401  (shared rcParams, Agg backend)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _base_series(model, traj):
    """Time and base coordinates of every sample, unfolded: the mirror flip is undone so
    that x shows the real side-to-side motion between the walls. Segments are separated
    by NaN rows so that lines break at the resets."""
    names = [c["name"] for c in model.desc["coordinates"]]
    ix = names.index("x") if "x" in names else None
    nb = 2 * len(names)
    ts, bs, phases = [], [], []
    sign = 1.0
    flips = {g for g, r in model.desc["resets"].items() if r.get("flip")}
    for k, seg in enumerate(traj.segments):
        f = model.f(f"{seg.phase}_base")
        for t, x in zip(seg.t, seg.x):
            b = np.array(f(x, seg.p)).ravel()
            if ix is not None:
                b[ix] *= sign
                b[ix + len(names)] *= sign
            ts.append(t)
            bs.append(b)
            phases.append(seg.phase)
        ts.append(np.nan)
        bs.append(np.full(nb, np.nan))
        phases.append(None)
        if k < len(traj.events) and traj.events[k].guard in flips:
            sign = -sign
    return np.array(ts), np.array(bs), phases


def plot_trajectory(model, traj, path, section=None, title=None):
    """Configuration variables against time with section crossings (Fig 3.25-3.27), and
    the phase portrait of the first non-height coordinate (Fig 3.3, 3.6)."""
    names = [c["name"] for c in model.desc["coordinates"]]
    t, base, _ph = _base_series(model, traj)
    # coordinates of the phases themselves (theta for the DSAC, zeta/psi for the SLIP models)
    own = {}
    for seg in traj.segments:
        st = model.desc["phases"][seg.phase]["state"]
        for j, nm in enumerate(st):
            own.setdefault(nm, ([], []))
            own[nm][0].extend(list(seg.t) + [np.nan])
            own[nm][1].extend(list(seg.x[:, j]) + [np.nan])
    extra = [n for n in ("zeta", "psi") if n in own]
    rows = len(names) + len(extra) + (1 if "phi" in model.desc.get("prescribed", {}) else 0)
    fig = plt.figure(figsize=(10, 1.9 * rows))
    gs = fig.add_gridspec(rows, 2, width_ratios=[2.2, 1])
    ev_t = [e.t for e in traj.events if section is None or model.family(e.guard) == section]
    r = 0
    axes = []
    for i, nm in enumerate(names):
        ax = fig.add_subplot(gs[r, 0], sharex=axes[0] if axes else None)
        ax.plot(t, base[:, i], lw=1)
        unit = model.desc["coordinates"][i]["unit"]
        ax.set_ylabel(f"{nm} [{unit}]" + (" (unfolded)" if nm == "x" else ""))
        axes.append(ax)
        r += 1
    for nm in extra:
        ax = fig.add_subplot(gs[r, 0], sharex=axes[0])
        tt, vv = own[nm]
        ax.plot(tt, vv, lw=1)
        if nm in ("theta", "psi"):
            cross = [e for e in traj.events if (section is None or model.family(e.guard) == section) and e.x_plus is not None
                     and nm in model.desc["phases"][e.next_phase]["state"]]
            ax.plot([e.t for e in cross],
                    [e.x_plus[model.desc["phases"][e.next_phase]["state"].index(nm)] for e in cross],
                    "rx", ms=6, label="Poincaré section (after flip)")
            ax.legend(loc="upper right", fontsize=7)
        ax.set_ylabel(f"{nm}" + (" [rad]" if nm in ("theta", "psi") else " [m]"))
        axes.append(ax)
        r += 1
    if "phi" in model.desc.get("prescribed", {}):
        ax = fig.add_subplot(gs[r, 0], sharex=axes[0])
        p = traj.segments[0].p
        A = p[model.param_index("A")]
        tau = own.get("tau")
        if tau:
            ax.plot(tau[0], A * np.sin(np.array(tau[1])), lw=1)
        ax.set_ylabel("phi [rad] (flipped frame)")
        axes.append(ax)
        r += 1
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        for te in ev_t:
            ax.axvline(te, color="0.8", lw=0.5, zorder=0)
    axp = fig.add_subplot(gs[:, 1])
    if "theta" in own and "theta_dot" in own:
        axp.plot(own["theta"][1], own["theta_dot"][1], lw=0.8)
        cross = [e for e in traj.events if (section is None or model.family(e.guard) == section) and e.x_plus is not None
                 and "theta" in model.desc["phases"][e.next_phase]["state"]]
        st = model.desc["phases"]
        axp.plot([e.x_plus[st[e.next_phase]["state"].index("theta")] for e in cross],
                 [e.x_plus[st[e.next_phase]["state"].index("theta_dot")] for e in cross], "rx", ms=6,
                 label="Poincaré section")
        axp.legend(loc="best", fontsize=7)
        axp.set_xlabel("theta [rad]")
        axp.set_ylabel("theta_dot [rad/s]")
        axp.set_title("phase portrait (with flip)")
    else:
        axp.plot(base[:, 0], base[:, 1], lw=1)
        axp.set_xlabel("x [m] (unfolded)")
        axp.set_ylabel("y [m]")
        axp.set_aspect("equal", adjustable="datalim")
        axp.set_title("path of the body")
    fig.suptitle(title or f"{model.desc['title']}: {len(ev_t)} section crossings, outcome {traj.outcome}")
    fig.savefig(path)
    plt.close(fig)
    return path
