"""The gallery's ParkourBot entries (Chapter 5): the Fig 5.6 multipliers under both damping readings, energy and continuation in zeta0_hat and psi0, and the height controller."""
from __future__ import annotations
import numpy as np
from ...sim.model import load_model
from .common import DEG, _continue, _fmt_bifs


PK_GUESS = [-0.4555, -0.1347]


PK_PRINTED = {"c_t": 0.0, "c_zeta_hat": 0.4770, "c_psi_hat": 0.2276}   # torque reading, Table 5.1's values as the groups


def _pk_fig56(m, p):
    from ...sim.shooting import find_fixed_point
    a = find_fixed_point(m, "touchdown", p, guesses=[PK_GUESS]).max_abs_multiplier
    c2 = [{"zeta0_hat": 0.87}, {"zeta0_hat": 0.90}]
    b = find_fixed_point(m, "touchdown", p, period=2, controls=c2, guesses=[PK_GUESS]).max_abs_multiplier
    c4 = [{"zeta0_hat": 0.90, "psi0": 30 * DEG}, {"zeta0_hat": 0.95, "psi0": 35 * DEG}]
    c = find_fixed_point(m, "touchdown", p, period=4, controls=c4, guesses=[PK_GUESS]).max_abs_multiplier
    return np.array([a, b, c])


PK_THESIS = np.array([0.9007, 0.8652, 0.5746])


# least-squares fit of (c_zeta_hat, c_t_hat) in the drag reading to the three printed multipliers
# (recomputed in the full mode; the fast mode evaluates the model at these values)
PK_DRAG_FIT = (0.4674, 0.4776)


def parkourbot_fig56(out, fast, log):
    """Fig 5.6 (a)-(c): the ParkourBot's gaits and their multipliers under the damping readings."""
    m = load_model("parkourbot")
    rows = []
    rows.append(("torque damper, Table 5.1's printed values as the groups (c_zeta_hat 0.4770, c_psi_hat 0.2276)",
                 _pk_fig56(m, m.with_params(PK_PRINTED))))
    rows.append(("drag on the body's velocity (Eq 5.3 as printed), c_zeta_hat = c_t_hat = 0.4770 "
                 "(c/sqrt(g/l0) with c_zeta = c_psi = 1, as Table 5.1 computes c_zeta_hat)",
                 _pk_fig56(m, m.with_params({"c_psi": 0.0, "c_zeta_hat": 0.4770, "c_t_hat": 0.4770}))))
    fit = PK_DRAG_FIT
    if not fast:
        from scipy.optimize import least_squares

        def resid(x):
            return _pk_fig56(m, m.with_params({"c_psi": 0.0, "c_zeta_hat": x[0], "c_t_hat": x[1]})) - PK_THESIS
        fit = tuple(least_squares(resid, PK_DRAG_FIT, diff_step=1e-3, max_nfev=30).x)
    rows.append((f"drag reading, coefficients fitted to the three printed values (c_zeta_hat {fit[0]:.4f}, "
                 f"c_t_hat {fit[1]:.4f})",
                 _pk_fig56(m, m.with_params({"c_psi": 0.0, "c_zeta_hat": fit[0], "c_t_hat": fit[1]}))))
    errs = [float(np.max(np.abs(v - PK_THESIS) / PK_THESIS)) for _l, v in rows]
    here = " ".join(f"{lab}: {v[0]:.4f}, {v[1]:.4f}, {v[2]:.4f} (worst {e * 100:.2f} %)."
                    for (lab, v), e in zip(rows, errs))
    return {"id": "parkourbot-fig56", "title": "ParkourBot: Fig 5.6 (a)-(c) and the damping readings (item 7)",
            "figure": None,
            "thesis": "max |multiplier| 0.9007 (a: period 1, psi0 = 30 deg, zeta0_hat = 0.93), 0.8652 (b: period 2, "
                      "zeta0_hat 0.87 / 0.90), 0.5746 (c: period 4, psi0 30 / 35 deg, zeta0_hat 0.90 / 0.95).",
            "here": here + " The spec's default is the drag reading with the printed coefficient (c_psi = 0, "
                           "c_zeta = c_t = 1.54 N s/m: c_zeta_hat = c_t_hat = 0.4770); the torque-damper reading "
                           "with Table 5.1's physical values is `--set c_t=0 --set c_zeta=1 --set c_psi=1`.",
            "verdict": (f"reproduced under the drag reading: within {errs[1] * 100:.1f} % with the printed "
                        f"coefficient, to 3 digits ({errs[2] * 100:.2f} %) with two fitted coefficients for three "
                        f"numbers; the torque-damper reading is {errs[0] * 100:.0f} % off"),
            "data": {"errors": errs}}


