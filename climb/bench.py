"""`climb bench`: this toolchain against the plain scipy code a careful Python user writes.

Everything is measured in the same run, on the same section point (the DSAC's stable
period-1 orbit, I1 = 1e-3, omega = 10, section release), so only ratios are meaningful
(the absolute times depend on the machine and on what else runs on it).

The baseline (`careful_scipy_dsac`): the DSAC equations from the same sympy derivation,
one right-hand side per phase with the accelerations solved symbolically (flight: M qdd = -h;
stance: the KKT system with the pin constraint, whose multiplier is the release guard),
lambdified with common-subexpression elimination into scalar `math` code; scipy's solve_ivp
(DOP853) with terminal, directed events (impact, release); the plastic impact with the
flip; the clock wrapped. It runs at the compiled engine's tolerances (rtol 1e-11,
atol 1e-12); `map_agreement` is the largest difference of the two images.
"""
from __future__ import annotations

import math
import time

import numpy as np

RTOL, ATOL = 1e-11, 1e-12
CASE = {"I1": 1e-3, "omega": 10.0}


def careful_scipy_dsac(p_vec, rtol=RTOL, atol=ATOL):
    """The release-to-release map of the DSAC as a careful scipy user writes it."""
    import sympy as sp
    from scipy.integrate import solve_ivp

    from climb.modelgen.mechanics import derive
    from climb.modelgen.spec import load_spec, spec_path

    spec = load_spec(spec_path("dsac"))
    phases, resets = derive(spec)
    fl, st = phases["flight"], phases["stance"]
    names = spec.param_names
    psyms = [sp.Symbol(n, real=True) for n in names]
    state = [sp.Symbol(n, real=True) for n in fl.state]
    p = [float(v) for v in p_vec]
    omega = p[names.index("omega")]
    d = p[names.index("d_wall")]

    def phase_rhs(ph, with_pin):
        subs = ph.prescribed_subs
        M, h = ph.M.xreplace(subs), ph.h.xreplace(subs)
        n = ph.n
        if with_pin:
            pin = ph.contacts[0]
            A, b = pin.A.xreplace(subs), pin.bias.xreplace(subs)
            K = sp.BlockMatrix([[M, A.T], [A, sp.zeros(2, 2)]]).as_explicit()
            sol = K.LUsolve(sp.Matrix.vstack(-h, -b))
            qdd, lam_n = sol[:n, 0], sol[n, 0]       # normal (1, 0): lambda_n = lambda_x
        else:
            qdd, lam_n = M.LUsolve(-h), None
        xdot = list(ph.qd) + list(qdd) + [sp.Symbol("omega", real=True)]
        xdot = [sp.sympify(e, strict=True).xreplace({sp.Symbol(q.name, real=True): q for q in ph.qd}) for e in xdot]
        f = sp.lambdify([state, psyms], xdot, modules="math", cse=True)
        g = sp.lambdify([state, psyms], lam_n, modules="math", cse=True) if with_pin else None
        return f, g

    f_flight, _ = phase_rhs(fl, False)
    f_stance, g_release = phase_rhs(st, True)
    reset = sp.lambdify([state, psyms], list(resets["impact"].state_map.xreplace(fl.prescribed_subs)),
                        modules="math", cse=True)

    def flight(t, z):
        return f_flight(z, p)

    def stance(t, z):
        return f_stance(z, p)

    def impact(t, z):
        return z[0] - d
    impact.terminal, impact.direction = True, 1

    def release(t, z):
        return g_release(z, p)
    release.terminal, release.direction = True, 1

    opts = dict(rtol=rtol, atol=atol, method="DOP853")
    T = 60.0 / omega

    def poincare(s):
        z = [-d, 0.0, s[0], 0.0, 0.0, s[1], s[2]]
        r1 = solve_ivp(flight, (0, T), z, events=impact, **opts)
        zp = [float(v) for v in reset(r1.y_events[0][0], p)]
        zp[6] = math.fmod(zp[6], 2 * math.pi) % (2 * math.pi)
        r2 = solve_ivp(stance, (0, T), zp, events=release, **opts)
        zr = r2.y_events[0][0]
        return np.array([zr[2], zr[5], np.mod(zr[6], 2 * np.pi)])

    return poincare


