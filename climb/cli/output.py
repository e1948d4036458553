"""What the commands print: with --json exactly one JSON object on stdout."""
from __future__ import annotations

import json
import math
import sys


def _strict(v):
    """JSON has no inf or NaN: +-inf (a friction coefficient's no-slip value) becomes the string
    "inf" / "-inf", NaN becomes null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, dict):
        return {k: _strict(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_strict(x) for x in v]
    return v


def emit_json(obj):
    text = json.dumps(obj, indent=1, sort_keys=False, default=float, allow_nan=True)
    if "Infinity" in text or "NaN" in text:
        text = json.dumps(_strict(json.loads(text)), indent=1, sort_keys=False, allow_nan=False)
    sys.stdout.write(text + "\n")


def log(msg):
    """A progress or side note: stderr, so that stdout stays the command's result."""
    print(msg, file=sys.stderr)
