"""The compiled hybrid engine of a model, from Python (ctypes).

`climb derive` emits generated/<model>/<model>_engine.c (C99, see modelgen/templates/engine.c.j2)
next to the CasADi functions it calls. On first use it is compiled with the system C
compiler (cc -O3, or $CC) into a shared library in a cache keyed by the hash of the
generated sources and the flags ($CLIMB_CACHE, else ~/.cache/climb); the library is
written under a temporary name and renamed into place, so a concurrent build never
loads a half-written file. `load_engine(model)` returns None, with one line on stderr,
when no compiler is present or the build fails; callers then use the CasADi path.

ctypes releases the GIL during each call, so batch_map splits its points over threads
(one workspace each: the C code has no global mutable state) and uses every core; the chunks
are guided (large first, small last), so the threads end together.
"""
from __future__ import annotations

import contextlib
import ctypes as C
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

from . import hybrid as _hybrid
from .model import Model, ModelError

CFLAGS = ["-std=c99", "-O3", "-fno-math-errno", "-fPIC", "-shared"]   # no -ffast-math: NaN checks and IEEE results stay
# The library is built on the machine that loads it, so it may use that machine's instructions
# (FMA and AVX2 on x86-64: about 13 % fewer instructions a DSAC map); fused multiply-adds change
# the last bits only. The cache key holds the CPU's identity, so a cache shared between machines
# never loads a library built for another CPU. -fno-semantic-interposition lets -fPIC code inline
# CasADi's small global helpers (casadi_sq). CLIMB_NATIVE=0 builds the portable library; so does
# a compiler that refuses the flags.
NATIVE_FLAGS = ["-march=native", "-ffp-contract=fast", "-fno-semantic-interposition"]
EVENT_LOG = 1024          # events kept per call in the Python build (the firmware default is 64)
_DP = C.POINTER(C.c_double)
_IP = C.POINTER(C.c_int)


class Options(C.Structure):
    _fields_ = [("rtol", C.c_double), ("atol", C.c_double), ("friction", C.c_double),
                ("strict_entry", C.c_int), ("max_steps", C.c_long),
                ("first_step", C.c_double), ("max_step", C.c_double)]


# Step sizes of every compiled-engine call, in units of each phase's time scale: the first step
# of a phase (None: the engine's 1/12, the fixed-step simulator's) and the largest (None:
# unbounded). Results do not depend on them beyond the tolerances (tests/test_step_invariance.py
# divides both by 10); set them with step_sizes().
STEP_SIZES = {"first_step": None, "max_step": None}


@contextlib.contextmanager
def step_sizes(first_step=None, max_step=None):
    """Within the block every compiled-engine call starts each phase with `first_step` and takes
    no step above `max_step` (both in units of the phase's time scale; None: the default)."""
    for v in (first_step, max_step):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise ModelError(f"step sizes are positive finite fractions of a time scale, got {v}")
    old = dict(STEP_SIZES)
    STEP_SIZES.update(first_step=first_step, max_step=max_step)
    try:
        yield
    finally:
        STEP_SIZES.update(old)


def cache_dir() -> Path:
    env = os.environ.get("CLIMB_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "climb"


def _compiler():
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc) or (cc if os.path.exists(cc) else None)
    return shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")


def _cpu_identity() -> bytes:
    """What tells this CPU's instruction set apart: the architecture and, on Linux, the model
    and feature flags of /proc/cpuinfo."""
    ident = platform.machine().encode()
    try:
        with open("/proc/cpuinfo", "rb") as fh:
            for line in fh:
                if line.split(b":")[0].strip() in (b"model name", b"flags", b"Features", b"CPU part"):
                    ident += b"\0" + line.strip()
                if line.strip() == b"":
                    break         # the first processor describes them all
    except OSError:
        pass
    return ident


