"""Reproduce the thesis's stability claims (docs/reproduction.md); prints one line per claim.

Run: .venv/bin/python benchmarks/reproduce.py            (a few minutes; not part of the tests)
     .venv/bin/python benchmarks/reproduce.py --figures  (docs/figures/dsac_multiplier_locus.png)
"""
import math
import warnings

import numpy as np

warnings.simplefilter("ignore")
from climb.planner.sim.model import load_model  # noqa: E402
from climb.planner.sim.poincare import NoOrbit, Section, poincare_map  # noqa: E402
from climb.planner.sim.shooting import find_fixed_point

DEG = math.pi / 180


def parkourbot(sets, period, controls=None, label=""):
    m = load_model("parkourbot")
    p = m.with_params(sets)
    try:
        o = find_fixed_point(m, "touchdown", p, period=period, controls=controls)
        print(f"parkourbot {label}: period {period}, max|mu| = {o.max_abs_multiplier:.4f}, "
              f"climb/leap {o.climb_per_leap * 1000:.1f} mm, points {np.round(o.points, 4).tolist()}")
    except NoOrbit as exc:
        print(f"parkourbot {label}: {exc}")


def slip_angles():
    m = load_model("slip_hopper")
    for a in (67, 67.4286, 67.8571, 68.2857, 68.7143, 69.1429, 69.5714, 70):
        p = m.with_params({"alpha0": a * DEG})
        try:
            o = find_fixed_point(m, "apex", p, guesses=[[0.95]])   # the low-apex branch of Fig 6.4
            slope = float(np.real(o.multipliers[0]))
            print(f"slip alpha0 = {a:8.4f} deg: apex y* = {o.points[0][0]:.4f} m, slope {slope:+.4f} "
                  f"({'stable' if abs(slope) < 1 else 'unstable'})")
        except NoOrbit as exc:
            print(f"slip alpha0 = {a:8.4f} deg: {exc}")


def slip_scan():
    """All fixed points of the 1-D apex map (grid + brentq), with slopes by central differences."""
    from scipy.optimize import brentq
    m = load_model("slip_hopper")
    sec = Section(m, "apex")
    for a in (67, 67.4286, 67.8571, 68.2857, 68.7143, 69.1429, 69.5714, 70):
        p = m.with_params({"alpha0": a * DEG})
        lo, hi = (float(v) for v in np.array(m.f("section_apex_search_box")(p)).ravel())
        ys = np.linspace(lo + 1e-3, hi, 120)
        F = np.array([(lambda r: r.s[0] - y if r.ok else np.nan)(poincare_map(m, sec, [y], p)) for y in ys])
        roots = []
        for i in range(len(ys) - 1):
            if np.isfinite(F[i]) and np.isfinite(F[i + 1]) and F[i] * F[i + 1] < 0:
                y0 = brentq(lambda y: poincare_map(m, sec, [y], p).s[0] - y, ys[i], ys[i + 1], xtol=1e-12)
                h = 1e-6
                sl = (poincare_map(m, sec, [y0 + h], p).s[0] - poincare_map(m, sec, [y0 - h], p).s[0]) / (2 * h)
                roots.append(f"y*={y0:.4f} slope {sl:+.3f}")
        print(f"slip scan alpha0 = {a:8.4f} deg: " + "; ".join(roots))


def slip_step(alpha_before, alpha_after, dy=-0.02, leaps=12):
    """Converge at alpha_before on level ground, switch to alpha_after, then step down by dy."""
    m = load_model("slip_hopper")
    sec = Section(m, "apex")
    p1 = m.with_params({"alpha0": alpha_before * DEG})
    o = find_fixed_point(m, "apex", p1, guesses=[[0.95]])
    s = o.points[0]
    p2 = m.with_params({"alpha0": alpha_after * DEG})
    for _ in range(leaps):                      # settle on the new controller, level ground
        r = poincare_map(m, sec, s, p2)
        if not r.ok:
            return f"fails before the step ({r.outcome})"
        s = r.s
    p3 = m.with_params({"alpha0": alpha_after * DEG, "dy": dy})
    for i in range(leaps):
        r = poincare_map(m, sec, s, p3)
        if not r.ok:
            return f"fails {i + 1} leap(s) after the step ({r.outcome})"
        s = r.s
    return f"survives the step, apex settles at {s[0]:.4f} m"


