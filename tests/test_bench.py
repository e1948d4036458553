"""`climb bench`: the ratios are a benchmark (printed, never asserted); what is tested is that
the baseline computes the same map (an independent scipy implementation, to the tolerances
both run at) and that the report has every key the issue names."""
import json
import subprocess
import sys

KEYS = ["map_us", "compiled_map_us", "scipy_map_us", "map_speedup_vs_scipy", "batch_maps_per_s",
        "batch_speedup_vs_one_core", "fixed_point_ms", "map_agreement", "two_process_speedup",
        "batch_vs_two_processes", "friction_map_us", "friction_map_ratio"]


def test_bench_json_reports_every_key_and_the_baseline_agrees():
    r = subprocess.run([sys.executable, "-m", "climb.cli", "bench", "--json", "--repeats", "2"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for k in KEYS:
        assert k in out, k
    # the careful scipy baseline and the compiled engine map the same point to the same image
    assert out["map_agreement"] < 1e-9
    assert out["compiled_agreement_with_default"] == 0.0     # poincare_map runs the compiled engine
