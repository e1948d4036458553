"""What the commands print: with --json exactly one JSON object on stdout."""
from __future__ import annotations

import json
import sys


def emit_json(obj):
    sys.stdout.write(json.dumps(obj, indent=1, sort_keys=False, default=float) + "\n")


def log(msg):
    """A progress or side note: stderr, so that stdout stays the command's result."""
    print(msg, file=sys.stderr)
