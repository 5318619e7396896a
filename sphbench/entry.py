"""The `sphbench` command's entry point: light on purpose, so that Ctrl-C during the first
seconds (importing numpy, pandas, numba and the CLI) ends in one line, not a traceback."""
import sys


def main(argv=None):
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        print("sphbench: interrupted while starting; nothing was run", file=sys.stderr)
        return 130
    return cli_main(argv)
