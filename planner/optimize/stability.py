"""Stability as smooth constraints: the Schur-Cohn (Jury) conditions on the monodromy's
characteristic polynomial, for a spectral radius <= rho.

The largest multiplier modulus is not differentiable where two multipliers meet (a complex pair
that turns real, the usual way the DSAC loses stability), so an NLP cannot constrain it
directly. The characteristic polynomial's coefficients are polynomials in the monodromy's
entries (Faddeev-LeVerrier), and the Schur-Cohn recursion turns "every root of p(rho z) inside
the unit circle" into 2n polynomial inequalities c_k >= 0 in those coefficients: smooth in
everything, and exact (strictly positive iff the spectral radius is below rho). Every function
works on numpy arrays and on CasADi expressions alike.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


def _is_casadi(M):
    return isinstance(M, (ca.SX, ca.MX, ca.DM))


def characteristic_polynomial(M):
    """Coefficients of det(z I - M), highest power first ([1, c_{n-1}, ..., c_0]), by the
    Faddeev-LeVerrier recursion (sums and products of the entries only)."""
    n = M.shape[0]
    if _is_casadi(M):
        eye, mul, tr = type(M).eye(n), ca.mtimes, ca.trace
    else:
        M = np.asarray(M, dtype=float)
        eye, mul, tr = np.eye(n), np.matmul, np.trace
    coeffs = [1.0]               # c_n, c_{n-1}, ...
    Mk = 0 * eye
    for k in range(1, n + 1):
        Mk = mul(M, Mk) + coeffs[-1] * eye
        coeffs.append(-tr(mul(M, Mk)) / k)
    return coeffs


def scaled(coeffs, rho):
    """Coefficients of z^n p(rho z) / rho^n: its roots are those of p divided by rho."""
    return [c / rho ** k for k, c in enumerate(coeffs)]


def schur_cohn_conditions(coeffs):
    """Quantities that are all > 0 iff every root of the polynomial (coefficients highest
    power first, leading one positive) lies strictly inside the unit circle.

    Schur-Cohn: with a_n the leading and a_0 the constant coefficient, all roots lie inside iff
    |a_0| < a_n and the reduced polynomial (a_n p(z) - a_0 z^n p(1/z)) / z, of degree n - 1 and
    leading coefficient a_n^2 - a_0^2, has all roots inside (Rouche on the unit circle). Each
    level contributes a_n - a_0 and a_n + a_0.
    """
    a = list(coeffs)
    out = []
    while len(a) > 1:
        lead, const = a[0], a[-1]
        out += [lead - const, lead + const]
        rev = a[::-1]
        a = [lead * x - const * y for x, y in zip(a[:-1], rev[:-1])]
    return out


def jury_conditions(coeffs):
    """The Schur-Cohn levels with Jury's p(1) > 0 and (-1)^n p(-1) > 0 (implied by them when
    strict, but in the closure they cut off the degenerate points where a level's leading
    coefficient vanishes and every later level with it, e.g. z (z + 0.6)(z + 1/0.6): the levels
    are all >= 0 there, p(-1) is not)."""
    n = len(coeffs) - 1
    at1 = sum(coeffs)
    at_minus1 = sum(c * (-1) ** (n - k) for k, c in enumerate(coeffs))
    return [at1, (-1) ** n * at_minus1] + schur_cohn_conditions(coeffs)


def spectral_radius_conditions(M, rho):
    """Quantities that are all > 0 iff the spectral radius of M is below rho (an NLP keeps each
    above a small margin: planner.optimize.transcription.STABILITY_MARGIN)."""
    return jury_conditions(scaled(characteristic_polynomial(M), rho))


def spectral_radius_below(M, rho):
    """numpy check: whether all the Schur-Cohn conditions hold strictly (spectral radius < rho)."""
    return bool(np.all(np.array(spectral_radius_conditions(np.asarray(M, float), float(rho)), dtype=float) > 0))
