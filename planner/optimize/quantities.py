"""The gait quantities that objectives and constraints name: each is a key of the optimum's
`gait` JSON, defined once here, with its CasADi form for the NLP (planner.optimize.transcription)
and its value on a verified orbit (the event-located trajectory of planner.sim.shooting).

Kinds: "smooth" quantities are functions of the gait's section point, durations and end states;
"peak" quantities are maxima over the gait's samples (only minimised, or bounded above: an NLP
takes them by an epigraph over every sample), "floor" quantities are minima over samples (only
maximised, or bounded below), and "stability" is the spectral radius of the monodromy (bounded
above or minimised through the Schur-Cohn conditions of planner.optimize.stability).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..sim.contact_modes import loaded
from .motor import voltage_function




@dataclass(frozen=True)
class Quantity:
    name: str
    unit: str
    kind: str          # smooth | peak | floor | stability
    natural: int       # +1: larger is better (the sense a Pareto front takes), -1: smaller is better
    doc: str


QUANTITIES = {q.name: q for q in [
    Quantity("climb_rate", "m/s", "smooth", +1,
             "height gained per second: the climb over the period divided by the period's duration"),
    Quantity("climb_per_leap", "m", "smooth", +1, "height gained per leap (mean over the period)"),
    Quantity("leap_time", "s", "smooth", -1, "duration of one leap (the period's duration over the period)"),
    Quantity("efficiency", "1", "smooth", +1,
             "energy gained over the motor's net work over the period (Sec 3.2.5, eta = dE / W)"),
    Quantity("work", "J", "smooth", -1, "net motor work over the period (integral of torque x joint rate)"),
    Quantity("work_per_metre", "J/m", "smooth", -1, "net motor work per metre climbed"),
    Quantity("max_abs_multiplier", "1", "stability", -1,
             "spectral radius of the section map's monodromy (largest |Floquet multiplier|)"),
    Quantity("peak_torque", "N*m", "peak", -1, "largest |motor torque| over the gait (every prescribed joint)"),
    Quantity("peak_power", "W", "peak", -1, "largest |motor power| (torque x joint rate) over the gait"),
    Quantity("motor_voltage", "1", "peak", -1,
             "largest fraction of its supply voltage a DC motor (parameters tau_stall, omega_noload) needs to "
             "hold the prescribed motion: max |tau / tau_stall + phi_dot / omega_noload| (planner.optimize.motor)"),
    Quantity("friction_needed", "1", "peak", -1,
             "largest |lambda_t / lambda_n| over the loaded part of the stance (every contact, where the normal "
             "force is at least LOADED_FRACTION of its peak): the friction coefficient a no-slip stance needs"),
    Quantity("takeoff_clearance", "m", "floor", +1,
             "smallest margin of the flight's outcome guards (the fall-back to the take-off wall) with each "
             "body's centre of mass in place of the guard's point: how close a body comes to the take-off wall"),
]}


def quantity(name):
    from ..sim.model import ModelError
    q = QUANTITIES.get(name)
    if q is None:
        raise ModelError(f"unknown quantity '{name}' (valid: {', '.join(QUANTITIES)})")
    return q


# -- sample functions: (x, p) -> values at one state of a phase ------------------------------------
def torque_function(model, phase):
    """(x, p) -> (torques, powers) of the prescribed joints, or None for a phase without a motor."""
    return model.functions.get(f"{phase}_motor")


def friction_function(model, phase):
    """(x, p) -> [lambda_n, lambda_t, ...] per contact (wall force -lambda; lambda_n < 0 in
    contact), or None for a phase without contact forces."""
    F = model.functions.get(f"{phase}_contact_force")
    if F is None:
        return None
    x = ca.SX.sym("x", F.size1_in(0))
    p = ca.SX.sym("p", F.size1_in(1))
    return ca.Function(f"{phase}_friction", [x, p], [F(x, p)[1]])


def clearance_function(model, phase):
    """(x, p) -> margins -dir * g of the phase's outcome guards that depend on the state's 'x'
    coordinate, with each body's centre-of-mass x (from the kinematics) in its place; None when
    the phase has none (stance phases, models without a fall-back guard)."""
    state = model.desc["phases"][phase]["state"]
    kin = model.functions.get(f"{phase}_kinematics")
    guards = [(g, gd) for g, gd in model.desc["guards"].items()
              if gd["phase"] == phase and gd["outcome"] is not None]
    if kin is None or "x" not in state or not guards or model.desc["phases"][phase]["contacts"]:
        return None
    ix = state.index("x")
    x = ca.SX.sym("x", len(state))
    p = ca.SX.sym("p", len(model.param_names))
    bodies = kin(x, p)
    nb = bodies.shape[0] // 6
    out = []
    for g, gd in guards:
        G = model.f(f"guard_{g}")
        if not ca.depends_on(G(x, p), x[ix]):
            continue
        for b in range(nb):
            xb = ca.vertcat(x[:ix], bodies[6 * b], x[ix + 1:])
            out.append(-gd["direction"] * G(xb, p))
    if not out:
        return None
    return ca.Function(f"{phase}_clearance", [x, p], [ca.vertcat(*out)])


# -- values on a verified orbit -----------------------------------------------------------------
def _samples(orbit):
    """(phase, states, parameters, is_last_segment_sample) per recorded segment of the orbit."""
    for seg in orbit.trajectory.segments:
        X = np.atleast_2d(np.asarray(seg.x, dtype=float))
        if len(X):
            yield seg.phase, X, np.asarray(seg.p, dtype=float)


def orbit_quantities(model, orbit) -> dict:
    """Every quantity of QUANTITIES on a verified orbit, from its event-located trajectory
    (the samples of every accepted step and the event states)."""
    T = sum(d for _ph, d in orbit.durations)
    climb = orbit.climb_per_leap * orbit.period
    out = {
        "climb_rate": climb / T if T > 0 else None,
        "climb_per_leap": orbit.climb_per_leap,
        "leap_time": T / orbit.period,
        "efficiency": orbit.efficiency,
        "work": orbit.work,
        "work_per_metre": orbit.work / climb if climb != 0 else None,
        "max_abs_multiplier": orbit.max_abs_multiplier,
    }
    torque, power, friction, clearance, voltage = [], [], [], [], []
    for phase, X, p in _samples(orbit):
        tf = torque_function(model, phase)
        if tf is not None:
            tq, pw = (np.asarray(v) for v in tf.map(len(X))(X.T, np.repeat(p[:, None], len(X), axis=1)))
            torque.append(np.max(np.abs(tq)))
            power.append(np.max(np.abs(pw)))
        vf = voltage_function(model, phase)
        if vf is not None:
            voltage.append(float(np.max(np.abs(np.asarray(vf.map(len(X))(X.T, np.repeat(p[:, None], len(X), axis=1)))))))
        ff = friction_function(model, phase)
        if ff is not None and len(X) > 1:
            lam = np.asarray(ff.map(len(X))(X.T, np.repeat(p[:, None], len(X), axis=1)))
            ln, lt = -lam[0::2], np.abs(lam[1::2])
            mask = loaded(ln)
            friction.append(float(np.max(lt[mask] / ln[mask])))
        cf = clearance_function(model, phase)
        if cf is not None:
            c = np.asarray(cf.map(len(X))(X.T, np.repeat(p[:, None], len(X), axis=1)))
            clearance.append(float(np.min(c)))
    out["peak_torque"] = float(max(torque)) if torque else None
    out["peak_power"] = float(max(power)) if power else None
    out["motor_voltage"] = float(max(voltage)) if voltage else None
    out["friction_needed"] = float(max(friction)) if friction and np.isfinite(max(friction)) else None
    out["takeoff_clearance"] = float(min(clearance)) if clearance else None
    return out
