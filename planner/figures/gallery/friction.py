"""The gallery's friction entry (issue 16, thesis Sec 7.1.1): the DSAC at I1 = 1e-3 with a Coulomb
tip, its gaits against mu_wall at omega = 10 and 15 and the continuation in mu_wall."""
from __future__ import annotations

import numpy as np

from ...sim.model import ModelError, load_model

MUS = (0.3, 0.5, 0.8, 1.0, 1.5, 3.0, 10.0)
OMEGAS = (10.0, 15.0)
MU_RANGE = (0.2, 10.0)
DS_MAX = 0.1                         # about twice the default's points: the curves are drawn through them
SECTION = "release_sliding"          # a release may slide: the tip's velocity along the wall is a coordinate


def _start(omega):
    """The one start of the forward iteration (theta, theta_dot, y_dot, tau): near the no-slip gait."""
    return np.array([0.47, -0.24 * omega, 0.0, 3.5])


def friction_table(m, omegas=OMEGAS, mus=MUS, leaps=300):
    """Per (omega, mu): the attractor of `leaps` maps from one start, its fixed point on
    release_sliding (shooting, exact monodromy) and the stance's contact modes; or why no gait."""
    from ...sim.poincare import Section, poincare_map
    from ...sim.shooting import contact_modes, find_fixed_point
    sec = Section(m, SECTION)
    rows = []
    for omega in omegas:
        for mu in mus:
            p = m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": mu})
            row = {"omega": omega, "mu_wall": mu, "orbit": None, "reason": None, "modes": None}
            r = poincare_map(m, sec, _start(omega), p, leaps=leaps)
            if not r.ok:
                row["reason"] = r.message
            else:
                try:
                    o = find_fixed_point(m, SECTION, p, guesses=[r.s])
                except ModelError as exc:
                    row["reason"] = f"the attractor is not a period-1 gait ({exc})"
                else:
                    row["orbit"] = o
                    row["modes"] = contact_modes(m, o) + ["release"]
            rows.append(row)
    return rows


def _segments(m, rows, omega):
    """The period-1 branches in mu_wall through every gait of the table at this omega, each
    continued over MU_RANGE until it ends (a border collision where the contact-mode sequence
    changes, or a fold/loss); a seed on a branch already found adds nothing."""
    from ...analysis.continuation import branches_to_dict, continue_branch
    from ...analysis.problems import model_problem
    from ...sim.shooting import find_fixed_point
    segs = []
    for row in rows:
        o = row["orbit"]
        if row["omega"] != omega or o is None:
            continue
        if any(s["lo"] - 1e-9 <= row["mu_wall"] <= s["hi"] + 1e-9 for s in segs):
            continue
        p = m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": row["mu_wall"]})
        pb, z0, lam0 = model_problem(m, SECTION, p, "mu_wall", guesses=[o.points[0]])
        branches, bifs = continue_branch(pb, z0, lam0, *MU_RANGE, switch=False, ds_max=DS_MAX)
        d = branches_to_dict(m.name, "mu_wall", branches, bifs, state_names=pb.section.state_names)
        pts = sorted((q for b in d["branches"] for q in b["points"]), key=lambda q: q["value"])
        # each bifurcation drawn where the shooting fixed point puts it (the branch's points are sparse)
        at = []
        for b in bifs:
            near = min(pts, key=lambda q: abs(q["value"] - b.value))
            try:
                ob = find_fixed_point(m, SECTION, m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": b.value}),
                                      guesses=[near["section_point"]])
                at.append((b.value, ob.climb_per_leap * 1e3, ob.max_abs_multiplier))
            except ModelError:                 # at a border the orbit may not converge: its nearest point
                at.append((b.value, near["climb_per_leap"] * 1e3, near["max_abs_multiplier"]))
        segs.append({"lo": pts[0]["value"], "hi": pts[-1]["value"], "points": pts, "bifs": bifs, "at": at,
                     "modes": row["modes"], "ends": [b["end"] for b in d["branches"]]})
    return sorted(segs, key=lambda s: s["lo"])


