"""Exit codes of every command, the exception class -> exit code mapping main() uses, and
CliError (docs/errors.md is generated from these, climb.errors_doc)."""
from __future__ import annotations

EXIT_OK = 0
EXIT_STALE = 1
EXIT_BAD_INPUT = 2
EXIT_NO_ORBIT = 3
EXIT_OUTCOME = 4
EXIT_NOT_VERIFIED = 5
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130
EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_STALE: "`climb derive --check`: the generated files are not what the specs give",
    EXIT_BAD_INPUT: "bad input: a malformed or unsafe spec or published file, an unknown model, section or "
                    "parameter, a value that is not finite or outside its admissible range, a mass matrix "
                    "that is not positive definite, a usage error",
    EXIT_NO_ORBIT: "`climb fixed-point`: no periodic orbit was found (the message gives the reason, often an outcome); "
                   "`climb optimize`: no gait in the box satisfies the constraints",
    EXIT_OUTCOME: "`climb simulate`: the run ended with a named outcome before completing its leaps",
    EXIT_NOT_VERIFIED: "`climb fixed-point`: an orbit was found but its independent verification did not "
                       "reach --rtol/--atol; `climb optimize`: shooting, simulation or that check did not confirm "
                       "the NLP's optimum",
    EXIT_INTERNAL: "internal error (a bug): one line; rerun with --debug for the traceback",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C)",
}

# what main() reports as bad input (one line, EXIT_BAD_INPUT unless exit_code_for says more)
INPUT_ERRORS = (ValueError, KeyError, RuntimeError, OSError, ArithmeticError)


def exit_code_for(exc_type) -> int:
    """The exit code main() gives an exception class (CliError carries its own)."""
    from climb.planner.sim.accuracy import AccuracyError
    from climb.planner.sim.poincare import NoOrbit
    if issubclass(exc_type, AccuracyError):
        return EXIT_NOT_VERIFIED
    if issubclass(exc_type, NoOrbit):
        return EXIT_NO_ORBIT
    if issubclass(exc_type, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if issubclass(exc_type, INPUT_ERRORS):
        return EXIT_BAD_INPUT
    return EXIT_INTERNAL


class CliError(Exception):
    """A command-line error with its exit code; the message is one line."""

    def __init__(self, msg, code=EXIT_BAD_INPUT, payload=None):
        super().__init__(msg)
        self.code = code
        self.payload = payload


def one_line(msg) -> str:
    """A message as one printable line: control characters and line breaks (which a user's
    file or --set text may carry into it) are shown escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(msg))