def parkourbot_energy(out, fast, log):
    """Fig 5.7: the energy input (zeta0_hat) sweep with multipliers and climb per leap."""
    m = load_model("parkourbot")
    # the drag reading with the printed coefficient (the reading that reproduces Fig 5.6)
    p = m.with_params({"c_psi": 0.0, "c_zeta_hat": 0.4770, "c_t_hat": 0.4770})
    pb, branches, bifs, d = _continue(m, "touchdown", p, "zeta0_hat", 0.85, 0.99, [PK_GUESS], switch=False)
    import matplotlib.pyplot as plt
    pts = d["branches"][0]["points"]
    v = np.array([q["value"] for q in pts])
    mu = np.array([q["max_abs_multiplier"] for q in pts])
    climb = np.array([q.get("climb_per_leap") or np.nan for q in pts])
    # the leg-angle sweep at zeta0_hat = 0.93 (Fig 5.7's companion)
    _pb, _br, bifs_psi, d_psi = _continue(m, "touchdown", p, "psi0", 20 * DEG, 45 * DEG, [PK_GUESS], switch=False)
    pp = d_psi["branches"][0]["points"]
    psi_v = np.array([q["value"] for q in pp]) / DEG
    psi_mu = np.array([q["max_abs_multiplier"] for q in pp])
    psi_climb = np.array([q.get("climb_per_leap") or np.nan for q in pp])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(5.6, 4.8), sharex=True)
    a1.plot(v, mu, "-", color="C0")
    a1.axhline(1.0, color="0.5", lw=0.8)
    a1.set_ylabel("max |multiplier|")
    a2.plot(v, climb * 100, "-", color="C2")
    a2.axhline(0.0, color="0.5", lw=0.8)
    a2.set_ylabel("climb per leap [cm]")
    a2.set_xlabel("zeta0_hat (leg length at touch-down; smaller = more energy)")
    zero = None
    sgn = np.sign(climb)
    for i in range(len(v) - 1):
        if np.isfinite(climb[i]) and np.isfinite(climb[i + 1]) and sgn[i] != sgn[i + 1]:
            zero = v[i] - climb[i] * (v[i + 1] - v[i]) / (climb[i + 1] - climb[i])
            a1.axvline(zero, color="tab:green", lw=1)
            a2.axvline(zero, color="tab:green", lw=1)
    for b in bifs:
        a1.plot([b.value], [1.0], "D", color="tab:green", mfc="none")
    a1.set_title("ParkourBot: period-1 gaits against the energy input (Fig 5.7)")
    path = out / "parkourbot_energy.png"
    fig.savefig(path)
    plt.close(fig)
    fig2, (b1, b2) = plt.subplots(2, 1, figsize=(5.6, 4.8), sharex=True)
    b1.plot(psi_v, psi_mu, "-", color="C0")
    b1.axhline(1.0, color="0.5", lw=0.8)
    b1.set_ylabel("max |multiplier|")
    b2.plot(psi_v, psi_climb * 100, "-", color="C2")
    b2.axhline(0.0, color="0.5", lw=0.8)
    b2.set_ylabel("climb per leap [cm]")
    b2.set_xlabel("psi0 [deg] (zeta0_hat = 0.93)")
    b1.set_title("ParkourBot: period-1 gaits against the leg angle at touch-down")
    path2 = out / "parkourbot_leg_angle.png"
    fig2.savefig(path2)
    plt.close(fig2)
    here_psi = (f" Leg angle psi0 over [{psi_v.min():.1f}, {psi_v.max():.1f}] deg at zeta0_hat = 0.93: max |multiplier| "
                f"{psi_mu.min():.3f} to {psi_mu.max():.3f}, climb per leap {np.nanmin(psi_climb) * 100:.2f} to "
                f"{np.nanmax(psi_climb) * 100:.2f} cm; bifurcations: {_fmt_bifs(bifs_psi, 'psi0 [rad]')} "
                f"(figure gallery/{path2.name}).")
    here = (f"Drag reading, the spec's default (c_psi = 0, c_zeta_hat = c_t_hat = 0.4770). Continuation in zeta0_hat over [0.85, 0.99]: max |multiplier| rises from {mu.min():.3f} to "
            f"{mu.max():.3f} with zeta0_hat (less energy, less stable); bifurcations: {_fmt_bifs(bifs, 'zeta0_hat')}"
            + (f"; climbing stops (jumping in place) at zeta0_hat = {zero:.4f}" if zero is not None else "") + "."
            + here_psi)
    return {"id": "parkourbot-energy", "title": "ParkourBot: energy input and leg angle sweeps (Fig 5.7)",
            "figure": path.name,
            "thesis": "Higher energy input (more leg retraction, smaller zeta0_hat) gives smaller multipliers; a "
                      "critical zeta0_hat separates climbing up from climbing down.",
            "here": here,
            "verdict": ("reproduced qualitatively (the trend" + (", and a critical zeta0_hat between climbing up "
                                                                  "and down)" if zero is not None else ")")
                        if mu[0] < mu[-1] else "not reproduced"),
            "data": {"d": d}}


