"""The friction the ParkourBot's Fig 5.6 gaits need, under both lift-off readings (issue 16 item 6).

Per gait: its fixed point (shooting), max |multiplier|, climb per leap, over every stance of its
period the largest |lambda_t / lambda_n| where the wall pushes (all of the stance, and the loaded
part that `climb simulate` reports), whether the wall pulls anywhere, and for each mu whether 30
periods run inside the friction cone (`friction=mu`: leaving it ends the run).

Then (`slip_table`) the same gaits with Coulomb friction at the foot (`mu_wall`, the derived slip
modes of modelgen.massless_slip): per mu and lift-off reading the fixed point found from the
frictionless one (existence), its max |multiplier|, climb per leap and the modes of its stances."""
from __future__ import annotations

import numpy as np

from planner.sim.contact_modes import mode_label
from planner.sim.model import load_model
from planner.sim.poincare import NoOrbit, Section, poincare_map
from planner.sim.shooting import find_fixed_point

DEG = np.pi / 180
GAITS = (("5.6a", 1, None),
         ("5.6b", 2, [{"zeta0_hat": 0.87, "psi0": 30 * DEG}, {"zeta0_hat": 0.90, "psi0": 30 * DEG}]),
         ("5.6c", 4, [{"zeta0_hat": 0.90, "psi0": 30 * DEG}, {"zeta0_hat": 0.95, "psi0": 35 * DEG}]))
MUS = (0.6, 0.7, 0.8, 0.9, 1.0)



def gait(model, reading, period, controls):
    p = model.with_params({"liftoff_reading": reading})
    sec = Section(model, "touchdown")
    o = find_fixed_point(model, "touchdown", p, period=period, controls=controls)
    res = poincare_map(model, sec, o.points[0], p, leaps=period, controls=controls, record=True,
                       engine="casadi")
    f = model.functions["stance_contact_force"]
    ln, lt, loaded, tan_psi = [], [], [], []
    for seg, ev in zip(res.trajectory.segments, res.trajectory.events):
        if seg.phase != "stance":
            continue    # mu_wall = inf here: the foot never slides
        pk = ev.p
        lam = np.array([np.array(f(x, pk)[1]).ravel() for x in seg.x])
        n, t = -lam[:, 0], np.abs(lam[:, 1])
        ln.append(n)
        lt.append(t)
        loaded.append(n >= 0.1 * n.max())
        tan_psi.append(np.abs(np.tan(seg.x[:, 1])))
    n, t, ld = np.concatenate(ln), np.concatenate(lt), np.concatenate(loaded)
    push = n > 0
    need = float(np.max(t[push] / n[push]))
    need = need if need < 1e6 else float("inf")   # lambda_t != 0 where lambda_n reaches 0
    need_loaded = float(np.max(t[ld] / n[ld]))
    pulls = bool(np.any(n < -1e-9 * n.max()))   # below rounding at the lift-off event itself
    # the need if the foot force were along the leg (c_t a drag on the body from outside): |tan psi|
    need_axial = float(np.max(np.concatenate(tan_psi)))
    runs = {}
    for mu in MUS:
        r = poincare_map(model, sec, o.points[0], p, leaps=30 * period, controls=controls, friction=mu)
        runs[mu] = "yes" if r.ok else ("cone left" if r.outcome == "left_friction_cone" else r.outcome)
    return o, need, need_loaded, need_axial, pulls, float(-n.min()), runs


def slip_gait(model, reading, mu, period, controls, start):
    """The gait with the foot's Coulomb friction mu (mu_wall) from the frictionless fixed point."""
    p = model.with_params({"liftoff_reading": reading, "mu_wall": mu})
    o = find_fixed_point(model, "touchdown", p, period=period, controls=controls, guesses=[start])
    res = poincare_map(model, Section(model, "touchdown"), o.points[0], p, leaps=period, controls=controls,
                       record=True)
    modes, stance = [], []
    for seg, ev in zip(res.trajectory.segments, res.trajectory.events):
        if model.desc["phases"][seg.phase]["contacts"]:
            stance.append(mode_label(model, seg.phase))
        elif stance:
            modes.append(" -> ".join(stance) + " -> release")
            stance = []
    return o, sorted(set(modes))


def slip_table(m, readings=((1, "normal force 0"), (0, "rest length"))):
    print("| gait | lift-off | mu_wall | max abs multiplier | climb per leap (mm) | stance modes |")
    print("|---|---|---|---|---|---|")
    for name, period, controls in GAITS:
        for reading, lab in readings:
            p = m.with_params({"liftoff_reading": reading})
            start = find_fixed_point(m, "touchdown", p, period=period, controls=controls).points[0]
            for mu in MUS:
                try:
                    o, modes = slip_gait(m, reading, mu, period, controls, start)
                except NoOrbit as exc:
                    print(f"| {name} | {lab} | {mu} | no gait: {str(exc)[:120]} | | |")
                    continue
                print(f"| {name} | {lab} | {mu} | {o.max_abs_multiplier:.4f} | {o.climb_per_leap * 1000:+.2f} | "
                      f"{'; '.join(modes)} |", flush=True)


def main():
    m = load_model("parkourbot")
    slip_table(m)
    print("| gait | lift-off | max abs multiplier | climb per leap (mm) | wall pulls (max N) | needed mu (stance) | needed mu (loaded) | foot force along the leg: max abs tan psi | "
          + " | ".join(f"mu {mu}" for mu in MUS) + " |")
    print("|" + "---|" * (8 + len(MUS)))
    for name, period, controls in GAITS:
        for reading, lab in ((0, "rest length"), (1, "normal force 0"), (2, "axial force 0")):
            try:
                o, need, need_loaded, need_axial, pulls, pull, runs = gait(m, reading, period, controls)
            except NoOrbit as exc:
                print(f"| {name} | {lab} | no gait: {exc} |")
                continue
            print(f"| {name} | {lab} | {o.max_abs_multiplier:.4f} | {o.climb_per_leap * 1000:+.2f} | "
                  f"{'yes (%.3f)' % pull if pulls else 'no'} | {need:.3f} | {need_loaded:.3f} | {need_axial:.3f} | "
                  + " | ".join(runs[mu] for mu in MUS) + " |")


if __name__ == "__main__":
    main()
