"""The gallery's DSAC entries (Chapter 3): branches in omega, I1, gamma and A, the doubling curves, the orbit diagram, spectra, the limping gait and the prototype search."""
from __future__ import annotations
import numpy as np
from ...sim.model import load_model
from .common import _continue, _fmt_bifs


DSAC_GUESS = [0.4708, -2.4174, 3.4994]      # a point near the period-1 gait at I1 = 1e-3, omega = 10


# the stable limping (period-2) gait at I1 = 1e-3 exists between its fold (omega = 23.0327) and its
# border collision (23.0704: beyond it a release sends the tip into the take-off wall)
OMEGA_LIMP = 23.05
LIMP_GUESS = [0.0053, -5.3175, 3.1477]      # near the period-2 gait at I1 = 1e-3, omega = 23.05


def dsac_omega(out, fast, log):
    """Fig 3.8a / 3.9a: the omega continuation at I1 = 1e-3, with branch switching."""
    from ..analysis import plot_branches
    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10})
    pb, branches, bifs, d = _continue(m, "release", p, "omega", 8.0, 30.0, [DSAC_GUESS])
    fig = plot_branches(d, out / "dsac_omega_I1_1e-3.png",
                        title="DSAC, I1 = 1e-3: period-1 and period-2 branches in omega")
    pd = [b for b in bifs if b.type == "period_doubling" and b.period == 1]
    folds = [b for b in bifs if b.type == "fold" and b.period == 2]
    borders = [b for b in bifs if b.type == "border_collision" and b.period == 2]
    here = (f"Pseudo-arclength continuation over omega in [8, 30] rad/s: {_fmt_bifs(bifs, 'omega')}. ")
    if pd:
        here += (f"The period-1 gait loses stability at omega = {pd[0].value:.6f} ({pd[0].criticality}: the "
                 "period-2 orbits born there are unstable and exist below it). ")
    if folds and borders:
        here += (f"The period-2 branch turns at a fold at omega = {folds[0].value:.4f}, becomes stable there and "
                 f"ends at omega = {borders[0].value:.4f} in a border collision ({borders[0].detail}); between "
                 "the two a stable period-2 (limping) gait coexists with the stable period-1 gait.")
    return {"id": "dsac-omega", "title": "DSAC: bifurcations in omega at I1 = 1e-3 (Fig 3.8a, 3.9a)",
            "figure": fig.name,
            "thesis": "A period doubling by omega = 15 rad/s, then a secondary Hopf (Neimark-Sacker) bifurcation of "
                      "the period-2 orbit giving quasi-periodic motion near omega = 22 and a period-10 orbit near 25.",
            "here": here,
            "verdict": _omega_verdict(pd, bifs, folds, borders),
            "data": {"doubling": pd[0].value if pd else None, "d": d}}


def _omega_verdict(pd, bifs, folds, borders):
    if pd and pd[0].value <= 15.5:
        return "reproduced: the period-1 gait doubles by omega = 15"
    if not pd:
        return "not reproduced: no period doubling of the period-1 gait in [8, 30]"
    ns = [b for b in bifs if b.type == "neimark_sacker"]
    out = (f"not reproduced: one ({pd[0].criticality or 'unknown criticality'}) doubling at omega = "
           f"{pd[0].value:.2f}, " + ("a Neimark-Sacker point" if ns else "no Neimark-Sacker point"))
    if folds and borders:
        out += ", a bistable window (period 1 and period 2) instead of a cascade"
    return out


def dsac_inertia(out, fast, log):
    """Fig 3.8b: I1 = 3.3e-4."""
    from ..analysis import plot_branches
    m = load_model("dsac")
    p = m.with_params({"I1": 3.3e-4, "omega": 10})
    pb, branches, bifs, d = _continue(m, "release", p, "omega", 6.0, 30.0, None)
    fig = plot_branches(d, out / "dsac_omega_I1_3.3e-4.png", title="DSAC, I1 = 3.3e-4: branches in omega")
    stable = all(q["stable"] for b in d["branches"] for q in b["points"] if b["period"] == 1)
    main = d["branches"][0]["points"]
    return {"id": "dsac-inertia", "title": "DSAC: omega at the smaller leg inertia I1 = 3.3e-4 (Fig 3.8b)",
            "figure": fig.name,
            "thesis": "Doublings to period 2 and period 4, then a secondary Hopf bifurcation after period 4.",
            "here": f"The period-1 branch over omega in [{main[0]['value']:.3f}, {main[-1]['value']:.3f}]: "
                    f"{'stable throughout' if stable else 'loses stability'}; bifurcations: {_fmt_bifs(bifs, 'omega')}. "
                    "The smaller inertia makes the gait more stable here, the opposite of the thesis's trend.",
            "verdict": "not reproduced" if stable else "partly reproduced",
            "data": {"d": d}}