def parkourbot_height_control(out, fast, log):
    """Sec 5.4, Fig 5.11-5.12: a PI law on the energy input at each touch-down holding 55 cm."""
    import matplotlib.pyplot as plt

    from ...analysis.control import PID, closed_loop
    from ...sim.shooting import find_fixed_point
    m = load_model("parkourbot")
    p = m.with_params({"c_psi": 0.0, "c_zeta_hat": 0.4770, "c_t_hat": 0.4770})
    o = find_fixed_point(m, "touchdown", p, guesses=[PK_GUESS])
    ctl = PID(target=0.55, kp=0.2, ki=0.05, u_ref=0.955)
    run = closed_loop(m, "touchdown", o.points[0], p, ctl, leaps=80)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(5.6, 4.6), sharex=True)
    a1.plot(run.times, run.heights * 100, ".-", ms=3)
    a1.axhline(55, color="0.4", ls=":", lw=0.8)
    a1.set_ylabel("height at touch-down [cm]")
    a2.plot(run.times, run.inputs, ".-", ms=3, color="C2")
    a2.set_ylabel("zeta0_hat (energy input)")
    a2.set_xlabel("t [s]")
    a1.set_title("ParkourBot: closed-loop height control (PI on zeta0_hat per touch-down)")
    path = out / "parkourbot_height_control.png"
    fig.savefig(path)
    plt.close(fig)
    tail = run.heights[-20:]
    err = float(np.max(np.abs(tail - 0.55))) if len(tail) else np.inf
    return {"id": "parkourbot-height", "title": "ParkourBot: closed-loop height control (Sec 5.4, Fig 5.11-5.12)",
            "figure": path.name,
            "thesis": "A PID on the energy input at each touch-down, from the height error at the section, holds the "
                      "robot at 55 cm (experiment; the gains are not given).",
            "here": f"Drag reading, the spec's default (c_psi = 0, c_zeta_hat = c_t_hat = 0.4770), PI gains kp = 0.2, ki = 0.05 (per metre of error, on zeta0_hat): {run.outcome}; over "
                    f"the last 20 of 80 leaps the height stays within {err * 1000:.1f} mm of 55 cm and the input settles "
                    f"at zeta0_hat = {run.inputs[-1]:.4f} (the jump-in-place input).",
            "verdict": "reproduced in simulation" if err < 0.01 else "not reproduced", "data": {}}


# -- Sec 7.1.5 (issue 18): the leg sweep of Fig 7.2 and the metastable period-4 gaits ---------------
LEG_SWEEP = {"zeta0_hat": 0.94, "d": 0.54, "sweep": 1.0}       # the energy input where 48-60 cm can be jumped in place
FIG72 = [(0, 0.54), (12, 0.48), (24, 0.60)]


