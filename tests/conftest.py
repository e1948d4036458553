"""Shared fixtures and small numerical helpers of the model-pipeline tests.

The helpers here are deliberately independent of modelgen's internals: they only
evaluate emitted CasADi functions and integrate them with scipy.  ``pytest --full``
turns on the slower variants (more random points, longer horizons).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

MODELS = ("dsac", "parkourbot", "slip_hopper", "dtar")


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true", default=False,
                     help="run the slow variants of the model-pipeline tests")


@pytest.fixture(scope="session")
def full(request):
    return bool(request.config.getoption("--full"))


@pytest.fixture(scope="session")
def export_root(tmp_path_factory):
    """One directory for the `climb export-c` packages of a session: test_export and
    test_firmware share each model's export (test_export.exported caches by directory)."""
    return str(tmp_path_factory.mktemp("export"))


# -- generated models (planner side: no sympy) ----------------------------------------
@lru_cache(maxsize=None)
def model(name):
    from climb.planner.sim.model import load_model
    return load_model(name)


@pytest.fixture(scope="session")
def dsac():
    return model("dsac")


@pytest.fixture(scope="session")
def parkourbot():
    return model("parkourbot")


@pytest.fixture(scope="session")
def slip():
    return model("slip_hopper")


@pytest.fixture(scope="session")
def dtar():
    return model("dtar")


# -- symbolic side (modelgen) ------------------------------------------------------------
@lru_cache(maxsize=None)
def spec(name):
    from climb.modelgen.spec import load_spec, spec_path
    return load_spec(spec_path(name))


@lru_cache(maxsize=None)
def derived(name):
    """(phases, resets) of modelgen.mechanics.derive for a model spec."""
    from climb.modelgen.mechanics import derive
    return derive(spec(name))


# -- numerics ----------------------------------------------------------------------------
def ev(f, *args):
    """Evaluate a CasADi function; one output -> 1-D array, several -> tuple of 1-D arrays."""
    out = f(*[np.asarray(a, dtype=float) for a in args])
    if isinstance(out, (list, tuple)):
        return tuple(np.asarray(o.full() if hasattr(o, "full") else o, dtype=float).ravel(order="F") for o in out)
    return np.asarray(out.full() if hasattr(out, "full") else out, dtype=float).ravel(order="F")


def evm(f, *args):
    """Evaluate a CasADi function with one matrix output as a 2-D array."""
    out = f(*[np.asarray(a, dtype=float) for a in args])
    return np.array(out.full() if hasattr(out, "full") else out, dtype=float)


def params(mdl, /, **kw):
    """Parameter vector of a model with some parameters set by name (SI values)."""
    p = mdl.default_params().copy()
    for k, v in kw.items():
        p[mdl.param_index(k)] = v
    return p


def integrate(m, fname, x0, p, t_end, t_eval=None, extra=None, rtol=1e-11, atol=1e-13):
    """Integrate xdot = fname(x, p) with scipy (DOP853); `extra(x) -> array` adds quadratures."""
    from scipy.integrate import solve_ivp
    f = m.functions[fname]
    n = len(x0)

    def rhs(_t, z):
        xd = ev(f, z[:n], p)
        if extra is None:
            return xd
        return np.concatenate([xd, np.atleast_1d(extra(z[:n]))])

    z0 = np.asarray(x0, dtype=float)
    if extra is not None:
        z0 = np.concatenate([z0, np.zeros(len(np.atleast_1d(extra(z0))))])
    sol = solve_ivp(rhs, (0.0, t_end), z0, method="DOP853", rtol=rtol, atol=atol,
                    t_eval=t_eval, dense_output=True)
    assert sol.success, sol.message
    return sol


def body_kinematics(m, phase, x, p):
    """Per body dicts r, v, angle, omega from <phase>_kinematics."""
    k = ev(m.functions[f"{phase}_kinematics"], x, p).reshape(-1, 6)
    return [{"r": row[0:2], "v": row[2:4], "angle": row[4], "omega": row[5]} for row in k]


def cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


def dsac_masses(m, p):
    """(masses, inertias) of the DSAC bodies [leg, body], read from the parameter vector."""
    ix = m.param_index
    return (np.array([p[ix("m1")], p[ix("m2")]]), np.array([p[ix("I1")], p[ix("I2")]]))


def angular_momentum(kin, masses, inertias, point):
    """H about a fixed point (world frame): sum r x m v + I omega (Eq 3.5)."""
    return sum(cross2(b["r"] - point, mm * b["v"]) + ii * b["omega"]
               for b, mm, ii in zip(kin, masses, inertias))


def rng(seed=0):
    return np.random.default_rng(seed)


# -- many CLI calls in one fresh interpreter (one import of casadi) --------------------------------------
_CLI_DRIVER = r"""
import contextlib, io, json, sys, traceback
from climb.cli import main
out = {}
for key, argv in json.loads(sys.argv[1]).items():
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
        except BaseException:
            rc = "uncaught"
            traceback.print_exc(file=se)
    out[key] = [rc, so.getvalue(), se.getvalue()]
sys.__stdout__.write(json.dumps(out))
"""


def run_cli_cases(cases, timeout=300, env=None):
    """{key: (exit code, stdout, stderr)} of climb.cli.main for each {key: argv}; "uncaught" if it raised."""
    r = subprocess.run([sys.executable, "-c", _CLI_DRIVER, json.dumps(cases)], cwd=ROOT, capture_output=True, text=True,
                       timeout=timeout, env=env)
    assert r.returncode == 0, r.stderr
    return {k: tuple(v) for k, v in json.loads(r.stdout).items()}


# -- helpers of the mechanics tests (test_mechanics, test_appendix_b) ----------------------
# -- random states ----------------------------------------------------------------------
def random_state(m, phase, r):
    """A plausible state of a phase: coordinates in range, velocities O(1) in model units."""
    st = m.desc["phases"][phase]["state"]
    p = m.default_params()
    P = dict(zip(m.param_names, p))
    x = np.zeros(len(st))
    for i, name in enumerate(st):
        if name in ("x", "y"):
            L = P.get("d_wall", P.get("l0", P.get("h", 1.0)))
            x[i] = r.uniform(-L, L)
        elif name in ("theta", "psi"):
            x[i] = r.uniform(-1.2, 1.2) + (0.0 if m.name != "slip_hopper" or name != "psi" else math.pi / 2)
        elif name == "zeta":
            x[i] = P["l0"] * r.uniform(0.3, 1.0)
        elif name == "tau":
            x[i] = r.uniform(0, 2 * math.pi)
        elif name == "x_foot":
            x[i] = -P["d"] / 2 if "d" in P else r.uniform(-1, 1)
        elif name == "y_foot":
            x[i] = r.uniform(-0.5, 0.5)
        elif name.endswith("_dot"):
            L = P.get("d_wall", P.get("l0", P.get("h", 1.0)))
            rate = P.get("omega", 1.0 / math.sqrt(L / P["g"]))
            x[i] = r.normal() * (rate if name[:-4] in ("theta", "psi") else L * rate)
        else:
            raise AssertionError(name)
    return x


# -- DSAC helpers -------------------------------------------------------------------------
def dsac_p(m, **kw):
    return params(m, **kw)


def motor(m, x, p):
    A, om = p[m.param_index("A")], p[m.param_index("omega")]
    tau = x[6]
    return A * math.sin(tau), A * om * math.cos(tau), -A * om ** 2 * math.sin(tau)
