"""`climb`: the command-line tool, a thin layer over modelgen, planner and climb.mainjob.

Errors are one line on stderr and a non-zero exit; --debug shows the traceback.
With --json a command prints exactly one JSON object on stdout.

`parser` builds the whole parser (the options several commands share are defined once, in
`options`); each command is a function in the module of its family: `models` (models, derive,
params), `orbits` (fixed-point, simulate), `dtar`, `audit`, `export` (export-c, bench),
`analysis` (continue, sweep, reproduce), `planning` (graph, plan), `run` (the main job). A
command parses its arguments, calls the package function that does the work, and prints.
`errors` holds the exit codes and CliError, `output` the printing of JSON.
"""
from __future__ import annotations

import sys

from .errors import EXIT_CODES, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, INPUT_ERRORS, CliError, exit_code_for, one_line
from .output import emit_json
from .parser import build_parser

__all__ = ["main", "build_parser", "CliError", "EXIT_CODES", "exit_code_for"]


def main(argv=None) -> int:
    """Run one command line (default sys.argv[1:]); returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except CliError as exc:
        if args.debug:
            raise
        if exc.payload is not None:
            emit_json(exc.payload)
        print(f"climb: error: {one_line(exc)}", file=sys.stderr)
        return exc.code
    except INPUT_ERRORS as exc:
        if args.debug:
            raise
        msg = one_line(str(exc).splitlines()[0]) if str(exc).strip() else type(exc).__name__
        if getattr(args, "json", False):
            emit_json({"error": msg})
        print(f"climb: error: {msg}", file=sys.stderr)
        return exit_code_for(type(exc))
    except KeyboardInterrupt:
        print("climb: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # anything else is a bug: still one line unless --debug
        if args.debug:
            raise
        print(f"climb: internal error: {type(exc).__name__}: {one_line(str(exc).splitlines()[0]) if str(exc).strip() else ''} "
              "(rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_OK