def _doubling_curve(mu_name, lo, hi, strict_entry=True):
    from ...analysis.bifurcation import continue_curve, crossing
    from ...analysis.continuation import continue_branch
    from ...analysis.problems import model_problem
    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 25.5})
    pb, z0, lam0 = model_problem(m, "release", p, "omega", guesses=[[0.4339, -4.71, 3.50]],
                                 strict_entry=strict_entry)
    _b, bifs = continue_branch(pb, z0, lam0, 25.5, 26.5, switch=False)
    pd = [b for b in bifs if b.type == "period_doubling"][0]
    curve, cont = continue_curve(pb, pd, mu_name, lo, hi)
    return pd, curve, crossing(curve, cont, 15.0)


def dsac_gamma(out, fast, log):
    """Fig 3.10a / 3.11a: the gamma continuation at I1 = 1e-3, omega = 15."""
    from ..analysis import plot_branches
    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 15})
    pb, branches, bifs, d = _continue(m, "release", p, "gamma", 0.5, 1.3, [[0.45, -3.6, 3.5]])
    fig = plot_branches(d, out / "dsac_gamma_I1_1e-3.png", title="DSAC, I1 = 1e-3, omega = 15: branches in gamma")
    main = d["branches"][0]["points"]
    stable = all(q["stable"] for q in main)
    mu = [q["max_abs_multiplier"] for q in main]
    pd = [b for b in bifs if b.type == "period_doubling"]
    return {"id": "dsac-gamma", "title": "DSAC: bifurcations in gamma at I1 = 1e-3 (Fig 3.10a, 3.11a)",
            "figure": fig.name,
            "thesis": "Varying gamma at I1 = 1e-3 the period-1 multiplier leaves the unit circle at -1 (a period-2 "
                      "orbit appears) and re-enters it: period 1, period 2, period 1 again.",
            "here": f"The period-1 branch over gamma in [{main[0]['value']:.3f}, {main[-1]['value']:.3f}] at omega = 15: "
                    f"max |multiplier| between {min(mu):.3f} and {max(mu):.3f}, "
                    f"{'stable throughout' if stable else 'not stable throughout'}; bifurcations: "
                    f"{_fmt_bifs(bifs, 'gamma')}.",
            "verdict": ("reproduced: a doubling in gamma" if pd else "not reproduced: no doubling in gamma at omega = 15"),
            "data": {}}


