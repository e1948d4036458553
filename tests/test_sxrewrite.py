"""modelgen.sxrewrite: the engine's functions are the model's functions, evaluated more cheaply.

Independent references: the unrewritten CasADi functions of each model (the same equations in
the derivation's own form), and closed forms of the addition theorems.
"""
import casadi as ca
import numpy as np
import pytest

from climb.modelgen.engine import engine_functions
from climb.modelgen.sxrewrite import count_trigonometry, hoist_parameters, share_trigonometry
from climb.planner.sim.model import load_model

MODELS = ["dsac", "parkourbot", "slip_hopper", "dtar"]


def _eval(f, *args):
    out = f.call([ca.DM(a) for a in args])
    return [np.array(o).ravel() for o in out]


def test_angle_addition_needs_fewer_arguments_and_keeps_the_values():
    a, b, c = ca.SX.sym("a"), ca.SX.sym("b"), ca.SX.sym("c")
    x = ca.vertcat(a, b, c)
    e = ca.vertcat(ca.sin(a + b) * ca.cos(a), ca.cos(a - b - c) + ca.sin(-(b + c)), ca.sin(b) * ca.cos(c))
    f = ca.Function("f", [x], [e], {"cse": True})
    g = share_trigonometry(f)
    # arguments a+b, a, a-b-c, b+c, b, c -> the leaves a, b, c
    assert count_trigonometry(f) == 6
    assert count_trigonometry(g) == 3
    rng = np.random.default_rng(3)
    for _ in range(50):
        v = rng.uniform(-10, 10, 3)
        exact = [np.sin(v[0] + v[1]) * np.cos(v[0]), np.cos(v[0] - v[1] - v[2]) + np.sin(-(v[1] + v[2])),
                 np.sin(v[1]) * np.cos(v[2])]
        np.testing.assert_allclose(_eval(g, v)[0], exact, rtol=0, atol=1e-14)


def test_angle_addition_is_not_applied_where_it_costs_more():
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    f = ca.Function("f", [ca.vertcat(a, b)], [ca.sin(a + b)])
    # one argument a+b would become two (a and b): kept as it is
    assert share_trigonometry(f) is f


@pytest.mark.parametrize("name", MODELS)
def test_engine_functions_equal_the_model_functions(name):
    """Every phase's f(x, [p; pre(p)]) is the model's right-hand side (plus motor power), and
    the guards in fg are the model's guards, at random states and parameters."""
    m = load_model(name)
    fns = {f.name(): f for f in engine_functions(name, m.functions, m.desc)}
    rng = np.random.default_rng(7)
    for ph in m.desc["phase_order"]:
        pre, f, fg = (fns[f"{name}_e_{ph}_{k}"] for k in ("pre", "f", "fg"))
        rhs = m.functions[f"{ph}_rhs"]
        guards = [g for g in sorted(m.desc["guards"]) if m.desc["guards"][g]["phase"] == ph]
        nx = rhs.size1_in(0)
        for _ in range(20):
            x = rng.uniform(-1.5, 1.5, f.size1_in(0))
            # a friction coefficient's inf (no slip) at a finite value: the slip modes need one
            p = np.where(np.isinf(m.params), 0.8, m.params) * rng.uniform(0.5, 1.5, len(m.params))
            pc = np.concatenate([p, _eval(pre, p)[0]])
            assert pc.size == f.size1_in(1) == fg.size1_in(1)      # what prepare() fills is what f reads
            xdot = _eval(f, x, pc)[0]
            ref = np.array(rhs(x[:nx], p)).ravel()
            motor = m.functions.get(f"{ph}_motor")
            if motor is not None:           # the work quadrature: the motor power
                ref = np.r_[ref, float(np.sum(np.array(motor(x[:nx], p)[1])))]
            assert xdot.size == ref.size
            np.testing.assert_allclose(xdot, ref, rtol=1e-12, atol=1e-12 * (1 + np.abs(ref).max()))
            xdot2, gv = _eval(fg, x, pc)
            np.testing.assert_array_equal(xdot2, xdot)
            for k, gname in enumerate(guards):
                gref = float(m.functions[f"guard_{gname}"](x[:nx], p))
                assert abs(gv[k] - gref) <= 1e-12 * (1 + abs(gref))


def test_hoisting_moves_only_parameter_arithmetic():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 3)
    e = ca.vertcat((p[0] * p[1] + 1) * x[0] + ca.sin(p[2]) * x[1], p[0] ** 2, x[0] * x[1])
    f = ca.Function("f", [x, p], [e], {"cse": True})
    ps, c, xs, pext, (out,) = hoist_parameters(f)
    pre = ca.Function("pre", [ps], [c])
    main = ca.Function("main", [xs, pext], [out])
    # p0 p1 + 1, sin(p2) and p0^2 are computed once; the main part only multiplies and adds
    assert c.numel() == 3
    assert count_trigonometry(main) == 0
    rng = np.random.default_rng(0)
    for _ in range(20):
        xv, pv = rng.standard_normal(2), rng.standard_normal(3)
        pc = np.concatenate([pv, _eval(pre, pv)[0]])
        # the same operations in the same order: equal to the last bit
        np.testing.assert_array_equal(_eval(main, xv, pc)[0], _eval(f, xv, pv)[0])


def test_long_and_shared_sums_are_rewritten_without_recursion():
    """A trig argument that is a chain of 3000 sums (and sums shared 40 levels deep) is expanded
    in linear time, and keeps its value."""
    x = ca.SX.sym("x", 2)
    chain = x[0]
    for k in range(3000):
        chain = chain + (x[1] if k % 2 else x[0])
    f = ca.Function("f", [x], [ca.vertcat(ca.sin(chain), ca.sin(x[0]), ca.cos(x[1] + x[0]))], {"cse": True})
    g = share_trigonometry(f)
    v = np.array([1e-3, -2e-3])
    np.testing.assert_allclose(_eval(g, v)[0], _eval(f, v)[0], rtol=0, atol=1e-12)
    shared = x[0] + x[1]
    for _ in range(40):
        shared = shared + shared            # 2^40 paths below the top node, 41 distinct nodes
    h = ca.Function("h", [x], [ca.vertcat(ca.sin(shared), ca.sin(x[0]), ca.cos(x[1]))], {"cse": True})
    v = np.array([1e-13, 2e-13])
    np.testing.assert_allclose(_eval(share_trigonometry(h), v)[0], _eval(h, v)[0], rtol=0, atol=1e-9)


def test_compiled_map_results_pickle_and_copy():
    """A MapResult of the compiled engine carries its events as plain data (lazily built)."""
    import copy
    import pickle

    from climb.planner.sim.poincare import Section, poincare_map
    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10.0})
    sec = Section(m, "release")
    r = poincare_map(m, sec, [0.47084664225296733, -2.4173557140460034, 3.4994116861035054], p, leaps=2)
    for other in (pickle.loads(pickle.dumps(r)), copy.deepcopy(r)):
        assert [e.guard for e in other.trajectory.events] == ["impact", "release", "impact", "release"]
        assert [e.t for e in other.trajectory.events] == [e.t for e in r.trajectory.events]
    # each leap has its own parameter row
    evs = r.trajectory.events
    assert evs[0].p is not evs[2].p and np.array_equal(evs[0].p, evs[2].p)
