"""Power spectra of simulated signals (Welch's method, Hamming window, as the thesis's
Fig 3.12-3.13 did with MATLAB's pwelch).

A signal is one state coordinate (or base coordinate) sampled along an event-located
simulation and resampled on a uniform grid; frequencies are normalised by the mean leap
frequency, so a period-1 gait has peaks at 1, 2, 3, ... and a period doubling adds 1/2.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

from ..sim.model import ModelError


@dataclass
class Spectrum:
    frequency: np.ndarray          # normalised by the leap frequency
    psd: np.ndarray
    leap_frequency: float          # leaps per second
    signal_name: str


def welch_psd(y, fs, nperseg=None):
    """(f, Pxx) of a uniformly sampled signal, Hamming window, half-overlapping segments."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or len(y) < 16 or not np.all(np.isfinite(y)):
        raise ModelError("a spectrum needs at least 16 finite samples")
    nperseg = min(len(y), nperseg or len(y) // 4)
    return sps.welch(y - np.mean(y), fs=fs, window="hamming", nperseg=nperseg, detrend="constant")


def sampled_signal(model, trajectory, name):
    """(t, values) of state coordinate `name` (every phase must have it) or of base
    coordinate `name` (from <phase>_base) along a recorded trajectory."""
    ts, ys = [], []
    base_names = [c["name"] for c in model.desc["coordinates"]]
    for seg in trajectory.segments:
        state = model.phase_state(seg.phase)
        if name in state:
            v = seg.x[:, state.index(name)]
        elif name in base_names:
            f = model.f(f"{seg.phase}_base")
            v = np.array([float(np.array(f(x, seg.p)).ravel()[base_names.index(name)]) for x in seg.x])
        else:
            raise ModelError(f"phase {seg.phase} of {model.name} has no coordinate '{name}' "
                             f"(state: {', '.join(state)}; base: {', '.join(base_names)})")
        ts.append(seg.t)
        ys.append(v)
    t = np.concatenate(ts)
    y = np.concatenate(ys)
    keep = np.r_[True, np.diff(t) > 0]
    return t[keep], y[keep]


def orbit_spectrum(model, section, s0, p, leaps=64, name=None, samples_per_leap=64, controls=None,
                   strict_entry=True):
    """Welch spectrum of coordinate `name` (default: the section's first) over `leaps` leaps from s0."""
    from ..sim.hybrid import Simulator
    from ..sim.poincare import poincare_map
    name = name or section.state_names[0]
    r = poincare_map(model, section, s0, p, leaps=leaps, controls=controls, record=True,
                     sim=Simulator(model, strict_entry=strict_entry))
    if not r.ok:
        raise ModelError(f"no spectrum: {r.message}")
    t, y = sampled_signal(model, r.trajectory, name)
    T = r.trajectory.t_end
    n = leaps * samples_per_leap
    grid = np.linspace(0.0, T, n, endpoint=False)
    yu = np.interp(grid, t, y)
    f_leap = leaps / T
    f, P = welch_psd(yu, fs=n / T, nperseg=min(n, 8 * samples_per_leap * 2))
    return Spectrum(f / f_leap, P, f_leap, name)


def peak_power(spec: Spectrum, at, width=0.05):
    """Largest PSD value within +-width of normalised frequency `at`."""
    sel = np.abs(spec.frequency - at) <= width
    return float(np.max(spec.psd[sel])) if np.any(sel) else 0.0
