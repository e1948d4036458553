"""`climb run`: the main job on the built-in defaults (climb.mainjob)."""
from __future__ import annotations

from .output import log


def cmd_run(args):
    from climb.mainjob import main_job
    main_job(args.out, say=print, log=log)
