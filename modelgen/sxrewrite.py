"""Cheaper compiled-engine functions by rewriting SX graphs: fewer trigonometric calls
(angle addition) and parameter-only subexpressions hoisted out of the right-hand side.

Trigonometry.
The derived equations are full of sin(theta + phi) and cos(theta + phi) next to sin(theta),
cos(phi) and sin(omega t). CasADi's common-subexpression elimination shares identical nodes
only, so every distinct argument costs a libm call, and in the compiled DSAC engine those
calls were about half of the time of a Poincare map. `share_trigonometry(f)` rewrites
sin(a +- b) and cos(a +- b) by the addition theorems, recursively, down to arguments that
are not sums, so that each leaf angle needs one sin and one cos (which the C compiler fuses
into one sincos). The rewrite is kept only where it lowers the number of distinct arguments.

Only the engine's functions are rewritten; the CasADi functions of <model>_functions.c keep
the derivation's own form, so that the tests comparing the two engines compare two
different evaluations of the same equations. The identities are exact; the results differ
by rounding, about 1e-16 per term in absolute terms (so relatively more where a sin of a
difference is itself tiny: sin(a - b) at a - b = 1e-9 keeps about 8 digits; the guards of the
models are not of that form).

Hoisting. A third to a half of the arithmetic of the DSAC's right-hand sides depends on the
parameters only (products of masses, lengths and inertias), yet a Poincare map evaluates them
in each of several hundred calls. `hoist_parameters(f)` splits f(x, p) into pre(p) -> c (the
largest parameter-only subexpressions that the state-dependent part uses) and
main(x, [p; c]); the engine evaluates pre once per phase run. The operations and their order
are unchanged, so main(x, [p; pre(p)]) is f(x, p) bit for bit (before the C compiler fuses
multiply-adds).
"""
from __future__ import annotations

import casadi as ca

_BINARY_SUM = {ca.OP_ADD: 1.0, ca.OP_SUB: -1.0}


class _Graph:
    """The instructions of an SX function as nodes: (op, argument node ids, value)."""

    def __init__(self, f: ca.Function):
        self.f = f
        self.inputs = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
        self.ops, self.args, self.value = [], [], []
        self.outputs = [[None] * f.nnz_out(i) for i in range(f.n_out())]
        self.trig_args = set()           # node ids under a sin or a cos
        self.plan = []                   # per instruction: ("node", id) or ("out", i, nz, id)
        reg = {}
        for k in range(f.n_instructions()):
            op = f.instruction_id(k)
            ins, outs = f.instruction_input(k), f.instruction_output(k)
            if op == ca.OP_OUTPUT:
                self.plan.append(("out", outs[0], outs[1], reg[ins[0]]))
                continue
            if op == ca.OP_INPUT:
                node = self._node(op, (ins[0], ins[1]))
            elif op == ca.OP_CONST:
                node = self._node(op, (f.instruction_constant(k),))
            elif op in (ca.OP_CALL, ca.OP_PARAMETER):
                raise NotImplementedError(op)
            else:
                node = self._node(op, tuple(reg[i] for i in ins))
                if op in (ca.OP_SIN, ca.OP_COS):
                    self.trig_args.add(self.args[node][0])
            reg[outs[0]] = node
            self.plan.append(("node", node))

    def _node(self, op, args):
        self.ops.append(op)
        self.args.append(args)
        self.value.append(None)
        return len(self.ops) - 1

    def leaves(self, n, memo):
        """The angles sin and cos of node n expand into (the node itself when it is no sum);
        memoized in memo and without recursion (sums can be long chains and shared)."""
        stack = [n]
        while stack:
            k = stack[-1]
            if k in memo:
                stack.pop()
                continue
            op = self.ops[k]
            kids = self.args[k] if op in _BINARY_SUM else (self.args[k][:1] if op == ca.OP_NEG else ())
            todo = [c for c in kids if c not in memo]
            if todo:
                stack.extend(todo)
                continue
            stack.pop()
            memo[k] = frozenset().union(*(memo[c] for c in kids)) if kids else frozenset((k,))
        return memo[n]


