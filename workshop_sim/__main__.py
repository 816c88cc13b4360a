"""The ``workshop-sim`` command and ``python -m workshop_sim``, with Ctrl-C caught early.

The ``workshop-sim`` script calls :func:`main` here rather than
:func:`workshop_sim.cli.main`, so that a signal that lands while the command
line's own modules are still being imported (before its handlers are in place)
ends the process with one line and the usual exit code, not a traceback.
"""

import os
import sys


def main() -> int:
    """Import the command line and run it; exit 130 on a Ctrl-C during the import."""
    try:
        from workshop_sim.cli import main as command_line
    except KeyboardInterrupt:
        # os._exit: a KeyboardInterrupt that passed through the import machinery would make
        # CPython end by SIGINT instead of with the code returned.
        os.write(2, b"interrupted\n")
        os._exit(130)
    return command_line()


if __name__ == "__main__":
    sys.exit(main())