def dsac_amplitude(out, fast, log):
    """Item 8: doubling curves in (A, omega) and (I1, omega): which change puts the doubling at omega = 15."""
    import matplotlib.pyplot as plt
    pd, curve, c15 = _doubling_curve("A", 0.78 if fast else 0.4, 1.25)
    _pd, curve_tc, c15_tc = _doubling_curve("A", 0.78, 1.3, strict_entry=False)
    _pd, curve_i, c15_i = _doubling_curve("I1", 2e-4, 4e-3)
    _pd, curve_g, c15_g = _doubling_curve("gamma", 0.45, 0.8)
    fig, (ax, ax2, ax3) = plt.subplots(1, 3, figsize=(9.6, 3.4))
    for cv, lab, st in ((curve_tc, "thesis contact reading", ":"), (curve, "unilateral contact", "-")):
        ax.plot([q.value for q in cv.points], [q.z[-1] for q in cv.points], st, color="tab:red", lw=1.5, label=lab)
    ax.axhline(15.0, color="0.4", lw=0.8, ls="--")
    ax.plot([0.8], [pd.value], "o", color="k", mfc="none", label=f"A = 0.8: omega = {pd.value:.3f}")
    ax.set_xlabel("A [rad]")
    ax.set_ylabel("omega at the doubling [rad/s]")
    ax.legend(fontsize=7)
    ax2.semilogx([q.value for q in curve_i.points], [q.z[-1] for q in curve_i.points], "-", color="tab:red")
    ax2.axhline(15.0, color="0.4", lw=0.8, ls="--")
    from matplotlib.ticker import NullFormatter
    ax2.xaxis.set_minor_formatter(NullFormatter())
    ax2.set_xlabel("I1 [kg m^2] (A = 0.8)")
    ax3.plot([q.value for q in curve_g.points], [q.z[-1] for q in curve_g.points], "-", color="tab:red")
    ax3.axhline(15.0, color="0.4", lw=0.8, ls="--")
    ax3.set_xlabel("gamma = b2/b1 (A = 0.8, I1 = 1e-3)")
    fig.suptitle("DSAC: the period-doubling curves (I1 = 1e-3 on the left)", fontsize=9)
    path = out / "dsac_doubling_curves.png"
    fig.savefig(path)
    plt.close(fig)
    A_end = max(curve.points, key=lambda q: q.value)
    w_i = [q.z[-1] for q in curve_i.points]
    here = (f"Two-parameter continuation of the doubling from (A, omega) = (0.8, {pd.value:.4f}). As A grows the "
            f"doubling moves to lower omega; with a unilateral contact the curve ends at A = {A_end.value:.4f}, omega = "
            f"{A_end.z[-1]:.4f}, in a border collision (beyond it the stance would have to begin with the wall "
            "pulling). ")
    if c15 is not None:
        here += f"The doubling is at omega = 15 for A = {c15[0]:.6f}. "
    if c15_tc is not None:
        here += (f"With the thesis's contact reading (the stance holds while the normal force pulls) the curve goes on and "
                 f"the doubling is at omega = 15 for **A = {c15_tc[0]:.4f}**. ")
    here += (f"In I1 (A = 0.8) the doubling stays between omega = {min(w_i):.2f} and {max(w_i):.2f} for I1 in "
             f"[{curve_i.points[0].value:.2g}, {curve_i.points[-1].value:.2g}]"
             + ("" if c15_i is None else f"; it is at 15 for I1 = {c15_i[0]:.4g}") +
             "; a smaller inertia moves it to higher omega, the opposite of the thesis's trend. ")
    w_g = [q.z[-1] for q in curve_g.points]
    kg = int(np.argmin(w_g))
    here += (f"In gamma (A = 0.8, I1 = 1e-3) the doubling comes down to omega = {w_g[kg]:.3f} at gamma = "
             f"{curve_g.points[kg].value:.3f}" + ("" if c15_g is None else f" and is at 15 for gamma = {c15_g[0]:.4f}")
             + ".")
    verdict = ("no Table 3.1/3.2 value gives a doubling at 15; it needs A = "
               f"{c15_tc[0]:.3f} (thesis contact reading)" if c15_tc is not None else
               "not reached in the computed range") + "; the leg inertia cannot move it there" + \
        ("" if c15_g is None else f"; gamma = {c15_g[0]:.3f} does")
    return {"id": "dsac-amplitude", "title": "DSAC: which parameter change doubles by omega = 15? (item 8)",
            "figure": path.name,
            "thesis": "The period-1 gait doubles by omega = 15 at A = 0.8 (Table 3.1), and smaller leg inertias double "
                      "earlier (Fig 3.8b-c).",
            "here": here, "verdict": verdict,
            "data": {"crossing_15": c15, "crossing_15_thesis_contact": c15_tc}}


