"""Analytic climbing conditions of the DTAR (Dynamic Tube Ascending Robot).

Implements Chapter 4 ("DTAR") of the thesis *Minimalistic Dynamic Climbing*:

* ``theta_m``                      -- jammed tilt angle, Eq. 4.9
* ``rotation_theta_ddot``          -- angular acceleration about the upper contact, Eq. 4.5
* ``rotation_omega_min``           -- rotation condition, Eq. 4.6-4.7
* ``jamming_force_range`` / ``jamming_feasible`` / ``jamming_omega_min``
                                   -- jamming condition of Sec. 4.2.2 as a general
                                      linear program over the composite wrench cone of
                                      the two Coulomb contacts (scipy ``linprog``)
* ``jamming_omega_min_vertex``     -- closed form of the same LP (moment labelling
                                      vertices), the corrected Eq. 4.8/4.10
* ``jamming_omega_min_printed``    -- Eq. 4.8-4.10 exactly as printed (audited in
                                      docs/dtar.md; it is *not* right as printed)
* ``climb_rate``                   -- Eq. 4.13
* ``analyse``                      -- all of the above for one parameter set

The parameter maps over these conditions are ``climb.planner.dtar.maps``, their figure
``climb.planner.figures.dtar``.

It lives in modelgen because it is the DTAR's model (Chapter 4's conditions are closed forms
and a linear program, not a Lagrangian spec), and the audit recomputes the thesis's DTAR tables
from it; planner's DTAR analysis builds on it. It never imports sympy, so planner may use it.

All quantities are SI.  Every public function takes a *partial* parameter dict that
is merged over :data:`DEFAULTS` (Table 4.1, straight-tube column).  This module uses
only numpy/scipy (never sympy).

Geometry conventions (see docs/dtar.md, "Contact geometry")
-----------------------------------------------------------
Jammed pose of Fig. 4.4 (theta = theta_m), drawn with the body tilted clockwise by
theta_m.  The origin is the *lower* contact: the bottom-left O-ring corner touching the
left wall.  Body axes: width axis ``e_x = (cos t, -sin t)``, body (long) axis
``e_z = (sin t, cos t)``.

* lower contact ``c1 = (0, 0)``, inward wall normal ``n1 = (+1, 0)``
* upper contact ``c2 = w e_x + h e_z = (d_wall, h cos t - w sin t)``, normal ``(-1, 0)``
  (``w cos t + h sin t = d_wall`` is exactly Eq. 4.9)
* CoM ``G = c2 - L (sin(alpha) e_x + cos(alpha) e_z)`` (L, alpha of Fig. 4.1b, measured
  from the upper contact point; default CoM = body centre, so L = sqrt(w^2+h^2)/2 and
  alpha = atan(w/h))
* eccentric mass ``E = c1 + (w/2) e_x + (h + l_e) e_z`` -- on the body axis, l_e above
  the top O-ring (the climbing placement of Fig. 4.5; the same l_e is the moment arm
  ``F l_e`` of Eq. 4.3 about the upper contact)
* eccentric force ``F u`` with ``u = e_x`` rotated by ``phase`` (phase 0: perpendicular
  to the body axis, pushing the top towards the wall of the upper contact -- the
  phase that Eq. 4.8's ``sec(theta_m)`` factor assumes).

Friction cones: edges ``n_i +/- mu t`` with ``t = (0, 1)``.  Wrenches are
``(f_x, f_y, tau_z)`` with moments about the origin.
"""

from __future__ import annotations

import math
from typing import Dict, Optional, Tuple

import numpy as np

__all__ = [
    "PARAMETERS",
    "DEFAULTS",
    "PRINTED_V_EQ_4_14",
    "MEASURED_V_SEC_4_4_1",
    "resolve_params",
    "eccentric_force",
    "theta_m",
    "rotation_theta_ddot",
    "rotation_omega_min",
    "jammed_pose",
    "contact_wrench_generators",
    "jamming_feasible",
    "jamming_force_range",
    "jamming_omega_min",
    "FORCE_DIRECTIONS",
    "force_phase",
    "jamming_omega_min_vertex",
    "jamming_printed_terms",
    "jamming_omega_min_printed",
    "jamming_omega_min_printed_fixed_cot",
    "jamming_omega_min_corrected",
    "wedged",
    "gait_validity",
    "climb_rate",
    "analyse",
]