def parkourbot_leg_sweep(out, fast, log):
    """Fig 7.2: jumping in place while the wall width goes 54 -> 48 -> 60 cm, with a dead-beat leg and one sweep."""
    import matplotlib.pyplot as plt

    from ...planning.legsweep import (absorbed_widths, dead_beat_run, fit_sweep, fixed_setting_run, gait,
                                      in_place_angle)
    m = load_model("parkourbot")
    p = m.with_params(LEG_SWEEP)
    psi, o = in_place_angle(m, p)
    p = m.with_params({"psi0": psi}, base=p)
    leaps = 36
    dead = dead_beat_run(m, p, o.points[0], FIG72, leaps)
    long_dead = dead_beat_run(m, p, o.points[0], [(0, 0.54), (25, 0.48), (50, 0.60)], 60)
    psi_fit, sweep_fit, rms = fit_sweep(dead)
    p_fit = m.with_params({"psi0": psi_fit, "sweep": sweep_fit}, base=p)
    o_fit = gait(m, p_fit)
    p_fix = m.with_params({"sweep": 0.0}, base=p)
    psi_fix, o_fix = in_place_angle(m, p_fix)
    p_fix = m.with_params({"psi0": psi_fix}, base=p_fix)
    runs = {"dead-beat leg (apex held)": dead,
            f"sweep {LEG_SWEEP['sweep']:g} rad s/m from {psi / DEG:.1f} deg": fixed_setting_run(m, p, o.points[0], FIG72, leaps),
            f"fitted sweep {sweep_fit:.3f} rad s/m from {psi_fit / DEG:.1f} deg":
                fixed_setting_run(m, p_fit, o_fit.points[0], FIG72, leaps),
            f"fixed angle {psi_fix / DEG:.1f} deg": fixed_setting_run(m, p_fix, o_fix.points[0], FIG72, leaps)}
    widths = np.round(np.arange(0.36, 0.801, 0.04 if fast else 0.02), 3)
    ranges = {"sweep": absorbed_widths(m, p, o.points[0], widths, leaps=60),
              "fitted": absorbed_widths(m, p_fit, o_fit.points[0], widths, leaps=60),
              "fixed": absorbed_widths(m, p_fix, o_fix.points[0], widths, leaps=60)}
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 6.0))
    lim = max(np.max(np.abs(r.heights)) for r in list(runs.values())[:3] if r.heights) * 100 + 2
    for k, (lab, r) in enumerate(runs.items()):
        hs = np.asarray(r.heights) * 100
        off = np.nonzero(np.abs(hs) > lim)[0]
        note = "" if r.outcome == "completed" else f" ({r.outcome.replace('_', ' ')})"
        if len(off):
            note += f" (leaves the plot at leap {off[0] + 1})"
        a1.plot(np.arange(1, len(hs) + 1), np.clip(hs, -lim, lim), "-", lw=1.3, color=f"C{k}", label=lab + note)
    a1.set_ylim(-lim, lim)
    for (k, d), nxt in zip(FIG72, FIG72[1:] + [(leaps, None)]):
        a1.axvspan(k, nxt[0], color="0.93" if d == 0.54 else "0.85" if d == 0.48 else "0.97", zorder=0)
        a1.text(0.5 * (k + nxt[0]), 1.02, f"d = {d * 100:.0f} cm", transform=a1.get_xaxis_transform(), ha="center",
                fontsize=8)
    a1.set_xlabel("leap")
    a1.set_ylabel("height at touch-down [cm]")
    a1.legend(fontsize=7, frameon=False)
    for k, (lab, rows) in enumerate(ranges.items()):
        ok = [r for r in rows if r.get("stable")]
        a2.plot([r["d"] * 100 for r in ok], [r["climb_per_leap"] * 1000 for r in ok], "o-", ms=3, color=f"C{k + 1}",
                label={"sweep": "sweep 1.0", "fitted": "fitted sweep", "fixed": "fixed angle"}[lab])
    a2.axhline(0, color="0.5", lw=0.8)
    a2.set_xlabel("wall width after the change from 54 cm [cm]")
    a2.set_ylabel("climb per leap [mm]")
    a2.legend(fontsize=7, frameon=False)
    fig.suptitle("ParkourBot: jumping in place through 54 -> 48 -> 60 cm (Fig 7.2)", fontsize=10)
    fig.tight_layout()
    path = out / "parkourbot_leg_sweep.png"
    fig.savefig(path)
    plt.close(fig)

    def span(rows, key="stable"):
        ok = [r["d"] for r in rows if r.get(key)]
        return f"{min(ok) * 100:.0f}-{max(ok) * 100:.0f} cm" if ok else "none"

    def climbs(rows):
        ok = [r["climb_per_leap"] for r in rows if r.get("stable")]
        return f"{min(ok) * 1000:+.1f} to {max(ok) * 1000:+.1f} mm/leap" if ok else "-"
    drift = {lab: (np.ptp(r.heights) * 100 if r.heights else float("nan"), r.outcome) for lab, r in runs.items()}
    sat = [k for k, v in enumerate(long_dead.saturated) if v]
    here = (f"zeta0_hat = {LEG_SWEEP['zeta0_hat']}, 12 leaps at each width. Dead-beat leg (the touch-down angle chosen "
            f"at each apex so that the next apex is at the first one's height, two section maps a candidate angle): "
            f"{dead.outcome}, every apex within {np.ptp(dead.apexes) * 1e6:.2g} um of the first, touch-down angles "
            f"{min(dead.angles) / DEG:.1f}-{max(dead.angles) / DEG:.1f} deg"
            + (f" (with 25 leaps at 48 cm it saturates from leap {sat[0] + 1}, after the change to 60 cm: the apex "
               f"target then needs an angle after which the lateral speed collapses; a height-only dead-beat leaves "
               f"the lateral motion to itself)" if sat else "") + ". A straight line through its angles against "
            f"the fall speed at touch-down (Seyfarth's constant swing rate): psi = {psi_fit / DEG:.2f} deg + "
            f"{sweep_fit:.3f} rad s/m x fall speed (sweep rate {sweep_fit * 0.98:.2f} rad/s), RMS {rms / DEG:.2f} deg. "
            + "; ".join(f"{lab}: {out_} (heights span {h:.1f} cm)" for lab, (h, out_) in drift.items())
            + f" (the fixed angle's gait is unstable, max |mu| {o_fix.max_abs_multiplier:.3f}: it drifts off). "
            f"Widths one setting absorbs (from its 54 cm gait, 60 leaps, a stable gait at the new width): sweep 1.0 "
            f"{span(ranges['sweep'])} ({climbs(ranges['sweep'])}), fitted sweep {span(ranges['fitted'])} "
            f"({climbs(ranges['fitted'])}; within 1 mm/leap of in place: {span(ranges['fitted'], 'in_place')}), "
            f"fixed angle {span(ranges['fixed'])} ({climbs(ranges['fixed'])}).")
    verdict = ("reproduced: a leg sweep jumps (nearly) in place through 54 -> 48 -> 60 cm"
               if runs[list(runs)[1]].outcome == "completed" else "not reproduced")
    return {"id": "parkourbot-leg-sweep", "title": "ParkourBot: leg sweep through changing wall widths (Sec 7.1.5, Fig 7.2)",
            "figure": path.name,
            "thesis": "A simple leg sweep (Seyfarth et al. 2003) stabilises jumping in place while the wall width changes "
                      "from 54 to 48 to 60 cm; the width it absorbs is bounded per leg angle and sweep rate.",
            "here": here, "verdict": verdict,
            "data": {"ranges": ranges, "fit": [psi_fit, sweep_fit, rms]}}