def dsac_omega_sweep(I1=1e-3, omegas=(8, 10, 12, 15, 18, 20, 22, 24, 25, 26, 27, 28)):
    m = load_model("dsac")
    guess = None
    for om in omegas:
        p = m.with_params({"I1": I1, "omega": om})
        for period in (1, 2):
            try:
                o = find_fixed_point(m, "release", p, period=period, guesses=[guess] if guess is not None else None)
                if period == 1:
                    guess = o.points[0]
                distinct = period == 1 or np.linalg.norm(o.points[0] - o.points[1]) > 1e-6
                if distinct:
                    print(f"dsac I1={I1:g} omega={om:5.1f}: period {period}, max|mu| {o.max_abs_multiplier:.4f}, "
                          f"mu {np.round(o.multipliers[:2], 3).tolist()}, climb/leap {o.climb_per_leap * 1000:.2f} mm")
            except NoOrbit as exc:
                if period == 1:
                    print(f"dsac I1={I1:g} omega={om:5.1f}: period 1: {str(exc)[:90]}")


if __name__ == "__main__" and "--figures" not in __import__("sys").argv:
    parkourbot({}, 1, label="Fig 5.6a psi0=30deg zeta0=0.93 (default: drag reading)")
    parkourbot({"c_t": 0.0, "c_zeta_hat": 0.4770, "c_psi_hat": 0.2276}, 1, label="Fig 5.6a with Table 5.1's printed damping values")
    for sets, lab in (({}, "drag reading (default)"), ({"c_t": 0.0, "c_zeta_hat": 0.4770, "c_psi_hat": 0.2276}, "printed damping")):
        parkourbot(sets, 2, [{"zeta0_hat": 0.87, "psi0": 30 * DEG}, {"zeta0_hat": 0.90, "psi0": 30 * DEG}],
                   label=f"Fig 5.6b ({lab})")
        parkourbot(sets, 4, [{"zeta0_hat": 0.90, "psi0": 30 * DEG}, {"zeta0_hat": 0.95, "psi0": 35 * DEG}],
                   label=f"Fig 5.6c ({lab})")
    slip_scan()
    slip_angles()
    for dy in (-0.02, 0.02):
        print(f"slip dy = {dy:+.2f} m at 69.1429 deg:", slip_step(69.1429, 69.1429, dy=dy))
        print(f"slip switch to 67.4286 deg, then dy = {dy:+.2f} m:", slip_step(69.1429, 67.4286, dy=dy))
    dsac_omega_sweep()


def dsac_locus_figure(path="docs/figures/dsac_multiplier_locus.png", I1=1e-3):
    """Fig 3.8a's characteristic multiplier locus while varying omega, by continuation."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from climb.planner.analysis.continuation import continue_orbit
    m = load_model("dsac")
    p = m.with_params({"I1": I1, "omega": 8.0})
    branch = continue_orbit(m, "release", p, "omega", 8.0, stop=27.0, steps=38)
    om = np.array([v for v, _o in branch])
    mus = [o.multipliers for _v, o in branch]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True,
                                   gridspec_kw={"width_ratios": [1.1, 1]})
    t = np.linspace(0, 2 * np.pi, 200)
    ax1.plot(np.cos(t), np.sin(t), "k", lw=0.6)
    sc = None
    for v, mu in zip(om, mus):
        mu = mu[np.abs(mu) > 1e-6]
        sc = ax1.scatter(mu.real, mu.imag, c=[v] * len(mu), cmap="viridis", vmin=om[0], vmax=om[-1], s=12)
    fig.colorbar(sc, ax=ax1, label="omega [rad/s]")
    ax1.set_aspect("equal")
    ax1.set_xlabel("Re mu")
    ax1.set_ylabel("Im mu")
    ax1.set_title(f"DSAC period-1 multipliers (I1 = {I1:g} kg m$^2$)", fontsize=10)
    ax2.plot(om, [np.max(np.abs(mu)) for mu in mus], "o-", ms=3)
    ax2.axhline(1.0, color="k", lw=0.6)
    ax2.set_xlabel("omega [rad/s]")
    ax2.set_ylabel("max |mu|")
    ax2.set_title("period doubling where a real multiplier reaches -1", fontsize=10)
    fig.savefig(path, dpi=200)
    plt.close(fig)
    print(f"figure: {path}")


if __name__ == "__main__" and "--figures" in __import__("sys").argv:
    dsac_locus_figure()
