"""The `sphbench` command's entry point: light on purpose, so that Ctrl-C during the first
seconds (importing numpy, pandas, numba and the CLI) ends in one line, not a traceback."""
import sys

from .errors import STARTING_INTERRUPTED


def main(argv=None):
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        print(STARTING_INTERRUPTED, file=sys.stderr)
        return 130
    return cli_main(argv)