#: name -> (unit, description).  ``L``, ``alpha`` and ``I`` default to ``None``
#: meaning "derived from w, h, M" (CoM at the body centre, uniform rectangle).
PARAMETERS: Dict[str, Tuple[str, str]] = {
    "w": ("m", "body width (Table 4.1)"),
    "h": ("m", "body height between the O-rings (Table 4.1)"),
    "d_wall": ("m", "tube width (Table 4.1)"),
    "mu": ("-", "Coulomb friction coefficient O-ring/wall (Table 4.1)"),
    "m": ("kg", "eccentric mass (Table 4.1)"),
    "e": ("m", "eccentricity of the eccentric mass (Table 4.1)"),
    "M": ("kg", "total mass (Table 4.1)"),
    "l_e": ("m", "shaft length: eccentric mass height above the top O-ring (Table 4.1)"),
    "omega": ("rad/s", "angular velocity of the eccentric mass (Table 4.1)"),
    "g": ("m/s^2", "gravitational acceleration"),
    "L": ("m", "distance upper contact point -> CoM (Fig. 4.1b); None: sqrt(w^2+h^2)/2 "
                "(CoM at body centre)"),
    "alpha": ("rad", "angle of r_G/c from the body axis (Fig. 4.1b); None: atan(w/h) "
                     "(CoM at body centre)"),
    "I": ("kg m^2", "moment of inertia about the CoM; None: M (w^2+h^2)/12 "
                    "(uniform rectangle)"),
}

#: Table 4.1, straight square tube column (Sec. 4.4.1).
DEFAULTS: Dict[str, Optional[float]] = {
    "w": 0.013,
    "h": 0.008,
    "d_wall": 0.0135,
    "mu": 0.5,
    "m": 0.0005,
    "e": 0.0013,
    "M": 0.0025,
    "l_e": 0.005,
    "omega": 600.0,
    "g": 9.81,
    "L": None,
    "alpha": None,
    "I": None,
}

#: Eq. 4.14 as printed, and the measured rate of Sec. 4.4.1 (14 mm in 100 ms).
PRINTED_V_EQ_4_14 = 0.1673
MEASURED_V_SEC_4_4_1 = 0.14

_POSITIVE = ("w", "h", "d_wall", "m", "e", "M", "l_e", "L", "I")
_NONNEG = ("mu", "omega", "g")
_DERIVABLE = ("L", "alpha", "I")


# --------------------------------------------------------------------------- params
def resolve_params(params: Optional[dict] = None, **overrides) -> Dict[str, float]:
    """Merge ``params``/``overrides`` over DEFAULTS, validate, derive L, alpha, I.

    Raises ``ValueError`` (one line, naming the parameter) for unknown keys,
    non-numeric, NaN/inf, negative or zero values where they are not allowed.
    """
    merged = dict(DEFAULTS)
    for src in (params or {}), overrides:
        for key, val in src.items():
            if key not in PARAMETERS:
                raise ValueError(f"unknown DTAR parameter {key!r} "
                                 f"(known: {', '.join(PARAMETERS)})")
            merged[key] = val
    out: Dict[str, float] = {}
    for key, val in merged.items():
        if val is None:
            if key in _DERIVABLE:
                out[key] = None  # type: ignore[assignment]
                continue
            raise ValueError(f"parameter {key!r} must be a number, got None")
        if isinstance(val, bool):
            raise ValueError(f"parameter {key!r} must be a number, got {val!r}")
        try:
            fval = float(val)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {key!r} must be a number, got {val!r}") from None
        if not math.isfinite(fval):
            raise ValueError(f"parameter {key!r} must be finite, got {fval!r}")
        if key in _POSITIVE and fval <= 0.0:
            raise ValueError(f"parameter {key!r} must be > 0 [{PARAMETERS[key][0]}], "
                             f"got {fval!r}")
        if key in _NONNEG and fval < 0.0:
            raise ValueError(f"parameter {key!r} must be >= 0 [{PARAMETERS[key][0]}], "
                             f"got {fval!r}")
        out[key] = fval
    w, h = out["w"], out["h"]
    if out["L"] is None:
        out["L"] = 0.5 * math.hypot(w, h)
    if out["alpha"] is None:
        out["alpha"] = math.atan2(w, h)
    if out["I"] is None:
        out["I"] = out["M"] * (w * w + h * h) / 12.0
    return out


