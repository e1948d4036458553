"""planner.analysis.stability_ranges on diagrams built by hand, where the answer is known: the
range between the bifurcations, the ranges of one branch continued across a border collision
merged, a fold beyond both points bounding a turned-back branch, and the zero of a climb that is
linear in the parameter (then the interpolation is exact)."""
from __future__ import annotations

import pytest

from climb.planner.analysis.stability_ranges import describe, stable_ranges


def pt(v, stable, climb):
    return {"value": v, "stable": stable, "climb_per_leap": climb}


def bif(kind, v, period=1):
    return {"type": kind, "value": v, "period": period}


def test_a_stable_run_is_bounded_by_its_bifurcations_and_its_climb_zero_is_exact_for_a_linear_climb():
    # climb = 2 (v - 0.75): zero at 0.75; unstable below a Neimark-Sacker at 0.652, stable up to a
    # doubling at 1.31, the branch computed from 0.6 to 1.4
    vals = [0.6 + 0.1 * k for k in range(9)]
    pts = [pt(v, 0.652 < v < 1.31, 2 * (v - 0.75)) for v in vals]
    d = {"branches": [{"period": 1, "end": "decreasing mu: left the range; increasing: left the range",
                       "points": pts}],
         "bifurcations": [bif("neimark_sacker", 0.652), bif("period_doubling", 1.31)]}
    (r,) = stable_ranges(d)
    assert (r["from"], r["from_bound"], r["to"], r["to_bound"]) == (0.652, "neimark_sacker", 1.31, "period_doubling")
    assert r["stable_points"] == 7 and r["climbing_points"] == 6
    (z,) = r["climb_changes_sign"]
    assert z["value"] == pytest.approx(0.75, abs=1e-12) and z["climbs_towards"] == "increasing"
    assert "changes sign at mu = 0.75 " in describe("mu", [r])[0]


def test_branches_continued_across_a_border_collision_are_one_range_and_a_fold_bounds_a_turned_branch():
    first = {"period": 1, "end": "decreasing mu: border collision at mu = 1.2: modes change; increasing: left the range",
             "points": [pt(1.2 + 0.1 * k, True, 1.0) for k in range(4)]}
    second = {"period": 1, "end": "lost at mu = 0.8",
              "points": [pt(1.19999, True, 1.0), pt(1.0, True, 1.0), pt(0.8, True, -1.0)]}
    # a period-2 branch from a doubling at 2.0 down to a fold at 1.5 and back up, stable after the fold
    third = {"period": 2, "end": "left the range",
             "points": [pt(1.9, False, 0.0), pt(1.55, False, 0.0), pt(1.52, True, 0.0), pt(1.6, True, 0.0)]}
    d = {"branches": [first, second, third],
         "bifurcations": [bif("border_collision", 1.199995), bif("fold", 1.5, 2), bif("period_doubling", 2.0)]}
    one, two = stable_ranges(d)
    assert (one["from"], one["to"], one["stable_points"]) == (0.8, 1.5, 7)
    assert one["from_bound"] == "end of the computed branch (lost at mu = 0.8)"
    assert one["to_bound"] == "end of the computed branch (left the range)"
    assert one["climb_changes_sign"][0]["value"] == pytest.approx(0.9)
    assert (two["period"], two["from"], two["from_bound"], two["to"]) == (2, 1.5, "fold", 1.6)


def test_runs_apart_without_a_border_collision_between_them_stay_two_ranges():
    d = {"branches": [{"period": 1, "end": "left the range",
                       "points": [pt(1.0, True, 1.0), pt(1.1, False, 1.0), pt(1.2, True, 1.0)]}],
         "bifurcations": []}
    a, b = stable_ranges(d)
    assert a["to"] == 1.0 and a["to_bound"] == "last stable point before an unstable one" and b["from"] == 1.2


def test_a_branch_of_one_point_has_each_of_its_ends_on_its_own_side():
    """A continuation started on the end of a parameter's range (e_wall = 0) whose first step meets a
    border collision: one stable point, bounded below by the range and above by the collision."""
    d = {"branches": [{"period": 1, "points": [pt(0.0, True, -0.0097)],
                       "end": "decreasing e_wall: left the range; increasing: border collision at e_wall = 0: modes change"}],
         "bifurcations": [bif("border_collision", 0.0)]}
    (r,) = stable_ranges(d)
    assert r["from_bound"] == "end of the computed branch (left the range)"
    assert r["to_bound"] == "end of the computed branch (border collision at e_wall = 0: modes change)"
