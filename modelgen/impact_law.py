"""The frictional impact in closed form: Darboux-Keller's impulse process with Routh's rule and
Poisson's restitution (issue 16 item 1; docs/friction.md "Impacts").

In the contact's (n, t) frame (n into the robot) the contact point's velocity changes with the
wall's impulse P on the robot as dv = G dP, G = [[a, b], [b, c]] = A M^-1 A^T (symmetric positive
definite). The impact starts approaching (v_n < 0) and P_n grows from 0:

- while v_t has the sign s the tip slides and dP_t = -s mu dP_n (Coulomb on the cone's edge);
- where v_t reaches 0 it sticks (dP_t = -(b / c) dP_n keeps v_t = 0) if |b / c| <= mu, else the
  slip reverses (dP_t = +s mu dP_n) -- Routh's rule;
- compression ends where v_n = 0 (P_n = P_c); the impact ends at P_n = (1 + e) P_c (Poisson's
  law: the restitution phase's normal impulse is e times the compression's; kinetic energy never
  grows, Stronge 2000), e = 0 being the plastic impact.

The process is piecewise linear in P_n, so each outcome (a branch) has a closed-form impulse and
an enabling region given by a few polynomial inequalities. Every expression is written with
im = 1/mu so that mu = inf (the thesis's no-slip pin) stays finite: there the slip stops at once.
The functions take sympy expressions or numbers alike.

Branches (s = sign of v_t at the start):
  slide        slides with s throughout (target: slip s)
  stick_c      the slip stops while compressing, then sticks (target: stick)
  stick_r      the slip stops while restituting (e > 0 only), then sticks
  reverse_c    the slip stops while compressing and reverses (target: slip -s)
  reverse_r    the slip stops while restituting and reverses
"""
from __future__ import annotations

import sympy as sp

BRANCHES = ("slide", "stick_c", "stick_r", "reverse_c", "reverse_r")


def parts(a, b, c, vn, vt, im, e, s):
    vabs = s * vt                       # |v_t| on the branch's side
    q = c - s * b * im                  # im (mu c - s b) > 0: the slip s stops at a finite impulse
    w_im = a * im - s * b               # im W_s: the slip's normal compliance (times im)
    d0 = w_im * vabs + q * vn           # sign of v_n where the slip stops (times im q > 0)
    de = w_im * vabs + (1 + e) * q * vn  # the same at the end of a slide-through impact
    return vabs, q, w_im, d0, de


def conditions(branch, a, b, c, vn, vt, im, e, s):
    """The branch's enabling conditions (all > 0) for a start with v_t of sign s (s may be
    sign(v_t) itself for the stick branches, which do not care which side the slip had)."""
    vabs, q, w_im, d0, de = parts(a, b, c, vn, vt, im, e, s)
    stick_ok, reverse_ok = c - sp.Abs(b) * im, sp.Abs(b) * im - c
    return {
        "slide": [s * vt, im, w_im, de],
        "stick_c": [q, -d0, stick_ok],
        "stick_r": [w_im, d0, -de, stick_ok],
        "reverse_c": [s * vt, q, -d0, reverse_ok],
        "reverse_r": [s * vt, w_im, d0, -de, reverse_ok],
    }[branch]


def impulse(branch, a, b, c, vn, vt, im, e, s):
    """(P_n, P_t): the wall's whole impulse on the robot in the branch (closed form)."""
    vabs, q, w_im, d0, de = parts(a, b, c, vn, vt, im, e, s)
    if branch == "slide":
        p_end = -(1 + e) * vn * im / w_im
        return p_end, s * (1 + e) * vn / w_im          # P_t = -s mu P_n
    p_stop = vabs * im / q
    pt_stop = -s * vabs / q                            # -s mu P_stop
    vn_stop = vn + w_im * vabs / q
    det = a * c - b * b
    if branch.startswith("stick"):
        ratio, comp = -b / c, det / c                  # dP_t / dP_n and dv_n / dP_n while sticking
    else:
        ratio, comp = s / im, a + s * b / im           # the reversed slip: dP_t = +s mu dP_n, W_-s
    if branch.endswith("_c"):
        p_c = p_stop - vn_stop / comp
    else:
        p_c = -vn * im / w_im
    p_end = (1 + e) * p_c
    return p_end, pt_stop + (p_end - p_stop) * ratio


def post_velocity(a, b, c, vn, vt, pn, pt):
    return vn + a * pn + b * pt, vt + b * pn + c * pt
