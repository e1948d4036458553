"""One section map per row with its own start and leap parameters, and the height it gains.

`batch_map` (planner.sim.batch) embeds each point with the parameters it maps it with. Planning
needs two things it does not give:

- a start embedded with other parameters than the leap runs with: the section point of the
  previous leap's parameters (alternating legs, a controller changed in flight: the leg length or
  angle set during the flight takes effect at the next touch-down) and
- the height gained over the leap (the section drops the height coordinate).

`map_rows` does one leap per row: the compiled engine's map (the C code embeds the start with
p_start, runs the leap with P_leap) and its final state, row by row over threads (ctypes releases
the GIL during each call), or the CasADi Simulator where no engine is built. The start and end
heights come from the model's base functions, one CasADi call for all rows.
"""
from __future__ import annotations

import ctypes as C
import os
import threading
from dataclasses import dataclass

import numpy as np

from ..sim.batch import batch_map, compiled_engine
from ..sim.hybrid import Simulator
from ..sim.model import Model, ModelError
from ..sim.poincare import Section


@dataclass
class LeapResult:
    images: np.ndarray          # (N, ns), NaN rows where the leap did not complete
    outcomes: list              # "completed" or the named outcome of each row
    rise: np.ndarray            # (N,) change of the base coordinate over the leap (NaN on failure)
    engine: str

    @property
    def ok(self):
        return np.array([o == "completed" for o in self.outcomes], bool)


_RAW: dict = {}


def _raw_functions(eng):
    """The engine's map and final_state with plain-address arguments (a second handle on the same
    library: the engine's own function objects keep their argument types)."""
    f = _RAW.get(eng.lib_path)
    if f is None:
        lib = C.CDLL(str(eng.lib_path))
        fmap = getattr(lib, f"{eng.name}_map")
        fmap.argtypes = [C.c_void_p, C.c_void_p, C.c_int, C.c_void_p, C.c_void_p, C.c_void_p, C.c_int, C.c_int,
                         C.c_void_p, C.c_void_p]
        fmap.restype = C.c_int
        fin = getattr(lib, f"{eng.name}_final_state")
        fin.argtypes = [C.c_void_p, C.c_void_p, C.c_void_p]
        fin.restype = C.c_int
        f = _RAW[eng.lib_path] = (lib, fmap, fin)
    return f


def _columns(f, A, B):
    """A CasADi function of (column, parameters) evaluated on the rows of A and B at once."""
    if len(A) == 0:
        return np.zeros((0, f.size1_out(0)))
    return np.array(f(np.asarray(A, float).T, np.asarray(B, float).T)).reshape(f.size1_out(0), -1).T


def base_height(model: Model, phase, X, P, coordinate="y"):
    """The base coordinate (height y, or x) of phase states (rows of X) with parameters (rows of P)."""
    names = [c["name"] for c in model.desc["coordinates"]]
    if coordinate not in names:
        return np.zeros(len(X))
    return _columns(model.f(f"{phase}_base"), X, P)[:, names.index(coordinate)]