def dsac_sweep(out, fast, log):
    """Fig 3.9a / 3.14 counterpart: forward iteration over omega with Lyapunov exponents."""
    from ..analysis import plot_sweep
    from ...sim.poincare import Section
    from ...analysis.sweep import initial_conditions, orbit_diagram, sweep_to_dict
    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10})
    sec = Section(m, "release")
    # with the compiled engine the full-size sweep takes seconds: --fast trims it only without one
    from ...sim.batch import compiled_engine
    small = fast and compiled_engine(m) is None
    # and the middle of the limping window, narrower than the grid's step
    values = np.union1d(np.arange(20.0, 28.01, 1.0 if small else 0.25), [OMEGA_LIMP])
    ics = np.vstack([[0.434, -4.41, 3.5008], LIMP_GUESS, initial_conditions(m, sec, p, 2 if small else 12)])
    # near the doubling (omega -> 26) the period-1 gait contracts slowly (exponent -0.03 per
    # leap): a long transient, or the period test (1e-6) reads its alternating approach as period 2
    leaps, discard = (200, 150) if small else (1000, 800)
    pts, engine = orbit_diagram(m, sec, p, "omega", values, ics=ics, leaps=leaps, discard=discard,
                                lyapunov_leaps=40 if small else 150)
    d = sweep_to_dict(m.name, "omega", pts, engine=engine, state_names=sec.state_names)
    fig = plot_sweep(d, out / "dsac_orbit_diagram_omega.png",
                     title="DSAC, I1 = 1e-3: orbit diagram in omega (forward iteration)")
    lyap = [a["lyapunov"] for q in d["points"] for a in q["attractors"] if a["lyapunov"] is not None]
    both = [q["value"] for q in d["points"] if {1, 2} <= {a["period"] for a in q["attractors"]}]
    none = [q["value"] for q in d["points"] if not q["attractors"]]
    methods = [a["lyapunov_method"] for q in d["points"] for a in q["attractors"] if a["lyapunov"] is not None]
    n_exact = sum(mth.startswith("exact") for mth in methods)
    here = (f"{len(values)} values, {len(ics)} initial conditions each, {leaps} leaps ({discard} discarded), "
            f"engine {engine}. Largest Lyapunov exponent per leap: max {max(lyap):.3f} (exact, from the periodic "
            f"orbit's monodromy, on {n_exact} attractors; Benettin's estimate on {len(methods) - n_exact} of no "
            f"detected period)" if lyap else "no attractor")
    here += (f"; period 1 and period 2 coexist at omega = {', '.join(f'{v:g}' for v in both)}" if both else "")
    here += (f"; no attractor from these initial conditions at omega = {', '.join(f'{v:g}' for v in none)}"
             if none else "") + "."
    return {"id": "dsac-sweep", "title": "DSAC: orbit diagram and Lyapunov exponents in omega (Fig 3.9a, 3.14)",
            "figure": fig.name,
            "thesis": "Fig 3.14: the largest Lyapunov exponent is never positive at I1 = 1e-3 (no chaos); it grazes "
                      "zero at the bifurcations and in the quasi-periodic region.",
            "here": here,
            "verdict": ("reproduced: no positive exponent" if lyap and max(lyap) < 0 else "not reproduced"),
            "data": {"d": d}}


def dsac_spectra(out, fast, log):
    """Fig 3.12 counterpart: Welch spectra of the period-1 and period-2 gaits."""
    import matplotlib.pyplot as plt

    from ...sim.poincare import Section
    from ...sim.shooting import find_fixed_point
    from ...analysis.spectra import orbit_spectrum, peak_power
    m = load_model("dsac")
    sec = Section(m, "release")
    cases = []
    p10 = m.with_params({"I1": 1e-3, "omega": 10})
    cases.append(("omega = 10, period 1", p10, find_fixed_point(m, "release", p10, guesses=[DSAC_GUESS])))
    pl = m.with_params({"I1": 1e-3, "omega": OMEGA_LIMP})
    cases.append((f"omega = {OMEGA_LIMP:g}, period 1", pl,
                  find_fixed_point(m, "release", pl, guesses=[[0.434, -4.41, 3.5008]])))
    cases.append((f"omega = {OMEGA_LIMP:g}, period 2 (limping)", pl,
                  find_fixed_point(m, "release", pl, period=2, guesses=[LIMP_GUESS])))
    fig, axes = plt.subplots(len(cases), 1, figsize=(5.6, 6.0), sharex=True)
    ratios = []
    for ax, (label, p, o) in zip(axes, cases):
        sp = orbit_spectrum(m, sec, o.points[0], p, leaps=64)
        ax.semilogy(sp.frequency, sp.psd, lw=1.0)
        ax.set_xlim(0, 4.2)
        ax.set_ylabel("PSD of theta")
        ax.set_title(label, fontsize=8)
        ratios.append(peak_power(sp, 0.5) / peak_power(sp, 1.0))
    axes[-1].set_xlabel("frequency / leap frequency")
    path = out / "dsac_spectra.png"
    fig.savefig(path)
    plt.close(fig)
    here = ("Welch spectra (Hamming window) of theta over 64 leaps; power at half the leap frequency relative to "
            "the fundamental: " + ", ".join(f"{lab}: {r:.1e}" for (lab, _p, _o), r in zip(cases, ratios)) + ". "
            + "; ".join(f"{lab}: {'stable' if o.stable else 'unstable'}, max |multiplier| {o.max_abs_multiplier:.4f}"
                        for lab, _p, o in cases) + ".")
    limp = cases[-1][2]
    return {"id": "dsac-spectra", "title": "DSAC: power spectra of period-1 and period-2 gaits (Fig 3.12)",
            "figure": path.name,
            "thesis": "Period 1 at omega = 10 (fundamental and harmonics); at omega = 15 a component at half the "
                      "fundamental appears (period 2).",
            "here": here,
            "verdict": "the instrument is reproduced (a subharmonic marks the period-2 gait); the "
                       f"{'stable' if limp.stable else 'unstable'} period-2 gait exists at omega = {OMEGA_LIMP:g} "
                       "(between its fold and its border collision), not 15",
            "data": {"ratios": ratios}}


