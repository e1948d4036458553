"""`climb graph` / `climb plan` with the options of issue 18: one JSON object, one-line errors.

Independent sources: the plan's Monte-Carlo counts against its own interval (Clopper-Pearson from
scipy's Beta quantiles), the nodes' expected leaps against the JSON's own metastability blocks."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from scipy.stats import beta

PY = sys.executable
GRAPH = ["graph", "parkourbot", "--controller", "psi0=0.35,0.5", "--terrain", "d=0.6833,0.85", "--set",
         "zeta0_hat=0.85", "--grid", "16", "--maps", "5", "--check", "simulation"]


def climb(*args):
    r = subprocess.run([PY, "-m", "climb.cli", *args], capture_output=True, text=True, timeout=600)
    return r.returncode, r.stdout, r.stderr


@pytest.fixture(scope="module")
def noisy_graph(tmp_path_factory):
    f = tmp_path_factory.mktemp("g") / "pk.json"
    rc, out, err = climb(*GRAPH, "--noise", "state=0.01", "--noise", "d=0.005", "--json", "--out", str(f))
    assert rc == 0, err
    return f, json.loads(out)


def test_graph_json_reports_the_noise_and_every_nodes_expected_leaps(noisy_graph):
    _f, d = noisy_graph
    st = d["stats"]["metastability"]
    assert st["noise"]["state"] == {"x_dot": 0.01, "y_dot": 0.01} and st["noise"]["params"] == {"d": 0.005}
    assert st["samples_per_cell"] == 20
    for n in d["nodes"]:
        assert n["expected_leaps"] == n["metastability"]["expected_leaps"]
        assert n["expected_leaps"] == "inf" or n["expected_leaps"] >= 1
    for e in d["edges"]:
        assert 0 <= e["failure_probability"] <= 1


def test_plan_with_a_risk_budget_reports_its_monte_carlo_interval(noisy_graph):
    f, _d = noisy_graph
    rc, out, err = climb("plan", "parkourbot", "--graph", str(f), "--from", "psi0=0.5,d=0.6833", "--to",
                         "psi0=0.5,d=0.85", "--risk-budget", "0.4", "--mc", "300", "--json")
    assert rc == 0, err
    res = json.loads(out)
    mc = res["simulation"]["monte_carlo"]
    k, n = mc["successes"], mc["runs"]
    assert n == 300 and mc["rate"] == pytest.approx(k / n)
    lo = beta.ppf(0.025, k, n - k + 1) if k else 0.0
    hi = beta.ppf(0.975, k + 1, n - k) if k < n else 1.0
    assert mc["clopper_pearson95"] == pytest.approx([lo, hi], abs=1e-9)
    assert 0 <= res["simulation"]["predicted_failure"] <= 1


@pytest.mark.parametrize("extra, message", [
    (["--noise", "state=-0.1"], "finite number >= 0"),
    (["--noise", "wall=0.1"], "not a parameter of parkourbot"),
    (["--uncertain", "k=525"], "expects NAME=VALUE±PCT%"),
    (["--uncertain", "k=525+-200%"], "percentage"),
    (["--risk-budget", "1.5"], "between 0 and 1"),
    (["--cost", "robust"], "--cost robust needs --uncertain"),
])
def test_bad_options_are_one_line_errors(noisy_graph, extra, message):
    f, _d = noisy_graph
    rc, out, err = climb("plan", "parkourbot", "--graph", str(f), "--from", "psi0=0.5,d=0.6833", "--to",
                         "psi0=0.5,d=0.85", *extra)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and message in err, err
