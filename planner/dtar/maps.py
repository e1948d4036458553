"""Parameter maps of the DTAR's climbing conditions (Chapter 4, Fig 4.6-style sweeps): the
minimum eccentric speed and the climbing rate over two parameters. The conditions themselves are
``climb.modelgen.dtar``; the figure is ``climb.planner.figures.dtar.plot_map``."""

from __future__ import annotations

import math
from typing import Iterable, Optional, Tuple

import numpy as np

from climb.modelgen.dtar import PARAMETERS, analyse, climb_rate, resolve_params

__all__ = ["default_range", "parameter_map"]


def default_range(name: str, params: Optional[dict] = None) -> Tuple[float, float]:
    """Default sweep range of a map axis: d_wall (w + 0.1 mm, 1.11 d_wall) [13.1-15
    mm for Table 4.1], h (4, 16 mm) for Table 4.1 (0.5x-2x), otherwise 0.5x-1.5x
    the base value (alpha: 0-pi/2)."""
    p = resolve_params(params)
    if name not in PARAMETERS:
        raise ValueError(f"unknown DTAR parameter {name!r} for the map axis")
    if name == "d_wall":
        return (p["w"] + 1e-4, 1.11 * p["d_wall"])
    if name == "h":
        return (0.5 * p["h"], 2.0 * p["h"])
    if name == "alpha":
        return (0.0, 0.5 * math.pi)
    v = p[name]
    if v == 0.0:
        return (0.0, 1.0)
    return (0.5 * v, 1.5 * v)


def parameter_map(params: Optional[dict] = None, xname: str = "d_wall",
                  yname: str = "h", xrange: Optional[Iterable[float]] = None,
                  yrange: Optional[Iterable[float]] = None, n: int = 41) -> dict:
    """Sweep two parameters on an n x n grid (ranges default to
    :func:`default_range`).

    Returns dict with ``x``, ``y`` (1-D), and 2-D arrays indexed ``[iy, ix]``:
    ``omega_min`` (max of rotation and jamming minima, NaN where the geometry is
    invalid), ``omega_min_rotation``, ``omega_min_jamming``, ``climb_rate``
    (Eq. 4.13, NaN where invalid), ``valid`` (geometry allows the gait),
    ``gait_holds`` (valid and omega above both minima), plus ``xname``,
    ``yname``, ``omega`` and the resolved base ``params``.
    """
    base = resolve_params(params)
    for nm in (xname, yname):
        if nm not in PARAMETERS:
            raise ValueError(f"unknown DTAR parameter {nm!r} for the map axis")
    if xname == yname:
        raise ValueError(f"map axes must differ, got {xname!r} twice")
    if xrange is None:
        xrange = default_range(xname, params)
    if yrange is None:
        yrange = default_range(yname, params)
    n = int(n)
    if n < 2:
        raise ValueError(f"parameter 'n' must be >= 2, got {n}")
    xs = np.linspace(float(xrange[0]), float(xrange[1]), n)
    ys = np.linspace(float(yrange[0]), float(yrange[1]), n)
    shape = (n, n)
    om_rot = np.full(shape, np.nan)
    om_jam = np.full(shape, np.nan)
    V = np.full(shape, np.nan)
    valid = np.zeros(shape, bool)
    user = {k: v for k, v in (params or {}).items()}
    for iy, yv in enumerate(ys):
        for ix, xv in enumerate(xs):
            pp = dict(user)
            pp[xname] = xv
            pp[yname] = yv
            a = analyse(pp)
            om_rot[iy, ix] = a["omega_min_rotation"]
            if a["omega_min_jamming"] is not None:
                om_jam[iy, ix] = a["omega_min_jamming"]
            ok = a["limiting_condition"] is not None   # geometry allows the gait
            valid[iy, ix] = ok
            if ok:
                V[iy, ix] = climb_rate(pp)   # Eq. 4.13 rate the gait would have
    om = np.where(valid, np.fmax(om_rot, om_jam), np.nan)
    omega = base["omega"] if xname != "omega" and yname != "omega" else None
    if omega is None:
        grid_om = np.meshgrid(xs, ys)[0 if xname == "omega" else 1]
        holds = valid & (grid_om > om)
    else:
        holds = valid & (omega > om)
    return {"x": xs, "y": ys, "xname": xname, "yname": yname,
            "omega_min": om, "omega_min_rotation": om_rot, "omega_min_jamming": om_jam,
            "climb_rate": V, "valid": valid, "gait_holds": holds,
            "omega": base["omega"], "params": base}