def engine_sources(model: Model):
    name = model.name
    files = [model.path / f"{name}_engine.c", model.path / f"{name}_engine.h",
             model.path / f"{name}_engine_functions.c", model.path / f"{name}_engine_functions.h"]
    return files if all(f.exists() for f in files) else None


_WARNED: set = set()
_LOCK = threading.Lock()
_ENGINES: dict = {}


def _warn(key, msg):
    if key not in _WARNED:
        _WARNED.add(key)
        print(f"climb: {msg}", file=sys.stderr)


def build_library(model: Model) -> Path | None:
    """Path of the compiled engine of `model` (building it if needed), or None with a warning."""
    src = engine_sources(model)
    if src is None:
        _warn(("src", str(model.path)), f"model {model.name} has no engine sources in {model.path} "
              "(rerun climb derive); using the CasADi engine")
        return None
    cc = _compiler()
    if cc is None:
        _warn("cc", "no C compiler found (cc, gcc, clang or $CC): using the slower CasADi engine")
        return None
    native = os.environ.get("CLIMB_NATIVE", "1") != "0"
    h = hashlib.sha256()
    for f in src:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    flags = CFLAGS + [f"-D{model.name.upper()}_EVENT_LOG={EVENT_LOG}"]
    h.update(" ".join([cc] + flags).encode())
    if native:
        h.update(" ".join(NATIVE_FLAGS).encode() + b"\0" + _cpu_identity())
    key = h.hexdigest()[:24]
    out_dir = cache_dir()
    lib = out_dir / f"{model.name}_engine_{key}.so"
    if lib.exists():
        return lib
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{model.name}_engine_", suffix=".so", dir=out_dir)
        os.close(fd)
        cmd = [cc, *flags, "-o", tmp, str(src[0]), str(src[2]), "-lm"]
        proc = subprocess.run(cmd[:1] + NATIVE_FLAGS + cmd[1:] if native else cmd, capture_output=True, text=True)
        if proc.returncode != 0 and native:
            proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            os.unlink(tmp)
            first = (proc.stderr.strip().splitlines() or ["?"])[0]
            _warn(("build", key), f"building the compiled engine of {model.name} failed ({first}); "
                  "using the CasADi engine")
            return None
        os.replace(tmp, lib)          # atomic: a concurrent reader sees the old name or the whole file
    except OSError as exc:
        _warn(("os", key), f"cannot build the compiled engine of {model.name} in {out_dir} ({exc}); "
              "using the CasADi engine")
        return None
    return lib


