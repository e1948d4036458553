"""The main job (`climb run`, the README's first command) on the built-in defaults: derive every
model (modelgen), summarise DSAC's equations, find, verify and draw both robots' gaits at the
thesis defaults, and end with a verified ParkourBot plan for a known terrain sequence (planner).

climb/ is the layer above modelgen and planner, so this module may use both.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

# Sec 6.4: zeta0_hat = 0.85; the damping is the spec's default drag reading of Eq 5.3 (reproduces Fig 5.6)
PARKOURBOT_CH6 = {"zeta0_hat": 0.85}

# the gaits of the main job: (model, section)
GAITS = (("dsac", "release"), ("parkourbot", "touchdown"))


def _stderr(msg):
    print(msg, file=sys.stderr)


def summary(model: str) -> str:
    """Text summary of a model's derived equations: phases, states, contacts, guards, groups."""
    from climb.planner.sim.model import load_model
    m = load_model(model)
    lines = [f"{m.desc['title']} ({model}): {', '.join(m.desc['phases'])} phases; "
             f"equations in generated/{model}/equations.md"]
    for name, ph in m.desc["phases"].items():
        lines.append(f"  phase {name}: state ({', '.join(ph['state'])})"
                     + (f", contacts {', '.join(c['name'] for c in ph['contacts'])}" if ph["contacts"] else ""))
    for name, gd in m.desc["guards"].items():
        then = f"-> {gd['next']} (reset {gd['reset']})" if gd["outcome"] is None else f"-> outcome {gd['outcome']}"
        lines.append(f"  guard {name}: {gd['expr']} crossing {'up' if gd['direction'] > 0 else 'down'} in {gd['phase']} {then}")
    g = m.groups()
    lines.append("  groups at thesis defaults: " + ", ".join(f"{n}={v:.4g}" for n, v in zip(m.group_names, g)))
    return "\n".join(lines)


def gait_rows(out: str, log=_stderr) -> list:
    """One table row per robot of GAITS: its verified period-1 gait at the thesis defaults (the
    thesis's contact reading where the strict one finds none), drawn over 6 leaps into `out`."""
    from climb.planner.figures.trajectory import plot_trajectory
    from climb.planner.sim.accuracy import find_verified_fixed_point
    from climb.planner.sim.model import load_model
    from climb.planner.sim.poincare import NoOrbit, Section, poincare_map

    os.makedirs(out, exist_ok=True)
    rows = []
    for model, section in GAITS:
        m = load_model(model)
        p = m.default_params()
        strict = True
        try:
            orbit = find_verified_fixed_point(m, section, p)
        except NoOrbit as exc:
            log(f"{model}: {exc}; retrying with the thesis's contact reading (--thesis-contact)")
            strict = False
            try:
                orbit = find_verified_fixed_point(m, section, p, strict_entry=False)
            except NoOrbit as exc2:
                rows.append((model, "-", str(exc2)))
                continue
        model_label = model if strict else model + " (thesis contact)"
        res = poincare_map(m, Section(m, section), orbit.points[0], p, leaps=6, record=True, strict_entry=strict)
        fig = os.path.join(out, f"{model}_gait.png")
        plot_trajectory(m, res.trajectory, fig, section=m.desc["sections"][section]["guard"],
                        title=f"{m.desc['title']}: period-1 gait at the thesis defaults, 6 leaps")
        pt = ", ".join(f"{n}={v:.4g}" for n, v in zip(orbit.state_names, orbit.points[0]))
        eff = "" if orbit.efficiency is None else f"{orbit.efficiency:.3g}"
        rows.append((model_label, pt, f"{orbit.max_abs_multiplier:.4f}", "yes" if orbit.stable else "no",
                     f"{orbit.climb_per_leap * 1e3:.3f}", f"{orbit.flight_time:.4f}", f"{orbit.stance_time:.4f}",
                     f"{orbit.work:.4g}" if orbit.work else "", eff,
                     f"{orbit.accuracy['map_difference']:.1e}", fig))
    return rows


# issue 16: the DSAC gait under the consistent contact model (a Coulomb tip at this coefficient),
# beside the thesis's no-slip pin (mu_wall = inf), at the gait the README's pictures show
FRICTION_GAIT = {"I1": 1e-3, "omega": 10.0}
FRICTION_MU = 0.8