def dsac_limping(out, fast, log, omega_entry):
    """Sec 3.3 / Fig 3.20: is limping better? Climb and efficiency along the period-1 and period-2 branches."""
    import matplotlib.pyplot as plt
    d = omega_entry["data"]["d"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(5.6, 5.0), sharex=True)
    rows = []
    for b in d["branches"]:
        pts = [q for q in b["points"] if q.get("climb_per_leap") is not None]
        v = np.array([q["value"] for q in pts])
        c = np.array([q["climb_per_leap"] for q in pts]) * 1e3
        e = np.array([q["efficiency"] if q["efficiency"] is not None else np.nan for q in pts])
        st = np.array([q["stable"] for q in pts])
        col = "C0" if b["period"] == 1 else "C3"
        a1.plot(v, np.where(st, c, np.nan), "-", color=col, label=f"period {b['period']} (stable)")
        a1.plot(v, np.where(~st, c, np.nan), "--", color=col, lw=0.8)
        a2.plot(v, np.where(st, e, np.nan), "-", color=col)
        a2.plot(v, np.where(~st, e, np.nan), "--", color=col, lw=0.8)
        for q in pts:
            if q["stable"]:
                rows.append((b["period"], q["value"], q["climb_per_leap"], q["efficiency"]))
    h, lab = a1.get_legend_handles_labels()
    keep = dict(zip(lab, h))
    a1.legend(keep.values(), keep.keys(), fontsize=7)
    a1.set_ylabel("climb per leap [mm]")
    a2.set_ylabel("efficiency (Eq 3.22)")
    a2.set_xlabel("omega [rad/s]")
    a1.set_title("DSAC, I1 = 1e-3: limping (period 2) against the symmetric gait")
    _limping_inset(a1, d)
    path = out / "dsac_limping.png"
    fig.savefig(path)
    plt.close(fig)
    two = [r for r in rows if r[0] == 2]
    here = "No stable period-2 gait on the computed branches."
    verdict = "not reproduced"
    if two:
        # both gaits shot at the middle of the limping window (its ends are the fold and the border
        # collision), from the branches' nearest points
        from ...sim.shooting import find_fixed_point
        m = load_model("dsac")
        w = 0.5 * sum(_limping_window(d))
        p = m.with_params({"I1": 1e-3, "omega": w})

        def nearest(period):
            return min((q for b in d["branches"] if b["period"] == period for q in b["points"]
                        if q["stable"]), key=lambda q: abs(q["value"] - w))["section_point"]
        o2 = find_fixed_point(m, "release", p, period=2, guesses=[nearest(2)])
        o1 = find_fixed_point(m, "release", p, guesses=[nearest(1)])
        t2 = (2, w, o2.climb_per_leap, o2.efficiency)
        one = (1, w, o1.climb_per_leap, o1.efficiency)
        here = (f"At omega = {w:.4f} the {'stable' if o2.stable else 'unstable'} limping gait (max |multiplier| "
                f"{o2.max_abs_multiplier:.4f}) climbs {t2[2] * 1e3:.2f} mm per leap (efficiency "
                f"{t2[3]:.4g}) against {one[2] * 1e3:.2f} mm (efficiency {one[3]:.4g}) for the symmetric gait at "
                f"the same omega (max |multiplier| {o1.max_abs_multiplier:.4f}).")
        verdict = ("reproduced: limping climbs faster" + (" and more efficiently" if t2[3] > one[3] else
                                                          ", though less efficiently"))
        verdict += (f"; its max |multiplier| is {'smaller' if o2.max_abs_multiplier < o1.max_abs_multiplier else 'larger'}"
                    f" ({o2.max_abs_multiplier:.3f} against {o1.max_abs_multiplier:.3f})")
    return {"id": "dsac-limping", "title": "DSAC: is limping better? (Sec 3.3, Fig 3.19-3.20)", "figure": path.name,
            "thesis": "The asymmetric period-2 and period-4 gaits have smaller multipliers, higher efficiency and "
                      "higher climbing rates than the symmetric gait.",
            "here": here, "verdict": verdict, "data": {}}