def eccentric_force(params: Optional[dict] = None) -> float:
    """Amplitude of the eccentric force F = m omega^2 e [N]."""
    p = resolve_params(params)
    return p["m"] * p["omega"] ** 2 * p["e"]


# ------------------------------------------------------------------ Eq 4.9 theta_m
def theta_m(params: Optional[dict] = None) -> Optional[float]:
    """Jammed tilt angle, Eq. 4.9: asin(d_wall/sqrt(w^2+h^2)) - atan(w/h) [rad].

    Returns ``None`` when ``d_wall >= sqrt(w^2+h^2)`` (the body can turn freely, the
    jammed pose of Fig. 4.4 does not exist).  For ``d_wall < w`` the value is
    negative (the body does not fit upright); :func:`gait_validity` flags it.
    """
    p = resolve_params(params)
    diag = math.hypot(p["w"], p["h"])
    if p["d_wall"] >= diag:
        return None
    return math.asin(p["d_wall"] / diag) - math.atan2(p["w"], p["h"])


# ------------------------------------------------------------ Eq 4.5-4.7 rotation
def rotation_theta_ddot(params: Optional[dict] = None, theta: float = 0.0,
                        F: Optional[float] = None) -> float:
    """Eq. 4.5: theta_ddot = (F l_e - M g L sin(theta+alpha)) / (I + M L^2)."""
    p = resolve_params(params)
    if F is None:
        F = p["m"] * p["omega"] ** 2 * p["e"]
    num = F * p["l_e"] - p["M"] * p["g"] * p["L"] * math.sin(theta + p["alpha"])
    return num / (p["I"] + p["M"] * p["L"] ** 2)


def rotation_omega_min(params: Optional[dict] = None, theta: float = 0.0) -> float:
    """Rotation condition.  theta=0 (default) is Eq. 4.7 exactly:
    omega > sqrt(M g L sin(alpha) / (m e l_e)).  A non-zero ``theta`` gives the
    (stricter, for theta+alpha < pi/2) requirement that Eq. 4.5 stays positive up to
    that angle, e.g. ``theta=theta_m(p)``.  Returns 0 if gravity helps the rotation.
    """
    p = resolve_params(params)
    s = p["M"] * p["g"] * p["L"] * math.sin(theta + p["alpha"])
    if s <= 0.0:
        return 0.0
    return math.sqrt(s / (p["m"] * p["e"] * p["l_e"]))


# ------------------------------------------------------------ Sec 4.2.2 jamming (LP)
def jammed_pose(params: Optional[dict] = None, phase: float = 0.0) -> dict:
    """Geometry of the jammed pose of Fig. 4.4 (see module docstring).

    Returns dict with ``theta`` and 2-vectors ``c1, n1, c2, n2, G, E, u``.
    Raises ValueError if the pose does not exist (d_wall >= sqrt(w^2+h^2)).
    """
    p = resolve_params(params)
    th = theta_m(p)
    if th is None:
        raise ValueError("parameter 'd_wall' >= sqrt(w^2+h^2): jammed pose does not exist")
    ex = np.array([math.cos(th), -math.sin(th)])
    ez = np.array([math.sin(th), math.cos(th)])
    c1 = np.zeros(2)
    c2 = p["w"] * ex + p["h"] * ez
    G = c2 - p["L"] * (math.sin(p["alpha"]) * ex + math.cos(p["alpha"]) * ez)
    E = c1 + 0.5 * p["w"] * ex + (p["h"] + p["l_e"]) * ez
    u = math.cos(phase) * ex + math.sin(phase) * ez
    return {"theta": th, "c1": c1, "n1": np.array([1.0, 0.0]),
            "c2": c2, "n2": np.array([-1.0, 0.0]), "G": G, "E": E, "u": u}


