"""The measured numbers of an exported C package, for its README.

`make report` in the package (report.sh) writes report.json: the host's code sizes and
worst-case stack chains, and, where arm-none-eabi-gcc and qemu-system-arm are installed, the
Cortex-M4F's: instructions per real-time period and per map counted under QEMU's -icount,
painted and call-graph stack, linked code and workspace sizes, float and double. This module
runs it at export and turns the JSON into the README's rows; a package exported without the
tools says so and its user runs `make report` there.
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path


def run_report(out: Path, notes: list, timeout: float = 1800) -> dict | None:
    """report.json of the package in `out` after `make report`, or None (no make or compiler)."""
    make, cc = shutil.which("make"), shutil.which("cc") or shutil.which("gcc")
    if make is None or cc is None:
        notes.append("not measured at export (no make or C compiler): run `make report`")
        return None
    r = subprocess.run([make, "-s", "report"], cwd=out, capture_output=True, text=True, timeout=timeout)
    try:
        report = json.loads((out / "report.json").read_text())
    except (OSError, ValueError):
        report = None
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["?"])[-1]
        notes.append(f"`make report` failed at export ({tail})")
    return report


def host_rows(report: dict | None, name: str) -> list:
    """(object, text double, text float) rows and the stack chains {entry: (double, float)}."""
    host = (report or {}).get("host") or {}
    if "double" not in host or "float" not in host:
        return [], {}
    rows = [(f"{name}_engine.o", host["double"]["text"]["engine"], host["float"]["text"]["engine"]),
            (f"{name}_engine_functions.o", host["double"]["text"]["functions"], host["float"]["text"]["functions"])]
    stack = {e: (b, host["float"]["stack"].get(e)) for e, b in host["double"]["stack"].items()}
    return rows, stack


def _events(cost: dict, k: int):
    c = cost.get(f"rt_events_{k}") or {}
    return (c.get("most"), c.get("mean")) if c.get("periods") else (None, None)


def target_rows(report: dict | None, name: str) -> list:
    """One dict per real type ("float", "double") with the Cortex-M4F's numbers; [] when not measured."""
    m4 = (report or {}).get("cortex-m4f") or {}
    rows = []
    for real in ("float", "double"):
        r = m4.get(real)
        if not r:
            continue
        cost, loop = r.get("cost") or {}, r.get("loop") or {}
        rt_only = r.get("rt_only") or {}
        none_most, none_mean = _events(cost, 0)
        one_most, one_mean = _events(cost, 1)
        rows.append({
            "real": real, "counts": cost.get("counts"), "periods": cost.get("rt_periods"),
            "period_us": cost.get("rt_period_us"), "substeps": cost.get("rt_substeps"),
            "max_events": cost.get("rt_max_events"),
            "no_event_most": none_most, "no_event_mean": none_mean, "one_event_most": one_most,
            "one_event_mean": one_mean, "rhs_most": cost.get("rt_rhs_most"), "rhs_bound": cost.get("rt_rhs_bound"),
            "map": cost.get("map"), "map_section": cost.get("map_section"), "map_rhs": cost.get("map_rhs"),
            "rt_stack_painted": cost.get("rt_stack_bytes"), "map_stack_painted": cost.get("map_stack_bytes"),
            "rt_chain": r["stack"].get(f"{name}_rt_advance"), "map_chain": r["stack"].get(f"{name}_map"),
            "rt_only_chain": (rt_only.get("stack") or {}).get(f"{name}_rt_advance"),
            "text_engine": r["text"]["engine"], "text_functions": r["text"]["functions"],
            "linked_engine": (r.get("linked") or {}).get("engine"), "linked_libm": (r.get("linked") or {}).get("libm"),
            "linked_rt_engine": (rt_only.get("linked") or {}).get("engine"),
            "linked_rt_libm": (rt_only.get("linked") or {}).get("libm"),
            "workspace": cost.get("workspace_bytes"), "workspace_rt": loop.get("workspace_bytes"),
            "rt_state": cost.get("rt_state_bytes"), "compiler": m4.get("compiler"),
        })
    return rows


def fmt(v) -> str:
    """A count for a table: thousands separated, '-' when not measured."""
    return "-" if v is None else f"{v:,}"