def _limping_inset(ax, d):
    """A zoom on the period-2 branch between its fold and its border collision (a window of
    0.04 rad/s that the main axes cannot show)."""
    lo, hi = _limping_window(d)
    if lo is None:
        return
    pad = 0.5 * (hi - lo)
    ins = ax.inset_axes([0.5, 0.07, 0.46, 0.42])
    for b in (b for b in d["branches"] if b["period"] == 2):
        pts = [q for q in b["points"] if q.get("climb_per_leap") is not None and lo - pad <= q["value"] <= hi + pad]
        v = np.array([q["value"] for q in pts])
        c = np.array([q["climb_per_leap"] for q in pts]) * 1e3
        st = np.array([q["stable"] for q in pts])
        ins.plot(v, c, "--", color="C3", lw=0.8)
        ins.plot(v, np.where(st, c, np.nan), "-", color="C3", lw=1.6)
    ins.set_xlim(lo - pad, hi + pad)
    ins.tick_params(labelsize=6)
    ins.set_title(f"period 2: stable for omega in [{lo:.4f}, {hi:.4f}]", fontsize=6)
    ins.set_ylabel("climb [mm]", fontsize=6)


def _limping_window(d):
    """The omega window of the stable period-2 gait: its fold and its border collision where the
    continuation found both, else the span of its stable points; (None, None) if none."""
    bif = {b["type"]: b["value"] for b in d["bifurcations"] if b["period"] == 2}
    if "fold" in bif and "border_collision" in bif:
        return bif["fold"], bif["border_collision"]
    stable = [q["value"] for b in d["branches"] if b["period"] == 2 for q in b["points"] if q["stable"]]
    return (min(stable), max(stable)) if stable else (None, None)


def _prototype_search(m, p, n, strict, leaps=500, discard=400):
    """Forward iteration from an n x n x n grid of the release section's search box, every
    attractor then confirmed by shooting (the smallest period whose orbit the attractor's last
    point lies on). Returns ({(period, stable): [orbit, count]}, lost outcomes, starts).

    The leg angle theta is taken mod 2 pi when orbits are told apart (a full turn of the leg is
    the same configuration: the spec declares theta periodic, so Section.diff does it). Confirmation by shooting matters here: these orbits contract slowly
    (max |mu| near 0.96), so after the transient the orbit diagram's period test (1e-6) still
    sees some starts as aperiodic or of a spurious long period."""
    from ...sim.model import ModelError
    from ...sim.poincare import Section
    from ...sim.shooting import find_fixed_point
    from ...analysis.sweep import orbit_diagram
    sec = Section(m, "release")
    lo, hi = (np.array(v).ravel() for v in m.functions["section_release_search_box"](p))
    axes = [lo[i] + (hi[i] - lo[i]) * (np.arange(n) + 0.5) / n for i in range(len(lo))]
    ics = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(lo), -1).T
    pts, _e = orbit_diagram(m, "release", p, "omega", [float(p[m.param_index("omega")])],
                            ics=ics, leaps=leaps, discard=discard, lyapunov_leaps=0, strict_entry=strict)
    q = pts[0]
    scale = np.maximum(hi - lo, 1e-12)
    found = []            # [orbit, count]

    def key_diff(a, b):
        return np.max(np.abs(sec.diff(a, b)) / scale)           # theta and tau mod 2 pi

    for att in q.attractors:
        x = np.array(att.points[-1], dtype=float)
        x[0] = (x[0] + np.pi) % (2 * np.pi) - np.pi              # the same configuration
        orbit = None
        for k in sorted({1, 2, att.period or 1}):
            try:
                o = find_fixed_point(m, "release", p, period=k, guesses=[x], strict_entry=strict)
            except ModelError:
                continue
            if k > 1 and max(key_diff(o.points[0], pt) for pt in o.points[1:]) < 1e-6:
                continue                                          # a lower period seen k times
            if min(key_diff(x, pt) for pt in o.points) < 1e-3:
                orbit = o
                break
        if orbit is None:
            found.append([None, att.count, att])
            continue
        for f in found:
            if f[0] is not None and f[0].period == orbit.period and \
                    min(key_diff(orbit.points[0], pt) for pt in f[0].points) < 1e-6:
                f[1] += att.count
                break
        else:
            found.append([orbit, att.count, att])
    return found, q.lost, len(ics)