def _least_stable_climbing(m, omega, segs):
    """The smallest mu_wall on these branches with a stable gait that climbs, what bounds it (the
    Neimark-Sacker point below which the gait is unstable, the zero of the climb per leap by Brent's
    method on the shooting fixed point, or the branch's end) and the climb there; (None, "", None)."""
    from scipy.optimize import brentq
    from ...sim.shooting import find_fixed_point
    for sg in segs:
        pts = sg["points"]
        k = next((i for i, q in enumerate(pts) if q["stable"] and q["climb_per_leap"] > 0), None)
        if k is None:
            continue
        prev = pts[k - 1] if k else None
        guess = [np.array((prev or pts[k])["section_point"])]

        def climb(mu):
            p = m.with_params({"I1": 1e-3, "omega": omega, "mu_wall": mu})
            return find_fixed_point(m, SECTION, p, guesses=guess).climb_per_leap
        if prev is None:
            return sg["lo"], "the end of its branch", climb(sg["lo"])
        if prev["stable"]:
            z = brentq(climb, prev["value"], pts[k]["value"], xtol=1e-7)
            return z, "below it the stable gait descends", climb(z)
        ns = [b.value for b in sg["bifs"] if b.type == "neimark_sacker" and prev["value"] <= b.value <= pts[k]["value"]]
        v = ns[0] if ns else pts[k]["value"]
        return v, "the Neimark-Sacker point; below it the gait is unstable" if ns else "", climb(v)
    return None, "", None


