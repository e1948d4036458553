"""Linear solves of the derivation: a closed form when it is cheap, else a solve at run time.

Impact maps and the velocities of a coordinate change each solve A x = b with a symbolic A.
Solved in sympy and simplified, such a solution can grow without bound: a two-leg walker
written in stance-foot coordinates gives a 4 x 4 impact system whose unsimplified solution
has 6423 operations, and sp.cancel on it ran for more than 26 minutes. So whether the closed
form is affordable is measured first: the system is eliminated without any simplification,
counting the operations of what is left after each pivot, and the attempt stops as soon as
the count exceeds CLOSED_FORM_BUDGET. Within the budget the derivation simplifies the solution
as before; over it the derivation keeps A and b as they are (a LinearSystem) and the emitters
solve them at run time (modelgen.functions: CasADi's solve on the symbolic matrices, a QR
factorization in the expression graph, O(n^3) operations whatever the entries).

The measure is a count, not a clock, so a spec gives the same generated files on any machine.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

# operations (sympy.count_ops) the partial results of the elimination may reach for a closed
# form: the DSAC's impact needs 62 (closed form), the rimless wheel's 1014 and the stance-foot
# walker's 29466 (both solved at run time)
CLOSED_FORM_BUDGET = 1000


@dataclass
class LinearSystem:
    """A x = b, solved at run time; `unknowns` are the symbols that stand for x elsewhere."""
    unknowns: list
    A: sp.Matrix
    b: sp.Matrix
    what: str = ""
    cost: int | None = None        # operations when the measure stopped (over the budget)


def elimination_cost(A, b, budget=None):
    """Operations of the unsimplified solution of A x = b by Gaussian elimination, or None as
    soon as a partial result exceeds `budget` (default CLOSED_FORM_BUDGET; or no structurally
    non-zero pivot is left)."""
    budget = CLOSED_FORM_BUDGET if budget is None else budget
    n = A.rows
    rows = [[A[i, j] for j in range(n)] + [b[i, k] for k in range(b.cols)] for i in range(n)]
    width = n + b.cols

    def over(entries):
        total = 0
        for e in entries:
            total += sp.count_ops(e)
            if total > budget:
                return None
        return total

    for k in range(n):
        piv = next((i for i in range(k, n) if not rows[i][k].is_zero), None)
        if piv is None:
            return None
        rows[k], rows[piv] = rows[piv], rows[k]
        for i in range(k + 1, n):
            if rows[i][k].is_zero:
                continue
            f = rows[i][k] / rows[k][k]
            rows[i] = [rows[i][j] - f * rows[k][j] if j > k else sp.Integer(0) for j in range(width)]
        if over([rows[i][j] for i in range(k, n) for j in range(k, width)]) is None:
            return None
    x = [[None] * b.cols for _ in range(n)]
    for i in reversed(range(n)):
        for c in range(b.cols):
            x[i][c] = (rows[i][n + c] - sum((rows[i][j] * x[j][c] for j in range(i + 1, n)), sp.Integer(0))) \
                / rows[i][i]
        if over([v for r in x[i:] for v in r]) is None:
            return None
    return over([v for r in x for v in r])


def closed_form_affordable(A, b, budget=None) -> bool:
    return elimination_cost(A, b, budget) is not None


def placeholders(names, suffix="__plus"):
    """Symbols for the unknowns of a run-time solve (`x_dot__plus`): no spec can declare them,
    a spec name being an identifier the reader checks against its declarations."""
    return [sp.Symbol(f"{n}{suffix}", real=True) for n in names]