def dsac_prototype(out, fast, log):
    """Table 3.2 / Fig 3.28-3.31: the period-2 prototype gait (A = 0.27, omega = 16.5, gamma = 0.769)."""
    m = load_model("dsac")
    t32 = dict(m1=0.09, m2=0.3, l1=0.135, b1=0.13, b2=0.1, I1=2.5e-3, I2=1e-8, d_wall=0.08, g=0.9807,
               omega=16.5, A=0.27)
    n = 8 if fast else 12
    parts = []
    found2 = False
    kinds = set()
    for label, short, extra in (("Table 3.2", "Table 3.2", {}),
                                ("with Fig 3.27's A = 0.65, d_wall = 0.06", "Fig 3.27's A and d_wall",
                                 {"A": 0.65, "d_wall": 0.06})):
        p = m.with_params({**t32, **extra})
        for strict in (True, False):
            found, lost, starts = _prototype_search(m, p, n, strict)
            descs = []
            for orbit, count, att in found:
                if orbit is None:
                    descs.append(f"{count} end on an attractor that shooting does not confirm "
                                 f"({'no period' if att.period is None else 'period ' + str(att.period)} "
                                 f"to 1e-6)")
                    continue
                found2 |= orbit.period == 2
                kinds.add((short, orbit.period, orbit.stable, orbit.climb_per_leap > 0,
                           round(orbit.climb_per_leap * 1e3, 1)))
                descs.append(f"{count} end on a{' stable' if orbit.stable else 'n unstable'} period-{orbit.period} "
                             f"gait that {'climbs' if orbit.climb_per_leap > 0 else 'descends'} "
                             f"{abs(orbit.climb_per_leap) * 1e3:.1f} mm/leap (max |mu| {orbit.max_abs_multiplier:.3f}, "
                             f"theta {orbit.points[0][0] % (2 * np.pi):.4f}, theta_dot {orbit.points[0][1]:.4f}, "
                             f"tau {orbit.points[0][2]:.4f})")
            lost_s = ", ".join(f"{k} {v}" for k, v in sorted(lost.items(), key=lambda kv: -kv[1]))
            parts.append(f"{label}, {'unilateral contact' if strict else 'the thesis contact reading'}: "
                         + ("; ".join(descs) if descs else "no attractor")
                         + (f"; the others are lost ({lost_s})" if lost else ""))
    summary = "; ".join(f"{short}: a{' stable' if st else 'n unstable'} period-{k} gait "
                        f"{'climbing' if up else 'descending'} {abs(c):.1f} mm/leap"
                        for short, k, st, up, c in sorted(kinds, key=lambda g: (g[0] != "Table 3.2", g[1:]))) \
        or "none"
    here = (f"Forward iteration (500 leaps, 400 discarded) from a {n} x {n} x {n} grid of the release section's "
            f"search box (theta, theta_dot, tau), {n ** 3} starts per case, every attractor confirmed by shooting "
            f"(theta taken mod 2 pi). " + ". ".join(parts) + ".")
    verdict = ("reproduced" if found2 else
               f"not reproduced: no period-2 attractor from {n ** 3} grid starts in either contact reading; "
               f"the attractors (both readings): {summary}")
    return {"id": "dsac-prototype", "title": "DSAC prototype: the period-2 gait of Table 3.2 (Fig 3.28-3.31)",
            "figure": None,
            "thesis": "A period-2 climbing gait of the prototype with Table 3.2's parameters (omega = 16.5 rad/s, "
                      "A = 0.27 rad, gamma = 0.769), correlated with simulation.",
            "here": here, "verdict": verdict, "data": {}}
