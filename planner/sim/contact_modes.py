"""The contact modes a run goes through (issue 16): per leap, the sequence of stick / slip / free
modes of its stance (phase names from the generated model: a derived slip mode carries `mode_of`
and `sliding`), and the largest |lambda_t / lambda_n| its contacts used while loaded."""
from __future__ import annotations

import numpy as np

# |lambda_t / lambda_n| is taken where the pushing normal force is at least this fraction of its
# peak over the phase: a no-slip stance that releases at lambda_n = 0 with lambda_t != 0 has an
# unbounded ratio at its end (the reason finite friction slides there)
LOADED_FRACTION = 0.1


def loaded(normal):
    """Mask of the samples (rows: contacts, columns: samples of one phase) where the pushing normal
    force -lambda_n is positive and at least LOADED_FRACTION of its peak over the phase."""
    n = np.atleast_2d(normal)
    return (n > 0) & (n >= LOADED_FRACTION * np.max(n, axis=-1, keepdims=True))


def mode_label(model, phase: str) -> str:
    """'free' (no contact), 'stick', 'slip+' / 'slip-' (derived slip modes, along the contact's t)."""
    pd = model.desc["phases"][phase]
    if not pd["contacts"]:
        return "free"
    sliding = pd.get("sliding") or {}
    if sliding:
        return "slip" + "".join("+" if s > 0 else "-" for s in sliding.values())
    return "stick"


def is_bounce(model, guard) -> bool:
    """An impact with Poisson's restitution that bounces (its reset names the coefficient)."""
    return "restitution" in model.desc["resets"].get(guard, {})


def _friction_ratio(model, seg):
    f = model.functions.get(f"{seg.phase}_contact_force")
    if f is None or len(seg.x) < 2:
        return None
    lam = np.array([np.array(f(x, seg.p)[1]).ravel() for x in seg.x])
    ln, lt = -lam[:, 0::2].T, np.abs(lam[:, 1::2].T)
    mask = loaded(ln)
    return float(np.max(lt[mask] / ln[mask])) if np.any(mask) else None


def stance_modes(model, trajectory, section) -> list:
    """Per leap (between crossings of the section's guard family): the modes of its contact phases
    in order (consecutive repeats merged; each bounce off a wall a "bounce") and the largest loaded
    |lambda_t / lambda_n|."""
    out, modes, ratio = [], [], None
    # one recorded segment per phase run, ended by its event
    for seg, ev in zip(trajectory.segments, trajectory.events):
        if model.desc["phases"][seg.phase]["contacts"]:
            label = mode_label(model, seg.phase)
            if not modes or modes[-1] != label:
                modes.append(label)
            r = _friction_ratio(model, seg)
            if r is not None:
                ratio = r if ratio is None else max(ratio, r)
        if is_bounce(model, ev.guard):
            modes.append("bounce")
        if ev.guard in section.members:
            out.append({"modes": modes, "max_abs_lambda_t_over_lambda_n": ratio})
            modes, ratio = [], None
    return out