def _cross(r, f) -> float:
    return float(r[0] * f[1] - r[1] * f[0])


def _wrench(point, force) -> np.ndarray:
    return np.array([force[0], force[1], _cross(point, force)])


def contact_wrench_generators(params: Optional[dict] = None) -> np.ndarray:
    """3x4 matrix whose columns are the friction-cone edge wrenches (unit normal
    force) of the two contacts in the jammed pose: n_i + mu t, n_i - mu t."""
    p = resolve_params(params)
    pose = jammed_pose(p)
    t = np.array([0.0, 1.0])
    cols = []
    for c, n in ((pose["c1"], pose["n1"]), (pose["c2"], pose["n2"])):
        for s in (+1.0, -1.0):
            cols.append(_wrench(c, n + s * p["mu"] * t))
    return np.array(cols).T


def _scaled_problem(p, pose):
    """Generators, gravity wrench, unit-F wrench, with moments scaled by 1/diag."""
    scale = np.array([1.0, 1.0, 1.0 / math.hypot(p["w"], p["h"])])
    A = contact_wrench_generators(p) * scale[:, None]
    wg = _wrench(pose["G"], np.array([0.0, -p["M"] * p["g"]])) * scale
    wu = _wrench(pose["E"], pose["u"]) * scale
    return A, wg, wu


def jamming_feasible(params: Optional[dict] = None, F: Optional[float] = None,
                     phase: float = 0.0) -> bool:
    """General jamming test: can the composite wrench cone of the two Coulomb
    contacts balance gravity + the eccentric force F u (F = m omega^2 e by default)?

    Solves the LP  find lambda >= 0 with A lambda = -(w_gravity + F w_u).
    """
    from scipy.optimize import linprog

    p = resolve_params(params)
    if F is None:
        F = p["m"] * p["omega"] ** 2 * p["e"]
    pose = jammed_pose(p, phase)
    A, wg, wu = _scaled_problem(p, pose)
    b = -(wg + F * wu)
    res = linprog(np.zeros(4), A_eq=A, b_eq=b, bounds=[(0, None)] * 4, method="highs")
    return bool(res.status == 0)


def jamming_force_range(params: Optional[dict] = None,
                        phase: float = 0.0) -> Tuple[float, float]:
    """Interval [F_lo, F_hi] of eccentric-force amplitudes for which the jam holds.

    The feasible set of F is convex (a ray intersected with a convex cone), so it
    is one interval; both ends come from one LP each (min F, max F).  Returns
    ``(inf, inf)`` if no F jams (e.g. mu = 0), ``F_hi = inf`` if unbounded above.
    """
    from scipy.optimize import linprog

    p = resolve_params(params)
    pose = jammed_pose(p, phase)
    A, wg, wu = _scaled_problem(p, pose)
    A_eq = np.hstack([A, wu[:, None]])
    bounds = [(0, None)] * 5
    lo = linprog(np.r_[np.zeros(4), 1.0], A_eq=A_eq, b_eq=-wg, bounds=bounds,
                 method="highs")
    if lo.status != 0:
        return (math.inf, math.inf)
    hi = linprog(np.r_[np.zeros(4), -1.0], A_eq=A_eq, b_eq=-wg, bounds=bounds,
                 method="highs")
    F_hi = math.inf if hi.status == 3 else float(hi.x[4])
    return (max(0.0, float(lo.x[4])), F_hi)


#: Readings of the eccentric force's direction in the jammed pose (issue 10, item 7):
#: "perpendicular" to the body axis (phase 0, what Eq. 4.8's sec(theta_m) implies; the
#: default) or "horizontal" (phase theta_m: u = (cos(theta_m - phase), -sin(theta_m - phase))
#: in the world frame, see the module docstring). docs/dtar.md gives both numbers.
FORCE_DIRECTIONS = ("perpendicular", "horizontal")


