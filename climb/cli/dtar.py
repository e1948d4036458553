"""`climb dtar` and `climb simulate dtar`: the DTAR's climbing conditions, climb rate and
parameter maps (climb.modelgen.dtar, planner.dtar, planner.figures.dtar)."""
from __future__ import annotations

from .errors import CliError
from .output import emit_json


def _params(args):
    from climb.planner.dtar.params import parse_params
    from climb.planner.sim.model import parse_settings
    return parse_params(parse_settings(args.set))


def _map_axes(text):
    """--map P1,P2 -> [P1, P2], two DTAR parameters."""
    from climb.modelgen.dtar import PARAMETERS
    names = [n.strip() for n in text.split(",")]
    if len(names) != 2:
        raise CliError("--map expects two parameter names, e.g. --map d_wall,h")
    for n in names:
        if n not in PARAMETERS:
            raise CliError(f"unknown parameter '{n}' for --map (valid: {', '.join(PARAMETERS)})")
    return names


def cmd_dtar(args):
    from climb.modelgen import dtar
    params = _params(args)
    if args.map:
        names = _map_axes(args.map)
        from climb.planner.figures.dtar import plot_map
        out = args.out or f"dtar_map_{names[0]}_{names[1]}.png"
        plot_map(path=out, params=params, xname=names[0], yname=names[1])
        if args.json:
            emit_json({"model": "dtar", "map": names, "out": out})
        else:
            print(f"map of {names[1]} against {names[0]} written to {out}")
        return
    res = dtar.analyse(params)
    if args.json:
        emit_json({"model": "dtar", **{k: (float(v) if isinstance(v, float) else v) for k, v in res.items()}})
        return
    for k, v in res.items():
        print(f"  {k:<20} {v}")


def cmd_simulate_dtar(args):
    from climb.modelgen import dtar
    from climb.planner.dtar.simulation import simulate_placements
    params = _params(args)
    res = simulate_placements(params)
    if args.plot:
        from climb.planner.figures.dtar import plot_simulation
        plot_simulation(res, args.plot)
    rows = {k: v["climb_rate"] for k, v in res.items()}
    predicted = dtar.analyse(params).get("climb_rate")
    if args.json:
        emit_json({"model": "dtar", "climb_rates": rows, "eq_4_13": predicted, "measured_sec_4_4_1": 0.14,
                   "plot": args.plot})
        return
    print("DTAR contact simulation, Fig 4.5 placements of the eccentric mass:")
    for k, v in rows.items():
        print(f"  {k:<10} climb rate {v:+.4f} m/s")
    print(f"  Eq 4.13 predicts {predicted if predicted is None else round(predicted, 4)} m/s; "
          "measured 0.14 m/s (Sec 4.4.1)")
