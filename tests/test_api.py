"""docs/api.md: the notebook example runs as written, and its numbers are the CLI's."""
from __future__ import annotations

import math
import re

import numpy as np

from conftest import ROOT, model


def test_api_example_runs_as_documented(tmp_path, monkeypatch):
    text = (ROOT / "docs" / "api.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert len(code.strip().splitlines()) <= 12
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(code, "docs/api.md", "exec"), env)  # noqa: S102 - our own documentation, not user data
    robot, gait, summary = env["robot"], env["gait"], env["summary"]
    assert (tmp_path / "dsac_gait.png").stat().st_size > 10_000
    # the documented settings reached the model: A = 40 deg, I1 and omega as set
    assert robot.params["A"] == math.radians(40) and robot.params["I1"] == 1e-3 and robot.params["omega"] == 10
    # an independent check of the orbit: one event-located map of its point returns to it
    from climb.planner.sim.poincare import Section, poincare_map
    m = model("dsac")
    r = poincare_map(m, Section(m, "release"), gait.points[0], robot.p)
    assert r.ok and np.max(np.abs(Section(m, "release").diff(r.s, gait.points[0]))) < 1e-8
    assert summary["accuracy"]["verified"] and summary["points"][0] == [float(v) for v in gait.points[0]]