def force_phase(direction: str = "perpendicular", params: Optional[dict] = None) -> float:
    """The phase of F (see jammed_pose) that points it in the named direction."""
    if direction not in FORCE_DIRECTIONS:
        raise ValueError(f"unknown force direction '{direction}' (valid: {', '.join(FORCE_DIRECTIONS)})")
    if direction == "perpendicular":
        return 0.0
    th = theta_m(resolve_params(params))
    if th is None:
        raise ValueError("the jammed pose does not exist for these parameters (no theta_m)")
    return th


def jamming_omega_min(params: Optional[dict] = None, phase: float = 0.0,
                      direction: Optional[str] = None) -> float:
    """Minimum omega for jamming from the LP: sqrt(F_lo / (m e)).  ``inf`` if the
    contacts can never balance the load (e.g. mu = 0); 0 if the jam is
    self-locking (wedged, see :func:`wedged`). ``direction`` (one of
    FORCE_DIRECTIONS) overrides ``phase``."""
    p = resolve_params(params)
    if direction is not None:
        phase = force_phase(direction, p)
    F_lo, _ = jamming_force_range(p, phase)
    if math.isinf(F_lo):
        return math.inf
    return math.sqrt(F_lo / (p["m"] * p["e"]))


def _plus_region_vertices(p, pose) -> Dict[str, np.ndarray]:
    """Vertices of the (+) moment-labelling region of Fig. 4.3(d).

    With c1 = (0, 0) and c2 = (d, dy): the (+) set is
    mu|x| < y < dy - mu|x - d|, a quadrilateral q-c1-p-c2 which is non-empty iff
    dy > mu d (otherwise the pose is force-closure / wedged).  ``p`` is the
    'top right corner' of Sec. 4.2.2.
    """
    d, dy = pose["c2"]
    mu = p["mu"]
    px = (dy + mu * d) / (2.0 * mu) if mu > 0 else math.inf
    qx = (mu * d - dy) / (2.0 * mu) if mu > 0 else -math.inf
    return {"p": np.array([px, mu * px]), "c1": pose["c1"], "c2": pose["c2"],
            "q": np.array([qx, -mu * qx])}


def jamming_omega_min_vertex(params: Optional[dict] = None, phase: float = 0.0) -> float:
    """Closed form of the jamming LP via moment labelling (corrected Eq. 4.8/4.10).

    The balancing wrench -w_r lies in the composite cone iff its moment about
    every vertex v of the (+) region is >= 0:
        M g (G_x - v_x) - F [(E - v) x u] >= 0     for v in {p, c1, c2, q}.
    Each vertex gives a lower (or upper) bound on F; F_min is the largest lower
    bound.  For the table values the critical vertex is p, i.e.
        F > M g (p_x - G_x) / ((E_y - p_y) u_x - (E_x - p_x) u_y).
    """
    p = resolve_params(params)
    if p["mu"] <= 0.0:
        return math.inf
    pose = jammed_pose(p, phase)
    if wedged(p):
        return 0.0
    Mg = p["M"] * p["g"]
    G, E, u = pose["G"], pose["E"], pose["u"]
    lo, hi = 0.0, math.inf
    for v in _plus_region_vertices(p, pose).values():
        a = Mg * (G[0] - v[0])          # need a - F c >= 0
        c = _cross(E - v, u)
        if c > 0:
            hi = min(hi, a / c)
        elif c < 0:
            lo = max(lo, a / c)
        elif a < 0:
            return math.inf
    if lo > hi:
        return math.inf
    return math.sqrt(lo / (p["m"] * p["e"]))