def _figure(path, segs_by_omega, rows, least):
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.0, 5.6), sharex=True)
    colors = {10.0: "C0", 15.0: "C3"}
    for omega, segs in segs_by_omega.items():
        col = colors[omega]
        for k, s in enumerate(segs):
            v = np.array([q["value"] for q in s["points"]])
            c = np.array([q["climb_per_leap"] for q in s["points"]]) * 1e3
            mm = np.array([q["max_abs_multiplier"] for q in s["points"]])
            st = np.array([q["stable"] for q in s["points"]])
            lab = f"omega = {omega:g} rad/s" if k == 0 else None
            for ax, y in ((a1, c), (a2, mm)):       # dashed through every point, solid where stable
                ax.plot(v, y, "--", color=col, lw=1.0)
                ax.plot(v, np.where(st, y, np.nan), "-", color=col, lw=1.6, label=lab)
            for b, (bv, bc, bm) in zip(s["bifs"], s["at"]):
                mk = "*" if b.type == "neimark_sacker" else "|"
                for ax, y in ((a1, bc), (a2, bm)):
                    ax.plot([bv], [y], mk, color="k", ms=10 if mk == "*" else 8,
                            mfc="gold" if mk == "*" else None, zorder=5)
        lo, _why, climb_lo = least.get(omega, (None, "", None))
        if lo is not None:
            a1.plot([lo], [climb_lo * 1e3], "D", color=col, ms=7, mfc="white", zorder=4)
        tab = [r for r in rows if r["omega"] == omega and r["orbit"] is not None]
        a1.plot([r["mu_wall"] for r in tab], [r["orbit"].climb_per_leap * 1e3 for r in tab], "o", color=col, mfc="none")
        a2.plot([r["mu_wall"] for r in tab], [r["orbit"].max_abs_multiplier for r in tab], "o", color=col, mfc="none")
    a1.axhline(0.0, color="0.5", lw=0.7)
    a2.axhline(1.0, color="0.5", lw=0.7)
    a2.plot([], [], "*", color="k", mfc="gold", ms=10, label="Neimark-Sacker")
    a2.plot([], [], "|", color="k", ms=8, label="border collision (modes change)")
    a2.plot([], [], "o", color="0.3", mfc="none", label="forward iteration + shooting")
    a2.plot([], [], "D", color="0.3", mfc="white", ms=6, label="smallest mu_wall of a stable climbing gait")
    a2.plot([], [], "--", color="0.3", lw=1.0, label="unstable")
    a2.legend(fontsize=7, loc="upper right")
    a1.set_ylabel("climb per leap [mm]")
    a2.set_ylabel("max |multiplier|")
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    a2.set_xscale("log")
    a2.set_xticks([0.3, 0.5, 0.8, 1, 1.5, 2, 3, 4])
    a2.xaxis.set_major_formatter(ScalarFormatter())
    a2.xaxis.set_minor_formatter(NullFormatter())
    a2.set_xlabel("friction coefficient mu_wall at the tip")
    a1.set_title("DSAC, I1 = 1e-3, Coulomb tip: period-1 gaits against mu_wall", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def _end(seg, side, segs):
    """A branch's end: to 4 decimals where it is a located bifurcation (of this branch or of the
    next, which begins there), else (the corrector was lost: the number moves with the step) to 2."""
    v = seg[side]
    if any(abs(b.value - v) < 1e-6 for sg in segs for b in sg["bifs"]):
        return f"{v:.4f}"
    return f"about {v:.2f} (lost)"


def _row_text(r, segs):
    if r["orbit"] is None:
        on = [sg for sg in segs if sg["lo"] <= r["mu_wall"] <= sg["hi"]]
        also = ""
        if on:
            q = min(on[0]["points"], key=lambda q: abs(q["value"] - r["mu_wall"]))
            also = (f" (the continuation finds a{' stable' if q['stable'] else 'n unstable'} gait there: "
                    f"{' -> '.join(on[0]['modes'])})")
        return f"| {r['omega']:g} | {r['mu_wall']:g} | no gait from this start: {r['reason']}{also} | | |"
    o = r["orbit"]
    return (f"| {r['omega']:g} | {r['mu_wall']:g} | {o.max_abs_multiplier:.4f} ({'stable' if o.stable else 'unstable'}) "
            f"| {o.climb_per_leap * 1e3:+.3f} | {' -> '.join(r['modes'])} |")


def dsac_friction(out, fast, log):
    """Sec 7.1.1 / issue 16: the DSAC's gaits with a Coulomb tip against mu_wall."""
    m = load_model("dsac")
    rows = friction_table(m)
    segs = {w: _segments(m, rows, w) for w in OMEGAS}
    path = out / "dsac_friction_mu.png"
    ns = {w: [b for sg in segs[w] for b in sg["bifs"] if b.type == "neimark_sacker"] for w in OMEGAS}
    least = {w: _least_stable_climbing(m, w, segs[w]) for w in OMEGAS}
    _figure(path, segs, rows, least)
    parts = []
    for w in OMEGAS:
        parts.append(f"omega = {w:g}: " + "; ".join(
            f"mu_wall in [{_end(sg, 'lo', segs[w])}, {_end(sg, 'hi', segs[w])}] ({' -> '.join(sg['modes'])}, max |multiplier| "
            f"{min(q['max_abs_multiplier'] for q in sg['points']):.4f} to "
            f"{max(q['max_abs_multiplier'] for q in sg['points']):.4f})" for sg in segs[w]))
    here = ("Forward iteration (300 leaps) from one start near the no-slip gait, its fixed point on "
            "release_sliding by shooting (exact monodromy), the stance's contact modes (slip- is the tip "
            "sliding down the wall, slip+ up):\n\n"
            "| omega (rad/s) | mu_wall | max abs multiplier | climb per leap (mm) | stance modes |\n|---|---|---|---|---|\n"
            + "\n".join(_row_text(r, segs[r["omega"]]) for r in rows) + "\n\n"
            "Continuation in mu_wall from every gait of the table, over [0.2, 10]; a branch ends where the "
            "sequence of contact modes changes (a border collision; the next branch starts there) or where "
            "the corrector is lost. " + ". ".join(parts) + ". ")
    for w in OMEGAS:
        if ns[w]:
            here += (f"At omega = {w:g} the gait loses stability at mu_wall = {ns[w][0].value:.4f} in a Neimark-Sacker "
                     f"bifurcation ({ns[w][0].detail}); below it the orbit is unstable. ")
    for w in OMEGAS:
        lo, why, _c = least[w]
        if lo is not None:
            here += f"The smallest mu_wall of a stable climbing gait on these branches at omega = {w:g}: {lo:.4f} ({why}). "
    lo10 = least[10.0][0]
    verdict = ("beyond the thesis (its no-slip pin needs unbounded friction at release): "
               + (f"stable climbing at omega = 10 needs mu_wall >= {lo10:.3f}" if lo10 is not None else
                  "no stable climbing gait at omega = 10")
               + (f"; the gait ends below in a Neimark-Sacker bifurcation at {ns[10.0][0].value:.4f}"
                  if ns[10.0] else ""))
    return {"id": "dsac-friction", "title": "DSAC with a Coulomb tip: gaits against mu_wall (Sec 7.1.1, issue 16)",
            "figure": path.name,
            "thesis": "The stance is a no-slip pin that releases when the normal force reaches zero (Sec 3.2); "
                      "Sec 7.1.1 names stick-slip transitions and a more general impact model as future work.",
            "here": here, "verdict": verdict,
            "data": {"rows": [{k: v for k, v in r.items() if k != "orbit"} for r in rows],
                     "neimark_sacker": {w: [b.value for b in ns[w]] for w in OMEGAS},
                     "least_stable_climbing": {w: least[w][0] for w in OMEGAS}}}