def share_trigonometry(f: ca.Function) -> ca.Function:
    """f with sin/cos of sums expanded by the addition theorems, when that needs fewer distinct
    trigonometric arguments; otherwise f itself."""
    if not f.is_a("SXFunction"):
        return f
    try:
        g = _Graph(f)
    except NotImplementedError:
        return f
    if not g.trig_args:
        return f
    memo_leaves = {}
    leaves = set().union(*(g.leaves(a, memo_leaves) for a in g.trig_args))
    if len(leaves) >= len(g.trig_args):
        return f
    memo = {}

    def sincos(n):
        """(sin, cos) of node n by the addition theorems; the nodes below n are done first, in
        creation order (a topological order), so there is no recursion."""
        if n in memo:
            return memo[n]
        needed, stack = set(), [n]
        while stack:
            k = stack.pop()
            if k in memo or k in needed:
                continue
            needed.add(k)
            op = g.ops[k]
            if op in _BINARY_SUM:
                stack.extend(g.args[k])
            elif op == ca.OP_NEG:
                stack.append(g.args[k][0])
        for k in sorted(needed):
            op = g.ops[k]
            if op in _BINARY_SUM:
                sa, ca_ = memo[g.args[k][0]]
                sb, cb = memo[g.args[k][1]]
                sign = _BINARY_SUM[op]
                memo[k] = (sa * cb + sign * ca_ * sb, ca_ * cb - sign * sa * sb)
            elif op == ca.OP_NEG:
                s_, c_ = memo[g.args[k][0]]
                memo[k] = (-s_, c_)
            else:
                memo[k] = (ca.sin(g.value[k]), ca.cos(g.value[k]))
        return memo[n]

    for step in g.plan:
        if step[0] == "out":
            _, i, nz, n = step
            g.outputs[i][nz] = g.value[n]
            continue
        n = step[1]
        op, args = g.ops[n], g.args[n]
        if op == ca.OP_INPUT:
            g.value[n] = g.inputs[args[0]].nz[args[1]]
        elif op == ca.OP_CONST:
            g.value[n] = ca.SX(args[0])
        elif op == ca.OP_SIN:
            g.value[n] = sincos(args[0])[0]
        elif op == ca.OP_COS:
            g.value[n] = sincos(args[0])[1]
        elif len(args) == 1:
            g.value[n] = ca.SX.unary(op, g.value[args[0]])
        else:
            g.value[n] = ca.SX.binary(op, g.value[args[0]], g.value[args[1]])
    outs = []
    for i in range(f.n_out()):
        sp = f.sparsity_out(i)
        vals = [v if v is not None else ca.SX(0) for v in g.outputs[i]]
        outs.append(ca.SX(sp, ca.vertcat(*vals)) if vals else ca.SX(sp))
    return ca.Function(f.name(), g.inputs, outs, f.name_in(), f.name_out(), {"cse": True})


def count_trigonometry(f: ca.Function) -> int:
    """Distinct sin/cos arguments of an SX function (what libm is called for per evaluation)."""
    if not f.is_a("SXFunction"):
        return 0
    try:
        return len(_Graph(f).trig_args)
    except NotImplementedError:
        return 0


def _depends_on_first_input(g: _Graph) -> list:
    dep = []
    for n, op in enumerate(g.ops):
        if op == ca.OP_INPUT:
            dep.append(g.args[n][0] == 0)
        elif op == ca.OP_CONST:
            dep.append(False)
        else:
            dep.append(any(dep[a] for a in g.args[n]))
    return dep


def hoist_parameters(f: ca.Function):
    """Split f(x, p) (an SX function) into (p, c, x, pext, outputs): c (an SX column in the symbol
    p) holds the parameter-only subexpressions that state-dependent nodes or outputs use; pext is the symbol
    [p; c]; outputs are f's outputs as SX expressions of x and pext. c has at least one entry
    (a zero when there is nothing to hoist) so that the C side needs no special case."""
    try:
        g = _Graph(f)
    except NotImplementedError:
        # a graph with calls of other functions: nothing hoisted, f itself on [p; 0]
        x, p = (ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(2))
        pext = ca.SX.sym("p", p.numel() + 1)
        return p, ca.SX.zeros(1), x, pext, f.call([x, pext[:p.numel()]])
    x, p = g.inputs
    dep = _depends_on_first_input(g)
    used_by_state = set()
    for n, op in enumerate(g.ops):
        if dep[n] and op not in (ca.OP_INPUT, ca.OP_CONST):
            used_by_state.update(g.args[n])
    for step in g.plan:
        if step[0] == "out":
            used_by_state.add(step[3])
    hoisted = [n for n in range(len(g.ops))
               if not dep[n] and n in used_by_state and g.ops[n] not in (ca.OP_INPUT, ca.OP_CONST)]
    slot = {n: k for k, n in enumerate(hoisted)}
    npar = p.numel()
    pext = ca.SX.sym("p", npar + max(len(hoisted), 1))
    pre_value = [None] * len(g.ops)       # values in p (the pre function)
    main_value = [None] * len(g.ops)      # values in x and pext
    outputs = [[None] * f.nnz_out(i) for i in range(f.n_out())]
    for step in g.plan:
        if step[0] == "out":
            _, i, nz, n = step
            outputs[i][nz] = main_value[n]
            continue
        n = step[1]
        op, args = g.ops[n], g.args[n]
        if op == ca.OP_INPUT:
            sym = g.inputs[args[0]].nz[args[1]]
            pre_value[n] = sym
            main_value[n] = sym if args[0] == 0 else pext[args[1]]
            continue
        if op == ca.OP_CONST:
            pre_value[n] = main_value[n] = ca.SX(args[0])
            continue
        src = main_value if dep[n] else pre_value
        v = ca.SX.unary(op, src[args[0]]) if len(args) == 1 else ca.SX.binary(op, src[args[0]], src[args[1]])
        if dep[n]:
            main_value[n] = v
        else:
            pre_value[n] = v
            if n in slot:
                main_value[n] = pext[npar + slot[n]]
    c = [pre_value[n] for n in hoisted] or [ca.SX(0)]
    outs = []
    for i in range(f.n_out()):
        vals = [v if v is not None else ca.SX(0) for v in outputs[i]]
        outs.append(ca.SX(f.sparsity_out(i), ca.vertcat(*vals)) if vals else ca.SX(f.sparsity_out(i)))
    return p, ca.vertcat(*c), x, pext, outs