def jamming_printed_terms(params: Optional[dict] = None) -> dict:
    """The terms of Eq. 4.8 exactly as printed: p_x, p_y, b_x, b_y, the ratio
    (p_y - b_y)/(p_x - b_x), cot(ratio), and the right-hand side of Eq. 4.8."""
    p = resolve_params(params)
    th = theta_m(p)
    if th is None:
        raise ValueError("parameter 'd_wall' >= sqrt(w^2+h^2): theta_m undefined")
    w, h, mu, le = p["w"], p["h"], p["mu"], p["l_e"]
    c, s = math.cos(th), math.sin(th)
    k = h * c - w * s + mu * w * c + h * mu * s
    px = k / (2.0 * mu)
    py = k / 2.0
    bx = 0.5 * (w * c + h * s)
    by = (h + le - th * w) * c + 0.5 * (h * th - 2.0 * le * th - w) * s
    ratio = (py - by) / (px - bx)
    cot = 1.0 / math.tan(ratio)
    rhs = p["M"] * p["g"] / c * cot
    return {"theta_m": th, "p_x": px, "p_y": py, "b_x": bx, "b_y": by,
            "ratio": ratio, "cot_ratio": cot, "F_rhs": rhs}


def jamming_omega_min_printed(params: Optional[dict] = None) -> float:
    """Eq. 4.10 literally: sqrt(M g sec(theta_m) cot((p_y-b_y)/(p_x-b_x)) / (m e)).

    With the printed coordinates the ratio is negative for the table values, so
    the radicand is negative and the literal expression is not real; we then
    return the value for the magnitude of the ratio, sqrt(Mg sec cot(|ratio|)/(me))
    (the only real reading).  See docs/dtar.md for the audit.
    """
    p = resolve_params(params)
    t = jamming_printed_terms(p)
    rhs = p["M"] * p["g"] / math.cos(t["theta_m"]) / math.tan(abs(t["ratio"]))
    return math.sqrt(max(rhs, 0.0) / (p["m"] * p["e"]))


def jamming_omega_min_corrected(params: Optional[dict] = None) -> float:
    """Corrected Eq. 4.8/4.10 in the thesis's own notation (critical vertex p):

        F > M g sec(theta_m) / ( (b_y - p_y)/(p_x - b_x) - tan(theta_m) )

    with the printed p, b_x = G_x, and b_y the height at which the eccentric
    force's line of action (along the body width axis, through E) crosses the
    vertical through the CoM:  b_y = E_y + (E_x - G_x) tan(theta_m)
    = (h + l_e) cos - (w/2) sin + (h/2 + l_e) sin tan   (CoM at the centre).
    Differences to the print: a slope ratio instead of cot(ratio), the
    ``- tan(theta_m)`` from F's vertical component, and b_y.  Equals the LP
    whenever p is the critical vertex (Table 4.1 and its neighbourhood).
    Returns inf if the denominator is <= 0 (no jam for any F at this vertex).
    """
    p = resolve_params(params)
    pose = jammed_pose(p)
    th, G, E = pose["theta"], pose["G"], pose["E"]
    verts = _plus_region_vertices(p, pose)
    px, py = verts["p"]
    bx = G[0]
    by = E[1] + (E[0] - G[0]) * math.tan(th)
    den = (by - py) / (px - bx) - math.tan(th)
    if den <= 0:
        return math.inf
    F = p["M"] * p["g"] / math.cos(th) / den
    return math.sqrt(F / (p["m"] * p["e"]))


def jamming_omega_min_printed_fixed_cot(params: Optional[dict] = None) -> float:
    """Eq. 4.10 with cot(ratio) replaced by cot(atan|ratio|) = 1/|ratio| (a slope
    ratio is not an angle), keeping the printed p and b."""
    p = resolve_params(params)
    t = jamming_printed_terms(p)
    rhs = p["M"] * p["g"] / math.cos(t["theta_m"]) / abs(t["ratio"])
    return math.sqrt(rhs / (p["m"] * p["e"]))