C4 = [{"zeta0_hat": 0.90, "psi0": 30 * DEG}, {"zeta0_hat": 0.95, "psi0": 35 * DEG}]     # Fig 5.6c's controls


def parkourbot_metastable(out, fast, log):
    """Sec 7.1.5: the unstable period-4 climbing gaits next to Fig 5.6c's, and how many leaps they last under noise."""
    import matplotlib.pyplot as plt

    from ...planning.cellmap import Chart, Grid
    from ...planning.metastable import cycle_metastability, parse_noise
    m = load_model("parkourbot")
    p = m.with_params({})
    from ...analysis.continuation import continue_branch
    from ...analysis.problems import model_problem
    from ...sim.shooting import find_fixed_point
    pb, z0, lam0 = model_problem(m, "touchdown", p, "d", period=4, guesses=[PK_GUESS], controls=C4)
    branches, bifs = continue_branch(pb, z0, lam0, 0.40, 0.84, switch=False)
    d_ns = next((b.value for b in bifs if b.type == "neimark_sacker"), None)
    d_pd = next((b.value for b in bifs if b.type == "period_doubling"), None)
    d_show = 0.80
    pts = [q for q in branches[0].points if q.value > (d_ns or 0.7)]
    q = min(pts, key=lambda q: abs(q.value - d_show))
    orbit = find_fixed_point(m, "touchdown", m.with_params({"d": d_show}, base=p), period=4, controls=C4,
                             guesses=[pb.point(q.z)], warmup=0)
    pv = m.with_params({"d": d_show}, base=p)
    cycle = [m.with_params(c, base=pv) for c in C4]
    chart = Chart(m, "touchdown")
    grid = Grid([-1.2, -0.8], [-0.2, 0.4], (40, 40) if fast else (60, 60))
    sigmas = [0.02, 0.03, 0.05] if fast else [0.01, 0.02, 0.03, 0.05]
    rows = []
    for s in sigmas:
        r = cycle_metastability(chart, grid, cycle, parse_noise([f"state={s}"], m, chart), orbit.points[0], samples=20,
                                mc_runs=500, mc_max_leaps=2000)
        rows.append((s, r))
        log(f"parkourbot_metastable: noise {s}: chain {r['expected_leaps']:.1f}, MC {r['monte_carlo']['mean_leaps']:.1f}")
    fig, ax = plt.subplots(figsize=(5.6, 3.6))
    ax.errorbar([s * 100 for s, _r in rows], [r["expected_leaps"] for _s, r in rows],
                yerr=[[r["expected_leaps"] - r["interval95"][0] for _s, r in rows],
                      [r["interval95"][1] - r["expected_leaps"] for _s, r in rows]], fmt="o-", label="cell chain (Markov)")
    ax.errorbar([s * 100 + 0.05 for s, _r in rows], [r["monte_carlo"]["mean_leaps"] for _s, r in rows],
                yerr=[r["monte_carlo"]["interval95"] for _s, r in rows], fmt="s--", label="Monte Carlo, 500 runs")
    ax.axhline(20, color="0.5", ls=":", lw=0.9)
    ax.text(sigmas[0] * 100, 21, "thesis: approximately 20 leaps", fontsize=7, color="0.4")
    ax.set_xlabel("noise on the touch-down velocities, sigma [cm/s]")
    ax.set_ylabel("expected leaps before failure")
    ax.set_title(f"ParkourBot: unstable period-4 gait at d = {d_show * 100:.0f} cm (max |mu| {orbit.max_abs_multiplier:.3f})",
                 fontsize=9)
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    path = out / "parkourbot_metastable.png"
    fig.savefig(path)
    plt.close(fig)
    near = min(rows, key=lambda sr: abs(sr[1]["expected_leaps"] - 20))
    table = "; ".join(f"sigma {s * 100:g} cm/s: chain {r['expected_leaps']:.1f} [{r['interval95'][0]:.1f}, "
                      f"{r['interval95'][1]:.1f}], Monte Carlo {r['monte_carlo']['mean_leaps']:.1f} +- "
                      f"{r['monte_carlo']['interval95']:.1f} (ratio {r['monte_carlo']['agreement']['ratio']:.2f})"
                      for s, r in rows)
    here = (f"Fig 5.6c's controls (psi0 30/35 deg, zeta0_hat 0.90/0.95), continued in the wall width d: the period-4 "
            f"gait is stable from d = {d_pd:.3f} (period doubling) to {d_ns:.3f} m (a complex pair leaves the unit "
            f"circle); at d = {d_show} m it is unstable (max |mu| {orbit.max_abs_multiplier:.3f}) and climbs "
            f"{orbit.climb_per_leap * 1000:.1f} mm a leap. Expected leaps before failure (a named outcome or leaving "
            f"x_dot in [-1.2, -0.2], y_dot in [-0.8, 0.4] m/s) from its first point, Gaussian noise on both touch-down "
            f"velocities at every leap, the chain over {grid.shape[0]} x {grid.shape[1]} cells x 2 legs, 20 sampled "
            f"maps a cell: {table}. About 20 leaps (the thesis's number) at sigma = {near[0] * 100:g} cm/s.")
    return {"id": "parkourbot-metastable", "title": "ParkourBot: metastable period-4 gaits (Sec 7.1.5)",
            "figure": path.name,
            "thesis": "The period-4 climbing gaits are not stable, yet the robot leaped approximately 20 times before "
                      "an imminent crash (metastable motion).",
            "here": here,
            "verdict": f"reproduced for noise of {near[0] * 100:g} cm/s on the touch-down velocities "
                       f"({near[1]['expected_leaps']:.0f} leaps by the chain, "
                       f"{near[1]['monte_carlo']['mean_leaps']:.0f} by Monte Carlo)",
            "data": {"rows": [(s, {k: r[k] for k in ("expected_leaps", "interval95", "monte_carlo")}) for s, r in rows],
                     "d_ns": d_ns, "d_pd": d_pd}}
