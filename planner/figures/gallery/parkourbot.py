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