def _best_of(fn, repeats, rounds=3):
    """Per-call time of fn: the best of `rounds` rounds of `repeats` calls (the least disturbed)."""
    best = math.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def _interleaved(fns, rounds=5):
    """Per-call times of several (fn, repeats): the rounds alternate between them, so that all
    see the same load of a shared machine; the best round of each."""
    best = [math.inf] * len(fns)
    for _ in range(rounds):
        for k, (fn, repeats) in enumerate(fns):
            t0 = time.perf_counter()
            for _ in range(repeats):
                fn()
            best[k] = min(best[k], (time.perf_counter() - t0) / repeats)
    return best


def _paired(one, many, rounds=15):
    """A one-core and an all-core run of the same batch, back to back, `rounds` times: the best
    time of each, and the median and range of the paired ratios. On a shared machine the load
    drifts between rounds; two runs a few milliseconds apart see the same load, so the ratio of
    a pair is steadier than the ratio of two bests taken at different moments."""
    pairs = []
    for k in range(rounds):
        first, second = (one, many) if k % 2 == 0 else (many, one)
        t0 = time.perf_counter()
        first()
        ta = time.perf_counter() - t0
        t0 = time.perf_counter()
        second()
        tb = time.perf_counter() - t0
        pairs.append((ta, tb) if k % 2 == 0 else (tb, ta))
    ratios = sorted(a / b for a, b in pairs)
    return (min(a for a, _ in pairs), min(b for _, b in pairs), float(np.median(ratios)),
            [ratios[0], ratios[-1]])


def _child_batch(eng, S, P, barrier, queue):
    eng.batch_map("release", S, P, threads=1)          # warm
    barrier.wait(timeout=60)
    t0 = time.perf_counter()
    eng.batch_map("release", S, P, threads=1)
    queue.put(time.perf_counter() - t0)


def _process_ceiling(eng, S, P, many, rounds=7):
    """What this machine gives two independent processes, and how close the threaded batch comes
    to it: each round runs the one-core batch alone, the all-core batch (`many`), and the same
    one-core batch in two forked processes at once (no threads, no shared memory). Returns the
    medians over the rounds of 2 t_alone / t_slower process (the ceiling of any two-core speedup
    here) and of (t_alone / t_many) / that (1 when threads lose nothing to processes), both
    measured within the same round so that a drifting load cancels; (None, None) where fork is
    not available or a child fails (the children are daemons with bounded waits: a failed child
    never leaves the bench waiting)."""
    import multiprocessing as mp
    import queue as _queue
    try:
        ctx = mp.get_context("fork")
    except ValueError:
        return None, None
    ceilings, efficiencies = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        eng.batch_map("release", S, P, threads=1)
        alone = time.perf_counter() - t0
        t0 = time.perf_counter()
        many()
        threaded = time.perf_counter() - t0
        barrier, results = ctx.Barrier(2), ctx.Queue()
        procs = [ctx.Process(target=_child_batch, args=(eng, S, P, barrier, results), daemon=True)
                 for _ in range(2)]
        try:
            for pr in procs:
                pr.start()
            times = [results.get(timeout=120) for _ in procs]
        except (_queue.Empty, OSError):
            return None, None
        finally:
            for pr in procs:
                if pr.is_alive():
                    pr.terminate()
                pr.join(timeout=10)
        ceiling = 2 * alone / max(times)
        ceilings.append(ceiling)
        efficiencies.append(alone / threaded / ceiling)
    return float(np.median(ceilings)), float(np.median(efficiencies))