def friction_lines() -> list:
    """The DSAC's verified period-1 gait at FRICTION_GAIT with the no-slip pin and with a Coulomb
    tip (mu_wall = FRICTION_MU): stance modes, multipliers, stability, climb per leap, as lines."""
    from climb.planner.sim.accuracy import find_verified_fixed_point
    from climb.planner.sim.model import load_model, section_name
    from climb.planner.sim.shooting import contact_modes
    m = load_model("dsac")
    lines = [f"\nthe DSAC gait (I1 = {FRICTION_GAIT['I1']:g}, omega = {FRICTION_GAIT['omega']:g}) under the consistent "
             f"contact model (Coulomb friction at the tip, mu_wall = {FRICTION_MU:g}) beside the thesis's no-slip pin:",
             "  contact | section | stance modes | max|mu| | stable | climb/leap [mm] | multipliers"]
    for label, mu in (("no-slip pin (mu_wall = inf)", float("inf")), (f"Coulomb, mu_wall = {FRICTION_MU:g}", FRICTION_MU)):
        p = m.with_params({**FRICTION_GAIT, "mu_wall": mu})
        sec = section_name(m, None, p)
        o = find_verified_fixed_point(m, sec, p)
        modes = " -> ".join(contact_modes(m, o) + ["release"])
        mults = ", ".join(f"{z.real:.4f}{z.imag:+.4f}j" for z in o.multipliers)
        lines.append(f"  {label} | {sec} | {modes} | {o.max_abs_multiplier:.4f} | {'yes' if o.stable else 'no'} | "
                     f"{o.climb_per_leap * 1e3:+.3f} | {mults}")
    return lines


def _orbit_cells(o) -> str:
    """max|mu| | stable | climb/leap [mm] | stance [s] of an orbit, as table cells."""
    return (f"{o.max_abs_multiplier:.4f} | {'yes' if o.stable else 'no'} | {o.climb_per_leap * 1e3:+.2f} | "
            f"{o.stance_time:.4f}")


def parkourbot_friction_lines() -> list:
    """The ParkourBot's default gait (Fig 5.6a) on a wall of friction FRICTION_MU: the thesis's
    foot (pinned, lift-off at rest length) checked against the cone, and the consistent contact
    model (Coulomb friction at the foot, mu_wall, with its slip modes; lift-off when the foot's
    normal force vanishes, liftoff_reading = 1, so the wall never pulls), as lines."""
    from climb.planner.sim.accuracy import find_verified_fixed_point
    from climb.planner.sim.model import load_model
    from climb.planner.sim.shooting import contact_modes
    from climb.planner.sim.simulate import simulate_leaps
    m = load_model("parkourbot")
    lines = [f"\nthe ParkourBot gait (Table 5.1, Fig 5.6a) with its foot on a wall of friction mu = {FRICTION_MU:g}:",
             "  contact | stance modes | max|mu| | stable | climb/leap [mm] | stance [s] | 30 leaps"]
    pin = m.with_params({})
    o = find_verified_fixed_point(m, "touchdown", pin)
    free, _, _ = simulate_leaps(m, "touchdown", pin, 1, start=o.points[0])
    needed = max((st["max_abs_lambda_t_over_lambda_n"] for st in free["stances"]
                  if st.get("max_abs_lambda_t_over_lambda_n") is not None), default=float("nan"))
    cone, _, _ = simulate_leaps(m, "touchdown", pin, 30, start=o.points[0], friction=FRICTION_MU)
    ended = ("inside the cone" if cone["outcome"] == "completed" else
             f"{cone['outcome']} after {cone['leaps_completed']} leaps (t = {cone['t_end']:.4f} s)")
    lines.append(f"  pinned foot, lift-off at rest length (thesis; loaded stance needs mu = {needed:.3f}) | stick -> release | "
                 f"{_orbit_cells(o)} | {ended}")
    p = m.with_params({"mu_wall": FRICTION_MU, "liftoff_reading": 1})
    o = find_verified_fixed_point(m, "touchdown", p)
    run, _, _ = simulate_leaps(m, "touchdown", p, 30, start=o.points[0])
    modes = " -> ".join(contact_modes(m, o) + ["release"])
    ended = "climbs" if run["outcome"] == "completed" else f"{run['outcome']} after {run['leaps_completed']} leaps"
    lines.append(f"  Coulomb, mu_wall = {FRICTION_MU:g}, lift-off at zero normal force | {modes} | "
                 f"{_orbit_cells(o)} | {ended}")
    return lines


# issue 18: the plan's success over a robot a few percent off its spec
MAIN_JOB_UNCERTAIN = ("k=525±5%", "m=1.54±3%", "c_zeta=1.54±20%", "c_t=1.54±20%")