def map_rows(model: Model, section, S, P_start, P_leap=None, strict_entry=True, heights=True, coordinate="y",
             threads=None) -> LeapResult:
    """One leap from each row of S: embedded with the row of P_start, run with the row of P_leap
    (default: P_start). Returns the images, outcomes and (heights=True) the rise of `coordinate`."""
    section = section if isinstance(section, Section) else Section(model, section)
    S = np.ascontiguousarray(np.atleast_2d(np.asarray(S, float)))
    n, ns = S.shape
    npar = len(model.param_names)
    P_start = np.ascontiguousarray(np.broadcast_to(np.atleast_2d(np.asarray(P_start, float)), (n, npar)))
    P_leap = P_start if P_leap is None else np.ascontiguousarray(
        np.broadcast_to(np.atleast_2d(np.asarray(P_leap, float)), (n, npar)))
    if ns != len(section.state_names):
        raise ModelError(f"section {section.name} points have {len(section.state_names)} values, got {ns}")
    same = P_leap is P_start or np.array_equal(P_leap, P_start)
    if not heights and same:
        r = batch_map(model, section, S, P_start, leaps=1, strict_entry=strict_entry)
        return LeapResult(r.images, r.outcomes, np.full(n, np.nan), r.engine)
    eng = compiled_engine(model)
    if eng is not None:
        images, outcomes, X1 = _compiled_rows(eng, section, S, P_start, P_leap, strict_entry, threads)
        engine = "compiled"
    else:
        images, outcomes, X1 = _casadi_rows(model, section, S, P_start, P_leap, strict_entry)
        engine = "casadi"
    ok = np.array([o == "completed" for o in outcomes], bool)
    rise = np.full(n, np.nan)
    if heights and np.any(ok):
        X0 = _columns(section.to_state, S[ok], P_start[ok])
        rise[ok] = (base_height(model, section.phase, X1[ok], P_leap[ok], coordinate)
                    - base_height(model, section.phase, X0, P_start[ok], coordinate))
    return LeapResult(images, outcomes, rise, engine)


def _compiled_rows(eng, section, S, P_start, P_leap, strict_entry, threads):
    n, ns = S.shape
    lib, fmap, fin = _raw_functions(eng)
    si = eng.section_index(section.name)
    nx = len(eng.model.desc["phases"][section.phase]["state"])
    images = np.full((n, ns), np.nan)
    X1 = np.full((n, eng.nx_max), np.nan)
    codes = np.zeros(n, dtype=np.intc)
    opt = C.addressof(eng.options(strict_entry))
    rs, rp, ri, rx = S.strides[0], P_start.strides[0], images.strides[0], X1.strides[0]
    a_s, a_p0, a_p1, a_i, a_x = (S.ctypes.data, P_start.ctypes.data, P_leap.ctypes.data, images.ctypes.data,
                                 X1.ctypes.data)

    def run(lo, hi):
        ws = eng.workspace()
        t_buf = (C.c_double * 1)()
        t_addr = C.addressof(t_buf)
        for i in range(lo, hi):
            rc = fmap(ws, opt, si, a_s + i * rs, a_p0 + i * rp, a_p1 + i * rp, 1, 1, a_i + i * ri, None)
            codes[i] = rc
            if rc == 0:
                fin(ws, t_addr, a_x + i * rx)

    if threads is None:
        threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    threads = max(1, min(int(threads), n // 64 or 1))
    if threads == 1:
        run(0, n)
    else:
        cuts = np.linspace(0, n, threads + 1).astype(int)
        helpers = [threading.Thread(target=run, args=(cuts[k], cuts[k + 1]), daemon=True) for k in range(1, threads)]
        for t in helpers:
            t.start()
        run(cuts[0], cuts[1])
        for t in helpers:
            t.join()
    completed = eng.outcomes.index("completed")
    outcomes = [eng.outcomes[c] for c in codes]
    bad = codes != completed
    images[bad] = np.nan
    return images, outcomes, X1[:, :nx]


def _casadi_rows(model, section, S, P_start, P_leap, strict_entry):
    sim = Simulator(model, strict_entry=strict_entry)
    n, ns = S.shape
    nx = len(model.desc["phases"][section.phase]["state"])
    images, X1, outcomes = np.full((n, ns), np.nan), np.full((n, nx), np.nan), []
    for i in range(n):
        try:
            x0 = np.array(section.to_state(S[i], P_start[i])).ravel()
            tr = sim.simulate(x0, section.phase, P_leap[i], stop_guard=section.guard, stops=1, record=False)
        except ModelError as exc:
            outcomes.append("mass_matrix_not_positive_definite" if str(exc).startswith("mass matrix")
                            else "invalid_input")
            continue
        outcomes.append(tr.outcome)
        if tr.ok:
            X1[i] = tr.events[-1].x_plus
            images[i] = section.wrap(np.array(section.from_state(X1[i], P_leap[i])).ravel())
    return images, outcomes, X1