def run_bench(repeats=20):
    from climb.planner.sim.batch import batch_map, compiled_engine
    from climb.planner.sim.model import load_model
    from climb.planner.sim.poincare import Section, poincare_map
    from climb.planner.sim.shooting import find_fixed_point

    m = load_model("dsac")
    p = m.with_params(CASE)
    orbit = find_fixed_point(m, "release", p)
    s = np.array(orbit.points[0])
    sec = Section(m, "release")
    eng = compiled_engine(m)
    out = {"case": "dsac, I1=1e-3, omega=10, section release",
           "engine": "compiled" if eng is not None else "casadi",
           "tolerances": {"rtol": RTOL, "atol": ATOL}}

    ours = poincare_map(m, sec, s, p).s
    scipy_map = careful_scipy_dsac(p)
    theirs = scipy_map(s)
    out["map_agreement"] = float(np.max(np.abs(sec.diff(ours, theirs))))
    timed = [(lambda: scipy_map(s), max(2, repeats // 8)),
             (lambda: poincare_map(m, sec, s, p), repeats * 5),
             (lambda: poincare_map(m, sec, s, p, engine="casadi"), max(2, repeats // 8))]
    if eng is not None:
        timed.append((lambda: eng.map("release", s, p), repeats * 10))
    times = _interleaved(timed)
    out["scipy_map_us"], out["map_us"], out["casadi_map_us"] = (t * 1e6 for t in times[:3])

    fp = lambda: find_fixed_point(m, "release", p, guesses=[s + 1e-3], warmup=0)  # noqa: E731
    fp()
    out["fixed_point_ms"] = _best_of(fp, max(3, repeats // 4)) * 1e3

    if eng is not None:
        one, _oc, _ = eng.map("release", s, p)
        out["compiled_map_us"] = times[3] * 1e6
        out["compiled_agreement_with_default"] = float(np.max(np.abs(sec.diff(one, ours))))
        n = 1500
        rng = np.random.default_rng(0)
        S = s + 1e-3 * rng.standard_normal((n, 3))
        P = np.tile(p, (n, 1))
        t1, tn, ratio, spread = _paired(lambda: eng.batch_map("release", S, P, threads=1),
                                        lambda: batch_map(m, sec, S, P), rounds=15)
        out["batch_map_us_one_core"] = t1 / n * 1e6
        out["batch_maps_per_s"] = n / tn
        out["batch_speedup_vs_one_core"] = ratio
        out["batch_speedup_spread"] = spread
        # two threads against two processes (on a machine with more cores the all-core batch
        # would be compared with a two-process ceiling)
        out["two_process_speedup"], out["batch_vs_two_processes"] = _process_ceiling(
            eng, S, P, lambda: eng.batch_map("release", S, P, threads=2))
        out["map_speedup_vs_scipy"] = out["scipy_map_us"] / out["compiled_map_us"]
        if "mu_wall" in m.param_names:
            # issue 16: a map of the Coulomb-friction gait (mu_wall = 0.8: a sliding impact, the slip
            # reversing, a sliding release) against the no-slip map, both compiled, in the same rounds
            pf = m.with_params({**CASE, "mu_wall": 0.8})
            secf = Section(m, "release_sliding")
            att = poincare_map(m, secf, np.array([0.47, -2.4, 0.0, 3.5]), pf, leaps=100).s   # its attractor
            of = find_fixed_point(m, "release_sliding", pf, guesses=[att])
            sf = np.array(of.points[0])
            tf, t0 = _interleaved([(lambda: eng.map("release_sliding", sf, pf), repeats * 10),
                                   (lambda: eng.map("release", s, p), repeats * 10)])
            out["friction_case"] = "dsac, I1=1e-3, omega=10, mu_wall=0.8, section release_sliding"
            out["friction_map_us"], out["no_slip_map_us"] = tf * 1e6, t0 * 1e6
            out["friction_map_ratio"] = tf / t0
    else:
        out["compiled_map_us"] = None
        out["batch_maps_per_s"] = None
        out["batch_speedup_vs_one_core"] = None
        out["map_speedup_vs_scipy"] = out["scipy_map_us"] / out["map_us"]
    out["default_map_speedup_vs_scipy"] = out["scipy_map_us"] / out["map_us"]
    out["default_map_speedup_vs_casadi"] = out["casadi_map_us"] / out["map_us"]
    return out
