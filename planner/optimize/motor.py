"""Motor profiles richer than the thesis's sinusoid, and the limits of a DC motor.

`--motor fourier:K`: the prescribed motor angle as the truncated Fourier series

    phi(tau) = A sin(tau) + sum_{k = 3, 5, ..., 2K-1} (a_k sin(k tau) + b_k cos(k tau)),

odd harmonics only: the DSAC's mirror flip maps phi to -phi by the half-period shift
tau -> tau + pi (modelgen/specs/dsac.toml), which holds for odd harmonics and for no others.
The fundamental has no cosine term: a phase of the fundamental is a shift of the clock, which
the section's tau already is. The series is declared in a spec (modelgen/specs/dsac_fourier.toml,
harmonics up to 5, coefficients a3, b3, a5, b5); K frees the harmonics up to 2K-1 in
[-FOURIER_BOX, FOURIER_BOX] rad, the higher ones keep their values (0 by default). `sinusoid`
(K = 1) is the model's own motor.

DC motor: a motor of stall torque tau_stall and no-load speed omega_noload (both parameters of
the spec, so data like the masses) driven at a voltage fraction u of its supply gives
tau = tau_stall (u - phi_dot / omega_noload). The quantity motor_voltage = max |tau / tau_stall
+ phi_dot / omega_noload| over the gait is the largest fraction of the supply the prescribed motion
needs (the impacts' impulsive torques excluded, as the thesis's model assumes them); a motor
profile given by --motor on a model that declares the motor is held to motor_voltage <= 1.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..sim.model import ModelError

FOURIER_BOX = 0.5          # rad, the default range of each free harmonic coefficient
MAX_HARMONIC_TERMS = 3     # K of the series the shipped spec declares (harmonics 1, 3, 5)
DC_MOTOR = ("tau_stall", "omega_noload")


def harmonic_names(K):
    """Parameter names of the free coefficients of fourier:K beyond the fundamental A."""
    out = []
    for k in range(3, 2 * K, 2):
        out += [f"a{k}", f"b{k}"]
    return out


def _clock(model):
    clock = model.desc.get("clock")
    if not clock or clock["rate"] not in model.param_names:
        return None
    return clock["rate"]


def joint_rate_function(model, phase):
    """(x, p) -> phi_dot of the model's single prescribed joint, from the Fourier series above
    (None when the model has no such motor). Checked against the spec's own motor power
    (power = torque x phi_dot) at sample states, so a spec with another motor is refused."""
    desc = model.desc["phases"][phase]
    rate = _clock(model)
    if rate is None or len(desc.get("prescribed", [])) != 1 or "A" not in model.param_names:
        return None
    motor = model.functions.get(f"{phase}_motor")
    if motor is None:
        return None
    x = ca.SX.sym("x", len(desc["state"]))
    p = ca.SX.sym("p", len(model.param_names))
    tau = x[desc["clock_index"]]
    pi = model.param_index
    dphi = p[pi("A")] * ca.cos(tau)
    k = 3
    while f"a{k}" in model.param_names and f"b{k}" in model.param_names:
        dphi += k * (p[pi(f"a{k}")] * ca.cos(k * tau) - p[pi(f"b{k}")] * ca.sin(k * tau))
        k += 2
    F = ca.Function(f"{phase}_joint_rate", [x, p], [p[pi(rate)] * dphi])
    _check_against_power(model, phase, F, motor)
    return F


def _check_against_power(model, phase, F, motor):
    rng = np.random.default_rng(3)
    nx = F.size1_in(0)
    p = model.params.copy()
    for name in [n for n in model.param_names if n == "A" or (n[0] in "ab" and n[1:].isdigit())]:
        p[model.param_index(name)] = rng.uniform(0.1, 0.5)
    for _ in range(3):
        x = rng.uniform(-1, 1, nx)
        tq, pw = (float(np.asarray(v).ravel()[0]) for v in motor(x, p))
        if abs(pw - tq * float(F(x, p))) > 1e-9 * max(1.0, abs(pw)):
            raise ModelError(f"model {model.name}: its prescribed motor is not the odd Fourier series "
                             "planner.optimize.motor assumes (power != torque x phi_dot)")


def voltage_function(model, phase):
    """(x, p) -> tau / tau_stall + phi_dot / omega_noload (None without a declared DC motor)."""
    if not all(n in model.param_names for n in DC_MOTOR):
        return None
    rate = joint_rate_function(model, phase)
    if rate is None:
        return None
    motor = model.functions[f"{phase}_motor"]
    x = ca.SX.sym("x", rate.size1_in(0))
    p = ca.SX.sym("p", len(model.param_names))
    ts, w0 = p[model.param_index(DC_MOTOR[0])], p[model.param_index(DC_MOTOR[1])]
    return ca.Function(f"{phase}_motor_voltage", [x, p], [motor(x, p)[0] / ts + rate(x, p) / w0])


@dataclass
class MotorProfile:
    kind: str                  # "model" (no --motor), "sinusoid" or "fourier"
    terms: int = 1
    limited: bool = False      # the model declares a DC motor and a profile was asked for

    def varies(self, model, base):
        if self.kind != "fourier":
            return []
        return [(n, -FOURIER_BOX, FOURIER_BOX) for n in harmonic_names(self.terms)]

    def constraints(self):
        return [("motor_voltage", "<=", 1.0)] if self.limited else []

    def describe(self):
        d = {"profile": "the model's prescribed motion" if self.kind == "model" else
             "A sin(tau)" if self.terms == 1 else
             "A sin(tau) + " + " + ".join(f"a{k} sin({k} tau) + b{k} cos({k} tau)" for k in range(3, 2 * self.terms, 2))}
        if self.limited:
            d["dc_motor"] = "tau = tau_stall (u - phi_dot / omega_noload), |u| <= 1 (motor_voltage <= 1)"
        return d


def parse_motor(model, text):
    """None -> the model's motor; 'sinusoid'; 'fourier:K' (K >= 1)."""
    if text is None:
        return MotorProfile("model")
    t = str(text).strip()
    limited = all(n in model.param_names for n in DC_MOTOR)
    if t == "sinusoid":
        return MotorProfile("sinusoid", 1, limited)
    if t.startswith("fourier:"):
        try:
            K = int(t.split(":", 1)[1])
        except ValueError:
            K = 0
        if K < 1:
            raise ModelError(f"--motor fourier:K needs a positive integer K, got '{t}'")
        missing = [n for n in harmonic_names(K) if n not in model.param_names]
        if missing:
            have = 1
            while all(n in model.param_names for n in harmonic_names(have + 1)) and have < 50:
                have += 1
            hint = (f"model {model.name} has no Fourier coefficients: its motor is a sinusoid "
                    "(use model dsac_fourier)" if have == 1 else f"model {model.name} declares harmonics up to "
                    f"{2 * have - 1} (K <= {have})")
            raise ModelError(f"--motor {t}: {hint}")
        return MotorProfile("fourier", K, limited)
    raise ModelError(f"unknown motor profile '{t}' (valid: sinusoid, fourier:K)")