# ------------------------------------------------------------- gait validity, V
def wedged(params: Optional[dict] = None) -> bool:
    """True if the jammed pose is force-closure (self-locking wedge): the segment
    joining the two contacts lies inside both friction cones,
    h cos(theta_m) - w sin(theta_m) <= mu d_wall.  Then the (+) region is empty,
    any wrench (even F = 0) is balanced, and the gait of Fig. 4.2 that Eq. 4.13
    assumes (jam made by F, released when F turns) no longer describes the motion.
    """
    p = resolve_params(params)
    th = theta_m(p)
    if th is None:
        return False
    dy = p["h"] * math.cos(th) - p["w"] * math.sin(th)
    return dy <= p["mu"] * p["d_wall"]


def gait_validity(params: Optional[dict] = None) -> Tuple[bool, Optional[str]]:
    """Whether the Fig. 4.2 gait (and hence Eq. 4.11-4.13) can exist geometrically.

    Returns ``(ok, reason)``; ``reason`` is None when ok.  Bounds:
    * d_wall <= w: no rocking clearance (theta_m <= 0),
    * d_wall >= sqrt(w^2+h^2): theta_m undefined, the body can turn over,
    * wedged (see :func:`wedged`): the documented bound on theta_m beyond which
      Eq. 4.13 is not valid.  It separates the thesis's Fig. 4.7(a) tubes
      exactly: d_wall = 14, 16 mm valid; 18, 20 mm (where Sec. 4.4.2 says the
      approximation breaks) wedged.
    """
    p = resolve_params(params)
    w, h, d = p["w"], p["h"], p["d_wall"]
    diag = math.hypot(w, h)
    if d <= w:
        return False, (f"d_wall={d:g} m <= w={w:g} m: no rocking clearance "
                       f"(theta_m <= 0), the body cannot tilt")
    if d >= diag:
        return False, (f"d_wall={d:g} m >= sqrt(w^2+h^2)={diag:g} m: theta_m "
                       f"(Eq. 4.9) undefined, the Fig. 4.2 gait cannot hold")
    if wedged(p):
        th = theta_m(p)
        dy = h * math.cos(th) - w * math.sin(th)
        return False, (f"tube too wide: theta_m={th:.4g} rad gives a self-locking "
                       f"(wedged) jam, (h cos - w sin)/d_wall={dy / d:.3g} <= mu="
                       f"{p['mu']:g}; Eq. 4.13 not valid (Sec. 4.4.2)")
    return True, None


def climb_rate(params: Optional[dict] = None) -> Optional[float]:
    """Eq. 4.13: V = omega/pi (w sin(theta_m) + h (1 - cos(theta_m))) [m/s].

    Returns None where :func:`gait_validity` says the gait cannot hold.
    """
    p = resolve_params(params)
    ok, _ = gait_validity(p)
    if not ok:
        return None
    th = theta_m(p)
    return p["omega"] / math.pi * (p["w"] * math.sin(th) + p["h"] * (1.0 - math.cos(th)))


def analyse(params: Optional[dict] = None) -> dict:
    """All conditions for one parameter set.

    Keys: theta_m, omega_min_rotation (Eq. 4.7), omega_min_jamming (LP),
    climb_rate (Eq. 4.13 or None), gait_holds (omega above both minima and the
    geometry valid), limiting_condition ("rotation"/"jamming"/None), reason
    (None or why the gait cannot hold).
    """
    p = resolve_params(params)
    th = theta_m(p)
    ok, reason = gait_validity(p)
    om_rot = rotation_omega_min(p)
    om_jam: Optional[float] = None
    if th is not None and th > 0:
        om_jam = jamming_omega_min(p)
    limiting = None
    holds = False
    if ok:
        limiting = "jamming" if om_jam > om_rot else "rotation"
        holds = p["omega"] > max(om_rot, om_jam)
        if not holds:
            reason = (f"omega={p['omega']:g} rad/s below the {limiting} minimum "
                      f"{max(om_rot, om_jam):.4g} rad/s")
    return {
        "theta_m": th,
        "omega_min_rotation": om_rot,
        "omega_min_jamming": om_jam,
        "climb_rate": climb_rate(p) if holds else None,
        "gait_holds": bool(holds),
        "limiting_condition": limiting,
        "reason": reason,
    }
