"""Installation hygiene: one import package (climb) in site-packages, no generic top-level names."""
import subprocess
import sys


def test_only_climb_is_importable_outside_the_checkout(tmp_path):
    # run from an unrelated folder so that the checkout is not on sys.path
    code = ("import importlib.util as u, climb.planner.sim.model as m, climb.modelgen.spec, climb.generated;"
            "print([u.find_spec(n) is None for n in ('planner', 'modelgen', 'generated')], len(m.available_models()))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    assert out.split() == ["[True,", "True,", "True]", "6"]
