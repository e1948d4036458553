"""The compiled engine on the DSAC's release_sliding search at high friction with Painleve's
readings (mu_wall = 10 and 100, painleve = 1 and 2): a segfault (rc 139, not always) was reported
on these commands. Each runs as a user runs it, in a subprocess, and must exit 0 with the same
fixed point, multipliers and climb as the CasADi path (CLIMB_ENGINE=casadi: an independent
evaluation of the same equations, by CasADi's virtual machine instead of the generated C)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT

CASE = ["--set", "I1=1e-3", "--set", "omega=10"]


def climb_json(args, engine=None):
    env = dict(os.environ)
    env.pop("CLIMB_ENGINE", None)
    if engine:
        env["CLIMB_ENGINE"] = engine
    proc = subprocess.run([sys.executable, "-m", "climb.cli", *args, "--json"], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=900)
    assert proc.returncode == 0, f"rc {proc.returncode}: {proc.stderr[-2000:]}"
    return json.loads(proc.stdout)


def multipliers(d):
    return np.sort_complex(np.array([complex(a, b) for a, b in d["multipliers"]]))


@pytest.mark.parametrize("mu, painleve", [(10, 1), (100, 2)])
def test_fixed_point_search_at_high_friction_exits_cleanly_and_agrees_with_casadi(mu, painleve):
    args = ["fixed-point", "dsac", *CASE, "--set", f"mu_wall={mu}", "--set", f"painleve={painleve}"]
    ours = climb_json(args)
    theirs = climb_json(args, engine="casadi")
    assert ours["section"] == theirs["section"] == "release_sliding"
    np.testing.assert_allclose(ours["points"], theirs["points"], rtol=0, atol=1e-7)
    assert np.max(np.abs(multipliers(ours) - multipliers(theirs))) < 1e-7
    assert abs(ours["climb_per_leap"] - theirs["climb_per_leap"]) < 1e-7


def test_thirty_leaps_at_mu_10_exit_cleanly_and_agree_with_casadi():
    args = ["simulate", "dsac", *CASE, "--set", "mu_wall=10", "--set", "painleve=1", "--leaps", "30"]
    ours = climb_json(args)
    theirs = climb_json(args, engine="casadi")
    assert ours["outcome"] == theirs["outcome"] == "completed"
    assert ours["leaps_completed"] == theirs["leaps_completed"] == 30
    np.testing.assert_allclose(ours["section_points"], theirs["section_points"], rtol=0, atol=1e-7)
    assert abs(ours["t_end"] - theirs["t_end"]) < 1e-7