class CompiledEngine:
    """ctypes front end of one model's generated engine."""

    def __init__(self, model: Model, lib_path: Path):
        self.model = model
        self.lib_path = lib_path
        self.lib = lib = C.CDLL(str(lib_path))
        n = model.name
        self.name = n
        self.np = len(model.param_names)
        self.phases = list(model.desc["phase_order"])
        self.guards = sorted(model.desc["guards"])      # the engine's order (modelgen.engine)
        self.sections = list(model.desc["section_order"])
        lib_ws = getattr(lib, f"{n}_workspace_size")
        lib_ws.restype = C.c_long
        self.ws_size = int(lib_ws())
        noc = getattr(lib, f"{n}_outcome_count")
        noc.restype = C.c_int
        names = (C.c_char_p * int(noc())).in_dll(lib, f"{n}_outcome_names")
        self.outcomes = [s.decode() for s in names]
        self.nx = [len(model.desc["phases"][ph]["state"]) for ph in self.phases]
        self.nx_max = max(self.nx)
        f = self._f = {}
        f["default_options"] = getattr(lib, f"{n}_default_options")
        f["simulate"] = getattr(lib, f"{n}_simulate")
        f["simulate"].argtypes = [C.c_void_p, C.POINTER(Options), C.c_int, _DP, _DP, C.c_int, C.c_int, C.c_int,
                                  C.c_int, _DP, C.c_int, _DP]
        f["simulate"].restype = C.c_int
        if self.sections:
            f["map"] = self._map = getattr(lib, f"{n}_map")
            # raw addresses (c_void_p): the cheapest ctypes conversion for one map per call
            f["map"].argtypes = [C.c_void_p, C.c_void_p, C.c_int, C.c_void_p, C.c_void_p, C.c_void_p,
                                 C.c_int, C.c_int, C.c_void_p, C.c_void_p]
            f["map"].restype = C.c_int
            f["batch"] = getattr(lib, f"{n}_batch_map")
            f["batch"].argtypes = [C.c_void_p, C.POINTER(Options), C.c_int, C.c_long, _DP, _DP, C.c_int, _DP, _IP]
            f["batch"].restype = None
        f["simulate_record"] = getattr(lib, f"{n}_simulate_record")
        f["simulate_record"].argtypes = [C.c_void_p, C.POINTER(Options), C.c_int, C.c_void_p, C.c_void_p, C.c_int,
                                         C.c_int, C.c_int, C.c_int, C.c_int, C.c_void_p, C.c_long,
                                         C.POINTER(C.c_long)]
        f["simulate_record"].restype = C.c_int
        f["event_get"] = getattr(lib, f"{n}_event_get")
        f["event_get"].argtypes = [C.c_void_p, C.c_int, _DP, _IP, _DP, _DP]
        f["events_copy"] = getattr(lib, f"{n}_events_copy")
        f["events_copy"].argtypes = [C.c_void_p, C.c_int, C.c_void_p, C.c_void_p, C.c_void_p, C.c_void_p]
        f["event_count"] = getattr(lib, f"{n}_event_count")
        f["event_count"].argtypes = [C.c_void_p]
        f["final_state"] = getattr(lib, f"{n}_final_state")
        f["final_state"].argtypes = [C.c_void_p, _DP, _DP]
        f["counters"] = getattr(lib, f"{n}_counters")
        f["counters"].argtypes = [C.c_void_p, C.POINTER(C.c_ulonglong)]
        self._local = threading.local()
        self._options: dict = {}
        self._sections = {sn: (k, len(model.desc["sections"][sn]["state"])) for k, sn in enumerate(self.sections)}
        self.event_log = EVENT_LOG

    # -- helpers -------------------------------------------------------------------
    def workspace(self):
        """This thread's workspace: its address (an int), 64-byte aligned with a cache line of
        padding on each side. Threads write their workspaces on every right-hand side; without the
        padding the end of one could share a cache line with the start of the next one malloc
        placed after it, and the two cores would fight over that line."""
        ws = getattr(self._local, "ws", None)
        if ws is None:
            buf = C.create_string_buffer(self.ws_size + 256)
            ws = (C.addressof(buf) + 64 + 63) // 64 * 64
            self._local.ws_buffer = buf
            self._local.ws = ws
        return ws

    def options(self, strict_entry=True, friction=None, rtol=None, atol=None):
        # the step bound per phase is the Simulator's (planner.sim.hybrid.MAX_STEPS_PER_PHASE)
        key = (bool(strict_entry), friction, rtol, atol, _hybrid.MAX_STEPS_PER_PHASE,
               STEP_SIZES["first_step"], STEP_SIZES["max_step"])
        o = self._options.get(key)
        if o is None:
            o = self._options[key] = self._make_options(*key)
        return o

    def _make_options(self, strict_entry, friction, rtol, atol, max_steps, first_step, max_step):
        o = Options()
        self._f["default_options"](C.byref(o))
        o.max_steps = int(max_steps)
        if first_step is not None:
            o.first_step = float(first_step)
        if max_step is not None:
            o.max_step = float(max_step)
        o.strict_entry = 1 if strict_entry else 0
        if friction is not None:
            o.friction = float(friction)
        if rtol is not None:
            o.rtol = float(rtol)
        if atol is not None:
            o.atol = float(atol)
        return o

    def section_index(self, section_name):
        try:
            return self.sections.index(section_name)
        except ValueError:
            raise ModelError(f"model {self.name} has no section '{section_name}' "
                             f"(valid: {', '.join(self.sections)})") from None

    def outcome_name(self, code):
        return self.outcomes[code]

    @staticmethod
    def _ptr(a):
        return a.ctypes.data_as(_DP)

    def events_raw(self, ws=None):
        """The logged events of the last call on this thread's workspace as arrays, copied in one
        call: (t_work (k, 2), ids (k, 4): guard, phase, next phase, outcome; x_minus, x_plus
        (k, nx_max)), and how many events there were (more than k when the log overflowed)."""
        ws = ws or self.workspace()
        n = self._f["event_count"](ws)
        k = min(n, self.event_log)
        nx = self.nx_max
        # ctypes buffers (the cheapest to pass), seen as numpy arrays
        dbl = (C.c_double * (k * (2 + 2 * nx)))()
        ids = (C.c_int * (4 * k))()
        if k:
            a = C.addressof(dbl)
            self._f["events_copy"](ws, k, a, C.addressof(ids), a + 16 * k, a + 8 * k * (2 + nx))
        d = np.frombuffer(dbl, dtype=float) if k else np.empty(0)
        tw = d[:2 * k].reshape(k, 2)
        xm = d[2 * k:k * (2 + nx)].reshape(k, nx)
        xp = d[k * (2 + nx):].reshape(k, nx)
        return (tw, np.frombuffer(ids, dtype=np.intc).reshape(k, 4) if k else np.empty((0, 4), np.intc), xm, xp), n

    def event_dicts(self, raw):
        """The events of events_raw as dicts (names for the engine's indices)."""
        tw, ids, xm, xp = raw
        out = []
        for i in range(len(tw)):
            g, ph, nxt, oc = (int(v) for v in ids[i])
            out.append({"t": float(tw[i, 0]), "work": float(tw[i, 1]),
                        "guard": self.guards[g] if g >= 0 else None,
                        "phase": self.phases[ph], "next_phase": self.phases[nxt] if nxt >= 0 else None,
                        "outcome": self.outcomes[oc], "x_minus": xm[i, :self.nx[ph]],
                        "x_plus": xp[i, :self.nx[nxt]] if nxt >= 0 else None})
        return out

    def events(self, ws=None):
        """The logged events of the last call on this thread's workspace, as dicts; and how many
        events there were (more than logged when the log overflowed)."""
        raw, n = self.events_raw(ws)
        return self.event_dicts(raw), n

    def counters(self, ws=None):
        ws = ws or self.workspace()
        c3 = (C.c_ulonglong * 3)()      # 64-bit counters of the last call
        self._f["counters"](ws, c3)
        return {"rhs": c3[0], "steps": c3[1], "rejected": c3[2]}

    # -- calls ------------------------------------------------------------------------
    def _buffers(self):
        """This thread's call buffers: (addresses, numpy views) of the section point, the start
        parameters, the image and the monodromy, plus the workspace address. One map call then
        costs a numpy copy in, the ctypes call with plain integers, and a copy out."""
        b = getattr(self._local, "buf", None)
        if b is None:
            ns = max([len(self.model.desc["sections"][sn]["state"]) for sn in self.sections] + [1])
            raw = ((C.c_double * ns)(), (C.c_double * self.np)(), (C.c_double * ns)(), (C.c_double * (ns * ns))())
            views = tuple(np.frombuffer(r) for r in raw)
            b = self._local.buf = (raw, tuple(C.addressof(r) for r in raw), views, self.workspace())
        return b

    def map(self, section_name, s, p_start, P=None, leaps=1, monodromy=False, strict_entry=True,
            friction=None, rtol=None, atol=None):
        """(image, outcome, monodromy or None) of `leaps` section maps; P: rows of per-leap parameters."""
        si, ns = self._sections.get(section_name) or (self.section_index(section_name), None)
        _raw, (sa, pa, oa, ma), (sv, pv, ov, mv), wsa = self._local.buf if hasattr(self._local, "buf") \
            else self._buffers()
        s = np.asarray(s, dtype=float)
        p_start = np.asarray(p_start, dtype=float)
        if s.size != ns:
            raise ModelError(f"section {section_name} points have {ns} values, got {s.size}")
        if p_start.size != self.np:
            raise ModelError(f"model {self.name} has {self.np} parameters")
        sv[:ns] = s.ravel()
        pv[:] = p_start.ravel()
        if P is None:
            Pa, rows = pa, 1
        else:
            P = np.ascontiguousarray(np.atleast_2d(P), dtype=float)
            rows = P.shape[0]
            if P.size != rows * self.np:
                raise ModelError(f"model {self.name} has {self.np} parameters")
            Pa = P.ctypes.data
        oaddr = C.addressof(self.options(strict_entry, friction, rtol, atol))
        rc = self._map(wsa, oaddr, si, sa, pa, Pa, rows, int(leaps), oa, ma if monodromy else None)
        out = ov[:ns].copy()
        mono = mv[:ns * ns].reshape(ns, ns, order="F").copy() if monodromy else None
        return out, self.outcomes[rc], mono

    def simulate(self, phase, x0, P, stop_guard=None, stops=1, max_events=0, strict_entry=True, friction=None,
                 J0=None, rtol=None, atol=None):
        """(outcome, final phase, final time, final state, J_out or None) from state x0 of `phase`."""
        ph = self.phases.index(phase)
        x0 = np.ascontiguousarray(x0, dtype=float).ravel()
        P = np.ascontiguousarray(np.atleast_2d(P), dtype=float)
        gi = -1 if stop_guard is None else self.guards.index(stop_guard)
        o = self.options(strict_entry, friction, rtol, atol)
        ns = 0
        Jp = Jo = None
        if J0 is not None:
            J0 = np.asfortranarray(J0, dtype=float)
            ns = J0.shape[1]
            Jo = np.zeros((self.nx_max, ns), order="F")
            Jp, Jo_p = J0.ctypes.data_as(_DP), Jo.ctypes.data_as(_DP)
        else:
            Jo_p = None
        ws = self.workspace()
        rc = self._f["simulate"](ws, C.byref(o), ph, self._ptr(x0), self._ptr(P), P.shape[0], gi, int(stops),
                                 int(max_events), Jp, ns, Jo_p)
        t = C.c_double()
        x = np.zeros(self.nx_max)
        fph = self._f["final_state"](ws, C.byref(t), self._ptr(x))
        J = None
        if J0 is not None:
            nxf = self.nx[fph]
            J = np.asarray(Jo).ravel(order="F")[:nxf * ns].reshape(nxf, ns, order="F")
        return self.outcomes[rc], self.phases[fph], t.value, x[:self.nx[fph]].copy(), J

    def simulate_record(self, phase, x0, P, stop_guard=None, stops=1, max_events=0, strict_entry=True,
                        friction=None, per_step=4):
        """(outcome, samples): `simulate` with the trajectory sampled; samples is a list of
        (segment index, phase, t array, x array) in order."""
        ph = self.phases.index(phase)
        x0 = np.ascontiguousarray(x0, dtype=float).ravel()
        P = np.ascontiguousarray(np.atleast_2d(P), dtype=float)
        gi = -1 if stop_guard is None else self.guards.index(stop_guard)
        o = self.options(strict_entry, friction)
        width = self.nx_max + 3
        max_rows = 4096
        ws = self.workspace()
        while True:
            rows = np.empty((max_rows, width))
            n = C.c_long()
            rc = self._f["simulate_record"](ws, o, ph, x0.ctypes.data, P.ctypes.data, P.shape[0], gi, int(stops),
                                            int(max_events), int(per_step), rows.ctypes.data, max_rows, C.byref(n))
            if n.value <= max_rows:
                break
            max_rows = n.value
        rows = rows[:n.value]
        samples = []
        if len(rows):
            cuts = np.flatnonzero(np.diff(rows[:, 0])) + 1
            for block in np.split(rows, cuts):
                phi = int(block[0, 1])
                samples.append((int(block[0, 0]), self.phases[phi], block[:, 2].copy(),
                                block[:, 3:3 + self.nx[phi]].copy()))
        return self.outcomes[rc], samples

    def batch_map(self, section_name, S, P, leaps=1, strict_entry=True, threads=None, rtol=None, atol=None):
        """Map each row of S with the parameters of the same row of P; (images, outcomes)."""
        si = self.section_index(section_name)
        S = np.ascontiguousarray(S, dtype=float)
        P = np.ascontiguousarray(P, dtype=float)
        n, ns = S.shape
        if P.shape != (n, self.np):
            raise ModelError(f"batch_map needs one parameter row ({self.np} values) per point")
        out = np.full((n, ns), np.nan)
        codes = np.zeros(n, dtype=np.intc)
        o = self.options(strict_entry, None, rtol, atol)
        if threads is None:
            threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        threads = max(1, min(int(threads), n // 8 or 1))

        def run(lo, hi):
            ws = self.workspace()
            self._f["batch"](ws, C.byref(o), si, hi - lo, self._ptr(S[lo:hi]), self._ptr(P[lo:hi]), int(leaps),
                             self._ptr(out[lo:hi]), codes[lo:hi].ctypes.data_as(_IP))

        if threads == 1:
            run(0, n)
        else:
            # guided self-scheduling: a free thread takes half its share of what is left (at least
            # 8 points), so chunks start large (little Python between the C calls) and end small
            # (no thread idles while another finishes a big chunk; maps that end early, a fall or a
            # miss, are balanced the same way). The calling thread is one of the workers.
            lock = threading.Lock()
            state = {"next": 0, "error": None}

            def worker():
                try:
                    while True:
                        with lock:
                            lo = state["next"]
                            if lo >= n or state["error"] is not None:
                                return
                            hi = min(n, lo + max(8, (n - lo) // (2 * threads)))
                            state["next"] = hi
                        run(lo, hi)
                except BaseException as exc:           # re-raised in the caller below
                    state["error"] = exc

            helpers = [threading.Thread(target=worker, daemon=True) for _ in range(threads - 1)]
            for t in helpers:
                t.start()
            worker()
            try:
                for t in helpers:
                    t.join()
            except BaseException as exc:      # Ctrl-C while waiting: the helpers stop after their chunk
                state["error"] = exc
                for t in helpers:
                    t.join()
            if state["error"] is not None:
                raise state["error"]
        return out, [self.outcomes[c] for c in codes]


def loaded_engine(model: Model) -> CompiledEngine | None:
    """load_engine(model) without the lock once the engine of this model is known (the per-map
    look-up of poincare_map)."""
    if os.environ.get("CLIMB_ENGINE", "").lower() == "casadi":
        return None
    eng = _ENGINES.get((str(model.path), id(model.functions)), _ENGINES)
    return load_engine(model) if eng is _ENGINES else eng


def load_engine(model: Model) -> CompiledEngine | None:
    """The compiled engine of `model`, built on first use; None (one warning line) when unavailable."""
    if os.environ.get("CLIMB_ENGINE", "").lower() == "casadi":
        return None
    key = (str(model.path), id(model.functions))
    with _LOCK:
        if key in _ENGINES:
            return _ENGINES[key]
        lib = build_library(model)
        eng = None
        if lib is not None:
            try:
                eng = CompiledEngine(model, lib)
            except (OSError, AttributeError) as exc:
                _warn(("load", str(lib)), f"cannot load the compiled engine {lib} ({exc}); using the CasADi engine")
        _ENGINES[key] = eng
        return eng
