"""Per-leap feedback in the schedule: the ParkourBot's closed-loop height control (Sec 5.4).

At each touch-down (the Poincare section) the height error e_k = y_target - y_k is measured and
a PID law sets the energy input of the next touch-down, u_{k+1} = u_ref - (kp e_k + ki sum e +
kd (e_k - e_{k-1})), clipped to [u_min, u_max]; for the ParkourBot u is zeta0_hat (a shorter leg
at touch-down stores more spring energy: more energy, a larger climb), so a positive error
(too low) lowers u. u_ref defaults to the input at which the period-1 gait jumps in place.

The closed loop is simulated leap by leap from the full state (the section drops the height),
with the event-located Simulator, so each leap runs under the parameters the law chose.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sim.hybrid import Simulator
from ..sim.model import ModelError
from ..sim.poincare import Section, _height


@dataclass
class PID:
    target: float
    kp: float
    ki: float = 0.0
    kd: float = 0.0
    u_ref: float = 0.93
    u_min: float = 0.80
    u_max: float = 0.99
    sign: float = -1.0               # d(climb)/du < 0 for zeta0_hat: a positive error lowers u
    _sum: float = field(default=0.0, repr=False)
    _prev: float | None = field(default=None, repr=False)

    def __call__(self, y):
        e = self.target - y
        self._sum += e
        de = 0.0 if self._prev is None else e - self._prev
        self._prev = e
        u = self.u_ref + self.sign * (self.kp * e + self.ki * self._sum + self.kd * de)
        return float(min(max(u, self.u_min), self.u_max))


@dataclass
class ControlRun:
    heights: np.ndarray              # y at each touch-down (after the leap)
    inputs: np.ndarray               # the input applied during each leap
    times: np.ndarray
    outcome: str
    message: str
    trajectories: list = field(default_factory=list, repr=False)


def closed_loop(model, section, s0, p, controller, name="zeta0_hat", leaps=40, y0=0.0, record=False,
                strict_entry=True):
    """Simulate `leaps` leaps from section point s0 (at height y0) with `controller(y) -> next input`."""
    section = section if isinstance(section, Section) else Section(model, section)
    if name not in model.param_names and name not in model.group_names:
        raise ModelError(f"unknown parameter '{name}' for model {model.name}")
    sim = Simulator(model, strict_entry=strict_entry)
    u = controller(y0)
    pk = model.with_params({name: u}, base=p)
    x = np.array(section.to_state(s0, pk)).ravel()
    names = model.phase_state(section.phase)
    # place the start at height y0: shift the phase's vertical coordinate or anchor
    shift = y0 - _height(model, section.phase, x, pk)
    for k, nm in enumerate(names):
        if nm in ("y", "y_foot"):
            x[k] += shift
    phase = section.phase
    heights, inputs, times = [], [], []
    t = 0.0
    trs = []
    outcome, message = "completed", ""
    for _ in range(leaps):
        tr = sim.simulate(x, phase, pk, stop_guard=section.guard, stops=1, record=record, t0=t)
        if record:
            trs.append(tr)
        if not tr.ok:
            outcome, message = tr.outcome, tr.message
            break
        ev = tr.events[-1]
        x, phase, t = ev.x_plus, ev.next_phase, ev.t
        y = _height(model, phase, x, pk)
        heights.append(y)
        inputs.append(u)
        times.append(t)
        u = controller(y)
        pk = model.with_params({name: u}, base=p)
    return ControlRun(np.array(heights), np.array(inputs), np.array(times), outcome, message, trs)
