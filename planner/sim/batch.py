"""Many section maps in one call: the interface every mass consumer (basins, sweeps) uses.

`batch_map(model, section, S, P)` maps N section points, each with its own parameter
vector, and returns the images and the named outcome of each. Callers never depend on
which engine ran: "compiled" (the generated C engine, when built and loadable) or "casadi"
(the event-located Simulator of planner.sim.hybrid, always available). `engine="auto"` picks
the fastest available one; the result records which ran.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import Model, ModelError
from .poincare import Section, poincare_map

ENGINES = ("auto", "compiled", "casadi")


@dataclass
class BatchResult:
    images: np.ndarray          # (N, ns); NaN rows where the map did not complete
    outcomes: list              # "completed" or the named outcome of each point
    engine: str                 # which engine computed them

    @property
    def ok(self) -> np.ndarray:
        return np.array([o == "completed" for o in self.outcomes], dtype=bool)


def _as_arrays(model: Model, section: Section, S, P):
    S = np.atleast_2d(np.asarray(S, dtype=float))
    ns = len(section.state_names)
    if S.shape[1] != ns:
        raise ModelError(f"section {section.name} points have {ns} values "
                         f"({', '.join(section.state_names)}), got {S.shape[1]}")
    n = S.shape[0]
    P = model.params if P is None else np.asarray(P, dtype=float)
    P = np.broadcast_to(np.atleast_2d(P), (n, len(model.param_names))).copy()
    return S, P


def _casadi_batch(model, section, S, P, leaps, strict_entry, progress):
    from .hybrid import Simulator
    sim = Simulator(model, strict_entry=strict_entry)
    images = np.full(S.shape, np.nan)
    outcomes = []
    for i in range(S.shape[0]):
        if not (np.all(np.isfinite(S[i])) and model.params_valid(P[i])):
            outcomes.append("invalid_input")
        else:
            try:
                r = poincare_map(model, section, S[i], P[i], leaps=leaps, sim=sim, engine="casadi")
            except ModelError as exc:
                # the same outcomes as the compiled engine's: a start where the mass matrix is not
                # positive definite, or a point with no state on the section (e.g. above the
                # SLIP's energy level)
                outcomes.append("mass_matrix_not_positive_definite" if str(exc).startswith("mass matrix")
                                else "invalid_input")
            else:
                outcomes.append(r.outcome)
                if r.ok:
                    images[i] = r.s
        if progress is not None:
            progress.step()
    return images, outcomes


def compiled_engine(model: Model):
    """The compiled engine of a model, or None when it is not available here."""
    try:
        from .engine import load_engine
    except ImportError:
        return None
    return load_engine(model)


def batch_map(model: Model, section, S, P=None, leaps: int = 1, engine: str = "auto",
              strict_entry: bool = True, progress=None) -> BatchResult:
    """Map each row of S (section points) `leaps` times with the parameters of the same row of P.

    P: None (the model's current parameters), one vector for all points, or one row per point.
    """
    if engine not in ENGINES:
        raise ModelError(f"unknown engine '{engine}' (valid: {', '.join(ENGINES)})")
    section = section if isinstance(section, Section) else Section(model, section)
    S, P = _as_arrays(model, section, S, P)
    if engine in ("auto", "compiled"):
        eng = compiled_engine(model)
        if eng is not None:
            images, outcomes = eng.batch_map(section.name, S, P, leaps=leaps, strict_entry=strict_entry)
            if progress is not None:
                progress.step(S.shape[0])
            return BatchResult(images, list(outcomes), "compiled")
        if engine == "compiled":
            raise ModelError(f"no compiled engine for model {model.name} here (is a C compiler installed?)")
    images, outcomes = _casadi_batch(model, section, S, P, leaps, strict_entry, progress)
    return BatchResult(images, outcomes, "casadi")