def known_terrain_plan(out: str) -> list:
    """The main job's ending (issue 9), as lines: a verified ParkourBot plan for the known terrain
    sequence planner/terrains/parkourbot_narrowing.toml (d = 0.5167 m to 1.2 m, then 0.35 m),
    with its figures in `out`."""
    import climb.planner as planner_pkg
    from climb.planner.figures.planning import plot_graph_figures, plot_run
    from climb.planner.planning.graph import build_graph
    from climb.planner.planning.plan import parse_node, plan_sequence
    from climb.planner.planning.terrain import load_terrain
    from climb.planner.sim.model import load_model

    t = time.perf_counter()
    m = load_model("parkourbot")
    seq = load_terrain(Path(planner_pkg.__file__).parent / "terrains" / "parkourbot_narrowing.toml")
    # Eq 5.3's damping as Table 5.1 prints it (the groups that reproduce Fig 5.6, docs/reproduction.md)
    tg = build_graph(m, "touchdown", ("psi0", [0.35, 0.5, 0.65]), ("d", [0.35, 0.5167]), PARKOURBOT_CH6,
                     grid_shape=(10, 10), maps=5, erosion=1, check="simulation")
    pl = plan_sequence(tg, seq, parse_node(tg, "psi0=0.35,d=0.5167"))
    st = tg.stats
    lines = [f"\nplan for a known terrain sequence (ParkourBot, zeta0_hat = 0.85, the drag reading of Eq 5.3; "
             f"d = 0.5167 m up to 1.2 m, then 0.35 m up to 2.5 m): graph of {len(tg.nodes)} nodes, "
             f"{tg.G.number_of_edges()} edges ({st['edges_by_cells']} by cell mapping, "
             f"{st['edges_by_simulation']} by simulation), {time.perf_counter() - t:.1f} s"]
    if not pl.found:
        return lines + [f"  no plan: {pl.reason}"]
    for s in pl.switches:
        lines.append(f"  {s['kind']:<10} {s['from']} -> {s['to']} at {s['at_height']:.3f} m")
    sim = pl.simulation
    lines.append(f"  verified by simulation: {sim['leaps']} leaps, outcome {sim['outcome']}, "
                 f"height gained {sim['height_gained']:.3f} m")
    from climb.planner.planning.beyond import sequence_success     # issue 18: a robot a few % off its spec
    r = sequence_success(tg, seq, pl, MAIN_JOB_UNCERTAIN, samples=100)
    lines.append(f"  success over {', '.join(MAIN_JOB_UNCERTAIN)} ({r['runs']} robots): {r['rate']:.2f} "
                 f"(Clopper-Pearson 95 % {r['clopper_pearson95'][0]:.2f}-{r['clopper_pearson95'][1]:.2f})")
    figs = plot_graph_figures(tg, out, pl.path) + [plot_run(tg, pl, os.path.join(out, "parkourbot_plan_run.png"), seq)]
    return lines + ["  figures: " + ", ".join(figs)]


def main_job(out: str = "climb-out", say=print, log=_stderr):
    """Derive, summarise, find the gaits, draw them, plan: the report line by line through `say`
    (stdout), progress and retries through `log` (stderr); figures under `out`."""
    from climb.modelgen.emit import write_model
    from climb.modelgen.spec import model_names

    t = time.perf_counter()
    for name in model_names():
        write_model(name)
    log(f"derived {len(model_names())} models in {time.perf_counter() - t:.1f} s")
    say(summary("dsac"))
    rows = gait_rows(out, log)
    say("\ngaits at the thesis defaults (Table 3.1, Table 5.1 with psi0 = 30 deg, zeta0_hat = 0.93):")
    head = ("model", "section point", "max|mu|", "stable", "climb/leap [mm]", "flight [s]", "stance [s]",
            "work [J]", "efficiency", "map vs solve_ivp", "figure")
    say(" | ".join(head))
    for r in rows:
        say(" | ".join(r))
    for line in friction_lines() + parkourbot_friction_lines():
        say(line)
    for line in known_terrain_plan(out):
        say(line)
    from climb.planner.figures.animation import main_job_pictures
    t = time.perf_counter()
    pictures = main_job_pictures(out)
    say(f"\npictures of the DSAC gait (I1 = 1e-3, omega = 10): {', '.join(pictures)} "
        f"({time.perf_counter() - t:.1f} s)")
