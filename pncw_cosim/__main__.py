"""The console script ``pncw-cosim`` and ``python -m pncw_cosim``: SIGINT and SIGTERM are
caught first, then the command line is imported and run.

The command line's imports (numpy, fmpy, the components) take a few tenths of a second; a
signal then would end the process with a traceback (SIGINT) or by the signal (SIGTERM).
Caught here, the first one is recorded and handed to :func:`pncw_cosim.cli.main`, which stops
before the command starts: one line, exit 128 + the signal's number. Only a signal during the
interpreter's own start-up, before this module runs, still takes its default action.
"""

import sys

try:  # the interpreter's own module, loaded already: `signal` would import enum first
    import _signal as signal
except ImportError:  # another Python implementation
    import signal

#: the first signal caught before the command line took over (at most one)
_caught: list[int] = []


def _record(signum, frame) -> None:
    if not _caught:
        _caught.append(signum)


def main() -> int:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _record)
    from .cli import main as cli_main

    return cli_main(caught=_caught)


if __name__ == "__main__":
    sys.exit(main())
